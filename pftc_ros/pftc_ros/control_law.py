"""The PFTC control law as it runs on board: u = K_e xi + K_x x, xi the integrated error.

Discrete at a fixed period T (zero-order hold on the command). Per sample k:

    u_k      = K_e xi_k + K_x x_k                    (commanded deflections, rad)
    xi_{k+1} = xi_k + T (e_k + K_e^+ (sat(u_k) - u_k) / T_t),   e_k = y_r,k - y_k

The second term is back-calculation anti-windup (K_e^+ the pseudo-inverse of K_e, T_t the
tracking time): while a command is beyond the +-limit the integrator is bled so that the
command returns towards it. It changes only the integrator; the commands, the saturation flags
and the delivered deflections are all recorded, so saturation is never hidden from the metrics.
`anti_windup='none'` integrates the error alone. Batched over N aircraft; K may differ per
aircraft (N, m, n + h) or be shared (m, n + h).
"""
from __future__ import annotations

import numpy as np

from admire_sim_ros.scenario import ANTI_WINDUP


def _times(M, v, M_T=None):
    """M v for a batch: M shared (r, c) or per aircraft (N, r, c); v (N, c). M_T: M.T as a
    contiguous array, for the shared case (4x faster than numpy's product with a transposed
    view here)."""
    if M.ndim == 2:
        return v @ (M.T if M_T is None else M_T)
    return np.einsum('nij,nj->ni', M, v)


class ControlLaw:
    def __init__(self, K, period: float, limit: float, n: int, *, anti_windup='back_calculation',
                 tracking_time: float = 0.5, n_outputs: int = 2):
        K = np.asarray(K, dtype=float)
        if K.ndim not in (2, 3) or (K.ndim == 3 and K.shape[0] != n):
            raise ValueError(f'K must be (m, n+h) or (N, m, n+h) with N = {n}, got {K.shape}')
        if anti_windup not in ANTI_WINDUP:
            raise ValueError(f'anti_windup must be one of {ANTI_WINDUP}, got {anti_windup!r}')
        if not period > 0 or not tracking_time > 0:
            raise ValueError('period and tracking_time must be > 0 s')
        self.h, self.n = n_outputs, n
        self.set_gain(K)
        self.period, self.limit = float(period), float(limit)
        self.anti_windup, self.tracking_time = anti_windup, float(tracking_time)
        self.xi = np.zeros((n, n_outputs))

    def set_gain(self, K):
        """Replace K (same shape rules as at construction), keeping the integrator state: a
        scheduled controller moving to a new flight condition. A K shared by the whole batch
        (m, n + h) is kept shared (one matrix product per sample for all aircraft)."""
        K = np.asarray(K, dtype=float)
        if hasattr(self, 'K_e'):
            shape = self.K_e.shape[-2:-1] + (self.K_e.shape[-1] + self.K_x.shape[-1],)
            if K.shape[-2:] != shape or K.ndim not in (2, 3) or \
                    (K.ndim == 3 and K.shape[0] != self.n):
                raise ValueError(f'K must keep its shape {shape}, got {K.shape[-2:]}')
            if self.K_e.ndim == 3 and K.ndim == 2:          # per aircraft stays per aircraft
                K = np.broadcast_to(K, (self.n,) + K.shape)
        if not np.all(np.isfinite(K)):
            raise ValueError('K has non-finite entries')
        self.K_e = np.ascontiguousarray(K[..., :self.h])
        self.K_x = np.ascontiguousarray(K[..., self.h:])
        self.K_e_pinv = np.linalg.pinv(self.K_e)                 # (h, m) or (N, h, m)
        self._T = [np.ascontiguousarray(M.T) if M.ndim == 2 else None
                   for M in (self.K_e, self.K_x, self.K_e_pinv)]

    def initialise(self, u, x_meas):
        """Set the integrator so that the next command K_e xi + K_x x is as near the deflections
        `u` (N, m) as K_e allows: xi = K_e^+ (u - K_x x), the least-squares fit (K_e has rank h
        < m, so in general the command matches u only in K_e's range). A controller restarted in
        flight takes over from where the surfaces are instead of from xi = 0 (bumpless)."""
        _, Kx_T, pinv_T = self._T
        u = np.asarray(u, dtype=float).reshape(self.xi.shape[0], -1)
        rest = u - _times(self.K_x, x_meas, Kx_T)
        self.xi = _times(self.K_e_pinv, rest, pinv_T)

    def step(self, y_ref, x_meas):
        """One sample: returns (u_cmd (N, m), saturated (N, m) bool) and advances xi."""
        Ke_T, Kx_T, pinv_T = self._T
        u = _times(self.K_e, self.xi, Ke_T)
        u += _times(self.K_x, x_meas, Kx_T)
        saturated = np.abs(u) > self.limit
        e = y_ref - x_meas[:, :self.h]
        if self.anti_windup == 'back_calculation' and saturated.any():
            excess = np.clip(u, -self.limit, self.limit) - u
            e += _times(self.K_e_pinv, excess, pinv_T) / self.tracking_time
        self.xi = self.xi + self.period * e
        return u, saturated
