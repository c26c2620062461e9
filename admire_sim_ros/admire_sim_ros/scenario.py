"""Scenario files: references, scheduled faults, actuator/sensor settings and uncertainty.

YAML, every field checked on load; an error names the file, the field and what is accepted.
Units: SI and radians, except fields whose name ends in `_deg` (degrees, for people writing the
file by hand) which are converted on load.

    name: scenario1
    description: ...
    duration: 20.0                 # s
    control_rate: 100.0            # Hz
    integration_substeps: 2        # RK4 steps per control period
    references:                    # steps of the outputs away from trim
      - {output: alpha, start: 1.0, value_deg: 5.0}
      - {output: beta, start: 1.0, value_deg: 1.0}
    faults:                        # see admire_sim_ros.actuators.validate_fault
      - {actuators: elevons, type: outage, start: 10.0}   # no duration (or .inf): permanent
    actuators: {time_constant: 0.05, limit_deg: 25.0, rate_limit_deg_s: null}
    sensors: {noise_std: [5 values], bias: [5 values], delay_steps: 0, seed: 0}
    controller: {anti_windup: back_calculation, tracking_time: 0.5}
    uncertainty:                   # optional: [dA, dB] = D F [E1, E2]
      D: ..., E1: ..., E2: ...
      realisations: [identity, minus_identity, {random_constant: {seed: 3}},
                     {random: {seed: 1, hold: 0.5}}]    # constant F, or redrawn every hold s
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from admire_sim_ros.actuators import (
    PERMANENT,
    ActuatorParams,
    FaultSpecError,
    check_conflicts,
    validate_fault,
)
from admire_sim_ros.aircraft.linear_model import OUTPUT_NAMES, RK4_STABLE, Uncertainty
from admire_sim_ros.aircraft.turbulence import TurbulenceError, TurbulenceSpec, parse_turbulence
from admire_sim_ros.checks import matrix_problem, number_problem
from admire_sim_ros.files import read_document
from admire_sim_ros.sensors import SensorParams

#: Anti-windup schemes of the control law (pftc_ros.control_law) a scenario may choose.
ANTI_WINDUP_SCHEMES = ('back_calculation', 'none')


class ScenarioError(ValueError):
    """A scenario file that cannot be run; the message names the file and the field."""


@dataclass(frozen=True)
class Step:
    """A reference step: y_ref[output] += value from `start` on.

    Parameters
    ----------
    output : int
        Index into OUTPUT_NAMES (0 alpha, 1 beta).
    start : float
        When the step happens (s).
    value : float
        Its size (rad).
    """

    output: int
    start: float
    value: float


@dataclass(frozen=True)
class FRealisation:
    """One realisation of the uncertainty's F (||F|| <= 1).

    Either a constant F (identity, minus identity, or random of spectral norm 1), or a
    time-varying F: random of spectral norm 1, redrawn every `hold` seconds (piecewise
    constant) from `seed`.

    Parameters
    ----------
    name : str
        How tables and plots name it.
    constant : array (p, q), optional
        The constant F; None for a time-varying one.
    seed : int, optional
        The random draws' seed (time-varying).
    hold : float, optional
        Seconds between draws (time-varying).
    """

    name: str
    constant: np.ndarray | None = None
    seed: int | None = None
    hold: float | None = None

    @property
    def time_varying(self) -> bool:
        """Whether F changes during the run (no constant F)."""
        return self.constant is None

    def sequence(self, shape, n_steps: int, period: float) -> np.ndarray:
        """F for every control period.

        Parameters
        ----------
        shape : (int, int)
            The shape (p, q) of F.
        n_steps : int
            Control periods of the run.
        period : float
            The control period (s).

        Returns
        -------
        array (n_steps, p, q)
        """
        if self.constant is not None:
            return np.broadcast_to(self.constant, (n_steps,) + shape)
        per = max(1, int(round(self.hold / period)))
        n_draws = -(-n_steps // per)
        rng = np.random.default_rng(self.seed)
        draws = rng.standard_normal((n_draws,) + shape)
        draws /= np.linalg.norm(draws, ord=2, axis=(1, 2))[:, None, None]
        return np.repeat(draws, per, axis=0)[:n_steps]


@dataclass(frozen=True)
class Scenario:
    """A run to fly: references, scheduled faults, actuators, sensors, the control law's
    anti-windup and the uncertainty with its realisations (see the module docstring for the
    file's fields; load_scenario builds one, with_changes derives another).

    Parameters
    ----------
    name : str
    duration : float
        Length of the run (s), a whole number of control periods.
    control_rate : float
        Hz.
    references : tuple of Step
    faults : tuple of admire_sim_ros.actuators.ActuatorFault
    actuators : ActuatorParams
    sensors : SensorParams
    anti_windup : str
        One of ANTI_WINDUP_SCHEMES.
    tracking_time : float
        The back-calculation anti-windup's tracking time (s).
    uncertainty : Uncertainty, optional
    realisations : tuple of FRealisation
        The F the run is flown with, one run each (none: the nominal model).
    integration_substeps : int
        RK4 steps per control period.
    description, path : str
        What it is, and the file it was read from.
    """

    name: str
    duration: float
    control_rate: float
    references: tuple
    faults: tuple = ()
    actuators: ActuatorParams = field(default_factory=ActuatorParams)
    sensors: SensorParams = field(default_factory=SensorParams)
    anti_windup: str = 'back_calculation'
    tracking_time: float = 0.5
    uncertainty: Uncertainty | None = None
    realisations: tuple = ()
    integration_substeps: int = 2
    description: str = ''
    path: str = ''
    #: Dryden turbulence and discrete gusts (aircraft.turbulence), flown on the 6-DOF
    turbulence: TurbulenceSpec = field(default_factory=TurbulenceSpec)

    @property
    def period(self) -> float:
        """The control period (s)."""
        return 1.0 / self.control_rate

    @property
    def n_steps(self) -> int:
        """Control periods in the run."""
        return int(round(self.duration * self.control_rate))

    @property
    def step_time(self) -> float:
        """When the first reference step happens (s)."""
        return min((s.start for s in self.references), default=0.0)

    @property
    def failure_time(self) -> float | None:
        """When the first fault begins (s), None for a fault-free scenario."""
        return min((f.start for f in self.faults), default=None)

    def reference(self, t) -> np.ndarray:
        """The references at times `t`.

        Parameters
        ----------
        t : float or array
            Times (s).

        Returns
        -------
        array (len(t), h)
            y_ref (rad), perturbations from trim; a step acts from its start on.

        Examples
        --------
        >>> Scenario('s', 2.0, 100.0, (Step(0, 1.0, 0.1),)).reference([0.5, 1.5])[:, 0]
        array([0. , 0.1])
        """
        if type(t) is list and len(t) == 1 and type(t[0]) is float:
            # one time (the controller's, each period): the same sums, without the arrays
            row = [0.0] * len(OUTPUT_NAMES)
            for s in self.references:
                row[s.output] += float(s.value) if t[0] >= s.start - 1e-9 else 0.0
            return np.array([row])
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((t.size, len(OUTPUT_NAMES)))
        for s in self.references:
            out[:, s.output] += np.where(t >= s.start - 1e-9, s.value, 0.0)
        return out

    def with_changes(self, **changes) -> 'Scenario':
        """A copy with the fields named in `changes` replaced (not validated again)."""
        values = {f: getattr(self, f) for f in self.__dataclass_fields__}
        values.update(changes)
        return Scenario(**values)


# --- loading --------------------------------------------------------------------------------

class FieldReader:
    """Validation of one file: every error (of class `error`) names the file and the field.

    The scenario loader's, and the base of the campaign file's reader (pftc_ros.campaign.spec),
    which sets its own `error` class.

    Parameters
    ----------
    path : str or Path
        What the messages name: the file, or e.g. 'campaign sample 12'.
    """

    error = ScenarioError

    def __init__(self, path):
        self.path = path

    def fail(self, where, message):
        """Raise `error` "<path>: <where>: <message>"."""
        raise self.error(f'{self.path}: {where}: {message}')

    def mapping(self, data, where, allowed, required=()):
        """`data`, checked to be a mapping of the `allowed` fields with the `required` ones."""
        if not isinstance(data, dict):
            self.fail(where, f'expected a mapping with {", ".join(sorted(allowed))}')
        unknown = set(data) - set(allowed)
        if unknown:
            self.fail(where, f'unknown field(s) {sorted(unknown)}; accepted: '
                             f'{", ".join(sorted(allowed))}')
        missing = [k for k in required if k not in data]
        if missing:
            self.fail(where, f'missing field(s) {missing}')
        return data

    def number(self, value, where, low=None, high=None, low_open=False, integer=False):
        """`value` as a float (an int with `integer`), finite and in [low, high] (low
        excluded with `low_open`); the message says what is accepted
        (admire_sim_ros.checks.number_problem)."""
        problem = number_problem(value, low, high, low_open=low_open, integer=integer)
        if problem:
            self.fail(where, problem)
        return int(value) if integer else float(value)

    def angle(self, data, key, where, **kw):
        """A field given as `key` (rad) or `key_deg` (deg): returns rad, or None if absent."""
        if key in data and f'{key}_deg' in data:
            self.fail(where, f'give {key} (rad) or {key}_deg (deg), not both')
        if f'{key}_deg' in data:
            if data[f'{key}_deg'] is None:
                return None
            return math.radians(self.number(data[f'{key}_deg'], f'{where}.{key}_deg', **kw))
        if key in data:
            if data[key] is None:
                return None
            return self.number(data[key], f'{where}.{key}', **kw)
        return None

    def matrix(self, value, where):
        """`value` as a finite 2-D float matrix."""
        arr, problem = matrix_problem(value)
        if problem:
            self.fail(where, problem)
        return arr


TOP = {'name', 'description', 'duration', 'control_rate', 'integration_substeps', 'references',
       'faults', 'actuators', 'sensors', 'controller', 'uncertainty', 'turbulence'}


def load_scenario(path) -> Scenario:
    """Read and validate a scenario file (see the module docstring).

    Parameters
    ----------
    path : str or Path
        A YAML (or JSON) file.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Naming the file, the field and what is accepted.
    """
    path = Path(path)
    return parse_scenario(read_document(path, ScenarioError, 'scenario file'), path)


def parse_scenario(data, path) -> Scenario:
    """Validate a scenario given as the mapping a scenario file holds.

    Parameters
    ----------
    data : object
        The file's content (a mapping, as in the module docstring).
    path : str or Path
        What the errors name: a file, or e.g. 'campaign sample 12'.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Naming the file, the field and what is accepted, at the first field that does not
        validate (the fields are checked in the order of the module docstring).
    """
    r = FieldReader(path)
    r.mapping(data, 'scenario', TOP, required=('name', 'duration', 'references'))
    duration, rate, substeps = _timing(r, data)
    actuators = _actuators(r, data)
    _check_step(r, rate, substeps, actuators)
    steps = _references(r, data['references'], duration)
    faults = _faults(r, data.get('faults', []) or [], actuators.limit, duration)
    sensors = _sensors(r, data)
    anti_windup, tracking = _controller(r, data)
    uncertainty, realisations = None, ()
    if data.get('uncertainty') is not None:
        uncertainty, realisations = _uncertainty(r, data['uncertainty'], duration)
    return Scenario(name=str(data['name']), description=str(data.get('description', '')),
                    duration=duration, control_rate=rate, references=steps,
                    faults=faults, actuators=actuators, sensors=sensors,
                    anti_windup=anti_windup, tracking_time=tracking, uncertainty=uncertainty,
                    realisations=realisations, integration_substeps=substeps, path=str(path),
                    turbulence=_turbulence(data.get('turbulence'), path))


def _timing(r: FieldReader, data) -> tuple:
    """(duration s, control rate Hz, RK4 substeps per period)."""
    duration = r.number(data['duration'], 'duration', low=0, high=3600, low_open=True)
    rate = r.number(data.get('control_rate', 100.0), 'control_rate', low=1, high=10000)
    if not float(duration * rate).is_integer() and abs(duration * rate - round(duration * rate)) > 1e-6:
        r.fail('duration', f'must be a whole number of control periods (1/{rate} s)')
    substeps = r.number(data.get('integration_substeps', 2), 'integration_substeps', low=1,
                        high=1000, integer=True)
    return duration, rate, substeps


def _actuators(r: FieldReader, data) -> ActuatorParams:
    """The `actuators` section: time constant (s), position limit and rate limit (rad, rad/s;
    or in degrees)."""
    act = r.mapping(data.get('actuators', {}) or {}, 'actuators',
                    {'time_constant', 'limit', 'limit_deg', 'rate_limit', 'rate_limit_deg_s'})
    limit = r.angle(act, 'limit', 'actuators', low=0, high=90, low_open=True)
    if 'rate_limit' in act and 'rate_limit_deg_s' in act:
        r.fail('actuators', 'give rate_limit (rad/s) or rate_limit_deg_s (deg/s), not both')
    rate_limit = act.get('rate_limit')
    if act.get('rate_limit_deg_s') is not None:
        rate_limit = math.radians(r.number(act['rate_limit_deg_s'], 'actuators.rate_limit_deg_s',
                                           low=0, low_open=True))
    elif rate_limit is not None:
        rate_limit = r.number(rate_limit, 'actuators.rate_limit', low=0, low_open=True)
    return ActuatorParams(
        time_constant=r.number(act.get('time_constant', 0.05), 'actuators.time_constant', low=0,
                               high=10, low_open=True),
        limit=limit if limit is not None else math.radians(25.0),
        rate_limit=rate_limit)


def _check_step(r: FieldReader, rate: float, substeps: int, actuators: ActuatorParams):
    """An RK4 step (1 / (rate substeps)) within RK4_STABLE times the actuators' lag."""
    step = 1.0 / (rate * substeps)
    if step / actuators.time_constant > RK4_STABLE:
        r.fail('integration_substeps', f'an RK4 step of {step * 1000:.1f} ms (control_rate {rate:g} '
               f'Hz, {substeps} substeps) is beyond RK4\'s stability for the actuators\' lag of '
               f'{actuators.time_constant:g} s: a step must be at most {RK4_STABLE:g} x the lag '
               f'({RK4_STABLE * actuators.time_constant * 1000:.1f} ms); raise control_rate or '
               f'integration_substeps')


def _references(r: FieldReader, refs, duration: float) -> tuple:
    """The reference steps, each within +-20 deg (the aircraft data's range)."""
    if not isinstance(refs, list):
        r.fail('references', 'must be a list of {output, start, value | value_deg}')
    steps = []
    for i, ref in enumerate(refs):
        where = f'references[{i}]'
        r.mapping(ref, where, {'output', 'start', 'value', 'value_deg'}, required=('output', 'start'))
        if ref['output'] not in OUTPUT_NAMES:
            r.fail(f'{where}.output', f'unknown output {ref["output"]!r}; accepted: '
                                      f'{", ".join(OUTPUT_NAMES)}')
        start = r.number(ref['start'], f'{where}.start', low=0, high=duration)
        value = r.angle(ref, 'value', where)
        if value is None:
            r.fail(where, 'needs value (rad) or value_deg (deg)')
        if abs(value) > math.radians(20):
            r.fail(where, f'a step of {math.degrees(value):.1f} deg is beyond +-20 deg, outside '
                          f'the aircraft data')
        steps.append(Step(OUTPUT_NAMES.index(ref['output']), start, value))
    return tuple(steps)


def _faults(r: FieldReader, specs, limit: float, duration: float) -> tuple:
    """The scheduled faults (admire_sim_ros.actuators.validate_fault), none overlapping."""
    faults = []
    for i, spec in enumerate(specs):
        where = f'faults[{i}]'
        r.mapping(spec, where, {'actuators', 'type', 'start', 'duration', 'value', 'value_deg'},
                  required=('actuators', 'type', 'start'))
        value = spec.get('value')
        if 'value_deg' in spec:
            value = r.angle(spec, 'value', where)
        try:
            new = validate_fault(spec['actuators'], spec['type'], spec['start'],
                                 spec.get('duration', PERMANENT), value, limit=limit, now=0.0)
        except FaultSpecError as exc:
            r.fail(f'{where}.{exc.field}', exc.reason)
        if new[0].start > duration:
            r.fail(f'{where}.start', f'{new[0].start} s is after the end of the run ({duration} s)')
        faults.extend(new)
    try:
        check_conflicts(faults)
    except FaultSpecError as exc:
        r.fail('faults', exc.reason)
    return tuple(faults)


def _sensors(r: FieldReader, data) -> SensorParams:
    """The `sensors` section (SensorParams checks the values)."""
    sen = r.mapping(data.get('sensors', {}) or {}, 'sensors',
                    {'noise_std', 'bias', 'delay_steps', 'seed'})
    try:
        return SensorParams(**{k: (tuple(v) if isinstance(v, list) else v)
                               for k, v in sen.items()})
    except (TypeError, ValueError) as exc:
        r.fail('sensors', str(exc))


def _controller(r: FieldReader, data) -> tuple:
    """(anti-windup scheme, tracking time s) of the `controller` section."""
    ctl = r.mapping(data.get('controller', {}) or {}, 'controller',
                    {'anti_windup', 'tracking_time'})
    anti_windup = ctl.get('anti_windup', 'back_calculation')
    if anti_windup not in ANTI_WINDUP_SCHEMES:
        r.fail('controller.anti_windup', f'{anti_windup!r} unknown; accepted: '
                                         f'{", ".join(ANTI_WINDUP_SCHEMES)}')
    tracking = r.number(ctl.get('tracking_time', 0.5), 'controller.tracking_time', low=0,
                        low_open=True)
    return anti_windup, tracking


def _turbulence(section, path) -> TurbulenceSpec:
    """The scenario's turbulence section (aircraft.turbulence.parse_turbulence), its errors as
    ScenarioErrors naming the file."""
    try:
        return parse_turbulence(section or {}, f'{path}: turbulence')
    except TurbulenceError as exc:
        raise ScenarioError(str(exc)) from None


def _uncertainty(r: FieldReader, section, duration: float) -> tuple:
    """(Uncertainty, realisations) of the `uncertainty` section."""
    u = r.mapping(section, 'uncertainty', {'D', 'E1', 'E2', 'realisations'},
                  required=('D', 'E1', 'E2', 'realisations'))
    uncertainty = Uncertainty(r.matrix(u['D'], 'uncertainty.D'),
                              r.matrix(u['E1'], 'uncertainty.E1'),
                              r.matrix(u['E2'], 'uncertainty.E2'))
    if not isinstance(u['realisations'], list) or not u['realisations']:
        r.fail('uncertainty.realisations', 'must be a non-empty list of identity, '
                                           'minus_identity or {random: {seed, hold}}')
    return uncertainty, tuple(
        _realisation(r, spec, f'uncertainty.realisations[{i}]', uncertainty.shape_F, duration)
        for i, spec in enumerate(u['realisations']))


def _realisation(r: FieldReader, spec, where: str, shape: tuple, duration: float) -> FRealisation:
    """One entry of uncertainty.realisations: identity, minus_identity, {random_constant: {seed}}
    or {random: {seed, hold}}."""
    if spec == 'identity':
        return FRealisation('F=I', constant=np.eye(*shape))
    if spec == 'minus_identity':
        return FRealisation('F=-I', constant=-np.eye(*shape))
    if isinstance(spec, dict) and set(spec) == {'random_constant'}:
        rnd = r.mapping(spec['random_constant'], where + '.random_constant', {'seed'},
                        required=('seed',))
        seed = r.number(rnd['seed'], where + '.random_constant.seed', low=0, integer=True)
        F = np.random.default_rng(seed).standard_normal(shape)
        return FRealisation(f'constant random F (seed {seed})', constant=F / np.linalg.norm(F, 2))
    if isinstance(spec, dict) and set(spec) == {'random'}:
        rnd = r.mapping(spec['random'], where + '.random', {'seed', 'hold'},
                        required=('seed', 'hold'))
        seed = r.number(rnd['seed'], where + '.random.seed', low=0, integer=True)
        hold = r.number(rnd['hold'], where + '.random.hold', low=0, low_open=True, high=duration)
        return FRealisation(f'random F (seed {seed}, hold {hold} s)', seed=seed, hold=hold)
    r.fail(where, f'{spec!r} not understood; accepted: identity, minus_identity, '
                  f'{{random_constant: {{seed: s}}}}, '
                  f'{{random: {{seed: s, hold: seconds}}}}')
