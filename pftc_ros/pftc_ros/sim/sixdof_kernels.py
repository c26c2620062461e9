"""Compiled per-period kernels of the batch simulator's 6-DOF path: one call advances every run
of a batch by one control period (measurement, control law, actuators, RK4 of the nonlinear
6-DOF, domain check) instead of some hundred numpy calls on (N, ...) arrays.

They hold no model of their own. Every constant and table comes from the Python objects the
numpy path flies, packed into arrays by `pack_model`, `pack_plant`, `pack_actuators` and
`pack_law`:

    admire_sim_ros.aircraft.sixdof.SixDofAdmire     reference constants, thrust law, the "effective"
                                           coefficient tables, the domain limits
    admire_sim_ros.aircraft.sixdof.SixDofAircraft   trim inputs, autothrottle, measured signals, the
                                           uncertainty D F (E1 y + E2 u)
    admire_sim_ros.actuators               the lag's RK4 stage coefficients (_linear_stages),
                                           limit, rate limit, the fault arrays (FaultState)
    pftc_ros.control_law.ControlLaw        K, K_e^+, the loop structure (C, R_e, R_x, set-point
                                           lag and trim), anti-windup

The numpy model stays the reference (the plant node and the reports fly it); each kernel's
docstring names the Python function it twins, and test/test_sixdof_kernels.py holds them equal
(derivative, closed-loop histories, campaign rows) to 1e-9.

Gusts: every kernel takes the air's motion per run, [u_g, v_g, w_g] (m/s, body axes, the air's
velocity relative to the earth) and [p_g, q_g, r_g] (rad/s, rotary gusts). The aerodynamics
(coefficients, dynamic pressure, the thrust's Mach number) then see the air-relative velocity
[u - u_g, v - v_g, w - w_g] with u = V cos(alpha) cos(beta), v = V sin(beta),
w = V sin(alpha) cos(beta), i.e. V_a = |.|, alpha_a = atan2(w_a, u_a), beta_a = asin(v_a / V_a),
and the air-relative rates [p - p_g, q - q_g, r - r_g]; the rigid body keeps the earth-relative
state. A run whose gust row is all zeros takes the state's V, alpha, beta and rates as they are:
exactly the flight without gusts.

Imported only by the batch simulator's compiled path and the campaign, never by a ROS node.
"""
from __future__ import annotations

import math

import numba
import numpy as np

#: Floating-point freedoms the kernels take: reassociation (sums vectorised) and contraction
#: (fused multiply-add), reciprocals and the sign of zero; not 'nnan' / 'ninf' (the domain
#: check must see a non-finite state). The results differ from numpy's by rounding only.
FASTMATH = frozenset({'reassoc', 'contract', 'arcp', 'nsz'})


def _compiled(fn=None, *, inline=False):
    """numba.njit(fn) with FASTMATH, cached on disk as pftc_ros.sim.kernels._compiled does (or
    compiled afresh where no cache folder is writable); inline=True for the per-state helpers,
    inlined into the batch kernels (the calls' array arguments cost as much as their
    arithmetic otherwise)."""
    if fn is None:
        return lambda f: _compiled(f, inline=inline)
    options = dict(nogil=True, fastmath=set(FASTMATH), inline='always' if inline else 'never')
    try:
        return numba.njit(cache=True, **options)(fn)
    except RuntimeError:            # "cannot cache function ...: no locator available"
        return numba.njit(**options)(fn)


# --- packing the Python objects into arrays ---------------------------------------------------

def _own(a):
    """A C-ordered float64 copy of `a`, writable: the kernels' argument types (and so their
    cached machine code) then do not depend on whether numpy handed out a read-only view (a
    broadcast, the actuators' cached stage coefficients)."""
    return np.array(a, dtype=float, order='C')


#: Indices into the model's scalar vector (pack_model).
(_S, _B, _C, _MASS, _G, _IX, _IY, _IZ, _IXZ, _ZREF, _ZENG, _TTRIM, _DTDM, _DTDTSS, _TSSTRIM,
 _MXBTRIM, _TZONE, _QGAIN, _ISAEXP, _ALO, _AHI, _BETAMAX, _RATEMAX, _HLO, _HHI, _INVG, _I1, _I2,
 _I3, _I4, _INVM, _INVIY) = range(32)
_N_MODEL = 32

#: Indices into the plant's scalar vector (pack_plant).
_ATRIM, _VTRIM, _HAS_AT, _KP, _KI, _THMAX, _COS_EULER, _FADE = range(8)

#: Indices into the law's scalar vector (pack_law).
(_PERIOD, _LIMIT, _TRACK, _BACKCALC, _STRUCT, _SPTIME, _SPGAIN, _TRATE, _TLIMIT,
 _TBAND) = range(10)

#: Runs whose RK4 stages `period` interleaves.
LANES = 8

#: The sensors' channels (admire_sim_ros.sensors: alpha, beta, p, q, r), the first measured
#: signals; sensor errors apply to them alone.
SENSOR_CHANNELS = 5

#: Measured-signal kinds (pack_plant): a state minus an offset, or the held bank (loop_bank).
KIND_STATE, KIND_BANK = 0, 1


def pack_model(model):
    """SixDofAdmire -> (scalars (32,), nodes (k,), static values (k, 6), static slopes (k, 6),
    lin (k - 1, 6, 24), surface trim (7,)): what `derivative` reads. lin[i, c] holds, for
    coefficient c, the twelve tables of the model's _tables (beta, |beta|, p_hat, q_hat, r_hat,
    then the seven surfaces) at node i and their slopes over the segment to node i + 1 (per
    rad): the linear interpolation of _interp as value + slope (alpha - a_i)."""
    from admire_sim_ros.aircraft import sixdof as sd
    from admire_sim_ros.aircraft.linear_model import ALPHA_RANGE, BETA_LIMIT, RATE_LIMIT
    P = np.zeros(_N_MODEL)
    P[_S], P[_B], P[_C], P[_MASS], P[_G] = model.S, model.b, model.c, model.m, model.g
    Ix, Iy, Iz, Ixz = model.Ix, model.Iy, model.Iz, model.Ixz
    P[_IX], P[_IY], P[_IZ], P[_IXZ] = Ix, Iy, Iz, Ixz
    # the inertia products of SixDofAdmire._rigid_body's moment equations, as it forms them
    # (and reciprocals: a product is cheaper than a quotient, and differs by rounding only)
    P[_INVG], P[_I1], P[_I2] = 1.0 / (Ix * Iz - Ixz**2), (Iy - Iz) * Iz - Ixz**2, (Ix - Iy + Iz) * Ixz
    P[_I3], P[_I4], P[_INVM], P[_INVIY] = Iz - Ix, Ix * (Ix - Iy) + Ixz**2, 1.0 / model.m, 1.0 / Iy
    P[_ZREF], P[_ZENG] = model.z_ref, model.z_eng
    P[_TTRIM], P[_DTDM], P[_DTDTSS] = model.T_trim, model.dT_dM, model.dT_dtss
    P[_TSSTRIM], P[_MXBTRIM] = model.tss_trim, model.Mxb_trim
    P[_TZONE], P[_QGAIN] = sd.TANGENT_ZONE, sd.QUATERNION_GAIN
    P[_ISAEXP] = 9.81 / (287.0 * 0.0065)             # the exponent of sixdof.isa
    P[_ALO], P[_AHI] = ALPHA_RANGE
    P[_BETAMAX], P[_RATEMAX] = BETA_LIMIT, RATE_LIMIT
    P[_HLO], P[_HHI] = sd.ALTITUDE_RANGE
    static = model.static
    if not np.array_equal(static.a, model.nodes):
        raise ValueError('pack_model: the static coefficients and the tables have different '
                         'alpha nodes')
    # per segment [a_i, a_i+1] and table: its value at a_i and its slope (per rad)
    tables = np.moveaxis(model._tables, -1, 0)                            # (k, 12, 6)
    slopes = np.diff(tables, axis=0) / np.diff(model.nodes)[:, None, None]
    lin = _own(np.concatenate([tables[:-1], slopes], axis=1).swapaxes(1, 2))
    return P, _own(model.nodes), _own(static.c), _own(static.s), lin, _own(model.delta_trim)


def pack_plant(plant):
    """SixDofAircraft -> (scalars (8,), trim inputs (8,), measured state index (n_y,), offset
    (n_y,), kind (n_y,), D, E1, E2): what `plant_derivative` and `measure` read. Without an
    uncertainty D, E1, E2 are (5, 0), (0, 5), (0, 6)."""
    from admire_sim_ros.aircraft import sixdof as sd
    Q = np.zeros(8)
    Q[_ATRIM], Q[_VTRIM] = plant.alpha_trim, plant.V_trim
    at = plant.autothrottle
    if at is not None:
        Q[_HAS_AT], Q[_KP], Q[_KI], Q[_THMAX] = 1.0, at.k_p, at.k_i, at.max_throttle
    Q[_COS_EULER], Q[_FADE] = sd._COS_EULER, sd._FADE
    idx, off, kind = [], [], []
    for name in plant.measured:
        if name == 'phi':
            idx.append(0), off.append(0.0), kind.append(KIND_BANK)
        else:
            idx.append(sd.STATE_NAMES.index(name))
            off.append(plant.alpha_trim if name == 'alpha' else plant.V_trim if name == 'V'
                       else 0.0)
            kind.append(KIND_STATE)
    if plant.uncertainty is None:
        D, E1, E2 = np.zeros((5, 0)), np.zeros((0, 5)), np.zeros((0, 6))
    else:
        D, E1, E2 = plant._D, plant._E1, plant._E2
    return (Q, _own(plant.trim.u), np.array(idx, dtype=np.int64),
            np.array(off), np.array(kind, dtype=np.int64),
            _own(D), _own(E1), _own(E2))


def pack_actuators(params, h: float, substeps: int):
    """ActuatorParams -> (a (substeps, 4), b (substeps, 4), [a_end, b_end, 1/tau, limit,
    rate_limit (inf: none), h]): the stage coefficients of actuators._linear_stages (each
    stage a delta + b target) and what the rate-limited recurrence (_rk4_stages) needs."""
    from admire_sim_ros.actuators import _linear_stages
    a, b, a_end, b_end = _linear_stages(params.time_constant, h, substeps)
    rl = math.inf if params.rate_limit is None else float(params.rate_limit)
    return (_own(a[:, :, 0]), _own(b[:, :, 0]),
            np.array([a_end, b_end, 1.0 / params.time_constant, params.limit, rl, h]))


def pack_law(law, n_measured: int):
    """ControlLaw -> (scalars (10,), K (N, m, h + n_y), K_e^+ (N, h, m), C (h, n_y), R_e (h, r),
    R_x (N, n_y, r), sel (N, r, n_y), has (N, r)): what `period` reads. Without a loop
    structure C = [I 0] and R_e = I (e = y_ref - y[:h], exactly: the other terms are zeros)
    and R_x = 0; sel / has are ControlLaw.step's trim selection (R_x != 0)."""
    N, h = law.xi.shape
    st = law.structure
    L = np.zeros(10)
    L[_PERIOD], L[_LIMIT], L[_TRACK] = law.period, law.limit, law.tracking_time
    L[_BACKCALC] = 1.0 if law.anti_windup == 'back_calculation' else 0.0
    K = _own(np.broadcast_to(law.K, (N,) + law.K.shape[-2:]))
    Kp = _own(np.broadcast_to(law.K_e_pinv, (N,) + law.K_e_pinv.shape[-2:]))
    if st is None:
        C = np.eye(h, n_measured)
        R_e = np.eye(h)
        R_x = np.zeros((N, n_measured, h))
    else:
        L[_STRUCT], L[_SPTIME] = 1.0, st.setpoint_time
        L[_SPGAIN] = min(1.0, law.period / st.setpoint_time) if st.setpoint_time > 0 else 1.0
        L[_TRATE], L[_TLIMIT], L[_TBAND] = st.trim_rate, st.trim_limit, st.trim_band
        C, R_e = st.C, st.R_e
        R_x = np.broadcast_to(st.R_x, (N,) + st.R_x.shape[-2:])
    R_x = _own(R_x)
    sel = _own(np.swapaxes(R_x != 0, 1, 2))
    has = np.ascontiguousarray(sel.any(axis=2))
    return (L, K, Kp, _own(C), _own(R_e),
            R_x, sel, has)


# --- the 6-DOF --------------------------------------------------------------------------------

# Numba counts the references to every array view it makes (x[j], a slice, an array taken
# out of a tuple), an atomic operation each, and a list is a heap allocation; in code run
# eight times per run and period they cost more than the arithmetic. The per-state helpers
# therefore take whole arrays with row indices, and scalars, and return scalars (tuples): no
# views, lists or allocations in the inner loops.

@_compiled(inline=True)
def _table_sum(k, i, v, d_lo, lin):
    """sum_j v_j (T_j(a_i) + T_j' d_lo) of coefficient k on segment i (lin: pack_model)."""
    a0 = (v[0] * lin[i, k, 0] + v[1] * lin[i, k, 1] + v[2] * lin[i, k, 2] + v[3] * lin[i, k, 3]
          + v[4] * lin[i, k, 4] + v[5] * lin[i, k, 5] + v[6] * lin[i, k, 6] + v[7] * lin[i, k, 7]
          + v[8] * lin[i, k, 8] + v[9] * lin[i, k, 9] + v[10] * lin[i, k, 10] + v[11] * lin[i, k, 11])
    a1 = (v[0] * lin[i, k, 12] + v[1] * lin[i, k, 13] + v[2] * lin[i, k, 14] + v[3] * lin[i, k, 15]
          + v[4] * lin[i, k, 16] + v[5] * lin[i, k, 17] + v[6] * lin[i, k, 18] + v[7] * lin[i, k, 19]
          + v[8] * lin[i, k, 20] + v[9] * lin[i, k, 21] + v[10] * lin[i, k, 22] + v[11] * lin[i, k, 23])
    return a0 + a1 * d_lo


@_compiled(inline=True)
def _static(k, i, d_lo, d_hi, near_lo, near_hi, hb, sc, ss, tz):
    """C_static of coefficient k at alpha on segment i: the node's tangent line within tz of
    a node (d_lo = alpha - a_i, d_hi = alpha - a_i+1), else the cubic Hermite segment with
    basis hb = (h00, h10, h01, h11) between the tangent lines' ends (sixdof._Static)."""
    if near_lo:
        return sc[i, k] + ss[i, k] * d_lo
    if near_hi:
        return sc[i + 1, k] + ss[i + 1, k] * d_hi
    y0 = sc[i, k] + ss[i, k] * tz
    y1 = sc[i + 1, k] - ss[i + 1, k] * tz
    return hb[0] * y0 + hb[1] * ss[i, k] + hb[2] * y1 + hb[3] * ss[i + 1, k]


@_compiled(inline=True)
def _coefficients(V, alpha, beta, p, q, r, d, nodes, sc, ss, lin, P):
    """SixDofAdmire.coefficients (with _Static and _interp) of one state: (CX, CY, CZ, Cl, Cm,
    Cn) at airspeed V (m/s), alpha, beta (rad), rates p, q, r (rad/s) and the deflections
    from the data's trim d (7-tuple, surf - delta_trim, rad):

        C = C_static(alpha) + sum_j v_j T_j(a_i) + (alpha - a_i) sum_j v_j T_j',
        v = [beta, |beta|, p b / 2V, q c / 2V, r b / 2V, d],

    C_static the tangent lines within +-TANGENT_ZONE of a node and cubic Hermite segments
    between; the twelve tables T_j linear in alpha on the segment [a_i, a_i+1] (numpy's
    searchsorted), from lin (pack_model)."""
    n = nodes.shape[0]
    i = 0
    while i < n - 2 and nodes[i + 1] < alpha:
        i += 1
    tz = P[_TZONE]
    d_lo = alpha - nodes[i]
    d_hi = alpha - nodes[i + 1]
    near_lo = abs(d_lo) <= tz
    near_hi = abs(d_hi) <= tz
    h = nodes[i + 1] - nodes[i] - 2 * tz
    t = (d_lo - tz) / h
    t2 = t * t
    t3 = t2 * t
    hb = (2 * t3 - 3 * t2 + 1, (t3 - 2 * t2 + t) * h, -2 * t3 + 3 * t2, (t3 - t2) * h)
    half_v = 1.0 / (2 * V)
    v = (beta, abs(beta), p * P[_B] * half_v, q * P[_C] * half_v, r * P[_B] * half_v,
         d[0], d[1], d[2], d[3], d[4], d[5], d[6])
    return (_static(0, i, d_lo, d_hi, near_lo, near_hi, hb, sc, ss, tz) + _table_sum(0, i, v, d_lo, lin),
            _static(1, i, d_lo, d_hi, near_lo, near_hi, hb, sc, ss, tz) + _table_sum(1, i, v, d_lo, lin),
            _static(2, i, d_lo, d_hi, near_lo, near_hi, hb, sc, ss, tz) + _table_sum(2, i, v, d_lo, lin),
            _static(3, i, d_lo, d_hi, near_lo, near_hi, hb, sc, ss, tz) + _table_sum(3, i, v, d_lo, lin),
            _static(4, i, d_lo, d_hi, near_lo, near_hi, hb, sc, ss, tz) + _table_sum(4, i, v, d_lo, lin),
            _static(5, i, d_lo, d_hi, near_lo, near_hi, hb, sc, ss, tz) + _table_sum(5, i, v, d_lo, lin))


@_compiled(inline=True)
def _rigid_body(s, d, throttle, g6, nodes, sc, ss, lin, P):
    """SixDofAdmire.derivative (quaternion state, check=False) of one state s (13-tuple [V,
    alpha, beta, p, q, r, q0..q3, x_N, y_E, z_D], SI) at the deflections from the data's trim
    d (7-tuple, rad) and throttle (tss), with the air's motion g6 (6-tuple, module
    docstring): the 13 derivatives. Rigid body as SixDofAdmire._rigid_body (flat earth, ISA
    troposphere at -z_D, forces and moments from the reference point and the thrust line),
    quaternion q' = 1/2 q (x) [0, p, q, r] + k (1 - |q|^2) q, position' = R(q) [u, v, w]."""
    V, alpha, beta, p, q, r, e0, e1, e2, e3 = s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9]
    # body-to-NED rotation (sixdof._dcm)
    s0, s1, s2, s3 = e0 * e0, e1 * e1, e2 * e2, e3 * e3
    R00 = s0 + s1 - s2 - s3
    R01 = 2 * (e1 * e2 - e0 * e3)
    R02 = 2 * (e1 * e3 + e0 * e2)
    R10 = 2 * (e1 * e2 + e0 * e3)
    R11 = s0 - s1 + s2 - s3
    R12 = 2 * (e2 * e3 - e0 * e1)
    R20 = 2 * (e1 * e3 - e0 * e2)
    R21 = 2 * (e2 * e3 + e0 * e1)
    R22 = s0 - s1 - s2 + s3
    # ISA troposphere at the altitude -z_D (sixdof.isa)
    T_air = 288.15 - 0.0065 * (-s[12])
    p_air = 101325.0 * (T_air / 288.15) ** P[_ISAEXP]
    rho = p_air / (287.0 * T_air)
    a_snd = math.sqrt(1.4 * 287.0 * T_air)
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    uu, vv, ww = V * ca * cb, V * sb, V * sa * cb
    if g6[0] == 0.0 and g6[1] == 0.0 and g6[2] == 0.0 and g6[3] == 0.0 and g6[4] == 0.0 \
            and g6[5] == 0.0:
        Va, alpha_a, beta_a, pa, qa, ra, ua = V, alpha, beta, p, q, r, uu
    else:
        ua, va, wa = uu - g6[0], vv - g6[1], ww - g6[2]
        Va = math.sqrt(ua * ua + va * va + wa * wa)
        alpha_a = math.atan2(wa, ua)
        beta_a = math.asin(min(1.0, max(-1.0, va / Va)))
        pa, qa, ra = p - g6[3], q - g6[4], r - g6[5]
    qbar = 0.5 * rho * (Va * Va)
    C = _coefficients(Va, alpha_a, beta_a, pa, qa, ra, d, nodes, sc, ss, lin, P)
    qS = qbar * P[_S]
    Xa, Ya, Za = qS * C[0], qS * C[1], qS * C[2]
    T = P[_TTRIM] + P[_DTDM] * (ua / a_snd - P[_MXBTRIM]) + P[_DTDTSS] * (throttle - P[_TSSTRIM])
    L = qS * P[_B] * C[3] - P[_ZREF] * Ya
    M = qS * P[_C] * C[4] + P[_ZREF] * Xa + P[_ZENG] * T
    N = qS * P[_B] * C[5]
    g, inv_m = P[_G], P[_INVM]
    u_dot = r * vv - q * ww + g * R20 + (Xa + T) * inv_m
    v_dot = p * ww - r * uu + g * R21 + Ya * inv_m
    w_dot = q * uu - p * vv + g * R22 + Za * inv_m
    V_dot = (uu * u_dot + vv * v_dot + ww * w_dot) / V
    Ix, Ixz, inv_G = P[_IX], P[_IXZ], P[_INVG]
    k = P[_QGAIN] * (1.0 - (s0 + s1 + s2 + s3))
    return (V_dot,
            (uu * w_dot - ww * u_dot) / (uu * uu + ww * ww),
            (V * v_dot - vv * V_dot) / ((V * V) * cb),
            (P[_I1] * q * r + P[_I2] * p * q + P[_IZ] * L + Ixz * N) * inv_G,
            (P[_I3] * p * r - Ixz * (p * p - r * r) + M) * P[_INVIY],
            (P[_I4] * p * q - P[_I2] * q * r + Ixz * L + Ix * N) * inv_G,
            0.5 * (-e1 * p - e2 * q - e3 * r) + k * e0,
            0.5 * (e0 * p + e2 * r - e3 * q) + k * e1,
            0.5 * (e0 * q - e1 * r + e3 * p) + k * e2,
            0.5 * (e0 * r + e1 * q - e2 * p) + k * e3,
            R00 * uu + R01 * vv + R02 * ww,
            R10 * uu + R11 * vv + R12 * ww,
            R20 * uu + R21 * vv + R22 * ww)


@_compiled(inline=True)
def _row13(a, j):
    return (a[j, 0], a[j, 1], a[j, 2], a[j, 3], a[j, 4], a[j, 5], a[j, 6], a[j, 7], a[j, 8],
            a[j, 9], a[j, 10], a[j, 11], a[j, 12])


@_compiled(inline=True)
def _row6(a, j):
    return a[j, 0], a[j, 1], a[j, 2], a[j, 3], a[j, 4], a[j, 5]


@_compiled
def derivative(x, u, gust, P, nodes, sc, ss, lin, dtrim, out):
    """SixDofAdmire.derivative(x, u, check=False) over a batch: x (N, 13) quaternion states,
    u (N, 8) absolute inputs [RC ... LOE, rudder (rad), throttle], gust (N, 6) the air's motion
    (module docstring; zeros: none); writes out (N, 13)."""
    for j in range(x.shape[0]):
        d = (u[j, 0] - dtrim[0], u[j, 1] - dtrim[1], u[j, 2] - dtrim[2], u[j, 3] - dtrim[3],
             u[j, 4] - dtrim[4], u[j, 5] - dtrim[5], u[j, 6] - dtrim[6])
        f = _rigid_body(_row13(x, j), d, u[j, 7], _row6(gust, j), nodes, sc, ss, lin, P)
        for i in range(13):
            out[j, i] = f[i]


@_compiled(inline=True)
def _plant_rate(s, xi_V, ue, Fa, jf, g6, P, nodes, sc, ss, lin, dtrim, Q, u_trim, D, E1, E2,
                out, jo, go):
    """SixDofAircraft.derivative of one run, written to out[jo, go, :13] (and :14 with the
    autothrottle): s the 13 model states (tuple), xi_V the autothrottle's integrator, ue (6-tuple)
    the effective deflections as perturbations from trim (l * delta), Fa[jf] the uncertainty
    realisation (p, q) (Fa (N, 0, 0): none). The inputs are trim + ue, the rudder at trim, the
    throttle the autothrottle's tss_trim + k_p (V_trim - V) + k_i xi limited to [0, max]
    (xi' = V_trim - V, 0 while the throttle is at a limit and the error drives it on), or
    trim; with F, D F (E1 y + E2 ue) is added to [alpha, beta, p, q, r]' (y those five as
    perturbations from trim)."""
    d = ((u_trim[0] + ue[0]) - dtrim[0], (u_trim[1] + ue[1]) - dtrim[1],
         (u_trim[2] + ue[2]) - dtrim[2], (u_trim[3] + ue[3]) - dtrim[3],
         (u_trim[4] + ue[4]) - dtrim[4], (u_trim[5] + ue[5]) - dtrim[5], u_trim[6] - dtrim[6])
    th = u_trim[7]
    if Q[_HAS_AT] != 0.0:
        e = Q[_VTRIM] - s[0]
        raw = u_trim[7] + Q[_KP] * e + Q[_KI] * xi_V
        th = min(max(raw, 0.0), Q[_THMAX])
        held = (raw > Q[_THMAX] and e > 0) or (raw < 0.0 and e < 0)
        out[jo, go, 13] = 0.0 if held else e
    f = _rigid_body(s, d, th, g6, nodes, sc, ss, lin, P)
    for i in range(13):
        out[jo, go, i] = f[i]
    n_p, n_q = Fa.shape[1], Fa.shape[2]
    if n_p > 0:
        y = (s[1] - Q[_ATRIM], s[2], s[3], s[4], s[5])
        for a in range(n_p):
            fw = 0.0
            for b in range(n_q):
                w = E1[b, 0] * y[0]
                for i in range(1, 5):
                    w += E1[b, i] * y[i]
                w2 = 0.0
                for i in range(6):
                    w2 += E2[b, i] * ue[i]
                fw += Fa[jf, a, b] * (w + w2)
            for i in range(5):
                out[jo, go, 1 + i] += D[i, a] * fw


@_compiled
def plant_derivative(x, u_eff, F, gust, model, plant, out):
    """SixDofAircraft.derivative(x, u_eff, F) over a batch: x (N, n_states), u_eff (N, 6),
    F (N, p, q) or (N, 0, 0) for none, gust (N, 6); writes out (N, n_states)."""
    P, nodes, sc, ss, lin, dtrim = model
    Q, u_trim, D, E1, E2 = plant[0], plant[1], plant[5], plant[6], plant[7]
    o3 = out.reshape((out.shape[0], 1, out.shape[1]))
    at = x.shape[1] > 13
    for j in range(x.shape[0]):
        _plant_rate(_row13(x, j), x[j, 13] if at else 0.0, _row6(u_eff, j), F, j, _row6(gust, j),
                    P, nodes, sc, ss, lin, dtrim, Q, u_trim, D, E1, E2, o3, j, 0)


@_compiled(inline=True)
def _measure(x, j, Q, idx, off, kind, y):
    """SixDofAircraft.measure of run j into y[j]: y_i = x[j, idx_i] - offset_i, or for the
    bank sixdof.loop_bank: with d = 2 (q2 q3 + q0 q1) / |q|^2 and b = (q0^2 - q1^2 - q2^2 +
    q3^2) / |q|^2 (the right wing's and the belly's downward components),
    asin(sign(b) clip(d / max(hypot(d, b), cos BANK_EULER_DEG), +-1)) min(1, |b| /
    sin BANK_FADE_DEG)."""
    for i in range(idx.shape[0]):
        if kind[i] == KIND_BANK:
            e0, e1, e2, e3 = x[j, 6], x[j, 7], x[j, 8], x[j, 9]
            s0, s1, s2, s3 = e0 * e0, e1 * e1, e2 * e2, e3 * e3
            n2 = s0 + s1 + s2 + s3
            wd = 2 * (e2 * e3 + e0 * e1) / n2
            bd = (s0 - s1 - s2 + s3) / n2
            cos_theta = math.hypot(wd, bd)
            sb = min(max(wd / max(cos_theta, Q[_COS_EULER]), -1.0), 1.0)
            bank = math.asin(-sb if bd < 0 else sb)
            y[j, i] = bank * min(1.0, abs(bd) / Q[_FADE])
        else:
            y[j, i] = x[j, idx[i]] - off[i]


@_compiled
def measure(x, plant, y):
    """SixDofAircraft.measure over a batch: x (N, n_states) -> y (N, n_y)."""
    Q, idx, off, kind = plant[0], plant[2], plant[3], plant[4]
    for j in range(x.shape[0]):
        _measure(x, j, Q, idx, off, kind, y)


@_compiled(inline=True)
def _outside(x, j, P):
    """SixDofAdmire.outside_domain of state x[j]: not finite, V <= 0, alpha outside the data,
    |beta| or a rate beyond its limit, altitude outside the ISA troposphere."""
    for i in range(13):
        if not math.isfinite(x[j, i]):
            return True
    if not x[j, 0] > 0:
        return True
    if not (x[j, 1] >= P[_ALO] and x[j, 1] <= P[_AHI]):
        return True
    if not abs(x[j, 2]) <= P[_BETAMAX]:
        return True
    for i in range(3, 6):
        if not abs(x[j, i]) <= P[_RATEMAX]:
            return True
    return not (-x[j, 12] >= P[_HLO] and -x[j, 12] <= P[_HHI])


@_compiled
def outside_domain(x, P, out):
    """SixDofAdmire.outside_domain over a batch: x (N, >= 13) -> out (N,) bool."""
    for j in range(x.shape[0]):
        out[j] = _outside(x, j, P)


@_compiled(inline=True)
def _stage13(x, j, kk, b, g, c):
    """The 13 model states of RK4 stage g of run j: x[j] (g = 0), else x[j] + c kk[b, g - 1]."""
    if g == 0:
        return _row13(x, j)
    return (x[j, 0] + c * kk[b, g - 1, 0], x[j, 1] + c * kk[b, g - 1, 1],
            x[j, 2] + c * kk[b, g - 1, 2], x[j, 3] + c * kk[b, g - 1, 3],
            x[j, 4] + c * kk[b, g - 1, 4], x[j, 5] + c * kk[b, g - 1, 5],
            x[j, 6] + c * kk[b, g - 1, 6], x[j, 7] + c * kk[b, g - 1, 7],
            x[j, 8] + c * kk[b, g - 1, 8], x[j, 9] + c * kk[b, g - 1, 9],
            x[j, 10] + c * kk[b, g - 1, 10], x[j, 11] + c * kk[b, g - 1, 11],
            x[j, 12] + c * kk[b, g - 1, 12])


# --- one control period -----------------------------------------------------------------------

@_compiled
def period(advance, check, x, delta, xi, r_f, tau, alive, y_ref, F, gust, eff, stuck, hardover,
           hard_pos, model, plant, act, law, y, u, sat, xi_prev, x_prev, delta_prev, bad,
           x_bad, k, y_err, delay, y_hist):
    """One control period of every live run j (pftc_ros.sim.simulate.run_batch's loop body on the
    6-DOF on RK4):

    1. y = SixDofAircraft.measure(x); what the law is given, as sensors.Sensors.measure: y +
       y_err[j] (bias and noise of this sample), delayed by delay[j] samples through y_hist[:,
       j] (filled with the first sample's at k = 0), on the sensors' SENSOR_CHANNELS (a 6-DOF
       PFTC's bank after them is ideal); y_err (0, 0) and delay (0,) for ideal sensors
    2. the control law (ControlLaw.step): with a loop structure x_fb = y - R_x (r_f (1 + tau)),
       tau += T trim_rate rel (rel = (y_ref - sel y) / y_ref where |y_ref| > 1e-9 and a
       set-point is there, 0 beyond the band), clipped to +-trim_limit; r_f += min(1,
       T / setpoint_time) (y_ref - r_f) (r_f = y_ref without a lag); without one x_fb = y;
       u = K [xi; x_fb], sat = |u| > limit, e = R_e y_ref - C y (+ K_e^+ (clip(u) - u) / T_t
       with back-calculation), xi += T e;
    3. the actuators (actuators.actuator_stages): target = clip(hardover position or u,
       +-limit); each RK4 stage of each substep a delta + b target (the lag's coefficients),
       or with a rate limit the clipped recurrence, a stuck surface at its position;
    4. the aircraft (linear_model.plant_rk4) by RK4 over the substeps with l * stage at each
       stage, F and gust held over the period, LANES runs side by side (one run's eight
       derivatives are a chain, each waiting on the last; the runs' are independent, and the
       processor overlaps them);
    (3 and 4 only where `advance`: not at the last sample)
    5. where `check`: a run outside the domain (SixDofAdmire.outside_domain) is flagged in
       bad, its state kept in x_bad, x and delta set back to the period's start, and alive
       cleared.

    x (N, n), delta (N, 6), xi (N, h), r_f, tau (N, r) advance in place; y (N, n_y), u, sat
    (N, 6), xi_prev (N, h) (xi before the update), x_prev (N, n), delta_prev (N, 6) (the state
    at the sample) are written for the observer. F is (N, p, q), or (N, 0, 0) for none."""
    N, n = x.shape
    m = 6
    P, nodes, sc, ss, lin, dtrim = model
    Q, u_trim, idx, off, kind, D, E1, E2 = plant
    L, K, Kp, Cm, R_e, R_x, sel, has = law
    a_st, b_st, A = act
    a_end, b_end, inv_tau, limit, rate_limit, h = A[0], A[1], A[2], A[3], A[4], A[5]
    n_sub = a_st.shape[0]
    T = L[_PERIOD]
    n_y = y.shape[1]
    n_h = xi.shape[1]
    n_r = y_ref.shape[1]
    structured = L[_STRUCT] != 0.0
    lagged = L[_SPTIME] > 0.0
    trimmed = L[_TRATE] > 0.0
    backcalc = L[_BACKCALC] != 0.0
    rate_limited = not math.isinf(rate_limit)
    n_c = n_h + n_y
    erred = y_err.shape[0] > 0
    n_s = min(n_y, SENSOR_CHANNELS)
    ym = np.empty(n_y)
    v = np.empty(n_c)
    ref = np.empty(n_r)
    excess = np.empty(m)
    target = np.empty(m)
    u_e = np.empty((N, n_sub, 4, m))        # effective deflections at every stage
    live = np.empty(N, dtype=np.int64)
    n_live = 0
    kk = np.empty((LANES, 4, n))
    for j in range(N):
        bad[j] = False
        if not alive[j]:
            continue
        _measure(x, j, Q, idx, off, kind, y)
        for i in range(n_y):
            ym[i] = y[j, i]
        if erred:
            for i in range(n_y):
                ym[i] += y_err[j, i]
            d = delay[j]
            if d > 0:
                if k == 0:
                    for b in range(d):
                        for i in range(n_s):
                            y_hist[b, j, i] = ym[i]
                slot = k % d
                for i in range(n_s):
                    held = y_hist[slot, j, i]
                    y_hist[slot, j, i] = ym[i]
                    ym[i] = held
        # --- the control law ---
        for i in range(n_h):
            xi_prev[j, i] = xi[j, i]
            v[i] = xi[j, i]
        if structured:
            for c in range(n_r):
                rf = r_f[j, c] if lagged else y_ref[j, c]
                ref[c] = rf * (1.0 + tau[j, c]) if trimmed else rf
            for i in range(n_y):
                acc = 0.0
                for c in range(n_r):
                    acc += R_x[j, i, c] * ref[c]
                v[n_h + i] = ym[i] - acc
            if trimmed:
                for c in range(n_r):
                    yr = y_ref[j, c]
                    rel = 0.0
                    if abs(yr) > 1e-9 and has[j, c]:
                        acc = 0.0
                        for i in range(n_y):
                            acc += sel[j, c, i] * ym[i]
                        rel = (yr - acc) / yr
                    if not abs(rel) <= L[_TBAND]:
                        rel = 0.0
                    tau[j, c] = min(max(tau[j, c] + T * L[_TRATE] * rel, -L[_TLIMIT]),
                                    L[_TLIMIT])
            if lagged:
                for c in range(n_r):
                    r_f[j, c] = r_f[j, c] + L[_SPGAIN] * (y_ref[j, c] - r_f[j, c])
        else:
            for i in range(n_y):
                v[n_h + i] = ym[i]
        any_sat = False
        for i in range(m):
            acc = 0.0
            for c in range(n_c):
                acc += K[j, i, c] * v[c]
            u[j, i] = acc
            s = abs(acc) > limit
            sat[j, i] = s
            any_sat = any_sat or s
            excess[i] = min(max(acc, -limit), limit) - acc
        for i in range(n_h):
            e = 0.0
            for c in range(n_r):
                e += R_e[i, c] * y_ref[j, c]
            acc = 0.0
            for c in range(n_y):
                acc += Cm[i, c] * ym[c]
            e = e - acc
            if backcalc and any_sat:
                acc = 0.0
                for c in range(m):
                    acc += Kp[j, i, c] * excess[c]
                e = e + acc / L[_TRACK]
            xi[j, i] = xi[j, i] + T * e
        # --- the actuators' stage positions over the period ---
        for i in range(n):
            x_prev[j, i] = x[j, i]
        for i in range(m):
            delta_prev[j, i] = delta[j, i]
        if not advance:
            continue
        live[n_live] = j
        n_live += 1
        for i in range(m):
            c = hard_pos[j, i] if hardover[j, i] else u[j, i]
            target[i] = min(max(c, -limit), limit)
        for s in range(n_sub):
            if not rate_limited:
                for i in range(m):
                    if stuck[j, i]:
                        for g in range(4):
                            u_e[j, s, g, i] = delta[j, i]
                    else:
                        for g in range(4):
                            u_e[j, s, g, i] = delta[j, i] * a_st[s, g] + target[i] * b_st[s, g]
                if s == n_sub - 1:
                    for i in range(m):
                        if not stuck[j, i]:
                            delta[j, i] = a_end * delta[j, i] + b_end * target[i]
            else:
                for i in range(m):
                    free = 0.0 if stuck[j, i] else 1.0
                    d0 = delta[j, i]
                    r1 = min(max((target[i] - d0) * inv_tau, -rate_limit), rate_limit) * free
                    s1 = d0 + 0.5 * h * r1
                    r2 = min(max((target[i] - s1) * inv_tau, -rate_limit), rate_limit) * free
                    s2 = d0 + 0.5 * h * r2
                    r3 = min(max((target[i] - s2) * inv_tau, -rate_limit), rate_limit) * free
                    s3 = d0 + h * r3
                    r4 = min(max((target[i] - s3) * inv_tau, -rate_limit), rate_limit) * free
                    u_e[j, s, 0, i], u_e[j, s, 1, i] = d0, s1
                    u_e[j, s, 2, i], u_e[j, s, 3, i] = s2, s3
                    delta[j, i] = d0 + h / 6 * (r1 + 2 * r2 + 2 * r3 + r4)
            # what the aircraft feels: l * delta
            for g in range(4):
                for i in range(m):
                    u_e[j, s, g, i] = eff[j, i] * u_e[j, s, g, i]
    # --- the aircraft by RK4 over the substeps, LANES runs side by side ---
    at = n > 13
    for first in range(0, n_live, LANES):
        nb = min(LANES, n_live - first)
        for s in range(n_sub):
            for g in range(4):
                c = 0.0 if g == 0 else 0.5 * h if g < 3 else h
                for b in range(nb):
                    j = live[first + b]
                    xi_V = 0.0
                    if at:
                        xi_V = x[j, 13] if g == 0 else x[j, 13] + c * kk[b, g - 1, 13]
                    ue = (u_e[j, s, g, 0], u_e[j, s, g, 1], u_e[j, s, g, 2], u_e[j, s, g, 3],
                          u_e[j, s, g, 4], u_e[j, s, g, 5])
                    _plant_rate(_stage13(x, j, kk, b, g, c), xi_V, ue, F, j, _row6(gust, j), P,
                                nodes, sc, ss, lin, dtrim, Q, u_trim, D, E1, E2, kk, b, g)
            for b in range(nb):
                j = live[first + b]
                for i in range(n):
                    x[j, i] = x[j, i] + h / 6 * (kk[b, 0, i] + 2 * kk[b, 1, i] + 2 * kk[b, 2, i]
                                                 + kk[b, 3, i])
        if check:
            for b in range(nb):
                j = live[first + b]
                if _outside(x, j, P):
                    bad[j] = True
                    alive[j] = False
                    for i in range(n):
                        x_bad[j, i] = x[j, i]
                        x[j, i] = x_prev[j, i]
                    for i in range(m):
                        delta[j, i] = delta_prev[j, i]


# --- the batch ----------------------------------------------------------------------------------

def applies(plant, runs) -> str | None:
    """Why the compiled path cannot fly these runs, or None if it can: it flies the 6-DOF
    (SixDofAircraft), sensors ideal or with errors on the sensors' five channels."""
    from admire_sim_ros.aircraft.sixdof import SixDofAircraft
    if not isinstance(plant, SixDofAircraft):
        return f'the plant is {type(plant).__name__}, not the 6-DOF'
    return None


def sensor_errors(runs, n_steps: int, n_y: int):
    """The runs' sensor errors for `period`: (y_err (n_steps + 1, N, n_y), delay (N,),
    y_hist (max delay, N, n_y)), sensors.Sensors.measure's bias and noise (its generator,
    seeded per run, drawn one sample at a time) on the first five measured signals (the
    sensors' channels; a 6-DOF PFTC's bank after them is ideal); None where every run's
    sensors are ideal."""
    if all(r.scenario.sensors.ideal for r in runs):
        return None
    N = len(runs)
    err = np.zeros((n_steps + 1, N, n_y))
    delay = np.zeros(N, dtype=np.int64)
    for j, r in enumerate(runs):
        p = r.scenario.sensors
        if p.ideal:
            continue
        c = len(p.bias)
        err[:, j, :c] = p.bias
        if any(p.noise_std):
            rng = np.random.default_rng(p.seed)
            # one draw of all samples: the same stream as one (1, c) draw per sample
            err[:, j, :c] += rng.standard_normal((n_steps + 1, c)) * np.asarray(p.noise_std)
        delay[j] = p.delay_steps
    return err, delay, np.zeros((max(1, int(delay.max())), N, n_y))


def run_batch(plant, runs, observer, *, check_every: int = 1, gust=None) -> str:
    """pftc_ros.sim.simulate.run_batch (method rk4) on the 6-DOF, one `period` call per control
    period: the same fault schedule, references, F sequences, control law and observer calls
    (observer.start, .sample(k, Sample) at every sample, .stopped(j, t, why) when a run leaves
    the domain, its reason from plant.domain_reason). gust: None (still air) or the air's motion
    per period (n_steps, N, 6) (module docstring). Returns 'rk4'."""
    from admire_sim_ros.actuators import FaultSchedule, FaultState
    from pftc_ros.control_law import ControlLaw, LoopStructure
    from pftc_ros.sim.simulate import References, Sample, _group_key
    why = applies(plant, runs)
    if why is not None:
        raise ValueError(f'the compiled 6-DOF path does not apply: {why}')
    N = len(runs)
    s0 = runs[0].scenario
    T, n_steps, n_sub, act = s0.period, s0.n_steps, s0.integration_substeps, s0.actuators
    if any(_group_key(r) != _group_key(runs[0]) for r in runs):
        raise ValueError('runs batched together must share duration, rate, substeps and '
                         'actuators')
    if any(r.scenario.anti_windup != s0.anti_windup or
           r.scenario.tracking_time != s0.tracking_time for r in runs):
        raise ValueError('runs batched together must share the anti-windup settings')
    t = np.arange(n_steps + 1) * T
    distinct, index = {}, []
    for r in runs:
        index.append(distinct.setdefault(id(r.scenario), (len(distinct), r.scenario))[0])
    refs = References(np.stack([s.reference(t) for _, s in distinct.values()]),
                      np.array(index))
    y_ref_k = np.ascontiguousarray(np.moveaxis(refs.distinct, 1, 0))           # (k, G, 2)
    one_each = len(distinct) == N
    F_k = None
    if any(r.realisation is not None for r in runs):
        shape = next(r.scenario.uncertainty.shape_F for r in runs if r.realisation is not None)
        if plant.uncertainty is None:
            raise ValueError('an uncertainty realisation F was given but the plant has none')
        F_k = np.zeros((n_steps, N) + shape)
        for j, r in enumerate(runs):
            if r.realisation is not None:
                F_k[:, j] = r.realisation.sequence(shape, n_steps, T)
    no_F = np.zeros((N, 0, 0))
    still = np.zeros((N, 6))
    if gust is not None:
        gust = _own(gust)
        if gust.shape != (n_steps, N, 6):
            raise ValueError(f'gust must be (n_steps, N, 6) = ({n_steps}, {N}, 6), got '
                             f'{gust.shape}')
    schedule = FaultSchedule([r.scenario.faults for r in runs], T)
    Ks = [r.K for r in runs]
    shared = all(K is Ks[0] or np.array_equal(K, Ks[0]) for K in Ks)
    law = ControlLaw(Ks[0] if shared else np.stack(Ks), T, act.limit, N,
                     anti_windup=s0.anti_windup, tracking_time=s0.tracking_time,
                     structure=None if runs[0].structure is None else
                     LoopStructure.stacked([r.structure for r in runs]))
    n_y = len(plant.measured)
    if law.K.shape[-1] != law.h + n_y:
        raise ValueError(f'K has {law.K.shape[-1]} columns; the plant measures {n_y} signals '
                         f'and the law integrates {law.h}')
    model_args = pack_model(plant.model)
    plant_args = pack_plant(plant)
    act_args = pack_actuators(act, T / n_sub, n_sub)
    law_args = pack_law(law, n_y)
    faults = FaultState(N, 6)
    x = _own(plant.initial_state(N))
    delta = np.zeros((N, 6))
    xi = np.zeros((N, law.h))
    r_f = np.zeros((N, refs.distinct.shape[2]))
    tau = np.zeros_like(r_f)
    alive = np.ones(N, dtype=bool)
    y, u = np.empty((N, n_y)), np.empty((N, 6))
    sat = np.zeros((N, 6), dtype=bool)
    xi_prev, x_prev, delta_prev = np.empty_like(xi), np.empty_like(x), np.empty_like(delta)
    bad, x_bad = np.zeros(N, dtype=bool), np.empty_like(x)
    errors = sensor_errors(runs, n_steps, n_y)
    if errors is None:
        no_err, delay, y_hist = np.zeros((0, 0)), np.zeros(0, dtype=np.int64), np.zeros((0, 0, 0))
    else:
        err_k, delay, y_hist = errors
    observer.start(runs, t, refs, plant.n_states)
    for k in range(n_steps + 1):
        schedule.apply(k, faults, delta)
        y_ref = y_ref_k[k] if one_each else np.ascontiguousarray(y_ref_k[k][refs.index])
        last = k == n_steps
        check = not last and ((k + 1) % check_every == 0 or k + 1 == n_steps)
        F = no_F if F_k is None or last else F_k[k]
        g = still if gust is None or last else gust[k]
        period(not last, check, x, delta, xi, r_f, tau, alive, y_ref, F, g,
               faults.effectiveness, faults.stuck, faults.hardover, faults.hardover_position,
               model_args, plant_args, act_args, law_args, y, u, sat, xi_prev, x_prev,
               delta_prev, bad, x_bad, k, no_err if errors is None else err_k[k], delay, y_hist)
        observer.sample(k, Sample(t[k], x_prev, y, y_ref, xi_prev, u, sat, delta_prev,
                                  faults.effectiveness, alive | bad))
        if bad.any():
            for j in np.flatnonzero(bad):
                observer.stopped(j, float(t[k + 1]), plant.domain_reason(x_bad[j]))
    return 'rk4'
