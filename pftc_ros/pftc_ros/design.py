"""pftc-design: the offline design step. Reads design configs, synthesises, certifies, writes gains.

    pftc-design config/design/theorem1.yaml [more.yaml ...] [-o OUT.json | --output-dir DIR] [-q]
    python -m pftc_ros.design ...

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

Exit status: 0 all designs written; 1 a design failed (no file written for it); 2 a config
was refused.
"""
from __future__ import annotations

import argparse
import datetime
import importlib.metadata
import platform
import sys
import time
from pathlib import Path

import numpy as np
from admire_sim_ros.files import read_document
from admire_sim_ros.linear_model import ModelError, load_linear_model

from .augmented import AugmentedPlant, PerformanceWeights, Uncertainty, augmented_state_names
from .certificate import certify
from .faults import FaultSetError, load_fault_set
from .gains import FORMAT, write_gains
from .lmi import METHODS, DesignError, design

KNOWN_KEYS = {'extends', 'name', 'description', 'method', 'model', 'fault_set',
              'performance_weights', 'lambda', 'margin', 'uncertainty', 'lq_hinf',
              'certificate', 'output'}


class ConfigError(ValueError):
    """A design config that cannot be used, naming the file and the field."""


def _read_yaml(path: Path) -> dict:
    data = read_document(path, ConfigError, 'design config')
    if not isinstance(data, dict):
        raise ConfigError(f'{path}: expected a mapping of design settings')
    return data


def load_config(path) -> dict:
    """Read a design config, resolve `extends` and make every path absolute."""
    path = Path(path).resolve()
    data = _read_yaml(path)
    unknown = set(data) - KNOWN_KEYS
    if unknown:
        raise ConfigError(f'{path}: unknown field(s) {sorted(unknown)}; accepted: '
                          f'{", ".join(sorted(KNOWN_KEYS))}')
    for key in ('model', 'fault_set', 'output'):
        if key in data:
            data[key] = str((path.parent / str(data[key])).resolve())
    if 'extends' in data:
        base = load_config(path.parent / str(data.pop('extends')))
        base.update(data)
        data = base
    data['_file'] = str(path)
    return data


def _matrix(cfg, where, value, shape=None):
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f'{cfg["_file"]}: {where} must be a numeric matrix') from None
    if arr.ndim != 2 or not np.all(np.isfinite(arr)) or (shape and arr.shape != shape):
        raise ConfigError(f'{cfg["_file"]}: {where} must be a finite '
                          f'{"x".join(map(str, shape)) if shape else "2-D"} matrix, '
                          f'got shape {arr.shape}')
    return arr


def _number(cfg, where, value, low=None, high=None):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) \
            or (low is not None and value <= low) or (high is not None and value >= high):
        rng = f' in ({low}, {high})' if high is not None else (f' > {low}' if low is not None else '')
        raise ConfigError(f'{cfg["_file"]}: {where} must be a finite number{rng}, got {value!r}')
    return float(value)


def build(cfg: dict):
    """Everything a design needs, validated: (model, fault_set, plant, design kwargs)."""
    f = cfg['_file']
    for key in ('name', 'method', 'model', 'fault_set', 'performance_weights', 'output'):
        if key not in cfg:
            raise ConfigError(f'{f}: missing field "{key}"')
    if cfg['method'] not in METHODS:
        raise ConfigError(f'{f}: method {cfg["method"]!r} unknown; accepted: {", ".join(METHODS)}')
    try:
        model = load_linear_model(cfg['model'])
        fault_set = load_fault_set(cfg['fault_set'], model)
    except (ModelError, FaultSetError) as exc:
        raise ConfigError(f'{f}: {exc}') from None
    w = cfg['performance_weights']
    if not isinstance(w, dict) or set(w) != {'integral_error', 'outputs', 'deflections'}:
        raise ConfigError(f'{f}: performance_weights needs integral_error (2), outputs (2) and '
                          f'deflections (6), got {w!r}')
    unc = None
    if cfg.get('uncertainty') is not None:
        u = cfg['uncertainty']
        if not isinstance(u, dict) or set(u) != {'D', 'E1', 'E2'}:
            raise ConfigError(f'{f}: uncertainty needs D, E1 and E2')
        unc = Uncertainty(_matrix(cfg, 'uncertainty.D', u['D']),
                          _matrix(cfg, 'uncertainty.E1', u['E1']),
                          _matrix(cfg, 'uncertainty.E2', u['E2']))
    try:
        plant = AugmentedPlant(model, PerformanceWeights(**w), unc)
    except ValueError as exc:
        raise ConfigError(f'{f}: {exc}') from None
    if cfg['method'] == 'theorem2' and unc is None:
        raise ConfigError(f'{f}: method theorem2 needs an "uncertainty" section (D, E1, E2)')
    kwargs = {'margin': _number(cfg, 'margin', cfg.get('margin', 1e-6), 0, 1)}
    lam = cfg.get('lambda', {})
    if cfg['method'] != 'lq_hinf':
        if not isinstance(lam, dict) or not (set(lam) <= {'value', 'search', 'grid', 'rtol'}) or \
                ('value' in lam) == ('search' in lam):
            raise ConfigError(f'{f}: lambda must be {{value: v}} or {{search: [low, high], grid: n, '
                              f'rtol: r}} (1/s), got {lam!r}')
        if 'value' in lam:
            kwargs['lam'] = _number(cfg, 'lambda.value', lam['value'], 0)
        else:
            s = lam['search']
            if not isinstance(s, list) or len(s) != 2:
                raise ConfigError(f'{f}: lambda.search must be [low, high] (1/s), got {s!r}')
            lo = _number(cfg, 'lambda.search[0]', s[0], 0)
            hi = _number(cfg, 'lambda.search[1]', s[1], lo)
            kwargs['lam_range'] = (lo, hi)
            grid = lam.get('grid', 6)
            if isinstance(grid, bool) or not isinstance(grid, int) or grid < 2:
                raise ConfigError(f'{f}: lambda.grid must be an integer >= 2, got {grid!r}')
            kwargs['lam_grid'] = grid
            kwargs['lam_rtol'] = _number(cfg, 'lambda.rtol', lam.get('rtol', 0.05), 0, 1)
    else:
        q = cfg.get('lq_hinf')
        if not isinstance(q, dict) or not {'state_weights', 'input_weights'} <= set(q):
            raise ConfigError(f'{f}: method lq_hinf needs lq_hinf: {{state_weights: [7], '
                              f'input_weights: [6], rho: r, min_decay_rate: a}}')
        sw, iw = np.asarray(q['state_weights'], float), np.asarray(q['input_weights'], float)
        if sw.shape != (plant.na,) or iw.shape != (plant.m,) or np.any(sw < 0) or np.any(iw <= 0):
            raise ConfigError(f'{f}: lq_hinf.state_weights needs {plant.na} values >= 0 and '
                              f'input_weights {plant.m} values > 0')
        kwargs['lq_weights'] = {'state': sw, 'input': iw,
                                'rho': _number(cfg, 'lq_hinf.rho', q.get('rho', 1.0), 0)}
        kwargs['min_decay_rate'] = float(q.get('min_decay_rate', 0.0))
    return model, fault_set, plant, kwargs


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


def run_design(cfg: dict, output=None) -> tuple:
    """Design, certify and (if the certificate passes) write the gains file.

    Returns (payload, path). Raises DesignError for a failed solve or certificate.
    """
    t0 = time.perf_counter()
    model, fault_set, plant, kwargs = build(cfg)
    result = design(cfg['method'], plant, fault_set, **kwargs)
    cert_cfg = cfg.get('certificate', {}) or {}
    cert = certify(plant, fault_set, result.K, result.gamma, method=result.method,
                   lmis=result.lmis, margin=kwargs['margin'],
                   hull_samples=int(cert_cfg.get('hull_samples', 200)),
                   uncertainty_samples=int(cert_cfg.get('uncertainty_samples', 20)),
                   seed=int(cert_cfg.get('seed', 0)))
    elapsed = time.perf_counter() - t0
    if not cert['passed']:
        raise DesignError(f'{cfg["name"]}: certificate failed: ' + '; '.join(cert['failures']))
    names = augmented_state_names(model)
    payload = _clean({
        'format': FORMAT,
        'name': cfg['name'],
        'description': cfg.get('description', ''),
        'method': result.method,
        'created_utc': datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds'),
        'K': result.K,
        'K_rows': list(model.input_names),
        'K_columns': list(names),
        'units': 'u [rad] = K x_a; x_a = [int e_alpha, int e_beta (rad s), alpha, beta (rad), '
                 'p, q, r (rad/s)]; e = y_r - y; perturbations from trim',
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
        'solver': dict(result.solver, lambda_search=[list(entry) for entry in result.search]),
        'versions': _versions(),
        'design_time_s': elapsed,
        'design_config': {k: v for k, v in cfg.items()
                          if k not in ('model', 'fault_set', 'output', '_file')},
    })
    path = write_gains(output or cfg['output'], payload)
    return payload, path


def summary(payload: dict, path) -> str:
    """Human-readable report of one design (degrees nowhere: all figures are gains and norms)."""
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
    return '\n'.join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog='pftc-design',
        description='Synthesise and certify PFTC gains (Theorem 1/2) and the baselines, and '
                    'write gains files for the controller node.')
    parser.add_argument('configs', nargs='+', type=Path, help='design config YAML file(s)')
    parser.add_argument('-o', '--output', type=Path,
                        help='gains file to write (only with a single config; default: the '
                             "config's output field)")
    parser.add_argument('--output-dir', type=Path,
                        help="write each gains file into this folder (under the config's output "
                             'file name) instead of where the config says')
    parser.add_argument('-q', '--quiet', action='store_true', help='print one line per design')
    args = parser.parse_args(argv)
    if args.output and len(args.configs) > 1:
        parser.error('--output needs exactly one config')
    if args.output and args.output_dir:
        parser.error('give --output or --output-dir, not both')
    status = 0
    for cfg_path in args.configs:
        try:
            cfg = load_config(cfg_path)
            output = args.output
            if args.output_dir and 'output' in cfg:
                output = args.output_dir / Path(cfg['output']).name
            payload, path = run_design(cfg, output)
        except ConfigError as exc:
            print(f'pftc-design: config refused: {exc}', file=sys.stderr)
            status = max(status, 2)
            continue
        except DesignError as exc:
            print(f'pftc-design: design failed, no gains file written: {exc}', file=sys.stderr)
            status = max(status, 1)
            continue
        text = summary(payload, path)
        print(text.splitlines()[0] if args.quiet else text)
    return status


if __name__ == '__main__':
    sys.exit(main())
