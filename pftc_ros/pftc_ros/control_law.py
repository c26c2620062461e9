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


class ControlLaw:
    def __init__(self, K, period: float, limit: float, n: int, *, anti_windup='back_calculation',
                 tracking_time: float = 0.5, n_outputs: int = 2):
        K = np.asarray(K, dtype=float)
        if K.ndim == 2:
            K = np.broadcast_to(K, (n,) + K.shape)
        if K.ndim != 3 or K.shape[0] != n:
            raise ValueError(f'K must be (m, n+h) or (N, m, n+h) with N = {n}, got {K.shape}')
        if anti_windup not in ANTI_WINDUP:
            raise ValueError(f'anti_windup must be one of {ANTI_WINDUP}, got {anti_windup!r}')
        if not period > 0 or not tracking_time > 0:
            raise ValueError('period and tracking_time must be > 0 s')
        self.h = n_outputs
        self.set_gain(K)
        self.period, self.limit = float(period), float(limit)
        self.anti_windup, self.tracking_time = anti_windup, float(tracking_time)
        self.xi = np.zeros((n, n_outputs))

    def set_gain(self, K):
        """Replace K (same shape rules as at construction), keeping the integrator state: a
        scheduled controller moving to a new flight condition."""
        K = np.asarray(K, dtype=float)
        if hasattr(self, 'K_e'):
            shape = self.K_e.shape[:2] + (self.K_e.shape[2] + self.K_x.shape[2],)
            if K.ndim == 2:
                K = np.broadcast_to(K, (shape[0],) + K.shape)
            if K.shape != shape:
                raise ValueError(f'K must keep its shape {shape[1:]}, got {K.shape[1:]}')
        if not np.all(np.isfinite(K)):
            raise ValueError('K has non-finite entries')
        self.K_e = np.ascontiguousarray(K[:, :, :self.h])
        self.K_x = np.ascontiguousarray(K[:, :, self.h:])
        self.K_e_pinv = np.linalg.pinv(self.K_e)                 # (N, h, m)

    def initialise(self, u, x_meas):
        """Set the integrator so that the next command K_e xi + K_x x is as near the deflections
        `u` (N, m) as K_e allows: xi = K_e^+ (u - K_x x), the least-squares fit (K_e has rank h
        < m, so in general the command matches u only in K_e's range). A controller restarted in
        flight takes over from where the surfaces are instead of from xi = 0 (bumpless)."""
        u = np.asarray(u, dtype=float).reshape(self.xi.shape[0], -1)
        rest = u - np.einsum('nij,nj->ni', self.K_x, x_meas)
        self.xi = np.einsum('nij,nj->ni', self.K_e_pinv, rest)

    def step(self, y_ref, x_meas):
        """One sample: returns (u_cmd (N, m), saturated (N, m) bool) and advances xi."""
        u = np.einsum('nij,nj->ni', self.K_e, self.xi) + np.einsum('nij,nj->ni', self.K_x, x_meas)
        saturated = np.abs(u) > self.limit
        e = y_ref - x_meas[:, :self.h]
        if self.anti_windup == 'back_calculation':
            excess = np.clip(u, -self.limit, self.limit) - u
            e = e + np.einsum('nij,nj->ni', self.K_e_pinv, excess) / self.tracking_time
        self.xi = self.xi + self.period * e
        return u, saturated
