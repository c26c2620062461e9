"""Gains files: what the offline design writes and the controller node loads.

A gains file is JSON (format "pftc-gains/1"). The fields a user reads:

    K             6 x 7, rows [RC, LC, ROE, RIE, LIE, LOE] (rad), columns
                  [int_e_alpha, int_e_beta, alpha, beta, p, q, r] (rad s, rad, rad/s):
                  u = K x_a with e = y_r - y, all SI units, perturbations from trim
    gamma         the certified bound (peak-to-peak, or H-infinity for lq_hinf)
    lambda, mu, epsilon, method, performance_weights, uncertainty, fault_set
    model         checksum of the linear model it was designed for (+ where it came from)
    certificate   see pftc_ros.synthesis.certificate
    lmi_solution  the design's LMI solution (S, Y_i, N, mu, lambda, gamma, ...): its proof,
                  see pftc_ros.synthesis.proof
    solver, versions, design_time_s, design_config
    payload_sha256  SHA-256 of every other field (canonical JSON): detects any edit or corruption

Loading checks the format, the payload hash, the model checksum against the model in use, that
the certificate passed, and re-checks the proof: K = N S^-1, and every LMI of every vertex
holding for the file's K and gamma on the model in use (pftc_ros.synthesis.proof; the LMIs imply that K
stabilises every vertex). Any mismatch is refused with a GainsFileError saying which, so an
edited K is refused whatever its payload hash says.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from admire_sim_ros.aircraft.linear_model import LinearModel
from admire_sim_ros.checks import matrix_problem
from admire_sim_ros.files import replaced_whole
from pftc_ros.synthesis.augmented import AugmentedPlant, PerformanceWeights, Uncertainty
from pftc_ros.synthesis.proof import ProofCheck, ProofError, check_solution

FORMAT = 'pftc-gains/1'
SCHEDULE_FORMAT = 'pftc-gain-schedule/1'


class GainsFileError(ValueError):
    """A gains file that must not be used, with the reason."""


def _canonical(payload: dict) -> bytes:
    return json.dumps(payload, sort_keys=True, separators=(',', ':'), allow_nan=False).encode()


def payload_hash(payload: dict) -> str:
    """'sha256:' and the SHA-256 of every field but payload_sha256, as canonical JSON (sorted
    keys, no spaces; ValueError for NaN or Infinity)."""
    body = {k: v for k, v in payload.items() if k != 'payload_sha256'}
    return 'sha256:' + hashlib.sha256(_canonical(body)).hexdigest()


def output_refusal(path, overwrite=False) -> str | None:
    """Why a gains file may not be written to `path`, or None: a path that cannot be created
    and written (admire_sim_ros.files.output_problem: under a device or a file, a read-only
    mount, ...), or an existing file that is no gains file (it would be replaced without a
    word; overwrite=True allows it). A gains file there (a design run again) is replaced."""
    from admire_sim_ros.files import output_problem
    problem = output_problem(path)
    if problem is not None:
        return problem
    path = Path(path)
    if overwrite or not path.exists():
        return None
    try:
        with open(path, 'rb') as f:
            head = json.loads(f.read(16 * 1024 * 1024)).get('format')
    except (OSError, ValueError, AttributeError):
        head = None
    if head in (FORMAT, SCHEDULE_FORMAT):
        return None
    return (f'{path} exists and is not a gains file (format {FORMAT!r} or '
            f'{SCHEDULE_FORMAT!r}): it is not replaced; give another output, or --overwrite')


def write_gains(path, payload: dict) -> Path:
    """Write a gains file atomically (temporary file, then rename) with its payload hash.

    Parameters
    ----------
    path : str or Path
        The file to write (its folder is created if missing).
    payload : dict
        JSON-ready, with "format" FORMAT or SCHEDULE_FORMAT; payload_sha256 is added.

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        For another format, or NaN or Infinity in the payload.
    """
    path = Path(path)
    if payload.get('format') not in (FORMAT, SCHEDULE_FORMAT):
        raise ValueError(f'payload format must be {FORMAT!r} or {SCHEDULE_FORMAT!r}')
    payload = dict(payload)
    payload['payload_sha256'] = payload_hash(payload)
    path.parent.mkdir(parents=True, exist_ok=True)
    with replaced_whole(path) as tmp, open(tmp, 'w') as f:
        json.dump(payload, f, indent=1, allow_nan=False)
        f.write('\n')
    return path


@dataclass(frozen=True)
class Gains:
    """A verified gains file (load_gains builds it).

    Parameters
    ----------
    K : array (m, h + n)
        Read-only; columns [int e; x].
    gamma : float
        The certified bound.
    method, name : str
    fault_cases : tuple of (str, tuple)
        (name, effectiveness) of the design's fault set.
    payload : dict
        The whole file.
    path : Path
    proof : ProofCheck
        What the re-check of its LMI solution established.
    """

    K: np.ndarray
    gamma: float
    method: str
    name: str
    fault_cases: tuple      # (name, effectiveness) pairs
    payload: dict
    path: Path
    proof: ProofCheck

    def gain_at(self, mach=None, altitude_m=None) -> np.ndarray:
        """The same K at every flight condition (the GainSchedule interface)."""
        return self.K

    @property
    def K_e(self) -> np.ndarray:
        """Gain on the integrated tracking error (first h columns)."""
        return self.K[:, :2]

    @property
    def K_x(self) -> np.ndarray:
        """Gain on the state [alpha, beta, p, q, r]."""
        return self.K[:, 2:]


def _read_verified(path: Path, formats) -> dict:
    """The JSON payload of a gains file whose format is one of `formats` and whose payload
    hash verifies (GainsFileError otherwise)."""
    try:
        payload = json.loads(path.read_text())
    except FileNotFoundError:
        raise GainsFileError(f'{path}: gains file not found') from None
    except IsADirectoryError:
        raise GainsFileError(f'{path}: a folder, not a gains file') from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise GainsFileError(f'{path}: not valid JSON ({exc})') from None
    if not isinstance(payload, dict) or payload.get('format') not in formats:
        raise GainsFileError(f'{path}: not a gains file (expected "format": one of '
                             f'{", ".join(repr(f) for f in formats)})')
    try:
        digest = payload_hash(payload)
    except ValueError:          # NaN or Infinity somewhere: write_gains never writes them
        raise GainsFileError(f'{path}: holds NaN or Infinity, which no gains file written by '
                             f'pftc-design contains; regenerate it with pftc-design') from None
    if payload.get('payload_sha256') != digest:
        raise GainsFileError(f'{path}: payload checksum mismatch: the file was edited or '
                             f'corrupted after it was written; regenerate it with pftc-design')
    return payload


def _gain_matrix(path, value, model: LinearModel, where='K') -> np.ndarray:
    """The file's K as a finite m x (h + n) matrix for the model (admire_sim_ros.checks), else
    GainsFileError."""
    K, problem = matrix_problem(value, (model.n_inputs, model.n_outputs + model.n_states))
    if K is None:
        raise GainsFileError(f'{path}: "{where}" missing or not a numeric matrix')
    if problem:
        raise GainsFileError(f'{path}: {where} {problem}')
    return K


def _design_plant(path, payload: dict, model: LinearModel) -> AugmentedPlant:
    """The augmented plant the file's LMIs are about: the model in use with the file's
    performance weights and uncertainty."""
    try:
        w = PerformanceWeights(**payload['performance_weights'])
        u = payload.get('uncertainty')
        unc = None if u is None else Uncertainty(np.array(u['D'], dtype=float),
                                                 np.array(u['E1'], dtype=float),
                                                 np.array(u['E2'], dtype=float))
        return AugmentedPlant(model, w, unc)
    except (KeyError, TypeError, ValueError) as exc:
        raise GainsFileError(f'{path}: "performance_weights" / "uncertainty" unusable: '
                             f'{exc}') from None


def _check_proof(path, section, method, K, gamma, plant_at, required, where='') -> ProofCheck:
    if isinstance(section, dict) and section.get('method') != method:
        raise GainsFileError(f'{path}: the file says method {method!r}, its LMI solution'
                             f'{where} is for {section.get("method")!r}')
    try:
        return check_solution(section, K, gamma, plant_at, required, where=where)
    except ProofError as exc:
        raise GainsFileError(f'{path}: {exc}') from None


def load_gains(path, model: LinearModel, grid=None) -> Gains:
    """Read and verify a gains file against the model in use (see the module docstring).

    Parameters
    ----------
    path : str or Path
    model : LinearModel
        The model in use: the file must have been designed for it (same checksum).
    grid : FlightGrid, optional
        For a gain designed over a flight grid (a `flight_grid` section): its proof is
        checked at every grid point when given, else at its design point.

    Returns
    -------
    Gains

    Raises
    ------
    GainsFileError
        Naming the file and the check that failed (format, hash, model, certificate, K, proof).
    """
    path = Path(path)
    return _verified_gains(path, _read_verified(path, (FORMAT,)), model, grid)


def _verified_gains(path: Path, payload: dict, model: LinearModel, grid) -> Gains:
    """load_gains on a payload already read and hash-checked."""
    designed_for = payload.get('model', {}).get('checksum')
    if designed_for != model.checksum():
        raise GainsFileError(f'{path}: designed for model {designed_for}, but the model in use '
                             f'is {model.checksum()} ({model.source[:60] or "unnamed"}); '
                             f'redesign for this model')
    cert = payload.get('certificate', {})
    if cert.get('passed') is not True:
        raise GainsFileError(f'{path}: its certificate did not pass: '
                             f'{"; ".join(cert.get("failures", [])) or "no certificate"}')
    K = _gain_matrix(path, payload.get('K'), model)
    cases = tuple((c['name'], tuple(c['effectiveness']))
                  for c in payload.get('fault_set', {}).get('cases', []))
    plant = _design_plant(path, payload, model)
    if 'flight_grid' not in payload:
        plants, required = {None: plant}, [(None, l) for _, l in cases]
    elif grid is None:
        dp = payload.get('model', {}).get('design_point')
        plants, required = {dp: plant}, [(dp, l) for _, l in cases]
    else:
        if payload['flight_grid'].get('checksum') != grid.checksum():
            raise GainsFileError(f'{path}: designed over flight grid '
                                 f'{payload["flight_grid"].get("checksum")}, but the grid in use '
                                 f'is {grid.checksum()}')
        plants = {p.name: AugmentedPlant(p.model, plant.weights, plant.uncertainty) for p in grid}
        required = [(p.name, l) for p in grid for _, l in cases]
    proof = _check_proof(path, payload.get('lmi_solution'), payload.get('method'), K,
                         payload.get('gamma'), plants.get, required)
    K.setflags(write=False)
    return Gains(K=K, gamma=float(payload['gamma']), method=str(payload['method']),
                 name=str(payload.get('name', path.stem)), fault_cases=cases, payload=payload,
                 path=path, proof=proof)


# --- gain schedules --------------------------------------------------------------------------


def scheduled_gain(grid, K: dict, mach: float, altitude_m: float) -> np.ndarray:
    """The scheduling law: K bilinear in (Mach, altitude) between the four neighbouring points.

    Parameters
    ----------
    grid : FlightGrid
    K : dict
        (mach, altitude_m) of each grid point -> its K.
    mach, altitude_m : float
        The flight condition (altitude in m).

    Returns
    -------
    array (m, h + n)

    Raises
    ------
    ModelError
        Outside the grid (a ValueError: no extrapolation).
    """
    return grid.blend(mach, altitude_m, lambda p: K[(p.mach, p.altitude_m)])


@dataclass(frozen=True)
class GainSchedule:
    """A verified gain schedule: one certified K per grid point, interpolated bilinearly in
    (Mach, altitude) between the four neighbouring points (the scheduling law). Outside the
    grid it refuses (ValueError): no extrapolation.

    Fields of the file (format "pftc-gain-schedule/1"): name, description, method,
    scheduling {variables, law}, flight_grid {checksum, file, mach, altitude_m}, points
    [{mach, altitude_m, model_checksum, K, gamma, lambda, mu, certificate_passed}], gamma (the
    largest of the points'), performance_weights, fault_set, verification (between the
    points), payload_sha256.
    """

    grid: object                 # admire_sim_ros.aircraft.flight_envelope.FlightGrid
    K: dict                      # (mach, altitude_m) -> K
    gamma: float
    method: str
    name: str
    fault_cases: tuple
    payload: dict
    path: Path
    proof: ProofCheck            # summed over the points

    def gain_at(self, mach: float, altitude_m: float) -> np.ndarray:
        """K at this flight condition: bilinear between the neighbours (ValueError outside)."""
        return scheduled_gain(self.grid, self.K, mach, altitude_m)


def load_gain_schedule(path, grid) -> GainSchedule:
    """Read and verify a gain schedule against the flight grid in use.

    Checked: format, payload hash, grid checksum, every point's model checksum and
    certificate, K shapes, and every point's proof (its LMI solution re-checked on that point's
    model, pftc_ros.synthesis.proof).

    Parameters
    ----------
    path : str or Path
    grid : FlightGrid

    Returns
    -------
    GainSchedule

    Raises
    ------
    GainsFileError
        Naming the file, the point and the check that failed.
    """
    path = Path(path)
    return _verified_schedule(path, _read_verified(path, (SCHEDULE_FORMAT,)), grid)


def _verified_schedule(path: Path, payload: dict, grid) -> GainSchedule:
    """load_gain_schedule on a payload already read and hash-checked."""
    designed_for = payload.get('flight_grid', {}).get('checksum')
    if designed_for != grid.checksum():
        raise GainsFileError(f'{path}: scheduled on flight grid {designed_for}, but the grid in '
                             f'use is {grid.checksum()}; redesign the schedule for this grid')
    dp = payload.get('design_point')
    try:
        grid.point(dp['mach'], dp['altitude_m'])
    except (KeyError, TypeError, ValueError):
        raise GainsFileError(f'{path}: "design_point" must name a grid point as {{mach, '
                             f'altitude_m}}, got {dp!r}') from None
    points = payload.get('points')
    if not isinstance(points, list) or len(points) != len(grid):
        raise GainsFileError(f'{path}: expected one entry per grid point ({len(grid)}) in '
                             f'"points"')
    cases = tuple((c['name'], tuple(c['effectiveness']))
                  for c in payload.get('fault_set', {}).get('cases', []))
    K, checks = {}, []
    for entry in points:
        try:
            point = grid.point(entry['mach'], entry['altitude_m'])
        except (KeyError, TypeError, ValueError) as exc:
            raise GainsFileError(f'{path}: a point entry names no grid point ({exc})') from None
        where = f' at {point.name}'
        if entry.get('model_checksum') != point.model.checksum():
            raise GainsFileError(f'{path}: the gain{where} was designed for model '
                                 f'{entry.get("model_checksum")}, not the grid\'s '
                                 f'{point.model.checksum()}')
        if entry.get('certificate_passed') is not True:
            raise GainsFileError(f'{path}: the certificate{where} did not pass')
        Kp = _gain_matrix(path, entry.get('K'), point.model, where=f'K{where}')
        plant = _design_plant(path, payload, point.model)
        checks.append(_check_proof(path, entry.get('lmi_solution'), payload.get('method'), Kp,
                                   entry.get('gamma'), {None: plant}.get,
                                   [(None, l) for _, l in cases], where=where))
        Kp.setflags(write=False)
        K[(point.mach, point.altitude_m)] = Kp
    if len(K) != len(grid):
        raise GainsFileError(f'{path}: some grid points appear twice in "points"')
    gamma = float(payload['gamma'])
    if not math.isclose(gamma, max(float(e['gamma']) for e in points), rel_tol=1e-12):
        raise GainsFileError(f'{path}: "gamma" {gamma!r} is not the largest of the '
                             f'points\' proved gammas')
    proof = ProofCheck(vertices_checked=sum(c.vertices_checked for c in checks),
                       vertices_skipped=sum(c.vertices_skipped for c in checks),
                       min_margin=min(c.min_margin for c in checks),
                       k_residual=max(c.k_residual for c in checks))
    return GainSchedule(grid=grid, K=K, gamma=gamma, method=str(payload['method']),
                        name=str(payload.get('name', path.stem)), fault_cases=cases,
                        payload=payload, path=path, proof=proof)


@dataclass(frozen=True)
class AnyGains:
    """A gains file of either kind, as envelope tools use it: `gains` (Gains or GainSchedule,
    both with gain_at(mach, altitude_m) -> K), and the model its fault set is enumerated on."""

    gains: object
    design_model: LinearModel

    scheduled = property(lambda self: isinstance(self.gains, GainSchedule))
    name = property(lambda self: self.gains.name)
    method = property(lambda self: self.gains.method)
    gamma = property(lambda self: self.gains.gamma)
    payload = property(lambda self: self.gains.payload)

    def gain_at(self, mach, altitude_m):
        """K at this flight condition (Mach, m)."""
        return self.gains.gain_at(mach, altitude_m)


def load_any_gains(path, grid) -> AnyGains:
    """Read and verify a gains file of either kind against the flight grid in use.

    A single gain is verified against the grid point whose model it was designed for, a
    schedule against the grid.

    Parameters
    ----------
    path : str or Path
    grid : FlightGrid

    Returns
    -------
    AnyGains

    Raises
    ------
    GainsFileError
        As load_gains and load_gain_schedule; also for a gain designed for no point of the grid.
    """
    path = Path(path)
    payload = _read_verified(path, (FORMAT, SCHEDULE_FORMAT))
    if payload['format'] == SCHEDULE_FORMAT:
        s = _verified_schedule(path, payload, grid)
        dp = s.payload['design_point']
        return AnyGains(s, grid.point(dp['mach'], dp['altitude_m']).model)
    over = payload.get('flight_grid', {}).get('checksum')
    if over is not None and over != grid.checksum():
        raise GainsFileError(f'{path}: designed over flight grid {over}, but the grid in use is '
                             f'{grid.checksum()}')
    designed_for = payload.get('model', {}).get('checksum')
    match = [p for p in grid if p.model.checksum() == designed_for]
    if not match:
        raise GainsFileError(f'{path}: designed for model {designed_for}, which is no point of '
                             f'the flight grid in use')
    return AnyGains(_verified_gains(path, payload, match[0].model, grid if over else None),
                    match[0].model)
