"""The offline design step as a library: design configs read and checked, the synthesis run,
certified, and the gains file written (the command line is pftc_ros.cli.design: pftc-design).

A design config (YAML; paths are relative to the file; `extends` merges a base file whose keys
this file overrides):

    extends: base/paper_common.yaml
    name: pftc_theorem1
    method: theorem1            # theorem1 | theorem2 | p2p | lq_hinf
    model: ../admire/admire_linear.json
    fault_set: ../fault_sets/paper.yaml
    performance_weights: {integral_error: [0, 0], outputs: [1, 1], deflections: [6 values]}
    lambda: {search: [low, high], grid: 6, rtol: 0.05}     # or {value: 1.4}; 1/s
    margin: 1.0e-6
    uncertainty: {D: 5x2, E1: 2x5, E2: 2x6}                # theorem2 (and to certify others)
    lq_hinf: {state_weights: [7], input_weights: [6], rho: 1.0, min_decay_rate: 0.7}
    certificate: {hull_samples: 200, uncertainty_samples: 20, seed: 0}
    output: ../gains/pftc_theorem1.json

Across the flight envelope (pftc_ros.synthesis.envelope; method theorem1), one of:

    envelope: {grid: ../admire/admire_linear_grid.json, design_point: [0.45, 3000],
               add_per_round: 16, max_rounds: 12, hull_samples: 50}
        one K designed over every (grid point, fault case) pair by constraint generation,
        certified at every pair; a gains file like the others, with a flight_grid section
    schedule: {grid: ../admire/admire_linear_grid.json, design_point: [0.45, 3000],
               hull_samples: 50}
        one design per grid point, K interpolated bilinearly in (Mach, altitude), verified
        between the points; a gain-schedule file (format pftc-gain-schedule/1)

`model` must then be the grid's model at design_point (the single-point file).
"""
from __future__ import annotations

import datetime
import importlib.metadata
import platform
import time
from pathlib import Path

import numpy as np

from admire_sim_ros.aircraft.flight_envelope import load_flight_grid
from admire_sim_ros.aircraft.linear_model import ModelError, load_model
from admire_sim_ros.aircraft.sixdof import SixDofAdmire
from admire_sim_ros.checks import matrix_problem, number_problem
from admire_sim_ros.files import read_document
from pftc_ros.synthesis.augmented import (
    AugmentedPlant,
    PerformanceWeights,
    Uncertainty,
    augmented_state_names,
)
from pftc_ros.synthesis.certificate import certify
from pftc_ros.synthesis.envelope import (
    all_pairs,
    certify_envelope,
    design_envelope,
    design_schedule,
    verify_schedule,
)
from pftc_ros.synthesis.faults import FaultSetError, load_fault_set
from pftc_ros.synthesis.gains import FORMAT, SCHEDULE_FORMAT, scheduled_gain, write_gains
from pftc_ros.synthesis.lmi import METHODS, DesignError, design
from pftc_ros.synthesis.proof import solution_section
from pftc_ros.synthesis.sixdof_loop import certify_loop, is_sixdof_design, loop_structure, setpoint_trim

KNOWN_KEYS = {'extends', 'name', 'description', 'method', 'model', 'fault_set',
              'performance_weights', 'lambda', 'margin', 'uncertainty', 'lq_hinf',
              'certificate', 'output', 'envelope', 'schedule', 'loop'}


class ConfigError(ValueError):
    """A design config that cannot be used; the message names the file and the field."""


def _read_yaml(path: Path) -> dict:
    data = read_document(path, ConfigError, 'design config')
    if not isinstance(data, dict):
        raise ConfigError(f'{path}: expected a mapping of design settings')
    return data


#: stated upper limits of a design config (refused beyond them before any work starts):
#: `extends` files deep; lambda grid points (an LMI solve each, about 0.5-5 s here);
#: certificate hull samples and uncertainty realisations, and the closed loops they make
#: (hull_samples x (uncertainty_samples + 3): about 0.15 ms each here, and about 0.5 kB of
#: memory per hull sample); an envelope or schedule design's rounds, pairs added per round and
#: hull samples per grid point (28 points)
LIMITS = {'extends': 16, 'lambda.grid': 50, 'hull_samples': 100_000,
          'uncertainty_samples': 1_000, 'closed_loops': 1_000_000, 'max_rounds': 100,
          'add_per_round': 1_000, 'envelope_hull_samples': 10_000}


def load_config(path, _chain=()) -> dict:
    """Read a design config, resolve `extends` and make every path absolute.

    Parameters
    ----------
    path : str or Path
        A design config (YAML; the module docstring lists its fields). An `extends` chain
        that comes back to a file of its own (a cycle) or is more than LIMITS['extends']
        files deep is refused, naming the files.

    Returns
    -------
    dict
        The config's fields, a base's (`extends`) under the file's own, with the model,
        fault set, output, grid and aero schedule paths absolute, and '_file' the file.

    Raises
    ------
    ConfigError
        For a file that is missing, not YAML, not a mapping, or has an unknown field.
    """
    path = Path(path).resolve()
    _check_chain(path, _chain)
    data = _read_yaml(path)
    unknown = set(data) - KNOWN_KEYS
    if unknown:
        raise ConfigError(f'{path}: unknown field(s) {sorted(unknown)}; accepted: '
                          f'{", ".join(sorted(KNOWN_KEYS))}')
    for key in ('model', 'fault_set', 'output'):
        if key in data:
            data[key] = str((path.parent / str(data[key])).resolve())
    if isinstance(data.get('loop'), dict) and 'aero_schedule' in data['loop']:
        data['loop'] = dict(data['loop'], aero_schedule=str(
            (path.parent / str(data['loop']['aero_schedule'])).resolve()))
    for key in ('envelope', 'schedule'):
        if isinstance(data.get(key), dict) and 'grid' in data[key]:
            data[key] = dict(data[key], grid=str((path.parent / str(data[key]['grid'])).resolve()))
    if 'extends' in data:
        base = load_config(path.parent / str(data.pop('extends')), _chain + (path,))
        base.update(data)
        data = base
    data['_file'] = str(path)
    return data


def _check_chain(path: Path, chain: tuple):
    """ConfigError when `path`, reached through the `extends` of `chain`, closes a cycle or
    makes the chain deeper than LIMITS['extends']."""
    if path in chain:
        names = ' -> '.join(str(p) for p in chain[chain.index(path):] + (path,))
        raise ConfigError(f'{chain[-1]}: extends cycle: {names}; a base must not extend '
                          f'the files that extend it')
    if len(chain) >= LIMITS['extends']:
        raise ConfigError(f'{chain[0]}: extends chain deeper than {LIMITS["extends"]} files '
                          f'(at {path})')


def _config_matrix(cfg, where, value):
    """A finite 2-D matrix of the config (admire_sim_ros.checks), else ConfigError."""
    arr, problem = matrix_problem(value)
    if problem:
        raise ConfigError(f'{cfg["_file"]}: {where} {problem}')
    return arr


def _config_number(cfg, where, value, low=None, high=None):
    """A finite number of the config in the open interval (low, high), else ConfigError."""
    problem = number_problem(value, low, high, low_open=True, high_open=True)
    if problem:
        raise ConfigError(f'{cfg["_file"]}: {where} {problem}')
    return float(value)


def build(cfg: dict) -> tuple:
    """Everything a design needs, validated.

    Parameters
    ----------
    cfg : dict
        A design config as load_config returns it.

    Returns
    -------
    (LinearModel, FaultSet, AugmentedPlant, dict)
        The model, the fault set, the augmented plant (weights and uncertainty) and the
        keyword arguments of pftc_ros.synthesis.lmi.design (margin, lambda or its search, or
        lq_hinf's weights).

    Raises
    ------
    ConfigError
        Naming the file and the field that cannot be used.
    """
    f = cfg['_file']
    for key in ('name', 'method', 'model', 'fault_set', 'performance_weights', 'output'):
        if key not in cfg:
            raise ConfigError(f'{f}: missing field "{key}"')
    if cfg['method'] not in METHODS:
        raise ConfigError(f'{f}: method {cfg["method"]!r} unknown; accepted: {", ".join(METHODS)}')
    try:
        model = load_model(cfg['model'])
        fault_set = load_fault_set(cfg['fault_set'], model)
    except (ModelError, FaultSetError) as exc:
        raise ConfigError(f'{f}: {exc}') from None
    plant = _plant(cfg, model)
    certificate_settings(cfg)                  # checked before any solve
    kwargs = {'margin': _config_number(cfg, 'margin', cfg.get('margin', 1e-6), 0, 1)}
    if cfg['method'] != 'lq_hinf':
        kwargs.update(_lambda_settings(cfg))
    else:
        kwargs.update(_lq_hinf_settings(cfg, plant))
    return model, fault_set, plant, kwargs


def certificate_settings(cfg: dict) -> dict:
    """The config's `certificate` section, checked: {hull_samples, uncertainty_samples, seed}
    (defaults 200, 20, 0), each an integer within LIMITS, and the closed loops they make at
    most LIMITS['closed_loops']; ConfigError otherwise, with what the value would cost."""
    f = cfg['_file']
    c = cfg.get('certificate') or {}
    accepted = {'hull_samples', 'uncertainty_samples', 'seed'}
    if not isinstance(c, dict) or set(c) - accepted:
        raise ConfigError(f'{f}: certificate must be a mapping of {", ".join(sorted(accepted))}, '
                          f'got {c!r}')
    out = {}
    for name, default, high in (('hull_samples', 200, LIMITS['hull_samples']),
                                ('uncertainty_samples', 20, LIMITS['uncertainty_samples']),
                                ('seed', 0, 2**32 - 1)):
        v = c.get(name, default)
        low = 1 if name == 'hull_samples' else 0
        if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
            cost = (f' (about {v * 500 / 2**30:.3g} GiB of memory for the hull alone)'
                    if name == 'hull_samples' and isinstance(v, (int, float)) else '')
            raise ConfigError(f'{f}: certificate.{name} must be an integer in [{low}, '
                              f'{high:,}], got {v!r}{cost}')
        out[name] = v
    loops = out['hull_samples'] * (out['uncertainty_samples'] + 3)
    if loops > LIMITS['closed_loops']:
        raise ConfigError(f'{f}: certificate: hull_samples x (uncertainty_samples + 3) = '
                          f'{loops:,} closed loops, more than {LIMITS["closed_loops"]:,} (about '
                          f'0.15 ms each here: {loops * 0.15e-3 / 60:.0f} min); sample less')
    return out


def _plant(cfg: dict, model) -> AugmentedPlant:
    """The augmented plant of the config's performance weights and uncertainty."""
    f = cfg['_file']
    w = cfg['performance_weights']
    if not isinstance(w, dict) or not ({'integral_error', 'outputs', 'deflections'} <= set(w)
                                       <= {'integral_error', 'outputs', 'deflections', 'states'}):
        raise ConfigError(f'{f}: performance_weights needs integral_error ({model.n_outputs}), '
                          f'outputs ({model.n_outputs}) and deflections ({model.n_inputs}) '
                          f'(and optionally states ({model.n_states})), got {w!r}')
    unc = None
    if cfg.get('uncertainty') is not None:
        u = cfg['uncertainty']
        if not isinstance(u, dict) or set(u) != {'D', 'E1', 'E2'}:
            raise ConfigError(f'{f}: uncertainty needs D, E1 and E2')
        unc = Uncertainty(_config_matrix(cfg, 'uncertainty.D', u['D']),
                          _config_matrix(cfg, 'uncertainty.E1', u['E1']),
                          _config_matrix(cfg, 'uncertainty.E2', u['E2']))
    try:
        plant = AugmentedPlant(model, PerformanceWeights(**w), unc)
    except ValueError as exc:
        raise ConfigError(f'{f}: {exc}') from None
    if cfg['method'] == 'theorem2' and unc is None:
        raise ConfigError(f'{f}: method theorem2 needs an "uncertainty" section (D, E1, E2)')
    return plant


def _lambda_settings(cfg: dict) -> dict:
    """design()'s lambda arguments of the `lambda` section: a value, or a search (1/s)."""
    f = cfg['_file']
    lam = cfg.get('lambda', {})
    if not isinstance(lam, dict) or not (set(lam) <= {'value', 'search', 'grid', 'rtol'}) or \
            ('value' in lam) == ('search' in lam):
        raise ConfigError(f'{f}: lambda must be {{value: v}} or {{search: [low, high], grid: n, '
                          f'rtol: r}} (1/s), got {lam!r}')
    if 'value' in lam:
        return {'lam': _config_number(cfg, 'lambda.value', lam['value'], 0)}
    s = lam['search']
    if not isinstance(s, list) or len(s) != 2:
        raise ConfigError(f'{f}: lambda.search must be [low, high] (1/s), got {s!r}')
    lo = _config_number(cfg, 'lambda.search[0]', s[0], 0)
    hi = _config_number(cfg, 'lambda.search[1]', s[1], lo)
    grid = lam.get('grid', 6)
    if isinstance(grid, bool) or not isinstance(grid, int) or not 2 <= grid <= LIMITS['lambda.grid']:
        raise ConfigError(f'{f}: lambda.grid must be an integer in [2, {LIMITS["lambda.grid"]}] '
                          f'(each point an LMI solve), got {grid!r}')
    return {'lam_range': (lo, hi), 'lam_grid': grid,
            'lam_rtol': _config_number(cfg, 'lambda.rtol', lam.get('rtol', 0.05), 0, 1)}


def _lq_hinf_settings(cfg: dict, plant: AugmentedPlant) -> dict:
    """design()'s lq_hinf arguments of the `lq_hinf` section: the weights and the decay rate."""
    q = cfg.get('lq_hinf')
    if not isinstance(q, dict) or not {'state_weights', 'input_weights'} <= set(q):
        raise ConfigError(f'{cfg["_file"]}: method lq_hinf needs lq_hinf: {{state_weights: [7], '
                          f'input_weights: [6], rho: r, min_decay_rate: a}}')
    sw, iw = np.asarray(q['state_weights'], float), np.asarray(q['input_weights'], float)
    if sw.shape != (plant.na,) or iw.shape != (plant.m,) or np.any(sw < 0) or np.any(iw <= 0):
        raise ConfigError(f'{cfg["_file"]}: lq_hinf.state_weights needs {plant.na} values >= 0 and '
                          f'input_weights {plant.m} values > 0')
    return {'lq_weights': {'state': sw, 'input': iw,
                           'rho': _config_number(cfg, 'lq_hinf.rho', q.get('rho', 1.0), 0)},
            'min_decay_rate': float(q.get('min_decay_rate', 0.0))}


def _versions() -> dict:
    out = {'python': platform.python_version()}
    for dist in ('numpy', 'scipy', 'cvxpy', 'clarabel', 'pftc_ros', 'admire_sim_ros'):
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[dist] = 'not installed'
    return out


def _clean(obj):
    """JSON-ready copy: numpy to lists/floats, no NaN."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items() if not str(k).startswith('_')}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if np.isfinite(v) else str(v)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    return obj


ENVELOPE_KEYS = {'grid', 'design_point', 'add_per_round', 'max_rounds', 'hull_samples'}
SCHEDULE_KEYS = {'grid', 'design_point', 'hull_samples'}


def _envelope_settings(cfg: dict, model, key: str, accepted: set) -> tuple:
    """(grid, design point, settings) of an `envelope` or `schedule` section, validated."""
    f = cfg['_file']
    sec = cfg[key]
    if not isinstance(sec, dict) or 'grid' not in sec or set(sec) - accepted:
        raise ConfigError(f'{f}: {key} must be a mapping with "grid" (and optionally '
                          f'{", ".join(sorted(accepted - {"grid"}))}), got {sec!r}')
    if cfg['method'] != 'theorem1':
        raise ConfigError(f'{f}: {key} designs use method theorem1, got {cfg["method"]!r}')
    if 'envelope' in cfg and 'schedule' in cfg:
        raise ConfigError(f'{f}: give "envelope" or "schedule", not both')
    try:
        grid = load_flight_grid(sec['grid'])
        dp = sec.get('design_point', [0.45, 3000])
        point = grid.point(*dp) if isinstance(dp, list) and len(dp) == 2 else None
    except (ModelError, TypeError, ValueError) as exc:
        raise ConfigError(f'{f}: {key}: {exc}') from None
    if point is None:
        raise ConfigError(f'{f}: {key}.design_point must be [Mach, altitude_m], got {dp!r}')
    if point.model.checksum() != model.checksum():
        raise ConfigError(f'{f}: "model" must be the grid\'s model at {point.name} (checksum '
                          f'{point.model.checksum()}), got {model.checksum()}')
    ints = {}
    for name, default, high in (('add_per_round', 16, LIMITS['add_per_round']),
                                ('max_rounds', 12, LIMITS['max_rounds']),
                                ('hull_samples', 50, LIMITS['envelope_hull_samples'])):
        v = sec.get(name, default)
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= high:
            raise ConfigError(f'{f}: {key}.{name} must be an integer in [1, {high:,}], got '
                              f'{v!r}')
        ints[name] = v
    return grid, point, ints


def _grid_section(grid, path) -> dict:
    return {'checksum': grid.checksum(), 'file': Path(path).name, 'mach': list(grid.machs),
            'altitude_m': list(grid.altitudes), 'source': grid.source}


def _common_payload(cfg, model, fault_set) -> dict:
    return {
        'name': cfg['name'],
        'description': cfg.get('description', ''),
        'created_utc': datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds'),
        'performance_weights': cfg['performance_weights'],
        'uncertainty': cfg.get('uncertainty'),
        'fault_set': fault_set.to_dict(),
        'versions': _versions(),
        'design_config': {k: v for k, v in cfg.items()
                          if k not in ('model', 'fault_set', 'output', '_file')},
    }


def _single_point_vertices(result, fault_set) -> list:
    """(name, point, effectiveness, Y_i) of every fault case, for solution_section."""
    Y = result.variables.get('Y') or [None] * len(fault_set.cases)
    return [(c.name, None, c.l, Yi) for c, Yi in zip(fault_set.cases, Y, strict=True)]


def run_design(cfg: dict, output=None, log=None) -> tuple:
    """Design, certify and (if the certificate passes) write the gains file.

    Parameters
    ----------
    cfg : dict
        A design config as load_config returns it (single point, `envelope` or `schedule`).
    output : str or Path, optional
        Where to write the gains file (default: the config's `output`).
    log : callable, optional
        Called with a line of progress at each step of an envelope or schedule design.

    Returns
    -------
    (dict, Path)
        The gains file's payload and where it was written.

    Raises
    ------
    ConfigError
        For a config that cannot be used (before any solve).
    DesignError
        For a failed solve or certificate: no file is written.
    """
    if ('envelope' in cfg or 'schedule' in cfg) and 'loop' in cfg:
        raise ConfigError(f'{cfg["_file"]}: loop: an envelope or schedule design (the paper\'s '
                          f'5-state model over the flight grid) has no loop as flown; only a '
                          f'6-DOF design model has; remove it')
    if 'envelope' in cfg:
        return _run_envelope_design(cfg, output, log)
    if 'schedule' in cfg:
        return _run_schedule_design(cfg, output, log)
    t0 = time.perf_counter()
    model, fault_set, plant, kwargs = build(cfg)
    _check_loop_section(cfg, model)
    result = design(cfg['method'], plant, fault_set, **kwargs)
    cert_cfg = certificate_settings(cfg)
    cert = certify(plant, fault_set, result.K, result.gamma, method=result.method,
                   lmis=result.lmis, margin=kwargs['margin'],
                   hull_samples=int(cert_cfg.get('hull_samples', 200)),
                   uncertainty_samples=int(cert_cfg.get('uncertainty_samples', 20)),
                   seed=int(cert_cfg.get('seed', 0)))
    loop_cert = _loop_certificate(cfg, model, fault_set, result.K, cert_cfg)
    elapsed = time.perf_counter() - t0
    if not cert['passed']:
        raise DesignError(f'{cfg["name"]}: certificate failed: ' + '; '.join(cert['failures']))
    if loop_cert is not None and not loop_cert['passed']:
        raise DesignError(f'{cfg["name"]}: the loop as flown is not certified: '
                          + '; '.join(loop_cert['failures']))
    payload = _single_point_payload(cfg, model, fault_set, result, cert, loop_cert, elapsed)
    path = write_gains(output or cfg['output'], payload)
    return payload, path


def _single_point_payload(cfg, model, fault_set, result, cert, loop_cert, elapsed) -> dict:
    """The gains file of a single-point design (format pftc-gains/1), JSON-ready."""
    return _clean({
        'format': FORMAT,
        'name': cfg['name'],
        'description': cfg.get('description', ''),
        'method': result.method,
        'created_utc': datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds'),
        'K': result.K,
        'K_rows': list(model.input_names),
        'K_columns': list(augmented_state_names(model)),
        'units': _units(model),
        'gamma': result.gamma,
        'lambda': result.lam,
        'mu': result.mu,
        'epsilon': result.epsilon,
        'performance_weights': cfg['performance_weights'],
        'uncertainty': cfg.get('uncertainty'),
        'fault_set': fault_set.to_dict(),
        'model': {'checksum': model.checksum(), 'file': Path(cfg['model']).name,
                  'source': model.source},
        'certificate': cert,
        'lmi_solution': solution_section(result, _single_point_vertices(result, fault_set)),
        **({} if loop_cert is None else {'loop_certificate': loop_cert,
                                          'setpoint_trim': _trim_settings(cfg)}),
        'solver': dict(result.solver, lambda_search=[list(entry) for entry in result.search]),
        'versions': _versions(),
        'design_time_s': elapsed,
        'design_config': {k: v for k, v in cfg.items()
                          if k not in ('model', 'fault_set', 'output', '_file')},
    })


def _check_loop_section(cfg, model):
    """`loop` is for a 6-DOF design model only; checked before the solve."""
    if 'loop' in cfg and not is_sixdof_design(model):
        raise ConfigError(f'{cfg["_file"]}: loop: only a 6-DOF design model (one with a phi '
                          f'state, config/admire/admire_sixdof_design.json) has a loop as '
                          f'flown; remove it for this model')
    if is_sixdof_design(model):
        _loop_settings(cfg)


def _loop_settings(cfg):
    loop = cfg.get('loop')
    if not isinstance(loop, dict) or 'aero_schedule' not in loop or \
            set(loop) - {'aero_schedule', 'trim'}:
        raise ConfigError(f'{cfg["_file"]}: a 6-DOF design model needs loop: {{aero_schedule: '
                          f'file}} (the 6-DOF the loop is certified on) and may give trim: '
                          f'{{rate_per_s, limit, band}} (the set-point trim), got {loop!r}')
    return loop, _trim_settings(cfg)


def _loop_certificate(cfg, model, fault_set, K, cert_cfg):
    """For a 6-DOF design model (pftc_ros.synthesis.sixdof_loop): the certificate of the loop as flown
    (autothrottle and set-point included), which needs `loop: {aero_schedule: file}`."""
    if not is_sixdof_design(model):
        return None
    loop, trim = _loop_settings(cfg)
    try:
        sixdof = SixDofAdmire(loop['aero_schedule'])
    except (OSError, KeyError, ValueError) as exc:
        raise ConfigError(f'{cfg["_file"]}: loop.aero_schedule: {exc}') from None
    out = certify_loop(sixdof, sixdof.trim(), model, K, fault_set,
                       structure=loop_structure(model, K, trim=trim),
                       hull_samples=int(cert_cfg.get('hull_samples', 200)),
                       seed=int(cert_cfg.get('seed', 0)))
    return out


def _trim_settings(cfg):
    """The 6-DOF loop's set-point trim (pftc_ros.synthesis.sixdof_loop.setpoint_trim) of a config,
    checked; None for any other design."""
    loop = cfg.get('loop')
    if not isinstance(loop, dict):
        return None
    try:
        return setpoint_trim(loop.get('trim'))
    except ValueError as exc:
        raise ConfigError(f'{cfg["_file"]}: loop.trim: {exc}') from None


def _units(model) -> str:
    if model.state_names == ('alpha', 'beta', 'p', 'q', 'r'):
        return ('u [rad] = K x_a; x_a = [int e_alpha, int e_beta (rad s), alpha, beta (rad), '
                'p, q, r (rad/s)]; e = y_r - y; perturbations from trim')
    return (f'u [rad] = K x_a; x_a = [int e of {", ".join(model.output_names)} (rad s), '
            f'{", ".join(model.state_names)} (rad, rad/s)]; e = y_r - y; perturbations from trim')


def _run_envelope_design(cfg: dict, output, log) -> tuple:
    """Theorem 1 over faults x flight conditions (pftc_ros.synthesis.envelope.design_envelope)."""
    t0 = time.perf_counter()
    model, fault_set, plant, kwargs = build(cfg)
    grid, point, s = _envelope_settings(cfg, model, 'envelope', ENVELOPE_KEYS)
    env = design_envelope('theorem1', grid, fault_set, plant.weights,
                          add_per_round=s['add_per_round'], max_rounds=s['max_rounds'],
                          log=log, **kwargs)
    r = env.result
    cert = certify_envelope(grid, fault_set, plant.weights, r.K, r.gamma, lmis=r.lmis,
                            margin=kwargs['margin'], hull_samples=s['hull_samples'],
                            seed=int((cfg.get('certificate') or {}).get('seed', 0)))
    pair_margins = [m for m in env.margins.values()]
    cert['pairs'] = len(env.margins)
    cert['pairs_lmi_certified'] = sum(m > 0 for m in pair_margins)
    if cert['pairs_lmi_certified'] != cert['pairs']:
        cert['passed'] = False
        cert['failures'].append(f'{cert["pairs"] - cert["pairs_lmi_certified"]} pairs without '
                                f'an LMI certificate')
    elapsed = time.perf_counter() - t0
    if not cert['passed']:
        raise DesignError(f'{cfg["name"]}: certificate failed: ' + '; '.join(cert['failures'][:5]))
    payload = _clean(dict(
        _common_payload(cfg, model, fault_set), format=FORMAT, method=r.method, K=r.K,
        K_rows=list(model.input_names), K_columns=list(augmented_state_names(model)),
        units='u [rad] = K x_a at every flight condition of the grid; x_a as in single-point '
              'gains files; perturbations from each condition\'s trim',
        gamma=r.gamma, **{'lambda': r.lam}, mu=r.mu, epsilon=r.epsilon,
        model={'checksum': model.checksum(), 'file': Path(cfg['model']).name,
               'source': model.source, 'design_point': point.name},
        flight_grid=_grid_section(grid, cfg['envelope']['grid']),
        envelope_design={
            'method': 'constraint generation: Theorem 1 on an active set of (point, case) '
                      'pairs; every other pair certified by the LMIs in its own Y with S, N, '
                      'lambda, mu, gamma fixed; violators added until none is left',
            'rounds': env.rounds, 'active_pairs': [q.name for q in env.active],
            'min_pair_margin': min(pair_margins), 'pair_margins': env.margins},
        certificate=cert,
        lmi_solution=solution_section(r, [(q.name, q.point, q.l, env.Y[q.name])
                                          for q in all_pairs(grid, fault_set)]),
        solver=dict(r.solver, lambda_search=[list(e) for e in r.search]),
        design_time_s=elapsed))
    return payload, write_gains(output or cfg['output'], payload)


def _run_schedule_design(cfg: dict, output, log) -> tuple:
    """A Theorem 1 design per grid point, scheduled bilinearly (pftc_ros.synthesis.envelope)."""
    t0 = time.perf_counter()
    model, fault_set, plant, kwargs = build(cfg)
    grid, point, s = _envelope_settings(cfg, model, 'schedule', SCHEDULE_KEYS)
    designs = design_schedule('theorem1', grid, fault_set, plant.weights,
                              hull_samples=s['hull_samples'], log=log, **kwargs)
    K = {(d['point'].mach, d['point'].altitude_m): d['result'].K for d in designs}

    verification = verify_schedule(lambda m, a: scheduled_gain(grid, K, m, a), grid, fault_set,
                                   plant.weights, jobs=2)
    if not verification['all_stable']:
        raise DesignError(f'{cfg["name"]}: the schedule is unstable between the grid points '
                          f'(max real eigenvalue {verification["max_real_eigenvalue"]:.4g} at '
                          f'{verification["max_real_eigenvalue_at"]})')
    points = []
    for d in designs:
        p, r, c = d['point'], d['result'], d['certificate']
        points.append({'mach': p.mach, 'altitude_m': p.altitude_m, 'name': p.name,
                       'model_checksum': p.model.checksum(), 'K': r.K, 'gamma': r.gamma,
                       'lambda': r.lam, 'mu': r.mu, 'certificate_passed': c['passed'],
                       'lmi_solution': solution_section(r, _single_point_vertices(r, fault_set)),
                       'max_real_eigenvalue': max(v['max_real_eigenvalue'] for v in c['vertices']),
                       'worst_measured_gain': max(v['peak_to_peak_gain'] for v in c['vertices'])})
    payload = _clean(dict(
        _common_payload(cfg, model, fault_set), format=SCHEDULE_FORMAT, method='theorem1',
        K_rows=list(model.input_names), K_columns=list(augmented_state_names(model)),
        units='u [rad] = K(Mach, altitude) x_a; x_a as in single-point gains files',
        scheduling={'variables': ['mach', 'altitude_m'],
                    'law': 'bilinear interpolation of K between the four neighbouring grid '
                           'points; refused outside the grid'},
        design_point={'mach': point.mach, 'altitude_m': point.altitude_m},
        gamma=max(q['gamma'] for q in points), points=points,
        flight_grid=_grid_section(grid, cfg['schedule']['grid']),
        verification=verification, design_time_s=time.perf_counter() - t0))
    return payload, write_gains(output or cfg['output'], payload)


def _envelope_summary(payload: dict, path) -> str:
    c, e = payload['certificate'], payload['envelope_design']
    worst_gain = max(v['peak_to_peak_gain'] for p in c['points'] for v in p['vertices'])
    worst_eig = max(v['max_real_eigenvalue'] for p in c['points'] for v in p['vertices'])
    lines = [f'{payload["name"]} (theorem1 over {c["pairs"]} (flight condition, fault case) '
             f'pairs): gamma = {payload["gamma"]:.4f}, lambda = {payload["lambda"]:.4g} 1/s, '
             f'designed in {payload["design_time_s"]:.2f} s -> {path}']
    for k, r in enumerate(e['rounds']):
        lines.append(f'  round {k + 1}: {r["active"]} active pairs, gamma {r["gamma"]:.4f}, '
                     f'{r["violators"]} violators (solve {r["solve_s"]:.1f} s, check '
                     f'{r["check_s"]:.1f} s)')
    lines.append(f'  every pair: LMI-certified {c["pairs_lmi_certified"]}/{c["pairs"]} (smallest '
                 f'margin {e["min_pair_margin"]:.2e}); max Re(eig) {worst_eig:.4f}; worst '
                 f'measured peak-to-peak gain {worst_gain:.4f} <= gamma')
    lines.append(f'  certificate: {"PASSED" if c["passed"] else "FAILED"}')
    return '\n'.join(lines)


def _schedule_summary(payload: dict, path) -> str:
    v = payload['verification']
    lines = [f'{payload["name"]} (theorem1 scheduled over {len(payload["points"])} grid points): '
             f'largest gamma {payload["gamma"]:.4f}, designed in '
             f'{payload["design_time_s"]:.2f} s -> {path}',
             f'  {"point":<14} {"gamma":>8} {"lambda":>7} {"max Re(eig)":>12} {"p2p gain":>9}']
    for q in payload['points']:
        lines.append(f'  {q["name"]:<14} {q["gamma"]:>8.4f} {q["lambda"]:>7.3g} '
                     f'{q["max_real_eigenvalue"]:>12.4f} {q["worst_measured_gain"]:>9.4f}')
    lines.append(f'  between the points ({v["conditions"]} interpolated conditions, {v["pairs"]} '
                 f'pairs): all stable {v["all_stable"]}, max Re(eig) '
                 f'{v["max_real_eigenvalue"]:.4f}, worst measured gain {v["worst_gain"]:.4f} '
                 f'({v["worst_gain_at"]})')
    return '\n'.join(lines)


def summary(payload: dict, path) -> str:
    """Human-readable report of one design (degrees nowhere: all figures are gains and norms).

    Parameters
    ----------
    payload : dict
        A gains file's payload as run_design returns it (single point, envelope or schedule).
    path : Path
        Where it was written.

    Returns
    -------
    str
        The first line says what was designed and where it went; the rest, the certificate
        per vertex (or per round and grid point).
    """
    if payload.get('format') == SCHEDULE_FORMAT:
        return _schedule_summary(payload, path)
    if 'envelope_design' in payload:
        return _envelope_summary(payload, path)
    c = payload['certificate']
    lam = payload['lambda']
    lines = [f'{payload["name"]} ({payload["method"]}): gamma = {payload["gamma"]:.4f}'
             + (f', lambda = {lam:.4g} 1/s' if lam is not None else '')
             + f', designed in {payload["design_time_s"]:.2f} s -> {path}',
             f'  {"vertex":<18} {"max Re(eig)":>12} {"p2p gain":>9} {"int smax":>9} '
             f'{"step peak":>10}' + ('  H-inf norm' if c['gamma_kind'] == 'hinf' else '')]
    for v in c['vertices']:
        line = (f'  {v["name"]:<18} {v["max_real_eigenvalue"]:>12.4f} '
                f'{v["peak_to_peak_gain"]:>9.4f} {v["l1_sigma_max_bound"]:>9.4f} '
                f'{v["step_peak"]:>10.4f}')
        if 'hinf_norm' in v:
            line += f'  {v["hinf_norm"]:>10.4f}'
        lines.append(line)
    worst = {}
    for l in c['lmis']:
        kind = l['name'].split('[')[0]
        worst[kind] = max(worst.get(kind, -np.inf), l['extreme_eigenvalue']) \
            if l['sense'] == '<0' else min(worst.get(kind, np.inf), l['extreme_eigenvalue'])
    lines.append(f'  hull: {c["hull"]["samples"]} samples, max Re(eig) '
                 f'{c["hull"]["max_real_eigenvalue"]:.4f}; uncertainty samples '
                 f'{c["uncertainty_samples"]}; LMIs (extreme eigenvalue, margin '
                 f'{c["margin"]:.0e}): ' + ', '.join(f'{k} {v:.2e}' for k, v in worst.items()))
    lines.append(f'  certificate: {"PASSED" if c["passed"] else "FAILED"}')
    lc = payload.get('loop_certificate')
    if lc is not None:
        lines.append('  loop as flown (6-DOF linearised: V, alpha, beta, p, q, r, phi, autothrottle, '
                     'integrators): ' + ', '.join(f'{v["name"]} max Re(eig) '
                                                  f'{v["max_real_eigenvalue"]:.4f}'
                                                  for v in lc['vertices'])
                     + f'; hull {lc["hull"]["samples"]} samples, max Re(eig) '
                       f'{lc["hull"]["max_real_eigenvalue"]:.4f}: '
                       f'{"PASSED" if lc["passed"] else "FAILED"}')
    return '\n'.join(lines)
