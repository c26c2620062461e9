"""The campaign file: the controllers (gains files) and the space of scenarios to sample.

A campaign file (config/campaigns/faults.yaml) names the controllers (gains files) and the space
to sample; every controller flies every sample, so the designs meet the same faults. Each axis
is a value spec: a value, a list (one of them, equally likely), {choice: [...], weights: [...]}
or {uniform: [low, high]}. `load_campaign` reads and checks it; every error names the file and
the field.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from admire_sim_ros.actuators import FAULT_TYPES, FaultSpecError, resolve_actuators
from admire_sim_ros.aircraft.linear_model import INPUT_NAMES, Uncertainty, load_linear_model, load_model
from admire_sim_ros.files import read_document
from admire_sim_ros.scenario import FieldReader, ScenarioError, parse_scenario

PLANTS = ('linear', 'sixdof')
UNCERTAINTY_KINDS = ('none', 'constant', 'time_varying')
MANOEUVRES = ('step', 'doublet', 'pilot')
#: Dryden intensities a campaign draws (aircraft.turbulence.INTENSITIES less 'custom')
TURBULENCE_LEVELS = ('none', 'light', 'moderate', 'severe')
GUST_AXES = ('u', 'v', 'w')
#: the sensors' channels (admire_sim_ros.sensors): the 6-DOF PFTC's bank is measured ideal
SENSOR_CHANNELS = ('alpha', 'beta', 'p', 'q', 'r')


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
        """One value, drawn with numpy's generator `rng` (a const draws nothing)."""
        if self.kind == 'const':
            return self.values[0]
        if self.kind == 'uniform':
            return float(rng.uniform(*self.values))
        p = None if self.weights is None else np.asarray(self.weights) / sum(self.weights)
        return self.values[int(rng.choice(len(self.values), p=p))]


class _Fields(FieldReader):
    """Validation of one campaign file (the scenario reader's mapping and number checks, and the
    campaign's value specs): every error names the file and the field."""

    error = CampaignError

    def file(self, value, where) -> Path:
        """`value`, a path relative to the campaign file, resolved: a file that exists."""
        if not isinstance(value, str) or not value:
            self.fail(where, f'must be a file path (relative to the campaign file), got {value!r}')
        p = (Path(self.path).parent / value).resolve()
        if not p.is_file():
            self.fail(where, f'no such file: {p}')
        return p

    def spec(self, data, where, *, words=None, low=None, high=None, integer=False):
        """A value spec of numbers in [low, high] or of the given words."""
        def one(v, w):
            if words is not None:
                if v not in words:
                    self.fail(w, f'{v!r} unknown; accepted: {", ".join(map(str, words))}')
                return v
            return self.number(v, w, low, high, integer=integer)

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
    """A campaign file, read and checked (load_campaign): paths resolved, every axis a Spec."""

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


#: where the campaign file's model, aero schedule and pilot scenario are by default (relative
#: to the campaign file)
DEFAULT_MODEL = '../admire/admire_linear.json'
DEFAULT_AERO = '../admire/aero_schedule.json'
DEFAULT_PILOT = '../scenarios/pilot_sixdof.yaml'


def load_campaign(path) -> Campaign:
    """Read and validate a campaign file (see the module docstring and faults.yaml).

    Each section is read and checked in the order of the file's fields; the first error raises
    CampaignError naming the file and the field.
    """
    path = Path(path)
    f = _Fields(path)
    data = read_document(path, CampaignError, 'campaign file')
    f.mapping(data, 'campaign', TOP, required=('name', 'samples', 'controllers'))
    name = _name(f, data['name'])
    controllers = _controllers(f, data['controllers'])
    run = _run_section(f, data.get('run', {}) or {})
    duration = run['duration']
    faults = _faults_section(f, data.get('faults', {}) or {}, duration)
    uncertainty = _uncertainty_section(f, data, duration)
    manoeuvre, pilot = _manoeuvre_section(f, data.get('manoeuvre', {}) or {}, duration)
    turbulence = _turbulence_section(f, data.get('turbulence'), duration)
    sensors = _sensors_section(f, data.get('sensors'))
    _check_hardover(f, run, faults)
    _check_amplitudes(f, manoeuvre)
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
        model_path=f.file(data.get('model', DEFAULT_MODEL), 'model'),
        aero_path=f.file(data.get('aero_schedule', DEFAULT_AERO), 'aero_schedule'),
        controllers=controllers, run=run, plant=plant,
        faults=faults, uncertainty=uncertainty, manoeuvre=manoeuvre,
        turbulence=turbulence, sensors=sensors,
        design_model_path=_design_model(f, data),
        band=f.number(sd.get('band', 0.05), 'score.band', 1e-4, 1),
        return_within=f.number(sd.get('return_within', min(5.0, duration / 2)),
                               'score.return_within', 0, duration),
        path=path)
    _check_sixdof_pftcs(f, campaign)
    _check_run(campaign)
    return dataclasses.replace(campaign, fingerprint=_fingerprint(campaign, pilot))


def _name(f: _Fields, name) -> str:
    """The campaign's name, which names its output folder."""
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in '_-' for c in name):
        f.fail('name', f'must be a non-empty name of letters, digits, _ and - (it names the '
                       f'output folder), got {name!r}')
    return name


def _controllers(f: _Fields, ctl) -> tuple:
    """The gains files, resolved, each once."""
    if not isinstance(ctl, list) or not ctl:
        f.fail('controllers', 'must be a non-empty list of gains files')
    controllers = tuple(f.file(c, f'controllers[{i}]') for i, c in enumerate(ctl))
    if len(set(controllers)) != len(controllers):
        f.fail('controllers', 'lists a gains file twice')
    return controllers


def _run_section(f: _Fields, data) -> dict:
    """The run settings every sample shares: duration (s), control_rate (Hz),
    integration_substeps, and the scenario's actuators and controller mappings (checked by the
    scenario loader, _check_run)."""
    run = f.mapping(data, 'run', {'duration', 'control_rate', 'integration_substeps',
                                  'actuators', 'controller'})
    return {'duration': f.number(run.get('duration', 20.0), 'run.duration', 0.01, 3600),
            'control_rate': f.number(run.get('control_rate', 100.0), 'run.control_rate', 1,
                                     10000),
            'integration_substeps': f.number(run.get('integration_substeps', 2),
                                             'run.integration_substeps', 1, 1000, integer=True),
            'actuators': run.get('actuators', {}) or {},
            'controller': run.get('controller', {}) or {}}


def _faults_section(f: _Fields, data, duration: float) -> dict:
    """The faults drawn per run: how many (in sequence), their types, the actuator sets they
    fall on, their levels, onsets and (intermittent ones) durations."""
    fd = f.mapping(data, 'faults', FAULT_FIELDS)
    return {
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


def _uncertainty_section(f: _Fields, data, duration: float) -> dict:
    """The uncertainty drawn per run (kind none, constant or time_varying; the pool of constant
    F and the hold of a time-varying one) and its matrices D, E1, E2 ([dA, dB] = D F [E1, E2]),
    checked against the campaign's linear model."""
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
            U.check(load_linear_model(f.file(data.get('model', DEFAULT_MODEL), 'model')))
        except (TypeError, ValueError) as exc:
            f.fail('uncertainty', str(exc))
        uncertainty['matrices'] = {k: np.array(ud[k], dtype=float).tolist()
                                   for k in ('D', 'E1', 'E2')}
    return uncertainty


def _manoeuvre_section(f: _Fields, data, duration: float) -> tuple:
    """(the manoeuvre drawn per run, the pilot scenario's path or None): its kind (step,
    doublet, pilot), start, signed alpha and beta amplitudes, sign and doublet width; with kind
    pilot also pilot_refs, the pilot scenario's references."""
    md = f.mapping(data, 'manoeuvre',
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
    pilot = None
    if 'pilot' in manoeuvre['kind'].values:
        pilot = f.file(md.get('pilot', DEFAULT_PILOT), 'manoeuvre.pilot')
        manoeuvre['pilot_refs'] = _pilot_references(f, pilot, duration)
    elif 'pilot' in md:
        f.fail('manoeuvre.pilot', 'names the pilot scenario of manoeuvre kind pilot, which '
                                  'manoeuvre.kind does not draw')
    return manoeuvre, pilot


def _check_hardover(f: _Fields, run: dict, faults: dict):
    """Hardover positions within the actuators' limit (the run's, 25 deg by default)."""
    act = run['actuators'] if isinstance(run['actuators'], dict) else {}
    limit_deg = act.get('limit_deg', math.degrees(act['limit']) if isinstance(
        act.get('limit'), (int, float)) else 25.0)
    hv = faults['hardover_deg'].values
    if isinstance(limit_deg, (int, float)) and max(abs(v) for v in hv) > limit_deg:
        f.fail('faults.hardover_deg', f'hardover positions must be within the actuator limit '
                                      f'+-{limit_deg} deg, got {list(hv)}')


def _check_amplitudes(f: _Fields, manoeuvre: dict):
    """A manoeuvre other than the pilot's moves alpha or beta: the band and the bound are
    relative to the reference."""
    if manoeuvre['kind'].values != ('pilot',) and all(
            manoeuvre[k].values == (0,) or manoeuvre[k].values == (0.0,)
            for k in ('alpha_deg', 'beta_deg')):
        f.fail('manoeuvre', 'alpha_deg and beta_deg are both 0: the band and the bound are '
                            'relative to the reference, a campaign needs a manoeuvre')


def _check_sixdof_pftcs(f: _Fields, campaign: Campaign):
    """No 6-DOF PFTC (a gains file designed on the design model) where the plant drawn is not
    the 6-DOF alone."""
    plant = campaign.plant
    if plant.values == ('sixdof',) or campaign.design_model_path is None:
        return
    design = load_model(campaign.design_model_path).checksum()
    for i, p in enumerate(campaign.controllers):
        try:
            designed_for = json.loads(p.read_text()).get('model', {}).get('checksum')
        except (ValueError, AttributeError):
            continue                       # load_claims names what is wrong with it
        if designed_for == design:
            f.fail(f'controllers[{i}]', f'{p.stem} is a 6-DOF PFTC (designed on '
                                        f'{campaign.design_model_path.name}): it flies plant '
                                        f'sixdof only, but plant draws {list(plant.values)} '
                                        f'(set plant: sixdof)')


def _check_run(campaign: Campaign):
    """The run settings, checked by the scenario loader on a sample scenario."""
    try:
        parse_scenario(base_scenario(campaign), f'{campaign.path}: run')
    except ScenarioError as exc:
        raise CampaignError(str(exc)) from None


def _fingerprint(campaign: Campaign, pilot: Path | None) -> str:
    """'sha256:' and the digest of the campaign file and every file it reads (model, aero
    schedule, gains files, design model, pilot scenario): what a resume checks."""
    digest = hashlib.sha256(campaign.path.read_bytes())
    extra_files = tuple(p for p in (campaign.design_model_path, pilot) if p is not None)
    for p in (campaign.model_path, campaign.aero_path) + campaign.controllers + extra_files:
        digest.update(p.read_bytes())
    return 'sha256:' + digest.hexdigest()


def _design_model(f: _Fields, data) -> Path | None:
    """The 6-DOF PFTCs' design model: the file's design_model, else admire_sixdof_design.json
    beside the campaign's linear model where there is one (None: no 6-DOF PFTC can be loaded)."""
    if 'design_model' in data:
        return f.file(data['design_model'], 'design_model')
    beside = f.file(data.get('model', DEFAULT_MODEL), 'model').parent / \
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


def base_scenario(c: Campaign) -> dict:
    """The scenario mapping every sample starts from: the campaign's run settings, no
    references and no faults (a scenario file's content, admire_sim_ros.scenario)."""
    run = c.run
    return {'name': c.name, 'duration': run['duration'], 'control_rate': run['control_rate'],
            'integration_substeps': run['integration_substeps'], 'actuators': run['actuators'],
            'controller': run['controller'], 'references': [], 'faults': []}

