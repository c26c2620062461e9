"""pftc-campaign: fault campaigns scored against each design's certificate, on Dask.

    pftc-campaign CONFIG.yaml [--scheduler ADDRESS] [--workers N] [--resume] [--output-dir DIR]
    pftc-campaign CONFIG.yaml --replay CONTROLLER:SAMPLE      one run again, alone

A campaign file (config/campaigns/faults.yaml) names the controllers (gains files) and the space
to sample; every controller flies every sample, so the designs meet the same faults. Each axis
is a value spec: a value, a list (one of them, equally likely), {choice: [...], weights: [...]}
or {uniform: [low, high]}. Sample i is drawn from numpy's generator seeded [seed, i] alone, so
it does not depend on the others, on the chunking or on the workers.

Each run is scored by `Scorer` while it flies (nothing is kept per sample): stayed in the
model's domain (else lost, with when and why), saturated or not, the time after each fault until
both outputs are back in the band (|y_j - r_j| <= 5 % of the manoeuvre's largest amplitude,
max_j,t |r_j(t)|) for good before the next fault, peak tracking deviations and
surface deflections, and the peak of the design's performance output z_a = C_z x_a + D_z L delta
(L delta the delivered deflections) against gamma times the peak of ||y_r||.

What the certificate covers (`coverage`): Theorem 1 (and 2) bound the peak with a
parameter-dependent Lyapunov function, so they speak for a fault case constant from the start, in
the convex hull of the design's vertices, with F inside its bound (Theorem 2: ||F|| <= 1, also
time-varying, its Lyapunov function does not depend on F; Theorem 1: F = 0), not across a switch
from one case to another. The classical peak-to-peak design's common Lyapunov matrix covers
arbitrary switching inside the hull. Both assume the linear plant and an unsaturated (linear)
loop; an H-infinity gamma (lq_hinf) bounds no peak. For a covered run peak(z_a) <= gamma
peak(y_r) must hold: a violation (or a covered run lost) is a defect. For the others the ratio
peak(z_a) / (gamma peak(y_r)) is reported as a figure.

Execution: the runs are cut into chunks of `chunk_size` (per controller, plant and integration
path; fixed by the file, not by the workers), each a task on a Dask cluster (a local one with
--workers processes by default, or the scheduler at --scheduler) that simulates its runs as one
vectorised batch (pftc_ros.sim.simulate: the exact discrete-time path on the linear plant with
constant F, RK4 on the 6-DOF (a compiled call per period, pftc_ros.sim.sixdof_kernels; engine)
and for time-varying F) and returns its rows; the client writes each
finished chunk as one Parquet file (atomically), so an interrupted campaign loses only the chunks
in flight and --resume runs only the missing ones. Output in reports/campaign_<name>/: chunks/,
summary.md, figures and replay/ scenario files of the worst cases.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from admire_sim_ros.actuators import FAULT_TYPES, FaultSpecError, resolve_actuators
from admire_sim_ros.aircraft.linear_model import INPUT_NAMES, LinearAircraft, Uncertainty, load_linear_model
from admire_sim_ros.files import is_write_failure, output_problem, read_document, write_failure
from admire_sim_ros.scenario import ScenarioError, _Reader, parse_scenario
from pftc_ros.campaign.chunks import ChunkError, audit, write_chunk
from pftc_ros.sim import kernels
from pftc_ros.sim.simulate import Run, run_batch
from pftc_ros.synthesis.augmented import AugmentedPlant, PerformanceWeights
from pftc_ros.synthesis.faults import enumerate_outages
from pftc_ros.synthesis.gains import GainsFileError, load_gains

PLANTS = ('linear', 'sixdof')
UNCERTAINTY_KINDS = ('none', 'constant', 'time_varying')
MANOEUVRES = ('step', 'doublet', 'pilot')
#: Dryden intensities a campaign draws (aircraft.turbulence.INTENSITIES less 'custom')
TURBULENCE_LEVELS = ('none', 'light', 'moderate', 'severe')
GUST_AXES = ('u', 'v', 'w')
#: the sensors' channels (admire_sim_ros.sensors): the 6-DOF PFTC's bank is measured ideal
SENSOR_CHANNELS = ('alpha', 'beta', 'p', 'q', 'r')
#: Lyapunov function behind each design method's gamma
LYAPUNOV = {'theorem1': 'parameter-dependent', 'theorem2': 'parameter-dependent',
            'p2p': 'common', 'lq_hinf': 'common'}


class CampaignError(ValueError):
    """A campaign file (or request) that cannot be run, naming the file and the field."""


# --- value specs ------------------------------------------------------------------------------

@dataclass(frozen=True)
class Spec:
    """A sampled axis: const (one value), choice (values, weights) or uniform (low, high)."""

    kind: str
    values: tuple
    weights: tuple | None = None

    def draw(self, rng):
        if self.kind == 'const':
            return self.values[0]
        if self.kind == 'uniform':
            return float(rng.uniform(*self.values))
        p = None if self.weights is None else np.asarray(self.weights) / sum(self.weights)
        return self.values[int(rng.choice(len(self.values), p=p))]


class _Fields(_Reader):
    """Validation of one campaign file (the scenario reader's mapping checks, and the campaign's
    value specs): every error names the file and the field."""

    error = CampaignError

    def number(self, value, where, low=None, high=None, integer=False):
        ok = not isinstance(value, bool) and isinstance(value, (int, float)) and \
            math.isfinite(value) and (not integer or float(value).is_integer())
        ok = ok and (low is None or value >= low) and (high is None or value <= high)
        if not ok:
            rng = f' in [{low}, {high}]' if low is not None and high is not None else \
                (f' >= {low}' if low is not None else '')
            self.fail(where, f'must be a finite {"integer" if integer else "number"}{rng}, '
                             f'got {value!r}')
        return int(value) if integer else float(value)

    def spec(self, data, where, *, words=None, low=None, high=None, integer=False):
        """A value spec of numbers in [low, high] or of the given words."""
        def one(v, w):
            if words is not None:
                if v not in words:
                    self.fail(w, f'{v!r} unknown; accepted: {", ".join(map(str, words))}')
                return v
            return self.number(v, w, low, high, integer)

        if isinstance(data, dict):
            if set(data) == {'uniform'}:
                if words is not None or integer:
                    self.fail(where, 'uniform is for real numbers; give a list or {choice: ...}')
                v = data['uniform']
                if not isinstance(v, list) or len(v) != 2:
                    self.fail(where + '.uniform', 'must be [low, high]')
                lo, hi = one(v[0], where + '.uniform[0]'), one(v[1], where + '.uniform[1]')
                if not lo <= hi:
                    self.fail(where + '.uniform', f'low {lo} must not exceed high {hi}')
                return Spec('uniform', (lo, hi))
            self.mapping(data, where, {'choice', 'weights'}, required=('choice',))
            values, weights = data['choice'], data.get('weights')
        elif isinstance(data, list):
            values, weights = data, None
        else:
            return Spec('const', (one(data, where),))
        if not values:
            self.fail(where, 'a list of values must not be empty')
        values = tuple(one(v, f'{where}[{i}]') for i, v in enumerate(values))
        if weights is not None:
            if not isinstance(weights, list) or len(weights) != len(values):
                self.fail(where + '.weights', f'must be a list of {len(values)} numbers >= 0')
            weights = tuple(self.number(w, f'{where}.weights[{i}]', low=0)
                            for i, w in enumerate(weights))
            if not sum(weights) > 0:
                self.fail(where + '.weights', 'must not all be 0')
        return Spec('choice', values, weights)


# --- the campaign file ------------------------------------------------------------------------

TOP = {'name', 'description', 'seed', 'samples', 'chunk_size', 'model', 'aero_schedule',
       'design_model', 'controllers', 'run', 'plant', 'faults', 'uncertainty', 'manoeuvre',
       'turbulence', 'sensors', 'score'}
TURBULENCE_FIELDS = {'intensity', 'gusts'}
GUST_FIELDS = {'probability', 'start', 'length_m', 'amplitude_mps', 'axis'}
SENSOR_FIELDS = {'noise_std', 'noise_scale', 'bias', 'bias_scale', 'delay_steps'}
FAULT_FIELDS = {'count', 'type', 'max_failed', 'extra_sets', 'extra_weight', 'effectiveness',
                'hardover_deg', 'at_start', 'onset', 'intermittent', 'duration'}


@dataclass(frozen=True)
class Campaign:
    name: str
    description: str
    seed: int
    samples: int
    chunk_size: int
    model_path: Path
    aero_path: Path
    controllers: tuple            # gains file paths
    run: dict                     # duration, control_rate, integration_substeps, actuators, controller
    plant: Spec
    faults: dict                  # name -> Spec (and max_failed int)
    uncertainty: dict             # kind Spec, D, E1, E2, pool, hold Spec
    manoeuvre: dict               # kind, start, alpha_deg, beta_deg, sign, width Specs
                                  # (and pilot_refs: the pilot scenario's references)
    band: float
    return_within: float
    path: Path
    fingerprint: str = ''
    extra: dict = field(default_factory=dict)
    #: intensity Spec and gusts (None, or probability and start, length_m, amplitude_mps,
    #: axis Specs); None: still air, nothing drawn
    turbulence: dict | None = None
    #: noise_std, bias (5 values each, rad, rad/s), noise_scale, bias_scale, delay_steps Specs;
    #: None: ideal sensors, nothing drawn
    sensors: dict | None = None
    design_model_path: Path | None = None


def load_campaign(path) -> Campaign:
    """Read and validate a campaign file (see the module docstring and faults.yaml)."""
    path = Path(path)
    f = _Fields(path)
    data = read_document(path, CampaignError, 'campaign file')
    f.mapping(data, 'campaign', TOP, required=('name', 'samples', 'controllers'))
    name = data['name']
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in '_-' for c in name):
        f.fail('name', f'must be a non-empty name of letters, digits, _ and - (it names the '
                       f'output folder), got {name!r}')
    base = path.parent

    def file(value, where):
        if not isinstance(value, str) or not value:
            f.fail(where, f'must be a file path (relative to the campaign file), got {value!r}')
        p = (base / value).resolve()
        if not p.is_file():
            f.fail(where, f'no such file: {p}')
        return p

    ctl = data['controllers']
    if not isinstance(ctl, list) or not ctl:
        f.fail('controllers', 'must be a non-empty list of gains files')
    controllers = tuple(file(c, f'controllers[{i}]') for i, c in enumerate(ctl))
    if len(set(controllers)) != len(controllers):
        f.fail('controllers', 'lists a gains file twice')

    run = f.mapping(data.get('run', {}) or {}, 'run',
                    {'duration', 'control_rate', 'integration_substeps', 'actuators',
                     'controller'})
    run = {'duration': f.number(run.get('duration', 20.0), 'run.duration', 0.01, 3600),
           'control_rate': f.number(run.get('control_rate', 100.0), 'run.control_rate', 1,
                                    10000),
           'integration_substeps': f.number(run.get('integration_substeps', 2),
                                            'run.integration_substeps', 1, 1000, integer=True),
           'actuators': run.get('actuators', {}) or {},
           'controller': run.get('controller', {}) or {}}
    duration = run['duration']

    fd = f.mapping(data.get('faults', {}) or {}, 'faults', FAULT_FIELDS)
    faults = {
        'count': f.spec(fd.get('count', 1), 'faults.count', low=0, high=4, integer=True),
        'type': f.spec(fd.get('type', list(FAULT_TYPES)), 'faults.type', words=FAULT_TYPES),
        'max_failed': f.number(fd.get('max_failed', 2), 'faults.max_failed', 1, 5, integer=True),
        'extra_sets': _extra_sets(f, fd.get('extra_sets', [])),
        'extra_weight': f.number(fd.get('extra_weight', 0.0), 'faults.extra_weight', 0, 1),
        'effectiveness': f.spec(fd.get('effectiveness', [0.25, 0.5, 0.75]),
                                'faults.effectiveness', low=0, high=0.999999),
        'hardover_deg': f.spec(fd.get('hardover_deg', {'uniform': [-10, 10]}),
                               'faults.hardover_deg', low=-90, high=90),
        'at_start': f.number(fd.get('at_start', 0.0), 'faults.at_start', 0, 1),
        'onset': f.spec(fd.get('onset', {'uniform': [0.0, duration / 2]}), 'faults.onset', low=0,
                        high=duration),
        'intermittent': f.number(fd.get('intermittent', 0.0), 'faults.intermittent', 0, 1),
        'duration': f.spec(fd.get('duration', {'uniform': [min(0.5, duration / 4),
                                                           min(3.0, duration / 2)]}),
                           'faults.duration',
                           low=1e-3, high=duration),
    }

    ud = f.mapping(data.get('uncertainty', {}) or {}, 'uncertainty',
                   {'kind', 'D', 'E1', 'E2', 'pool', 'hold'})
    kind = f.spec(ud.get('kind', 'none'), 'uncertainty.kind', words=UNCERTAINTY_KINDS)
    uncertainty = {'kind': kind, 'pool': f.number(ud.get('pool', 6), 'uncertainty.pool', 2, 1000,
                                                  integer=True),
                   'hold': f.spec(ud.get('hold', [0.05, 0.5]), 'uncertainty.hold', low=1e-3,
                                  high=duration)}
    needs_F = kind.values != ('none',)
    if needs_F or any(k in ud for k in ('D', 'E1', 'E2')):
        missing = [k for k in ('D', 'E1', 'E2') if k not in ud]
        if missing:
            f.fail('uncertainty', f'kind {list(kind.values)} needs D, E1 and E2 ([dA, dB] = '
                                  f'D F [E1, E2]); missing {missing}')
        try:
            U = Uncertainty(*(np.array(ud[k], dtype=float) for k in ('D', 'E1', 'E2')))
            U.check(load_linear_model(file(data.get('model', '../admire/admire_linear.json'),
                                           'model')))
        except (TypeError, ValueError) as exc:
            f.fail('uncertainty', str(exc))
        uncertainty['matrices'] = {k: np.array(ud[k], dtype=float).tolist()
                                   for k in ('D', 'E1', 'E2')}

    md = f.mapping(data.get('manoeuvre', {}) or {}, 'manoeuvre',
                   {'kind', 'start', 'alpha_deg', 'beta_deg', 'sign', 'width', 'pilot'})
    manoeuvre = {
        'kind': f.spec(md.get('kind', list(MANOEUVRES)), 'manoeuvre.kind', words=MANOEUVRES),
        'start': f.spec(md.get('start', min(1.0, duration / 4)), 'manoeuvre.start', low=0,
                        high=duration),
        'alpha_deg': f.spec(md.get('alpha_deg', {'uniform': [-3.0, 6.0]}),
                            'manoeuvre.alpha_deg', low=-10, high=10),
        'beta_deg': f.spec(md.get('beta_deg', {'uniform': [-2.0, 2.0]}), 'manoeuvre.beta_deg',
                           low=-10, high=10),
        'sign': f.spec(md.get('sign', 'positive'), 'manoeuvre.sign',
                       words=('positive', 'negative')),
        'width': f.spec(md.get('width', {'uniform': [min(1.0, duration / 4),
                                                     min(3.0, duration / 2)]}),
                        'manoeuvre.width', low=0.01, high=duration),
    }
    if 'pilot' in manoeuvre['kind'].values:
        manoeuvre['pilot_refs'] = _pilot_references(
            f, file(md.get('pilot', '../scenarios/pilot_sixdof.yaml'), 'manoeuvre.pilot'),
            duration)
    elif 'pilot' in md:
        f.fail('manoeuvre.pilot', 'names the pilot scenario of manoeuvre kind pilot, which '
                                  'manoeuvre.kind does not draw')
    turbulence = _turbulence_section(f, data.get('turbulence'), duration)
    sensors = _sensors_section(f, data.get('sensors'))
    act = run['actuators'] if isinstance(run['actuators'], dict) else {}
    limit_deg = act.get('limit_deg', math.degrees(act['limit']) if isinstance(
        act.get('limit'), (int, float)) else 25.0)
    hv = faults['hardover_deg'].values
    if isinstance(limit_deg, (int, float)) and max(abs(v) for v in hv) > limit_deg:
        f.fail('faults.hardover_deg', f'hardover positions must be within the actuator limit '
                                      f'+-{limit_deg} deg, got {list(hv)}')
    if manoeuvre['kind'].values != ('pilot',) and all(
            manoeuvre[k].values == (0,) or manoeuvre[k].values == (0.0,)
            for k in ('alpha_deg', 'beta_deg')):
        f.fail('manoeuvre', 'alpha_deg and beta_deg are both 0: the band and the bound are '
                            'relative to the reference, a campaign needs a manoeuvre')
    sd = f.mapping(data.get('score', {}) or {}, 'score', {'band', 'return_within'})
    seed = f.number(data.get('seed', 0), 'seed', 0, 2**63 - 1, integer=True)
    plant = f.spec(data.get('plant', 'linear'), 'plant', words=PLANTS)
    if turbulence is not None and plant.values != ('sixdof',):
        f.fail('turbulence', f'turbulence and gusts are flown on the 6-DOF only; plant draws '
                             f'{list(plant.values)} (set plant: sixdof)')
    campaign = Campaign(
        name=name, description=str(data.get('description', '')), seed=seed,
        samples=f.number(data['samples'], 'samples', 1, 10**7, integer=True),
        chunk_size=f.number(data.get('chunk_size', 500), 'chunk_size', 1, 10**6, integer=True),
        model_path=file(data.get('model', '../admire/admire_linear.json'), 'model'),
        aero_path=file(data.get('aero_schedule', '../admire/aero_schedule.json'),
                       'aero_schedule'),
        controllers=controllers, run=run, plant=plant,
        faults=faults, uncertainty=uncertainty, manoeuvre=manoeuvre,
        turbulence=turbulence, sensors=sensors,
        design_model_path=_design_model(file, data),
        band=f.number(sd.get('band', 0.05), 'score.band', 1e-4, 1),
        return_within=f.number(sd.get('return_within', min(5.0, duration / 2)),
                               'score.return_within', 0, duration),
        path=path)
    if plant.values != ('sixdof',) and campaign.design_model_path is not None:
        from admire_sim_ros.aircraft.linear_model import load_model
        design = load_model(campaign.design_model_path).checksum()
        for i, p in enumerate(controllers):
            try:
                designed_for = json.loads(p.read_text()).get('model', {}).get('checksum')
            except (ValueError, AttributeError):
                continue                       # load_claims names what is wrong with it
            if designed_for == design:
                f.fail(f'controllers[{i}]', f'{p.stem} is a 6-DOF PFTC (designed on '
                                            f'{campaign.design_model_path.name}): it flies plant '
                                            f'sixdof only, but plant draws {list(plant.values)} '
                                            f'(set plant: sixdof)')
    # the run settings are checked by the scenario loader on a sample scenario
    try:
        parse_scenario(_base_scenario(campaign), f'{path}: run')
    except ScenarioError as exc:
        raise CampaignError(str(exc)) from None
    digest = hashlib.sha256(path.read_bytes())
    extra_files = tuple(p for p in (campaign.design_model_path,) if p is not None) + (
        (file(md.get('pilot', '../scenarios/pilot_sixdof.yaml'), 'manoeuvre.pilot'),)
        if 'pilot_refs' in manoeuvre else ())
    for p in (campaign.model_path, campaign.aero_path) + controllers + extra_files:
        digest.update(p.read_bytes())
    return _replace(campaign, fingerprint='sha256:' + digest.hexdigest())


def _design_model(file, data) -> Path | None:
    """The 6-DOF PFTCs' design model: the file's design_model, else admire_sixdof_design.json
    beside the campaign's linear model where there is one (None: no 6-DOF PFTC can be loaded)."""
    if 'design_model' in data:
        return file(data['design_model'], 'design_model')
    beside = file(data.get('model', '../admire/admire_linear.json'), 'model').parent / \
        'admire_sixdof_design.json'
    return beside if beside.is_file() else None


def _pilot_references(f: _Fields, path: Path, duration: float) -> tuple:
    """The references of the pilot scenario (a scenario file, config/scenarios/pilot_sixdof.yaml)
    that start within the run: manoeuvre kind pilot flies them as they are (its faults are
    the campaign's, drawn)."""
    try:
        data = read_document(path, ScenarioError, 'scenario file')
        parse_scenario(data, str(path))
    except ScenarioError as exc:
        f.fail('manoeuvre.pilot', str(exc))
    refs = tuple(dict(r) for r in data.get('references', []) if float(r['start']) < duration)
    if not refs:
        f.fail('manoeuvre.pilot', f'{path}: no reference starts within the run\'s {duration:g} s')
    return refs


def _turbulence_section(f: _Fields, data, duration: float):
    """The campaign's turbulence section: intensity (a value spec of TURBULENCE_LEVELS), each
    sample with its own seed, and discrete 1-cosine gusts (gusts.probability of one per run,
    its start (s), length_m, amplitude_mps and axis value specs). None: still air."""
    if data is None:
        return None
    d = f.mapping(data or {}, 'turbulence', TURBULENCE_FIELDS)
    out = {'intensity': f.spec(d.get('intensity', 'none'), 'turbulence.intensity',
                               words=TURBULENCE_LEVELS), 'gusts': None}
    if d.get('gusts') is not None:
        g = f.mapping(d['gusts'], 'turbulence.gusts', GUST_FIELDS)
        out['gusts'] = {
            'probability': f.number(g.get('probability', 1.0), 'turbulence.gusts.probability',
                                    0, 1),
            'start': f.spec(g.get('start', {'uniform': [0.0, duration / 2]}),
                            'turbulence.gusts.start', low=0, high=duration),
            'length_m': f.spec(g.get('length_m', {'uniform': [30.0, 300.0]}),
                               'turbulence.gusts.length_m', low=1e-3, high=10000),
            'amplitude_mps': f.spec(g.get('amplitude_mps', {'uniform': [-5.0, 5.0]}),
                                    'turbulence.gusts.amplitude_mps', low=-30, high=30),
            'axis': f.spec(g.get('axis', list(GUST_AXES)), 'turbulence.gusts.axis',
                           words=GUST_AXES)}
    return out


def _sensors_section(f: _Fields, data):
    """The campaign's sensors section: per-channel noise_std and bias (5 values, rad and rad/s,
    on alpha, beta, p, q, r) scaled per sample by the noise_scale (>= 0) and bias_scale value
    specs, and delay_steps (an integer value spec, sample periods). None: ideal sensors."""
    if data is None:
        return None
    d = f.mapping(data or {}, 'sensors', SENSOR_FIELDS)

    def channels(key):
        v = d.get(key, [0.0] * len(SENSOR_CHANNELS))
        if not isinstance(v, list) or len(v) != len(SENSOR_CHANNELS):
            f.fail(f'sensors.{key}', f'must be a list of {len(SENSOR_CHANNELS)} numbers, one per '
                                     f'channel {", ".join(SENSOR_CHANNELS)} (rad, rad/s), got '
                                     f'{v!r}')
        low = 0 if key == 'noise_std' else -1
        return tuple(f.number(x, f'sensors.{key}[{i}]', low, 1) for i, x in enumerate(v))

    return {'noise_std': channels('noise_std'), 'bias': channels('bias'),
            'noise_scale': f.spec(d.get('noise_scale', 1.0), 'sensors.noise_scale', low=0,
                                  high=100),
            'bias_scale': f.spec(d.get('bias_scale', 0.0), 'sensors.bias_scale', low=-100,
                                 high=100),
            'delay_steps': f.spec(d.get('delay_steps', 0), 'sensors.delay_steps', low=0,
                                  high=1000, integer=True)}


def _extra_sets(f: _Fields, value) -> tuple:
    """Actuator sets sampled besides the enumeration: each a name, a group or a list."""
    if not isinstance(value, list):
        f.fail('faults.extra_sets', 'must be a list of actuator sets (a name, a group such as '
                                    'elevons, or a list of names)')
    out = []
    for i, v in enumerate(value):
        try:
            out.append([INPUT_NAMES[j] for j in resolve_actuators(v)])
        except FaultSpecError as exc:
            f.fail(f'faults.extra_sets[{i}]', exc.reason)
    return tuple(out)


def _replace(c: Campaign, **changes) -> Campaign:
    values = {k: getattr(c, k) for k in c.__dataclass_fields__}
    values.update(changes)
    return Campaign(**values)


def _base_scenario(c: Campaign) -> dict:
    run = c.run
    return {'name': c.name, 'duration': run['duration'], 'control_rate': run['control_rate'],
            'integration_substeps': run['integration_substeps'], 'actuators': run['actuators'],
            'controller': run['controller'], 'references': [], 'faults': []}


# --- controllers and what their certificates claim ------------------------------------------

@dataclass(frozen=True)
class Claim:
    """A design and what its certificate claims: gamma (peak-to-peak or H-infinity), which
    Lyapunov function stands behind it, the vertices of its fault set, whether it was designed
    against the uncertainty, and its performance output z_a = C_z x_a + D_z L u."""

    name: str
    path: str
    K: np.ndarray
    method: str
    gamma: float
    gamma_kind: str
    lyapunov: str
    vertices: np.ndarray
    robust: bool
    C_z: np.ndarray
    D_z: np.ndarray
    #: a 6-DOF PFTC (sixdof_loop.is_sixdof_design of its design model): it flies the 6-DOF
    #: with its loop structure (sixdof_loop.gains_structure), measuring the design model's
    #: states (sixdof_loop.sixdof_plant), without anti-windup (sixdof_loop.ANTI_WINDUP)
    sixdof: bool = False
    structure: object = None


def _designed_for(path, payload_model: dict, models) -> tuple:
    """The model (of `models`) a gains file was designed for, by its checksum."""
    want = payload_model.get('checksum')
    for m in models:
        if m is not None and m.checksum() == want:
            return m
    return models[0]


def load_claims(campaign: Campaign, model, design_model=None) -> list:
    """The Claim of every controller: each gains file loaded against the model it was
    designed for, the campaign's linear model or (a 6-DOF PFTC) the 6-DOF design model."""
    from pftc_ros.synthesis import sixdof_loop
    claims = []
    for i, p in enumerate(campaign.controllers):
        try:
            payload_model = json.loads(Path(p).read_text()).get('model', {}) or {}
        except (OSError, ValueError, AttributeError):
            payload_model = {}
        m = _designed_for(p, payload_model if isinstance(payload_model, dict) else {},
                          (model, design_model))
        try:
            g = load_gains(p, m)
        except GainsFileError as exc:
            raise CampaignError(f'{campaign.path}: controllers[{i}]: {exc}') from None
        sixdof = sixdof_loop.is_sixdof_design(m)
        w = g.payload.get('performance_weights') or {}
        try:
            plant = AugmentedPlant(m, PerformanceWeights(w['integral_error'], w['outputs'],
                                                         w['deflections'], w.get('states', ())))
            structure = sixdof_loop.gains_structure(m, g) if sixdof else None
        except (KeyError, TypeError, ValueError) as exc:
            raise CampaignError(f'{p}: performance_weights or loop unusable ({exc})') from None
        if sixdof and campaign.plant.values != ('sixdof',):
            raise CampaignError(f'{campaign.path}: controllers[{i}]: {g.name} is a 6-DOF PFTC: '
                                f'it flies plant sixdof only, but plant draws '
                                f'{list(campaign.plant.values)} (set plant: sixdof)')
        kind = g.payload.get('certificate', {}).get('gamma_kind') or \
            ('hinf' if g.method == 'lq_hinf' else 'peak_to_peak')
        claims.append(Claim(
            name=g.name, path=str(p), K=np.array(g.K), method=g.method, gamma=g.gamma,
            gamma_kind=kind, lyapunov=LYAPUNOV.get(g.method, 'unknown'),
            vertices=np.array([l for _, l in g.fault_cases], dtype=float).reshape(-1, 6),
            robust=g.method == 'theorem2' and g.payload.get('uncertainty') is not None,
            C_z=plant.C_z, D_z=plant.D_z, sixdof=sixdof, structure=structure))
    names = [c.name for c in claims]
    if len(set(names)) != len(names):
        raise CampaignError(f'{campaign.path}: controllers: two gains files share a name '
                            f'({names})')
    return claims


def in_hull(vertices, l, tol=1e-9, *, residual=1e-7) -> bool:
    """Whether l is a convex combination of the vertices (rows), to `residual` (largest
    component of the miss): decided without an LP where it can be (l a vertex; l outside the
    vertices' bounding box, which holds the hull; two vertices: the distance from l to their
    segment), else a feasibility LP (lp_in_hull: the same residual, on top of the solver's
    own tolerance, so a point within about 1e-7 of the hull may be decided differently)."""
    V = np.asarray(vertices, dtype=float)
    l = np.asarray(l, dtype=float)
    if np.any(np.all(np.abs(V - l) <= tol, axis=1)):
        return True
    if np.any(l < V.min(axis=0) - residual) or np.any(l > V.max(axis=0) + residual):
        return False
    if len(V) == 2:
        d = V[1] - V[0]
        dd = float(np.dot(d, d))
        s = 0.0 if dd == 0 else min(1.0, max(0.0, float(np.dot(l - V[0], d)) / dd))
        return float(np.max(np.abs(V[0] + s * d - l))) <= residual
    return lp_in_hull(V, l, residual)


def lp_in_hull(V, l, residual=1e-7) -> bool:
    """in_hull by the feasibility LP alone: l = V^T w, sum w = 1, w >= 0."""
    import scipy.optimize
    A_eq = np.vstack([V.T, np.ones(len(V))])
    res = scipy.optimize.linprog(np.zeros(len(V)), A_eq=A_eq, b_eq=np.append(l, 1.0),
                                 bounds=[(0, None)] * len(V), method='highs')
    return res.status == 0 and np.max(np.abs(A_eq @ res.x - np.append(l, 1.0))) <= residual


def effectiveness_cases(faults) -> list:
    """The distinct effectiveness vectors a run goes through (from t = 0), in order."""
    times = sorted({0.0} | {t for f in faults for t in (f.start, f.end) if math.isfinite(t)})
    cases = []
    for t in times:
        l = np.ones(6)
        for f in faults:
            if f.start <= t < f.end:
                if f.type == 'outage':
                    l[f.actuator] = 0.0
                elif f.type == 'loss_of_effectiveness':
                    l[f.actuator] = f.value
        if not cases or not np.array_equal(cases[-1], l):
            cases.append(l)
    return cases


def coverage(claim: Claim, plant: str, faults, uncertainty: str, saturated: bool,
             hull_cache: dict | None = None) -> tuple:
    """(covered, reason): whether the design's certificate speaks for this run, and why."""
    if plant != 'linear':
        return False, 'the 6-DOF: the certificate is for the linear model'
    if claim.gamma_kind != 'peak_to_peak':
        return False, f'gamma is an {claim.gamma_kind} bound, not a peak-to-peak one'
    if claim.lyapunov == 'unknown':
        return False, f'no coverage rule for method {claim.method}'
    odd = sorted({f.type for f in faults} & {'stuck', 'hardover'})
    if odd:
        return False, f'{" and ".join(odd)}: not an effectiveness fault'
    if uncertainty != 'none' and not claim.robust:
        return False, 'F != 0, but the design assumed no uncertainty'
    if claim.lyapunov == 'parameter-dependent':
        if any(f.start > 0 or math.isfinite(f.end) for f in faults):
            return False, ('the fault case switches mid-run: the parameter-dependent Lyapunov '
                           'function covers a case constant from the start')
    hull_cache = {} if hull_cache is None else hull_cache
    for l in effectiveness_cases(faults):
        key = (claim.name, l.tobytes())
        if key not in hull_cache:
            hull_cache[key] = in_hull(claim.vertices, l)
        if not hull_cache[key]:
            return False, 'effectiveness outside the hull of the design\'s vertices'
    if saturated:
        return False, 'a command saturated: the certified loop is linear'
    if claim.lyapunov == 'common' and len(effectiveness_cases(faults)) > 1:
        return True, 'switching inside the hull (common Lyapunov matrix)'
    return True, 'constant fault case inside the hull' + (', ||F|| <= 1' if uncertainty != 'none'
                                                          else '')


def linear_certificate(claim: Claim, faults, uncertainty: str,
                       hull_cache: dict | None = None) -> tuple:
    """What the design's linear certificate says of a run's fault case, whatever the run flies:
    ('covered' | 'not covered' | 'no certificate', reason). The fault case is the faults, their
    timing and F, judged by `coverage` as if on the linear plant with the loop unsaturated
    (saturation is what the flight did, not the case). 'no certificate': the design has no
    peak-to-peak bound (an H-infinity gamma) or no coverage rule. The axes no linear
    certificate speaks for at all (the 6-DOF, turbulence, gusts, sensor errors) are listed
    apart (uncertified_axes): a run is then covered in its fault case only."""
    if claim.gamma_kind != 'peak_to_peak' or claim.lyapunov == 'unknown':
        return 'no certificate', coverage(claim, 'linear', faults, uncertainty, False,
                                          hull_cache)[1]
    ok, why = coverage(claim, 'linear', faults, uncertainty, False, hull_cache)
    return ('covered' if ok else 'not covered'), why


def uncertified_axes(d) -> str:
    """The axes of a drawn run that no linear certificate speaks for ('; '-joined, '' for none):
    the 6-DOF itself, Dryden turbulence, a discrete gust, sensor errors."""
    axes = ['6-DOF'] if d.plant == 'sixdof' else []
    if d.turbulence != 'none':
        axes.append('turbulence')
    if d.gust != 'none':
        axes.append('gust')
    if d.noise_scale > 0 or d.bias_scale != 0 or d.delay_steps > 0:
        axes.append('sensor errors')
    return '; '.join(axes)


# --- sampling -------------------------------------------------------------------------------

@dataclass(frozen=True)
class Draw:
    """One sampled scenario: the scenario mapping (a scenario file's content) and labels."""

    index: int
    plant: str
    scenario: dict
    uncertainty: str
    F_label: str
    fault_class: str
    manoeuvre: str
    turbulence: str = 'none'          # Dryden intensity
    turbulence_seed: int = -1         # its noise streams' seed (-1: still air)
    gust: str = 'none'                # the 1-cosine gust, described
    gust_amplitude: float = 0.0       # m/s
    noise_scale: float = 0.0          # x the campaign's noise_std per channel
    bias_scale: float = 0.0           # x the campaign's bias per channel
    delay_steps: int = 0              # sample periods


def actuator_sets(model, max_failed: int) -> list:
    """The admissible sets of up to max_failed actuators (faults.enumerate_outages), as names."""
    return [list(c.failed) for c in enumerate_outages(model, max_failed).cases if c.failed]


def draw_sample(c: Campaign, i: int, sets: list) -> Draw:
    """Sample i of the campaign, from the generator seeded [seed, i] alone."""
    rng = np.random.default_rng([c.seed, i])
    fs, ms, us = c.faults, c.manoeuvre, c.uncertainty
    duration = c.run['duration']
    plant = c.plant.draw(rng)
    # manoeuvre: alpha and beta steps or doublets (+A, -2A, +A at start, start + w, start + 2w)
    kind, start = ms['kind'].draw(rng), ms['start'].draw(rng)
    width = ms['width'].draw(rng)
    refs = []
    for out in ('alpha', 'beta'):
        amp = ms[f'{out}_deg'].draw(rng) * (1 if ms['sign'].draw(rng) == 'positive' else -1)
        if amp == 0 or kind == 'pilot':
            continue
        refs.append({'output': out, 'start': start, 'value_deg': amp})
        if kind == 'doublet':
            for dt, scale in ((width, -2), (2 * width, 1)):
                if start + dt <= duration:
                    refs.append({'output': out, 'start': start + dt, 'value_deg': scale * amp})
    if kind == 'pilot':
        refs = [dict(r) for r in ms['pilot_refs']]
    # faults, in sequence, on disjoint admissible actuator sets
    n = fs['count'].draw(rng)
    onsets = sorted(fs['onset'].draw(rng) for _ in range(n))
    if n and rng.random() < fs['at_start']:
        onsets[0] = 0.0
    faults, used, types = [], set(), []
    extra = [list(s) for s in fs['extra_sets']]
    for t0 in onsets:
        pool = extra if extra and rng.random() < fs['extra_weight'] else sets
        free = [s for s in pool if not used & set(s)] or \
            [s for s in sets + extra if not used & set(s)]
        if not free:
            break
        acts = free[int(rng.integers(len(free)))]
        ftype = fs['type'].draw(rng)
        spec = {'actuators': acts, 'type': ftype, 'start': t0}
        if ftype == 'loss_of_effectiveness':
            spec['value'] = fs['effectiveness'].draw(rng)
        elif ftype == 'hardover':
            spec['value_deg'] = fs['hardover_deg'].draw(rng)
        if rng.random() < fs['intermittent']:
            spec['duration'] = fs['duration'].draw(rng)
        used |= set(acts)
        faults.append(spec)
        types.append(ftype + (' (intermittent)' if 'duration' in spec else ''))
    fault_class = 'none' if not types else types[0] if len(types) == 1 else 'sequence'
    scenario = _base_scenario(c)
    scenario.update(name=f'{c.name}_{i}', references=refs, faults=faults)
    # uncertainty: none, a constant F from the pool, or a time-varying F
    ukind = us['kind'].draw(rng)
    label = ''
    if ukind != 'none':
        if ukind == 'constant':
            j = int(rng.integers(us['pool']))
            real = 'identity' if j == 0 else 'minus_identity' if j == 1 else \
                {'random_constant': {'seed': j}}
            label = 'F=I' if j == 0 else 'F=-I' if j == 1 else f'constant F (seed {j})'
        else:
            seed, hold = int(rng.integers(2**31)), us['hold'].draw(rng)
            real = {'random': {'seed': seed, 'hold': hold}}
            label = f'random F (seed {seed}, hold {hold:.3g} s)'
        scenario['uncertainty'] = dict(us['matrices'], realisations=[real])
    # the 6-DOF's axes, drawn after the others (a campaign without them draws as before)
    extra = {}
    tu = c.turbulence
    if tu is not None:
        level = tu['intensity'].draw(rng)
        tseed = int(rng.integers(2**31))
        section = {'intensity': level, 'seed': tseed}
        gs = tu['gusts']
        if gs is not None and rng.random() < gs['probability']:
            gust = {'start_s': gs['start'].draw(rng), 'length_m': gs['length_m'].draw(rng),
                    'amplitude_mps': gs['amplitude_mps'].draw(rng), 'axis': gs['axis'].draw(rng)}
            section['gusts'] = [gust]
            extra.update(gust=f'{gust["axis"]} {gust["amplitude_mps"]:.2f} m/s over '
                              f'{gust["length_m"]:.0f} m at {gust["start_s"]:.2f} s',
                         gust_amplitude=float(gust['amplitude_mps']))
        if level != 'none' or 'gusts' in section:
            scenario['turbulence'] = section
            extra.update(turbulence=level, turbulence_seed=tseed)
    se = c.sensors
    if se is not None:
        ns, bs = se['noise_scale'].draw(rng), se['bias_scale'].draw(rng)
        delay, sseed = se['delay_steps'].draw(rng), int(rng.integers(2**31))
        noise = [ns * v for v in se['noise_std']]
        bias = [bs * v for v in se['bias']]
        if any(noise) or any(bias) or delay:
            scenario['sensors'] = {'noise_std': noise, 'bias': bias, 'delay_steps': int(delay),
                                   'seed': sseed}
            extra.update(noise_scale=float(ns) if any(noise) else 0.0,
                         bias_scale=float(bs) if any(bias) else 0.0, delay_steps=int(delay))
    return Draw(i, plant, scenario, ukind, label, fault_class, kind, **extra)


# --- scoring --------------------------------------------------------------------------------

class Scorer:
    """Observer (pftc_ros.sim.simulate.run_batch) scoring a batch of runs while they fly; rows()
    gives one dict per run. Per sample, while a run is in the domain (pftc_ros.sim.kernels'
    score_sample does the pass over the batch):

        peak_z        max |z_a|, z_a = C_z [xi; y] + D_z (l delta), the design's
                      performance output (its certificate bounds it by gamma max ||y_ref||)
        peak_<surf>   max |delta| per surface;  saturated_time: samples with a command beyond
                      the limit, times T
        peak_dev_*    max |alpha_ref - alpha|, |beta_ref - beta| from the first fault's onset
        return_times  per fault window (from an onset to the next): the time from the onset
                      to the sample after the last one with alpha or beta outside the band
                      (band x the reference's amplitude), i.e. back inside for good; 0 if
                      never out, NaN if still out at the window's end or lost.

    On the 6-DOF (n_states >= 13) also the 6-DOF criteria (sixdof_loop.criteria's, after every
    fault), from what the batch gives per sample, nothing kept per time step:

        alpha_return_s, beta_return_s   the largest over the fault windows of the time back
                      into the output's own band for good (band x max_t |r_j(t)|, the
                      campaign's band where the output's reference is 0); inf if not back by
                      the window's end or lost; 0 without a fault
        beta_holdable whether the surfaces working at the end hold the sideslip reference at
                      the end with level wings (sixdof_loop.sideslip_holdable); if not, the
                      criterion is peak |beta| from the first onset <= BETA_BOUND_DEG instead
        peak_phi      max |Euler phi| while |theta| < THETA_VERTICAL_DEG, up to the first
                      sample it reaches it
        saturated_working   a working surface (effectiveness > 0) commanded beyond its limit
    crit_* each criterion's verdict, criteria_met all of them and in the domain."""

    def __init__(self, claims, band: float, return_within: float, linearisation=None,
                 holdable_cache: dict | None = None):
        """claims: the Claim of each run (runs of one controller best kept together);
        linearisation: the 6-DOF's (A_12, B_12) at trim, for sideslip_holdable."""
        self.claims, self.band_fraction, self.return_within = list(claims), band, return_within
        self.linearisation = linearisation
        self.holdable_cache = {} if holdable_cache is None else holdable_cache

    def start(self, runs, t, refs, n_states):
        N = len(runs)
        self.sixdof = n_states >= 13
        self.runs, self.t, self.T = runs, t, t[1] - t[0]
        # per distinct reference (pftc_ros.sim.simulate.References): its amplitude max |y_ref| sets
        # the band, its peak max ||y_ref(t)|| the certified bound gamma * peak
        Y = refs.distinct
        self.band = self.band_fraction * np.max(np.abs(Y), axis=(1, 2))[refs.index]
        self.ref_peak = np.sqrt(np.max(np.einsum('nki,nki->nk', Y, Y), axis=1))[refs.index]
        # fault windows: from each onset (the period it takes effect) to the next
        self.onset_k, self.window_starts = [], {}
        for j, r in enumerate(runs):
            ks = sorted({int(math.ceil(f.start / self.T - 1e-9)) for f in r.scenario.faults})
            self.onset_k.append(ks)
            for k in ks:
                self.window_starts.setdefault(k, []).append(j)
        n_f = max([len(o) for o in self.onset_k] + [1])
        self.window = np.zeros(N, dtype=np.int64)              # faults begun so far
        self.last_out = np.full((N, n_f), -1, dtype=np.int64)   # last sample out of band
        self.peak_dev = np.zeros((N, 2))                   # |alpha, beta - reference|
        self.peak_defl = np.zeros((N, 6))
        self.peak_z = np.zeros(N)                          # of |z_a|^2
        self.sat_count = np.zeros(N, dtype=np.int64)
        self.lost = [None] * N
        # z_a = [C_z, D_z] [xi; y; l delta] per controller, each by its nonzero entries (a
        # weighted selection of errors and inputs), each run's controller as an index
        names = [cl.name for cl in self.claims]
        order = list(dict.fromkeys(names))
        first = [names.index(name) for name in order]
        self.z_group = np.array([order.index(name) for name in names], dtype=np.int64)
        # a 6-DOF PFTC's z_a (x_a = [int e; 6 design states]) in numpy, its batch its own
        self.z_dense = None
        if any(self.claims[j].sixdof for j in first):
            if len(first) > 1:
                raise ValueError('Scorer: a 6-DOF PFTC flies in a batch of its own')
            cl = self.claims[0]
            self.z_dense = np.hstack([cl.C_z, cl.D_z]).T.copy()
            first = []
            self.z_group[:] = 0
        h = self.claims[0].C_z.shape[1] - 5               # x_a = [int e (h); x (5)]
        ptr, rows, cols, vals = [0], [], [], []
        if not first:
            ptr.append(0)
        for j in first:
            cl = self.claims[j]
            if cl.C_z.shape[1] != h + 5:
                raise ValueError('Scorer: the controllers batched together must share their '
                                 f'integrator size, got {cl.C_z.shape[1] - 5} and {h}')
            M = np.hstack([cl.C_z, cl.D_z])
            r, col = np.nonzero(M)
            rows += r.tolist()
            cols += col.tolist()
            vals += M[r, col].tolist()
            ptr.append(len(rows))
        self.z_sparse = (np.array(ptr, dtype=np.int64), np.array(rows, dtype=np.int64),
                         np.array(cols, dtype=np.int64), np.array(vals, dtype=float),
                         max([self.claims[j].C_z.shape[0] for j in first] + [1]))
        if self.sixdof:
            # per output: its own band (the campaign's where its reference is 0)
            amp = np.max(np.abs(Y), axis=1)[refs.index]                         # (N, 2)
            self.band2 = self.band_fraction * np.where(amp > 0, amp, np.max(amp, axis=1,
                                                                          keepdims=True))
            self.last_ab = np.full((N, n_f, 2), -1, dtype=np.int64)
            self.peak_beta = np.zeros(N)
            self.peak_phi = np.zeros(N)
            self.vertical = np.zeros(N, dtype=bool)
            self.sat_work = np.zeros(N, dtype=bool)
            self.eff_end = np.ones((N, 6))
            self.beta_ref_end = Y[:, -1, 1][refs.index]

    def sample(self, k, s):
        started = self.window_starts.get(k)
        if started:
            self.window[started] += 1
        kernels.score_sample(k, s.y_ref, s.y, s.xi, s.delta, s.effectiveness, s.saturated,
                             s.alive, self.z_group, *self.z_sparse, self.window, self.band,
                             self.peak_defl, self.peak_z, self.sat_count, self.peak_dev,
                             self.last_out)
        if self.z_dense is not None:
            v = np.hstack([s.xi, s.y, s.effectiveness * s.delta])
            z2 = np.einsum('ni,ni->n', *(2 * [v @ self.z_dense]))
            np.maximum(self.peak_z, np.where(s.alive, z2, 0.0), out=self.peak_z)
        if self.sixdof:
            self._criteria_sample(k, s)

    def _criteria_sample(self, k, s):
        from admire_sim_ros.aircraft.sixdof import euler_angles
        from pftc_ros.synthesis.sixdof_loop import THETA_VERTICAL_DEG
        alive, w = s.alive, self.window
        live = np.flatnonzero(alive & (w > 0))
        if live.size:
            wi = w[live] - 1
            out = np.abs(s.y_ref[live] - s.y[live, :2]) > self.band2[live]
            for c in range(2):
                o = out[:, c]
                self.last_ab[live[o], wi[o], c] = k
            self.peak_beta[live] = np.maximum(self.peak_beta[live], np.abs(s.y[live, 1]))
        e = euler_angles(s.x)
        with np.errstate(invalid='ignore'):
            self.vertical |= alive & (np.abs(e[:, 1]) >= math.radians(THETA_VERTICAL_DEG))
            level = alive & ~self.vertical
            self.peak_phi[level] = np.maximum(self.peak_phi[level], np.abs(e[level, 2]))
        self.sat_work |= alive & np.any(s.saturated & (s.effectiveness > 0), axis=1)
        if k == len(self.t) - 1:
            self.eff_end = np.array(s.effectiveness, dtype=float)

    def _holdable(self, j) -> bool:
        from pftc_ros.synthesis.sixdof_loop import sideslip_requirement
        beta = float(self.beta_ref_end[j])
        if beta == 0.0:
            return True
        l = self.eff_end[j]
        key = l.tobytes()
        if key not in self.holdable_cache:
            # the requirement is linear in the sideslip: kept per unit sideslip (rad)
            A, B = self.linearisation
            self.holdable_cache[key] = sideslip_requirement(A, B, l, beta=1.0)
        return self.holdable_cache[key] * abs(beta) <= self.runs[j].scenario.actuators.limit

    def _criteria_row(self, j) -> dict:
        from pftc_ros.synthesis.sixdof_loop import BETA_BOUND_DEG, PHI_LIMIT_DEG, RETURN_S
        ks, n_end, lost = self.onset_k[j], len(self.t), self.lost[j] is not None
        back = []
        for c in range(2):
            times = []
            for i, k0 in enumerate(ks):
                last = self.last_ab[j, i, c]
                k1 = ks[i + 1] if i + 1 < len(ks) else n_end
                times.append(math.inf if lost or last >= k1 - 1 else
                             0.0 if last < 0 else float(self.t[last + 1] - self.t[k0]))
            back.append(max(times, default=0.0))
        holdable = self._holdable(j)
        peak_beta = float(self.peak_beta[j])
        verdict = {'crit_alpha': back[0] <= RETURN_S,
                   'crit_beta': back[1] <= RETURN_S if holdable else
                   peak_beta <= math.radians(BETA_BOUND_DEG),
                   'crit_phi': float(self.peak_phi[j]) <= math.radians(PHI_LIMIT_DEG),
                   'crit_no_saturation': not bool(self.sat_work[j]),
                   'crit_in_domain': not lost}
        names = {'crit_alpha': 'alpha not back', 'crit_beta': 'beta not back' if holdable else
                 '|beta| beyond bound', 'crit_phi': '|phi| beyond limit',
                 'crit_no_saturation': 'working surface saturated',
                 'crit_in_domain': 'left the domain'}
        row = {'alpha_return_s': back[0], 'beta_return_s': back[1], 'beta_holdable': holdable,
               'peak_beta_after_fault': peak_beta, 'peak_phi': float(self.peak_phi[j]),
               'saturated_working': bool(self.sat_work[j])}
        row.update(verdict)
        row['criteria_met'] = all(verdict.values())
        row['criteria_failed'] = '; '.join(names[k] for k, v in verdict.items() if not v)
        return row

    def stopped(self, j, t, reason):
        self.lost[j] = (t, reason)

    def rows(self):
        out = []
        n_end = len(self.t)
        peak_z = np.sqrt(self.peak_z)
        for j, run in enumerate(self.runs):
            returns = []
            ks = self.onset_k[j]
            for i, k0 in enumerate(ks):
                k1 = ks[i + 1] if i + 1 < len(ks) else n_end
                last = self.last_out[j, i]
                if self.lost[j] is not None:
                    returns.append(math.nan)
                elif last < 0:
                    returns.append(0.0)
                elif last >= k1 - 1:
                    returns.append(math.nan)                      # still out at the window's end
                else:
                    returns.append(float(self.t[last + 1] - self.t[k0]))
            returned = all(math.isfinite(r) for r in returns)
            ok = self.lost[j] is None and returned and \
                all(r <= self.return_within for r in returns)
            row = {'in_domain': self.lost[j] is None,
                   'lost_at': math.nan if self.lost[j] is None else self.lost[j][0],
                   'lost_reason': '' if self.lost[j] is None else self.lost[j][1],
                   'saturated': bool(self.sat_count[j] > 0),
                   'saturated_time': float(self.sat_count[j] * self.T),
                   'returned': returned, 'return_times': returns,
                   'max_return_time': max(returns) if returns and returned else
                   (math.nan if returns else 0.0),
                   'survived': ok,
                   'peak_dev_alpha': float(self.peak_dev[j, 0]),
                   'peak_dev_beta': float(self.peak_dev[j, 1]),
                   'ref_peak': float(self.ref_peak[j]), 'peak_z': float(peak_z[j])}
            row.update({f'peak_{a}': float(self.peak_defl[j, i])
                        for i, a in enumerate(INPUT_NAMES)})
            if self.sixdof:
                row.update(self._criteria_row(j))
            out.append(row)
        return out


# --- chunks and tasks -----------------------------------------------------------------------

@dataclass(frozen=True)
class Task:
    """One chunk: samples [first, last) for every controller (each sample drawn once; every
    controller's runs in one batch per plant and integration path)."""

    id: str
    first: int
    last: int

    @property
    def samples(self) -> int:
        return self.last - self.first


def plan(c: Campaign) -> list:
    """The chunks (a pure function of the file: not of the workers)."""
    return [Task(f'samples_{i:08d}', i, min(i + c.chunk_size, c.samples))
            for i in range(0, c.samples, c.chunk_size)]


@dataclass
class Context:
    """What a task needs besides its chunk (sent to the workers once)."""

    campaign: Campaign
    claims: list
    plants: dict                 # 'linear' / 'sixdof' / 'sixdof_pftc' -> plant object
    sets: list                   # the admissible actuator sets faults are drawn on
    #: the 6-DOF's RK4 (pftc_ros.sim.simulate.ENGINES): 'auto' the compiled kernels
    #: (pftc_ros.sim.sixdof_kernels), 'numpy' the numpy model step by step
    engine: str = 'auto'
    #: the 6-DOF's (A_12, B_12) at trim (sideslip_holdable), where the 6-DOF flies
    linearisation: tuple | None = None


def make_context(c: Campaign, model, need_sixdof: bool | None = None,
                 engine: str = 'auto') -> Context:
    from admire_sim_ros.aircraft.linear_model import load_model
    design = load_model(c.design_model_path) if c.design_model_path else None
    claims = load_claims(c, model, design)
    U = None
    if 'matrices' in c.uncertainty:
        m = c.uncertainty['matrices']
        U = Uncertainty(np.array(m['D']), np.array(m['E1']), np.array(m['E2']))
    plants = {'linear': LinearAircraft(model, U)}
    if need_sixdof is None:
        need_sixdof = 'sixdof' in c.plant.values
    lin = None
    if need_sixdof:
        from admire_sim_ros.aircraft.sixdof import SixDofAdmire, SixDofAircraft
        from pftc_ros.synthesis.sixdof_loop import sixdof_plant
        aero = SixDofAdmire(c.aero_path)
        plants['sixdof'] = SixDofAircraft(aero, uncertainty=U)
        if any(cl.sixdof for cl in claims):
            plants['sixdof_pftc'] = sixdof_plant(aero, plants['sixdof'].trim, U)
        lin = aero.linearise(plants['sixdof'].trim)
    return Context(c, claims, plants, actuator_sets(model, c.faults['max_failed']), engine,
                   lin)


def _parse(c: Campaign, d: Draw):
    return parse_scenario(d.scenario, f'{c.path}: sample {d.index}')


def run_samples(ctx: Context, draws, scenarios, controllers=None) -> list:
    """Simulate and score the given samples for every controller (or those listed by index):
    rows, one dict per run, in controller then sample order."""
    from threadpoolctl import threadpool_limits
    c = ctx.campaign
    chosen = [ci for ci in range(len(ctx.claims)) if controllers is None or ci in controllers]
    # one batch per plant and path (the linear plant with a time-varying F flies RK4, with a
    # constant one the exact path), every controller's runs in it, each controller's together
    # (the control law then takes one matrix product per controller)
    # a 6-DOF PFTC flies its own batch (its loop structure, no anti-windup, the plant measuring
    # its design model's states); runs with sensor errors fly apart from the ideal ones (the
    # compiled 6-DOF path is for ideal sensors)
    batches = {}
    for d, scen in zip(draws, scenarios):
        tv = d.uncertainty == 'time_varying'
        for ci in chosen:
            six = ctx.claims[ci].sixdof
            key = ('sixdof_pftc' if six else d.plant, tv, ci if six else -1,
                   scen.sensors.ideal)
            batches.setdefault(key, []).append((ci, d, scen))
    by_run, hull = {}, {}
    holdable = {}
    for (plant, _, _, _), members in batches.items():
        members.sort(key=lambda m: (m[0], m[2].realisations[0].name if m[2].realisations else ''))
        claims = [ctx.claims[ci] for ci, _, _ in members]
        runs = [_run(cl, d, scen) for cl, (_, d, scen) in zip(claims, members)]
        scorer = Scorer(claims, c.band, c.return_within, ctx.linearisation, holdable)
        with threadpool_limits(limits=1, user_api='blas'):
            method = run_batch(ctx.plants[plant], runs, scorer, method='auto',
                               engine=ctx.engine)
        engine = _engine_used(ctx, plant, runs, method)
        for cl, (ci, d, scen), score in zip(claims, members, scorer.rows()):
            by_run[ci, d.index] = _row(cl, d, scen, score, method, hull, engine,
                                       'sixdof' in c.plant.values)
    return [by_run[ci, d.index] for ci in chosen for d in draws]


def _run(claim: Claim, d: Draw, scen) -> Run:
    """The Run of one controller on one sample: a 6-DOF PFTC with its loop structure and
    without anti-windup (as sixdof_loop.sixdof_runs builds it)."""
    real = scen.realisations[0] if scen.realisations else None
    if claim.sixdof:
        from pftc_ros.synthesis.sixdof_loop import ANTI_WINDUP
        return Run(f'{claim.name}:{d.index}', scen.with_changes(anti_windup=ANTI_WINDUP),
                   claim.K, real, structure=claim.structure)
    return Run(f'{claim.name}:{d.index}', scen, claim.K, real)


def _engine_used(ctx: Context, plant: str, runs, method: str) -> str:
    """How a batch flew: 'exact' (the linear ZOH path), 'rk4' (numpy), 'compiled' (the
    6-DOF's kernels, pftc_ros.sim.sixdof_kernels: run_batch takes it where it applies)."""
    if method == 'exact':
        return 'exact'
    if ctx.engine != 'numpy':
        from pftc_ros.sim import sixdof_kernels
        if sixdof_kernels.applies(ctx.plants[plant], runs) is None:
            return 'compiled'
    return 'rk4'


#: the 6-DOF criteria's columns of a run not flown on the 6-DOF (in a campaign that flies both)
_NO_CRITERIA = {'alpha_return_s': math.nan, 'beta_return_s': math.nan, 'beta_holdable': False,
                'peak_beta_after_fault': math.nan, 'peak_phi': math.nan,
                'saturated_working': False, 'crit_alpha': False, 'crit_beta': False,
                'crit_phi': False, 'crit_no_saturation': False, 'crit_in_domain': False,
                'criteria_met': False, 'criteria_failed': 'not flown on the 6-DOF'}


def _row(claim, d: Draw, scen, score, method, hull, engine='', criteria=False) -> dict:
    covered, reason = coverage(claim, d.plant, scen.faults, d.uncertainty, score['saturated'],
                               hull)
    lin_cert, lin_reason = linear_certificate(claim, scen.faults, d.uncertainty, hull)
    axes = uncertified_axes(d)
    ratio = score['peak_z'] / (claim.gamma * score['ref_peak']) if score['ref_peak'] > 0 \
        else math.nan
    row = {'controller': claim.name, 'sample': d.index, 'plant': d.plant, 'method': method,
           'engine': engine, 'design': '6-DOF PFTC' if claim.sixdof else '5-state',
           'fault_class': d.fault_class, 'n_faults': len(d.scenario['faults']),
           'faults': describe_faults(d.scenario['faults']),
           'first_onset': min((f['start'] for f in d.scenario['faults']), default=math.nan),
           'uncertainty': d.uncertainty, 'F': d.F_label, 'manoeuvre': d.manoeuvre,
           'turbulence': d.turbulence, 'turbulence_seed': d.turbulence_seed, 'gust': d.gust,
           'gust_amplitude': d.gust_amplitude, 'noise_scale': d.noise_scale,
           'bias_scale': d.bias_scale, 'delay_steps': d.delay_steps}
    if criteria:
        row.update(_NO_CRITERIA)
    row.update(score)
    met = row.get('criteria_met', score['survived'])
    row.update({'gamma': claim.gamma, 'peak_ratio': ratio, 'covered': covered,
                'coverage': reason,
                'defect': bool(covered and (not score['in_domain'] or ratio > 1.0)),
                'linear_certificate': lin_cert, 'linear_reason': lin_reason,
                'uncertified_axes': axes,
                # where the linear certificate and the nonlinear flight disagree: a fault
                # case it covers, failing the 6-DOF criteria on the 6-DOF
                'disagreement': bool(d.plant == 'sixdof' and lin_cert == 'covered' and
                                     not met)})
    return row


def run_chunk(task: Task, ctx: Context) -> list:
    """One chunk: draw its samples, simulate and score them for every controller (what a
    worker does); the rows."""
    c = ctx.campaign
    draws = [draw_sample(c, i, ctx.sets) for i in range(task.first, task.last)]
    return run_samples(ctx, draws, [_parse(c, d) for d in draws])


def describe_faults(faults) -> str:
    parts = []
    for f in faults:
        acts = f['actuators'] if isinstance(f['actuators'], str) else '+'.join(f['actuators'])
        v = f' {f["value"]:.2f}' if 'value' in f else \
            (f' {f["value_deg"]:.1f} deg' if 'value_deg' in f else '')
        d = f' for {f["duration"]:.2f} s' if 'duration' in f else ''
        parts.append(f'{acts} {f["type"]}{v} at {f["start"]:.2f} s{d}')
    return '; '.join(parts) if parts else 'none'


# --- results on disk ------------------------------------------------------------------------

def chunk_table(task: Task, ctx: Context):
    """run_chunk's rows as an Arrow table: what a worker sends back (columns pickle an order
    of magnitude smaller and faster than a list of dicts, and the conversion runs on the
    worker, not on the process that writes every chunk)."""
    import pyarrow as pa
    return pa.Table.from_pylist(run_chunk(task, ctx))


# --- execution ------------------------------------------------------------------------------

class AllocatorSettings:
    """A Dask worker plugin giving every worker, local or remote, the glibc allocator settings
    of ALLOCATOR (mallopt at the worker's start; Dask's own MALLOC_TRIM_THRESHOLD_ switches off
    glibc's adaptive mmap threshold, see _client)."""

    name = 'pftc-allocator'

    def setup(self, worker=None):
        import ctypes
        try:
            libc = ctypes.CDLL('libc.so.6')
        except OSError:                     # not glibc: nothing to set
            return
        for option, value in ALLOCATOR.values():
            libc.mallopt(option, value)


#: glibc mallopt options (M_TRIM_THRESHOLD -1, M_MMAP_THRESHOLD -3) and the values the workers
#: run with, by their environment-variable names.
ALLOCATOR = {'MALLOC_TRIM_THRESHOLD_': (-1, 1 << 30), 'MALLOC_MMAP_THRESHOLD_': (-3, 1 << 26)}


def _register_allocator(client):
    from distributed.diagnostics.plugin import WorkerPlugin
    plugin = type('PftcAllocator', (AllocatorSettings, WorkerPlugin), {})()
    client.register_plugin(plugin)


def _client(scheduler, workers):
    import logging

    from distributed import Client, LocalCluster
    if scheduler:
        client = Client(scheduler)
        _register_allocator(client)
        return client, None
    # glibc's allocator in the workers: Dask sets MALLOC_TRIM_THRESHOLD_ to 64 KiB, which also
    # switches off glibc's adaptive mmap threshold, so every array above 128 KiB - a batch's
    # per-period arrays - was mapped and unmapped again each time, page faults and all: chunks
    # took 1.3-1.4x as long as in one process (bench/campaign_bench.py, (b): 60,000 against
    # 80,000-84,000 runs per minute with the thresholds below). The workers live for one
    # campaign; keeping up to 1 GiB of freed memory for reuse costs nothing here.
    import dask
    environ = dict(dask.config.get('distributed.nanny.pre-spawn-environ'),
                   **{k: v for k, (_, v) in ALLOCATOR.items()})
    with dask.config.set({'distributed.nanny.pre-spawn-environ': environ}):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR)
    client = Client(cluster)
    # every worker registered before the context is broadcast to them (the scheduler sends a
    # chunk where its context already is, so a worker that registered later would be passed
    # over)
    client.wait_for_workers(workers, timeout=120)
    _register_allocator(client)
    return client, cluster


def _clear_previous(out_dir: Path, chunk_dir: Path):
    """A fresh run's start: the previous run's chunks, temporary files and summary go, once the
    cluster has answered (a failed start leaves the previous results as they were)."""
    for p in list(chunk_dir.glob('*.parquet')) + list(chunk_dir.glob('*.tmp')):
        p.unlink()
    (out_dir / 'summary.md').unlink(missing_ok=True)


def _check_resumable(c: Campaign, out_dir: Path):
    manifest = out_dir / 'manifest.json'
    if manifest.exists():
        old = json.loads(manifest.read_text()).get('fingerprint')
        if old != c.fingerprint:
            raise CampaignError(f'{out_dir}: holds the results of another campaign (its file, '
                                f'model or gains files changed); run without --resume to '
                                f'start afresh')


def execute(c: Campaign, out_dir: Path, *, scheduler=None, workers=None, resume=False,
            progress=True, direct=False, engine: str = 'auto') -> dict:
    """Run the campaign's missing chunks; returns {'runs', 'ran', 'wall_s', 'start_s',
    'tasks', 'set_aside'} (start_s: of wall_s, the seconds spent bringing the cluster up;
    set_aside: the chunk files a resume moved out of the way, chunks.SetAside).
    direct=True runs the chunks in this process (no Dask): the batch simulator alone.
    engine: the 6-DOF's (Context.engine)."""
    problem = output_problem(out_dir, folder=True)
    if problem:                           # before any run: a folder that cannot be written
        raise CampaignError(f'--output-dir: {problem}')
    model = load_linear_model(c.model_path)
    tasks = plan(c)
    ctx = make_context(c, model, engine=engine)
    per_sample = len(ctx.claims)
    chunk_dir = out_dir / 'chunks'
    chunk_dir.mkdir(parents=True, exist_ok=True)
    done, aside = set(), []
    if resume:
        _check_resumable(c, out_dir)
        done, aside = audit(chunk_dir, c.fingerprint, {t.id: (t.first, t.last) for t in tasks},
                            per_sample)
    total = c.samples * per_sample
    todo = [t for t in tasks if t.id not in done]
    t0 = time.perf_counter()
    client = cluster = None
    if todo and not direct:
        client, cluster = _client(scheduler, workers or os.cpu_count() or 1)
    try:
        if not resume:
            _clear_previous(out_dir, chunk_dir)
        (out_dir / 'manifest.json').write_text(json.dumps(
            {'campaign': str(c.path), 'fingerprint': c.fingerprint, 'tasks': len(tasks),
             'runs': total}, indent=1) + '\n')
        ran, start_s = _run_tasks(c, ctx, todo, chunk_dir, client, total, per_sample, progress, t0)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    return {'runs': total, 'ran': ran, 'wall_s': time.perf_counter() - t0, 'start_s': start_s,
            'tasks': len(tasks), 'set_aside': aside}


def _run_tasks(c, ctx, todo, chunk_dir, client, total, per_sample, progress, t0):
    """The chunks of `todo`, in this process (client None) or on the cluster, each written as
    it finishes; returns (rows written, seconds before the first task was submitted)."""
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=total, initial=total - sum(t.samples for t in todo) * per_sample,
                   unit='run', desc=f'campaign {c.name}', smoothing=0.05, dynamic_ncols=True)
    ran, start_s = 0, 0.0

    def finished(t, table):
        nonlocal ran
        write_chunk(chunk_dir / f'{t.id}.parquet', table, c.fingerprint, t.id, t.first, t.last)
        ran += table.num_rows
        if bar is not None:
            bar.update(table.num_rows)

    try:
        if client is None:
            for t in todo:
                finished(t, chunk_table(t, ctx))
        else:
            from distributed import as_completed
            ctx_f = client.scatter(ctx, broadcast=True)
            start_s = time.perf_counter() - t0
            futures = {client.submit(chunk_table, t, ctx_f, key=f'{t.id}-{c.fingerprint[7:19]}',
                                     pure=False): t for t in todo}
            for fut in as_completed(futures):
                finished(futures[fut], fut.result())
    finally:
        if bar is not None:
            bar.close()
    return ran, start_s


def replay(c: Campaign, controller: str, sample: int, ctx: Context | None = None):
    """One run of the campaign again, alone, with its full time history:
    (Result, row, draw, claim)."""
    from pftc_ros.sim.simulate import Recorder
    ctx = ctx or make_context(c, load_linear_model(c.model_path))
    names = [cl.name for cl in ctx.claims]
    if controller not in names:
        raise CampaignError(f'--replay: no controller {controller!r} in {c.path}; accepted: '
                            f'{", ".join(names)}')
    if not 0 <= sample < c.samples:
        raise CampaignError(f'--replay: sample must be in [0, {c.samples - 1}], got {sample}')
    d = draw_sample(c, sample, ctx.sets)
    scen = _parse(c, d)
    ci = names.index(controller)
    row = run_samples(ctx, [d], [scen], controllers=(ci,))[0]
    claim = ctx.claims[ci]
    rec = Recorder()
    run_batch(ctx.plants['sixdof_pftc' if claim.sixdof else d.plant], [_run(claim, d, scen)],
              rec, method='auto', engine=ctx.engine)
    return rec.results[0], row, d, claim


# --- the command ----------------------------------------------------------------------------

def os_failure(exc, what='the campaign') -> str:
    """What to say about an error that ended the command: for a write that failed (a full
    disk, a device error), the file, that the finished chunks stay, and how to go on."""
    if not is_write_failure(exc):
        return str(exc)
    return (f'{what} stopped: {write_failure(exc.filename or "a file of the output", exc)}; '
            f'every chunk finished before stays; once there is room, --resume runs only the '
            f'missing chunks and writes the summary')


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='pftc-campaign', description=__doc__.split('\n')[0])
    parser.add_argument('config', type=Path, help='campaign file (config/campaigns/faults.yaml)')
    parser.add_argument('--scheduler', help='address of a Dask scheduler (default: a local '
                                            'cluster on this machine)')
    parser.add_argument('--workers', type=int, default=None,
                        help='worker processes of the local cluster (default: one per core)')
    parser.add_argument('--resume', action='store_true',
                        help='run only the chunks not yet in the output folder')
    parser.add_argument('--output-dir', type=Path, default=Path('reports'),
                        help='results go to OUTPUT_DIR/campaign_<name>/ (default reports)')
    parser.add_argument('--direct', action='store_true',
                        help='run the chunks in this process, without Dask')
    parser.add_argument('--replay', metavar='CONTROLLER:SAMPLE',
                        help='run one sample of one controller again and print its row')
    parser.add_argument('--no-report', action='store_true', help='skip summary.md and figures')
    parser.add_argument('-q', '--quiet', action='store_true', help='no progress bar')
    args = parser.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        parser.error('--workers must be >= 1')
    if args.scheduler and args.workers:
        parser.error('--workers is for the local cluster; a scheduler brings its own workers')
    try:
        c = load_campaign(args.config)
        out_dir = args.output_dir / f'campaign_{c.name}'
        if args.replay:
            ctl, _, idx = args.replay.rpartition(':')
            if not ctl or not idx.isdigit():
                raise CampaignError(f'--replay: expected CONTROLLER:SAMPLE, got {args.replay!r}')
            result, row, s, claim = replay(c, ctl, int(idx))
            from pftc_ros.campaign.report import replay_files
            files = replay_files(out_dir, c, s, claim, result, row)
            for k, v in row.items():
                if not k.startswith('_'):
                    print(f'{k:>16}: {v}')
            print('wrote ' + ', '.join(str(f) for f in files))
            return 0
        stats = execute(c, out_dir, scheduler=args.scheduler, workers=args.workers,
                        resume=args.resume, progress=not args.quiet, direct=args.direct)
    except (CampaignError, ScenarioError) as exc:
        print(f'pftc-campaign: {exc}', file=sys.stderr)
        return 2
    except ChunkError as exc:
        print(f'pftc-campaign: {exc}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('pftc-campaign: interrupted; finished chunks are kept, continue with --resume',
              file=sys.stderr)
        return 130
    except OSError as exc:        # an unreachable scheduler, an output folder not writable
        print(f'pftc-campaign: {os_failure(exc)}', file=sys.stderr)
        return 1
    for a in stats['set_aside']:
        print(f'pftc-campaign: {a.path.name}: {a.reason}; set aside as {a.moved_to} and its '
              f'chunk run again', file=sys.stderr)
    rate = stats['ran'] / stats['wall_s'] * 60 if stats['ran'] else 0.0
    print(f'pftc-campaign: {stats["runs"]} runs in {stats["tasks"]} chunks; ran {stats["ran"]} '
          f'in {stats["wall_s"]:.1f} s ({rate:,.0f} runs/min'
          + (f'; {stats["start_s"]:.1f} s of it bringing the cluster up' if stats['start_s']
             else '') + ')')
    if not args.no_report:
        from pftc_ros.campaign.report import write_report
        try:
            summary = write_report(c, out_dir, stats)
        except (ChunkError, OSError) as exc:
            print(f'pftc-campaign: {os_failure(exc, "the summary")}', file=sys.stderr)
            return 1
        print(f'pftc-campaign: wrote {summary}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
