"""Gains files: what the offline design writes and the controller node loads.

A gains file is JSON (format "pftc-gains/1"). The fields a user reads:

    K             6 x 7, rows [RC, LC, ROE, RIE, LIE, LOE] (rad), columns
                  [int_e_alpha, int_e_beta, alpha, beta, p, q, r] (rad s, rad, rad/s):
                  u = K x_a with e = y_r - y, all SI units, perturbations from trim
    gamma         the certified bound (peak-to-peak, or H-infinity for lq_hinf)
    lambda, mu, epsilon, method, performance_weights, uncertainty, fault_set
    model         checksum of the linear model it was designed for (+ where it came from)
    certificate   see pftc_ros.certificate
    solver, versions, design_time_s, design_config
    payload_sha256  SHA-256 of every other field (canonical JSON): detects any edit or corruption

Loading checks the format, the payload hash, the model checksum against the model in use, that
the certificate passed, and re-checks closed-loop stability at every listed vertex with the
model in use; any mismatch is refused with a GainsFileError saying which.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from admire_sim_ros.linear_model import LinearModel

from .augmented import augment

FORMAT = 'pftc-gains/1'


class GainsFileError(ValueError):
    """A gains file that must not be used, with the reason."""


def _canonical(payload: dict) -> bytes:
    return json.dumps(payload, sort_keys=True, separators=(',', ':'), allow_nan=False).encode()


def payload_hash(payload: dict) -> str:
    body = {k: v for k, v in payload.items() if k != 'payload_sha256'}
    return 'sha256:' + hashlib.sha256(_canonical(body)).hexdigest()


def write_gains(path, payload: dict) -> Path:
    """Write a gains file atomically (temporary file, then rename) with its payload hash."""
    path = Path(path)
    if payload.get('format') != FORMAT:
        raise ValueError(f'payload format must be {FORMAT!r}')
    payload = dict(payload)
    payload['payload_sha256'] = payload_hash(payload)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + '.', suffix='.tmp', dir=path.parent)
    try:
        with os.fdopen(fd, 'w') as f:
            json.dump(payload, f, indent=1, allow_nan=False)
            f.write('\n')
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


@dataclass(frozen=True)
class Gains:
    """A verified gains file."""

    K: np.ndarray
    gamma: float
    method: str
    name: str
    fault_cases: tuple      # (name, effectiveness) pairs
    payload: dict
    path: Path

    @property
    def K_e(self) -> np.ndarray:
        """Gain on the integrated tracking error (first h columns)."""
        return self.K[:, :2]

    @property
    def K_x(self) -> np.ndarray:
        """Gain on the state [alpha, beta, p, q, r]."""
        return self.K[:, 2:]


def load_gains(path, model: LinearModel) -> Gains:
    """Read and verify a gains file against the model in use (see the module docstring)."""
    path = Path(path)
    try:
        payload = json.loads(path.read_text())
    except FileNotFoundError:
        raise GainsFileError(f'{path}: gains file not found') from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise GainsFileError(f'{path}: not valid JSON ({exc})') from None
    if not isinstance(payload, dict) or payload.get('format') != FORMAT:
        raise GainsFileError(f'{path}: not a gains file (expected "format": "{FORMAT}")')
    if payload.get('payload_sha256') != payload_hash(payload):
        raise GainsFileError(f'{path}: payload checksum mismatch: the file was edited or '
                             f'corrupted after it was written; regenerate it with pftc-design')
    designed_for = payload.get('model', {}).get('checksum')
    if designed_for != model.checksum():
        raise GainsFileError(f'{path}: designed for model {designed_for}, but the model in use '
                             f'is {model.checksum()} ({model.source[:60] or "unnamed"}); '
                             f'redesign for this model')
    cert = payload.get('certificate', {})
    if cert.get('passed') is not True:
        raise GainsFileError(f'{path}: its certificate did not pass: '
                             f'{"; ".join(cert.get("failures", [])) or "no certificate"}')
    try:
        K = np.array(payload['K'], dtype=float)
    except (KeyError, TypeError, ValueError):
        raise GainsFileError(f'{path}: "K" missing or not a numeric matrix') from None
    expected = (model.n_inputs, model.n_outputs + model.n_states)
    if K.shape != expected or not np.all(np.isfinite(K)):
        raise GainsFileError(f'{path}: K must be a finite {expected[0]}x{expected[1]} matrix, '
                             f'got shape {K.shape}')
    cases = tuple((c['name'], tuple(c['effectiveness']))
                  for c in payload.get('fault_set', {}).get('cases', []))
    # Independent re-check with the model in use: every listed vertex is stable under K.
    A_ao, B_ao, _ = augment(model)
    for name, l in cases:
        worst = np.max(np.linalg.eigvals(A_ao + B_ao @ np.diag(l) @ K).real)
        if worst >= 0:
            raise GainsFileError(f'{path}: K does not stabilise vertex "{name}" of its own fault '
                                 f'set (max real eigenvalue {worst:.4g})')
    K.setflags(write=False)
    return Gains(K=K, gamma=float(payload['gamma']), method=str(payload['method']),
                 name=str(payload.get('name', path.stem)), fault_cases=cases, payload=payload,
                 path=path)
