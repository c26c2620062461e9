"""Compiled per-period kernels of the batch simulator's exact path and of the campaign scorer.

A period of a batch of N runs is a few hundred flops per run; written as numpy operations on
(N, 6) arrays it is some forty calls, each paying numpy's fixed cost, and that fixed cost, not
the arithmetic, would bound a campaign (bench/campaign_bench.py). These kernels do one pass over the
runs per period instead, compiled by numba (once per machine, cached into __pycache__ beside
this file or numba's user cache: _compiled). They hold no model of their own: the
matrices and weights come from pftc_ros.sim.simulate.ExactLinearStep and the definitions of every
score from pftc_ros.campaign.scoring.Scorer, whose docstrings state the math; this module only runs it.

Imported only by the batch simulator's exact path and the campaign, never by a ROS node (numba
and llvmlite cost about 50 MB in a process).
"""
from __future__ import annotations

import numba
import numpy as np


def _compiled(fn):
    """numba.njit(fn), its machine code cached on disk where numba can write (beside this
    file, $NUMBA_CACHE_DIR or the user's cache folder); where none is writable (a read-only
    install with no home folder) compiled afresh in each process instead, about 1 s, rather
    than refusing to load."""
    try:
        return numba.njit(cache=True, nogil=True)(fn)
    except RuntimeError:            # "cannot cache function ...: no locator available"
        return numba.njit(nogil=True)(fn)


@_compiled
def exact_step(x, delta, command, limit, group, Phi, P, Q, R, w_free, w_stuck, any_stuck, a,
               b, x_out, delta_out):
    """One period of ExactLinearStep for every run j, written into x_out and delta_out.

    With run j's F's matrices Phi[g], P[g], Q[g], R[g] (g = group[j]; not transposed:
    x+ = Phi x + ...):

        c      = clip(command, -limit, limit)
        x+     = Phi x + P (w_free delta) + Q (w_free c) + R (w_stuck delta)
        delta+ = a delta + b c

    (the R term skipped unless any_stuck: w_stuck is then zero).

    Parameters
    ----------
    x, delta, command : numpy.ndarray, shapes (N, n), (N, m), (N, m)
        The plant states, the surface positions (rad) and the held commands (rad) at the
        period's start; read only.
    limit : float
        The deflection limit (rad).
    group : numpy.ndarray of int64, shape (N,)
        Each run's row of the matrix stacks.
    Phi, P, Q, R : numpy.ndarray, shapes (G, n, n), (G, n, m), (G, n, m), (G, n, m)
        Per distinct F: the state transition and the input columns (ExactLinearStep).
    w_free, w_stuck, a, b : numpy.ndarray, shape (N, m)
        Per run and surface: l * free, l * stuck and the lag's coefficients.
    any_stuck : bool
        Whether any entry of w_stuck is nonzero.
    x_out, delta_out : numpy.ndarray, shapes (N, n), (N, m)
        Written with the states and positions at the period's end.
    """
    N, n = x.shape
    m = delta.shape[1]
    d_free, c_free, d_stuck = np.empty(m), np.empty(m), np.empty(m)
    for j in range(N):
        g = group[j]
        for i in range(m):
            c = min(max(command[j, i], -limit), limit)
            d_free[i] = w_free[j, i] * delta[j, i]
            c_free[i] = w_free[j, i] * c
            d_stuck[i] = w_stuck[j, i] * delta[j, i]
            delta_out[j, i] = a[j, i] * delta[j, i] + b[j, i] * c
        for r in range(n):
            acc = 0.0
            for s in range(n):
                acc += Phi[g, r, s] * x[j, s]
            for i in range(m):
                acc += P[g, r, i] * d_free[i] + Q[g, r, i] * c_free[i]
            if any_stuck:
                for i in range(m):
                    acc += R[g, r, i] * d_stuck[i]
            x_out[j, r] = acc


@_compiled
def score_sample(k, y_ref, y, xi, delta, effectiveness, saturated, alive, group, z_ptr, z_row,
                 z_col, z_val, n_z, window, band, peak_defl, peak_z, sat_count, peak_dev,
                 last_out):
    """One sample k of Scorer for every run j still alive, updating its arrays in place.

    peak_z = max(peak_z, |z_a|^2), z_a = M_g [xi, y, l * delta], M_g run j's [C_z, D_z] (g = group[j])
    by its nonzero entries (z_row, z_col, z_val)[z_ptr[g]:z_ptr[g + 1]], n_z rows;
    peak_defl = max(peak_defl, |delta|); sat_count += any(saturated); once a fault has begun (window > 0):
    peak_dev = max |alpha_ref - alpha|, |beta_ref - beta|; last_out[j, window - 1] = k where either > band.

    Parameters
    ----------
    k, y_ref, y, xi, delta, effectiveness, saturated, alive : int, numpy.ndarray
        Sample k's Sample fields: (N, 2) rad, (N, n_y), (N, h), (N, m) rad, (N, m), (N, m), (N,).
    group, z_ptr, z_row, z_col, z_val, n_z, window, band : numpy.ndarray, int
        Each run's controller (N,), the sparse M_g as above; the fault windows begun, the band (rad).
    peak_defl, peak_z, sat_count, peak_dev, last_out : numpy.ndarray
        (N, m) rad, (N,) |z_a|^2, (N,) samples, (N, 2) rad, (N, windows) sample indices.
    """
    N, n_y = y.shape
    h = xi.shape[1]
    m = delta.shape[1]
    v = np.empty(h + n_y + m)
    z = np.empty(n_z)
    for j in range(N):
        if not alive[j]:
            continue
        g = group[j]
        for i in range(h):
            v[i] = xi[j, i]
        for i in range(n_y):
            v[h + i] = y[j, i]
        sat = False
        for i in range(m):
            v[h + n_y + i] = effectiveness[j, i] * delta[j, i]
            d = abs(delta[j, i])
            if d > peak_defl[j, i]:
                peak_defl[j, i] = d
            sat = sat or saturated[j, i]
        if sat:
            sat_count[j] += 1
        z[:] = 0.0
        for t in range(z_ptr[g], z_ptr[g + 1]):
            z[z_row[t]] += z_val[t] * v[z_col[t]]
        zn = 0.0
        for r in range(n_z):
            zn += z[r] * z[r]
        if zn > peak_z[j]:
            peak_z[j] = zn
        w = window[j]
        if w > 0:
            e0 = abs(y_ref[j, 0] - y[j, 0])
            e1 = abs(y_ref[j, 1] - y[j, 1])
            if e0 > peak_dev[j, 0]:
                peak_dev[j, 0] = e0
            if e1 > peak_dev[j, 1]:
                peak_dev[j, 1] = e1
            if max(e0, e1) > band[j]:
                last_out[j, w - 1] = k


@_compiled
def criteria_sample(k, y_ref, y, x, effectiveness, saturated, alive, window, band2, last_ab,
                    peak_beta, peak_phi, vertical, sat_work, theta_vertical):
    """One sample k of Scorer's 6-DOF criteria for every run j still alive (x (N, >= 10)
    quaternion states, y[:, :2] alpha and beta):

        once a fault has begun (window > 0): last_ab[j, window - 1, c] = k where output c
        (alpha, beta) is outside its own band band2[j, c]; peak_beta = max(peak_beta, |beta|)
        vertical  |= |theta| >= theta_vertical (rad), Euler theta of the quaternion
        peak_phi  = max(peak_phi, |phi|) while not vertical (Euler phi)
        sat_work  |= any(saturated and effectiveness > 0)

    with theta = asin(clip(2 (e0 e2 - e1 e3) / |e|^2, +-1)) and phi = atan2(2 (e2 e3 + e0 e1),
    e0^2 - e1^2 - e2^2 + e3^2), as admire_sim_ros.aircraft.sixdof.euler_angles. Updates the
    arrays in place.

    Parameters
    ----------
    k, y_ref, y, x : int, numpy.ndarray
        The sample; its references (N, 2) and measured signals (N, n_y) (rad), states (N, >= 10).
    effectiveness, saturated, alive : numpy.ndarray, shapes (N, m), (N, m) bool, (N,) bool
        Sample k's surface effectiveness, saturation and whether each run is in the domain.
    window, band2 : numpy.ndarray, shapes (N,) int64, (N, 2)
        The fault windows begun so far; each run's band for alpha and for beta (rad).
    last_ab : numpy.ndarray of int64, shape (N, windows, 2)
        Per fault window and output, the last sample outside the band (-1: none yet).
    peak_beta, peak_phi : numpy.ndarray, shape (N,)
        max |beta| since the first fault and max |phi| while not vertical (rad).
    vertical, sat_work : numpy.ndarray of bool, shape (N,)
        Whether the pitch has reached theta_vertical, and whether a working surface saturated.
    theta_vertical : float
        The pitch (rad) from which phi is not followed.
    """
    N = y.shape[0]
    m = saturated.shape[1]
    for j in range(N):
        if not alive[j]:
            continue
        w = window[j]
        if w > 0:
            for c in range(2):
                if abs(y_ref[j, c] - y[j, c]) > band2[j, c]:
                    last_ab[j, w - 1, c] = k
            b = abs(y[j, 1])
            if b > peak_beta[j]:
                peak_beta[j] = b
        e0, e1, e2, e3 = x[j, 6], x[j, 7], x[j, 8], x[j, 9]
        n2 = e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3
        st = min(max(2 * (e0 * e2 - e1 * e3) / n2, -1.0), 1.0)
        if abs(np.arcsin(st)) >= theta_vertical:
            vertical[j] = True
        if not vertical[j]:
            phi = abs(np.arctan2(2 * (e2 * e3 + e0 * e1), e0 * e0 - e1 * e1 - e2 * e2 + e3 * e3))
            if phi > peak_phi[j]:
                peak_phi[j] = phi
        if not sat_work[j]:
            for i in range(m):
                if saturated[j, i] and effectiveness[j, i] > 0:
                    sat_work[j] = True
                    break
