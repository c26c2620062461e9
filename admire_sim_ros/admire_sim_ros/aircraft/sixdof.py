"""Nonlinear flat-earth 6-DOF ADMIRE near Mach 0.45 / 3000 m, from config/admire/aero_schedule.json.

State (SI, radians; REP 103 body axes x forward, y right, z down; NED position):

    x = [V, alpha, beta, p, q, r, q0, q1, q2, q3, x_N, y_E, z_D]      (z_D = -altitude)

[q0, q1, q2, q3] is the attitude as a unit quaternion (scalar first, body to NED), integrated
as such, so that any attitude is flown (a loop through the vertical too); Euler angles
(euler_angles) are for output only. Trim and linearisation use the same equations in Euler
coordinates [V, alpha, beta, p, q, r, psi, theta, phi, x_N, y_E, z_D] (derivative_euler).

Inputs (absolute): u = [RC, LC, ROE, RIE, LIE, LOE, rudder, throttle] (rad; throttle 0..1).

Aerodynamics: the schedule's "effective" coefficient set (the C model's alpha_dot / beta_dot /
nz / q_dot feedback folded in), body-axis CX, CY, CZ for the forces and Cl, Cm, Cn about the
aerodynamic reference point 0.15 m above the CG. Static coefficients in alpha by cubic Hermite
segments from the node values and slopes, each node's tangent line used within +-0.25 deg of the
node; every other derivative linear in alpha. Per coefficient

    C = C_static(alpha) + C_beta beta + C_|beta| |beta| + C_p p_hat + C_q q_hat + C_r r_hat
        + sum_j C_delta_j (delta_j - delta_j,trim)        (+0.1 rad secant slopes)

Thrust T = T_trim + dT/dMach_xb (Mach_xb - Mach_xb,trim) + dT/dtss (tss - tss_trim) along body
x, 0.15 m above the CG. Rigid-body equations as in aero_schedule.md section 3.4 (flat earth,
constant mass, ISA troposphere for rho and a at the current altitude). The model covers alpha
-4 ... 20 deg and one speed and altitude (no Mach dependence); outside alpha -4 ... 20 deg,
|beta| > 20 deg, rates beyond 5 rad/s, altitude outside 0 ... 11000 m, V <= 0 or a non-finite
state `derivative` raises OutOfDomain (check=True), and the simulator stops the run (it calls
outside_domain): nothing is extrapolated silently.

Examples
--------
The attitude round trip, and the two bank measures of a state banked 20 deg to the left at
10 deg of pitch:

>>> x = np.zeros((1, 12))
>>> x[0, 0], x[0, 11] = 150.0, -3000.0                 # V (m/s), z_D (m)
>>> x[0, 6:9] = np.radians([90.0, 10.0, -20.0])        # psi, theta, phi
>>> xq = to_quaternion_state(x)
>>> xq.shape, np.round(np.degrees(euler_angles(xq)), 6), altitude(xq)
((1, 13), array([[ 90.,  10., -20.]]), array([3000.]))
>>> np.round(np.degrees([wing_bank(xq)[0], loop_bank(xq)[0]]), 2)
array([-19.68, -20.  ])
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from admire_sim_ros.aircraft.linear_model import ALPHA_RANGE, BETA_LIMIT, RATE_LIMIT, fmt_value
from admire_sim_ros.aircraft.turbulence import air_relative

#: The simulated state (quaternion attitude), SI and rad.
STATE_NAMES = ('V', 'alpha', 'beta', 'p', 'q', 'r', 'q0', 'q1', 'q2', 'q3', 'x_N', 'y_E', 'z_D')
#: The state in Euler coordinates, for trim and linearisation.
EULER_STATE_NAMES = ('V', 'alpha', 'beta', 'p', 'q', 'r', 'psi', 'theta', 'phi', 'x_N', 'y_E', 'z_D')
Z_D = 12                            # index of z_D in the quaternion state
QUATERNION_GAIN = 1.0               # 1/s: the pull of the attitude quaternion's norm to 1
#: The absolute inputs: six surfaces and the rudder (rad), the throttle (0 ... 1).
INPUT_NAMES = ('RC', 'LC', 'ROE', 'RIE', 'LIE', 'LOE', 'rudder', 'throttle')
#: The aerodynamic coefficients, body axes: forces, then moments about the reference point.
COEFFS = ('CX', 'CY', 'CZ', 'Cl', 'Cm', 'Cn')
_SURFACE_KEYS = ('drc', 'dlc', 'droe', 'drie', 'dlie', 'dloe', 'dr')
#: The half-width (rad) around each alpha node where a static coefficient is its tangent line.
TANGENT_ZONE = math.radians(0.25)
ALTITUDE_RANGE = (0.0, 11000.0)      # m: the ISA troposphere the atmosphere model covers


class OutOfDomain(ValueError):
    """A state outside what the aerodynamic data cover."""


def isa(h):
    """The C model's ISA troposphere: air density and speed of sound at an altitude.

    T = 288.15 - 0.0065 h K, p = 101325 (T / 288.15)^(g / (R 0.0065)) Pa, rho = p / (R T),
    a = sqrt(1.4 R T), with g = 9.81 m/s^2 and R = 287 J/(kg K).

    Parameters
    ----------
    h : float or array_like
        Altitude (m), 0 ... 11000 m (the troposphere).

    Returns
    -------
    rho, a : float or numpy.ndarray
        Density (kg/m^3) and speed of sound (m/s), the shape of `h`.

    Examples
    --------
    >>> rho, a = isa(3000.0)
    >>> round(float(rho), 4), round(float(a), 2)
    (0.9091, 328.55)
    """
    T = 288.15 - 0.0065 * h
    p = 101325.0 * (T / 288.15) ** (9.81 / (287.0 * 0.0065))
    return p / (287.0 * T), np.sqrt(1.4 * 287.0 * T)


class _Static:
    """C(alpha) for several coefficients at once: tangent lines within +-TANGENT_ZONE of each
    node, cubic Hermite segments between (from the node values and slopes)."""

    def __init__(self, nodes, values, slopes):
        self.a = np.asarray(nodes, dtype=float)          # (nodes,)
        self.c = np.asarray(values, dtype=float).T       # (nodes, coefficients)
        self.s = np.asarray(slopes, dtype=float).T

    def __call__(self, alpha):
        """(N, coefficients) at (N,) alphas (rad)."""
        a, c, s = self.a, self.c, self.s
        i = np.clip(np.searchsorted(a, alpha) - 1, 0, len(a) - 2)      # segment [a_i, a_i+1]
        d_lo, d_hi = (alpha - a[i])[:, None], (alpha - a[i + 1])[:, None]
        near_lo, near_hi = np.abs(d_lo) <= TANGENT_ZONE, np.abs(d_hi) <= TANGENT_ZONE
        ci, ci1, si, si1 = c[i], c[i + 1], s[i], s[i + 1]
        h = (a[i + 1] - a[i] - 2 * TANGENT_ZONE)[:, None]
        t = (d_lo - TANGENT_ZONE) / h
        y0, y1 = ci + si * TANGENT_ZONE, ci1 - si1 * TANGENT_ZONE
        t2, t3 = t * t, t * t * t
        cubic = ((2 * t3 - 3 * t2 + 1) * y0 + (t3 - 2 * t2 + t) * h * si
                 + (-2 * t3 + 3 * t2) * y1 + (t3 - t2) * h * si1)
        out = np.where(near_lo, ci + si * d_lo, cubic)
        return np.where(near_hi & ~near_lo, ci1 + si1 * d_hi, out)


@dataclass(frozen=True)
class Trim:
    """A trimmed flight condition (SixDofAdmire.trim).

    Attributes
    ----------
    x : numpy.ndarray, shape (12,)
        The state in Euler coordinates (EULER_STATE_NAMES); to_quaternion_state(x) for the
        simulation.
    u : numpy.ndarray, shape (8,)
        The absolute inputs (INPUT_NAMES).
    cost : float
        The trim cost at the optimum (SixDofAdmire.trim_cost).
    xdot : numpy.ndarray, shape (12,)
        derivative_euler at the trim (V_dot is not trimmed and is nonzero).
    """

    x: np.ndarray          # Euler coordinates (12); to_quaternion_state(x) for the simulation
    u: np.ndarray
    cost: float
    xdot: np.ndarray


class SixDofAdmire:
    """The 6-DOF model (module docstring); `derivative` is vectorised over a batch of states.

    Parameters
    ----------
    path : str or pathlib.Path
        The aerodynamic schedule, config/admire/aero_schedule.json or a file of its layout
        (reference_constants, trim, schedule.effective).

    Attributes
    ----------
    S, b, c : float
        Reference area (m^2), span and chord (m).
    m, g : float
        Mass (kg) and gravity (m/s^2).
    V_trim, h_trim : float
        The schedule's trim airspeed (m/s) and altitude (m).
    delta_trim : numpy.ndarray, shape (7,)
        The schedule's trim deflections of the six surfaces and the rudder (rad).
    source : str
        The file's provenance.

    Raises
    ------
    OSError, json.JSONDecodeError, KeyError
        For a file that cannot be read, is not JSON, or lacks a field of that layout.
    """

    state_names = STATE_NAMES
    input_names = INPUT_NAMES

    def __init__(self, path):
        path = Path(path)
        data = json.loads(path.read_text())
        rc, trim, sched = data['reference_constants'], data['trim'], data['schedule']
        self.source = data.get('provenance', '')
        self.S, self.b, self.c = rc['S_ref_m2'], rc['b_ref_m'], rc['c_ref_m']
        self.m, self.g = rc['mass_kg'], rc['gravity_mps2']
        self.Ix, self.Iy, self.Iz, self.Ixz = rc['Ix_kgm2'], rc['Iy_kgm2'], rc['Iz_kgm2'], rc['Ixz_kgm2']
        self.z_ref = rc['aero_ref_point_position_relative_to_cg_body_m'][2]          # -0.15 m
        self.z_eng = rc['engine']['thrust_line_position_relative_to_cg_body_m'][2]   # -0.15 m
        self.V_trim, self.h_trim = trim['Vt_mps'], trim['altitude_m']
        self.T_trim, self.dT_dM = trim['thrust_N'], trim['dThrust_dMach_xb_N']
        self.dT_dtss, self.tss_trim = trim['dThrust_dtss_N'], trim['throttle_tss']
        self.Mxb_trim = trim['Mach_xb_trim']
        self.delta_trim = np.array([trim['surfaces_rad'][k] for k in _SURFACE_KEYS])
        self.selector = trim['fcs_selector_line']
        self.alpha_trim_data = trim['alpha_rad']
        self.k_trim_data = trim['fcs_pitch_k_rad']
        eff = sched['effective']
        nodes = np.asarray(sched['alpha_rad'], dtype=float)
        self.nodes = nodes
        self.static = _Static(nodes, [eff['static_coefficients'][C] for C in COEFFS],
                              [eff['dC_dalpha_per_rad'][C] for C in COEFFS])

        def table(key):
            return np.array([eff[key][C] for C in COEFFS])               # (6 coeffs, nodes)

        # the five state-derivative tables stacked: beta, |beta|, p_hat, q_hat, r_hat
        self.state_tables = np.stack([table(k) for k in ('dC_dbeta_per_rad', 'dC_dabsbeta_per_rad',
                                                         'dC_dphat', 'dC_dqhat', 'dC_drhat')])
        self.surface_tables = np.stack([table(f'dC_d{k}_secant_plus0p1rad_per_rad')
                                        for k in _SURFACE_KEYS])          # (7, 6, nodes)
        # both interpolated at once (one index and weight per state)
        self._tables = np.concatenate([self.state_tables, self.surface_tables])

    # --- the model ---------------------------------------------------------------------------

    def _interp(self, tab, alpha):
        """Linear interpolation in alpha of (..., nodes) tables at (N,) alphas: (N, ...)."""
        i = np.clip(np.searchsorted(self.nodes, alpha) - 1, 0, len(self.nodes) - 2)
        w = ((alpha - self.nodes[i]) / (self.nodes[i + 1] - self.nodes[i]))
        lo, hi = np.take(tab, i, axis=-1), np.take(tab, i + 1, axis=-1)   # (..., N)
        out = lo + (hi - lo) * w
        return np.moveaxis(out, -1, 0)

    def coefficients(self, V, alpha, beta, p, q, r, delta):
        """The aerodynamic coefficients (module docstring's sum) of a batch of flight states.

        Parameters
        ----------
        V, alpha, beta, p, q, r : numpy.ndarray, shape (N,)
            Airspeed (m/s), angle of attack and sideslip (rad), body rates (rad/s), relative
            to the air.
        delta : numpy.ndarray, shape (N, 7)
            The absolute deflections of the six surfaces and the rudder (rad).

        Returns
        -------
        numpy.ndarray, shape (N, 6)
            [CX, CY, CZ, Cl, Cm, Cn] (body axes; moments about the aerodynamic reference point).
        """
        vars_ = np.stack([beta, np.abs(beta), p * self.b / (2 * V), q * self.c / (2 * V),
                          r * self.b / (2 * V)], axis=1)                  # (N, 5)
        C = self.static(alpha)
        tables = self._interp(self._tables, alpha)                         # (N, 5 + 7, 6)
        C = C + np.einsum('nj,njk->nk', vars_, tables[:, :5])
        return C + np.einsum('nj,njk->nk', delta - self.delta_trim, tables[:, 5:])

    def outside_domain(self, x):
        """Where a state leaves the data's domain (module docstring) or is not finite.

        Parameters
        ----------
        x : numpy.ndarray, shape (N, 13)
            Quaternion states.

        Returns
        -------
        numpy.ndarray of bool, shape (N,)
        """
        with np.errstate(invalid='ignore'):
            ok = (np.all(np.isfinite(x), axis=1) & (x[:, 0] > 0)
                  & (x[:, 1] >= ALPHA_RANGE[0]) & (x[:, 1] <= ALPHA_RANGE[1])
                  & (np.abs(x[:, 2]) <= BETA_LIMIT)
                  & np.all(np.abs(x[:, 3:6]) <= RATE_LIMIT, axis=1)
                  & (-x[:, Z_D] >= ALTITUDE_RANGE[0]) & (-x[:, Z_D] <= ALTITUDE_RANGE[1]))
        return ~ok

    def domain_reason(self, x_row) -> str:
        """Why a state that outside_domain flags is outside: the first of non-finite, airspeed,
        alpha, beta, altitude, and otherwise the largest body rate.

        Parameters
        ----------
        x_row : numpy.ndarray, shape (13,)
            A quaternion state.

        Returns
        -------
        str
            E.g. 'alpha 21.5 deg outside -4 ... 20 deg' (degrees for the angles, as the data's
            ranges are stated).
        """
        if not np.all(np.isfinite(x_row)):
            return 'non-finite state'
        if x_row[0] <= 0:
            return f'airspeed {fmt_value(x_row[0])} m/s <= 0'
        if not ALPHA_RANGE[0] <= x_row[1] <= ALPHA_RANGE[1]:
            return f'alpha {fmt_value(math.degrees(x_row[1]))} deg outside -4 ... 20 deg'
        if abs(x_row[2]) > BETA_LIMIT:
            return f'beta {fmt_value(math.degrees(x_row[2]))} deg beyond +-20 deg'
        if not ALTITUDE_RANGE[0] <= -x_row[Z_D] <= ALTITUDE_RANGE[1]:
            return f'altitude {fmt_value(-x_row[Z_D], 0)} m outside the ISA troposphere 0 ... 11000 m'
        i = int(np.argmax(np.abs(x_row[3:6])))
        return f'{STATE_NAMES[3 + i]} {fmt_value(x_row[3 + i], 2)} rad/s beyond +-{RATE_LIMIT} rad/s'

    def derivative(self, x, u, check=True, gust=None):
        """x_dot for quaternion states x (N, 13) or (13,) and absolute inputs u (N, 8) or (8,).

        The attitude quaternion [q0, q1, q2, q3] (scalar first, body to NED) obeys
        q' = 1/2 q (x) [0, p, q, r] + k (1 - |q|^2) q; the last term (k = QUATERNION_GAIN)
        pulls the norm back to 1 against integration drift and vanishes on the unit sphere.

        gust (N, 6) or (6,), optional: [u_g, v_g, w_g] the air's velocity over the earth in body
        axes (m/s) and [p_g, q_g, r_g] the rotary gusts (rad/s) (aircraft.turbulence); the
        aerodynamic forces, moments and the thrust's Mach then follow the air-relative motion
        (turbulence.air_relative) while the state stays the motion over the earth. None is the
        still air, the same arithmetic as without the argument.

        Parameters
        ----------
        x : array_like, shape (N, 13) or (13,)
            Quaternion states (STATE_NAMES; SI, rad; position NED).
        u : array_like, shape (N, 8) or (8,)
            Absolute inputs (INPUT_NAMES: rad, throttle 0 ... 1).
        check : bool
            Whether to refuse states outside the domain.
        gust : array_like, shape (N, 6) or (6,), optional
            The air's motion, as above.

        Returns
        -------
        numpy.ndarray, shape of x
            x_dot: [V_dot, alpha_dot, beta_dot, p_dot, q_dot, r_dot, q0_dot ... q3_dot,
            x_N_dot, y_E_dot, z_D_dot] (the last three the NED velocity over the earth).

        Raises
        ------
        OutOfDomain
            With check, for a state outside the domain (the message names the state and why).
        """
        single = np.ndim(x) == 1
        x, u = np.atleast_2d(np.asarray(x, dtype=float)), np.atleast_2d(np.asarray(u, dtype=float))
        if check:
            self._check(x)
        with np.errstate(invalid='ignore', over='ignore'):
            e0, e1, e2, e3 = (x[:, i] for i in range(6, 10))
            R = _dcm(e0, e1, e2, e3)
            rates, vel = self._rigid_body(x, u, R[:, 2, 0], R[:, 2, 1], R[:, 2, 2], x[:, Z_D],
                                          None if gust is None else np.atleast_2d(gust))
            p, q, r = x[:, 3], x[:, 4], x[:, 5]
            k = QUATERNION_GAIN * (1.0 - (e0**2 + e1**2 + e2**2 + e3**2))
            qdot = np.stack([0.5 * (-e1 * p - e2 * q - e3 * r) + k * e0,
                             0.5 * (e0 * p + e2 * r - e3 * q) + k * e1,
                             0.5 * (e0 * q - e1 * r + e3 * p) + k * e2,
                             0.5 * (e0 * r + e1 * q - e2 * p) + k * e3], axis=1)
            ned = np.einsum('nij,nj->ni', R, vel)
            out = np.concatenate([rates, qdot, ned], axis=1)
        return out[0] if single else out

    def derivative_euler(self, x, u, check=True):
        """x_dot in Euler coordinates [V, alpha, beta, p, q, r, psi, theta, phi, x_N, y_E, z_D]
        (12): the same aircraft, for trim and linearisation about level flight (the Euler
        rates are singular at theta = +-90 deg; the simulation integrates the quaternion).

        Parameters
        ----------
        x : array_like, shape (N, 12) or (12,)
            States in Euler coordinates (EULER_STATE_NAMES).
        u : array_like, shape (N, 8) or (8,)
            Absolute inputs (INPUT_NAMES).
        check : bool
            Whether to refuse states outside the domain.

        Returns
        -------
        numpy.ndarray, shape of x
            x_dot in the same coordinates (psi_dot, theta_dot, phi_dot the Euler rates).

        Raises
        ------
        OutOfDomain
            With check, for a state outside the domain.
        """
        single = np.ndim(x) == 1
        x, u = np.atleast_2d(np.asarray(x, dtype=float)), np.atleast_2d(np.asarray(u, dtype=float))
        if check:
            self._check(to_quaternion_state(x))
        with np.errstate(invalid='ignore', over='ignore'):
            psi, theta, phi = x[:, 6], x[:, 7], x[:, 8]
            st, ct, sp, cp = np.sin(theta), np.cos(theta), np.sin(phi), np.cos(phi)
            rates, vel = self._rigid_body(x, u, -st, ct * sp, ct * cp, x[:, 11])
            p, q, r = x[:, 3], x[:, 4], x[:, 5]
            euler = np.stack([(q * sp + r * cp) / ct, q * cp - r * sp,
                              p + np.tan(theta) * (q * sp + r * cp)], axis=1)
            R = _dcm(*euler_to_quaternion(psi, theta, phi).T)
            ned = np.einsum('nij,nj->ni', R, vel)
            out = np.concatenate([rates, euler, ned], axis=1)
        return out[0] if single else out

    def _check(self, x):
        bad = self.outside_domain(x)
        if np.any(bad):
            j = int(np.flatnonzero(bad)[0])
            raise OutOfDomain(f'6-DOF state {j} outside the model domain: '
                              f'{self.domain_reason(x[j])} (data cover alpha -4 ... 20 deg)')

    def _rigid_body(self, x, u, gx, gy, gz, z_down, gust=None):
        """[V, alpha, beta, p, q, r] derivatives and the body velocity [u, v, w] (N, 3), with
        (gx, gy, gz) the body-axis components of the unit downward vector (the gravity
        direction: -sin theta, sin phi cos theta, cos phi cos theta in Euler angles); the
        aerodynamics and the thrust's Mach from the air-relative motion under a gust."""
        V, alpha, beta, p, q, r = (x[:, i] for i in range(6))
        rho, a = isa(-z_down)
        ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
        uu, vv, ww = V * ca * cb, V * sb, V * sa * cb
        if gust is None:
            air, u_air = (V, alpha, beta, p, q, r), uu
        else:
            air = air_relative(V, alpha, beta, p, q, r, gust)
            u_air = uu - gust[:, 0]
        qbar = 0.5 * rho * air[0]**2
        C = self.coefficients(*air, u[:, :7])
        Xa, Ya, Za = (qbar * self.S * C[:, i] for i in range(3))
        T = self.T_trim + self.dT_dM * (u_air / a - self.Mxb_trim) + self.dT_dtss * (u[:, 7] - self.tss_trim)
        # moments about the CG: aerodynamic moments moved from the reference point, thrust line
        L = qbar * self.S * self.b * C[:, 3] - self.z_ref * Ya
        M = qbar * self.S * self.c * C[:, 4] + self.z_ref * Xa + self.z_eng * T
        N = qbar * self.S * self.b * C[:, 5]
        g, m = self.g, self.m
        u_dot = r * vv - q * ww + g * gx + (Xa + T) / m
        v_dot = p * ww - r * uu + g * gy + Ya / m
        w_dot = q * uu - p * vv + g * gz + Za / m
        V_dot = (uu * u_dot + vv * v_dot + ww * w_dot) / V
        alpha_dot = (uu * w_dot - ww * u_dot) / (uu**2 + ww**2)
        beta_dot = (V * v_dot - vv * V_dot) / (V**2 * cb)
        Ix, Iy, Iz, Ixz = self.Ix, self.Iy, self.Iz, self.Ixz
        G = Ix * Iz - Ixz**2
        p_dot = (((Iy - Iz) * Iz - Ixz**2) * q * r + (Ix - Iy + Iz) * Ixz * p * q + Iz * L + Ixz * N) / G
        q_dot = ((Iz - Ix) * p * r - Ixz * (p**2 - r**2) + M) / Iy
        r_dot = ((Ix * (Ix - Iy) + Ixz**2) * p * q - (Ix - Iy + Iz) * Ixz * q * r + Ixz * L + Ix * N) / G
        return (np.stack([V_dot, alpha_dot, beta_dot, p_dot, q_dot, r_dot], axis=1),
                np.stack([uu, vv, ww], axis=1))

    # --- trim and linearisation --------------------------------------------------------------

    def selector_inputs(self, k, throttle=None):
        """Absolute inputs on the FCS pitch selector line for the selector variable k.

        Parameters
        ----------
        k : float
            The selector variable (rad): canards offset + canard_per_k k, elevons
            offset + elevon_per_k k (the schedule's fcs_selector_line).
        throttle : float, optional
            The throttle (None: the schedule's trim throttle).

        Returns
        -------
        numpy.ndarray, shape (8,)
            INPUT_NAMES: both canards alike, the four elevons alike, rudder 0, the throttle.
        """
        s = self.selector
        canard = s['canard_offset_rad'] + s['canard_per_k'] * k
        elevon = s['elevon_offset_rad'] + s['elevon_per_k'] * k
        return np.array([canard, canard, elevon, elevon, elevon, elevon, 0.0,
                         self.tss_trim if throttle is None else throttle])

    def level_state(self, alpha, V=None, h=None):
        """Straight and level in Euler coordinates: theta = alpha, wings level, no rates,
        no sideslip, heading north, at the origin of x_N, y_E.

        Parameters
        ----------
        alpha : float
            Angle of attack (rad).
        V, h : float, optional
            Airspeed (m/s) and altitude (m); None: the schedule's trim values.

        Returns
        -------
        numpy.ndarray, shape (12,)
        """
        x = np.zeros(12)
        x[0] = self.V_trim if V is None else V
        x[1] = x[7] = alpha
        x[11] = -(self.h_trim if h is None else h)
        return x

    def trim_cost(self, alpha, k):
        """ADMIRE's trim cost (admc_cost_sl): 0.1 CD^2 + 14 alpha_dot^2 + 22 q_dot^2
        + 1e-6 Ztot^2 + 10 q^2 + 1e-6 Mtot^2, with Ztot the body-z force (aero + gravity, N) and
        Mtot the pitching moment about the CG (N m); q = 0 in level flight.

        Parameters
        ----------
        alpha : float
            Angle of attack (rad), in level flight at the trim speed and altitude.
        k : float
            The selector variable (rad, selector_inputs).

        Returns
        -------
        float
        """
        x, u = self.level_state(alpha), self.selector_inputs(k)
        xd = self.derivative_euler(x, u)
        rho, _ = isa(self.h_trim)
        qbar = 0.5 * rho * x[0]**2
        C = self.coefficients(np.array([x[0]]), np.array([alpha]), np.zeros(1), np.zeros(1),
                              np.zeros(1), np.zeros(1), u[None, :7])[0]
        CD = -(C[0] * math.cos(alpha) + C[2] * math.sin(alpha))
        Ztot = qbar * self.S * C[2] + self.m * self.g * math.cos(alpha)
        Mtot = xd[4] * self.Iy
        return 0.1 * CD**2 + 14 * xd[1]**2 + 22 * xd[4]**2 + 1e-6 * Ztot**2 + 1e-6 * Mtot**2

    def trim(self) -> Trim:
        """Straight and level trim at the schedule's V and altitude, as admire_linear.json was:
        throttle held at the FCS table value, canards and elevons on the FCS pitch selector line,
        alpha and the selector variable k minimising `trim_cost` (Nelder-Mead, from alpha 3 deg,
        k 0); speed not trimmed (V_dot != 0). Trim.x is in Euler coordinates (12).

        Returns
        -------
        Trim
        """
        import scipy.optimize  # here: the nodes that import this module never trim (scipy: ~40 MB)
        res = scipy.optimize.minimize(lambda z: self.trim_cost(z[0], z[1]),
                                      x0=[math.radians(3.0), 0.0], method='Nelder-Mead',
                                      options={'xatol': 1e-12, 'fatol': 1e-20, 'maxiter': 20000,
                                               'maxfev': 40000})
        alpha, k = res.x
        x, u = self.level_state(alpha), self.selector_inputs(k)
        return Trim(x=x, u=u, cost=float(res.fun), xdot=self.derivative_euler(x, u))

    def linearise(self, trim: Trim, state_step=1e-3, input_step=0.1):
        """One-sided Jacobians in Euler coordinates at a trim, ADMIRE's linmod recipe.

        Column i is (f(x + h e_i) - f(x)) / h, f = derivative_euler.

        Parameters
        ----------
        trim : Trim
        state_step : float
            h for every state (in its unit: m/s, rad, rad/s, m).
        input_step : float
            h for every input (rad; the throttle's fraction).

        Returns
        -------
        A : numpy.ndarray, shape (12, 12)
        B : numpy.ndarray, shape (12, 8)
        """
        f0 = self.derivative_euler(trim.x, trim.u)
        A = np.empty((12, 12))
        B = np.empty((12, 8))
        for i in range(12):
            x = trim.x.copy()
            x[i] += state_step
            A[:, i] = (self.derivative_euler(x, trim.u) - f0) / state_step
        for j in range(8):
            u = trim.u.copy()
            u[j] += input_step
            B[:, j] = (self.derivative_euler(trim.x, u) - f0) / input_step
        return A, B


REDUCED = (1, 2, 3, 4, 5)      # alpha, beta, p, q, r in the 12-state vector


def reduced(A, B):
    """The [alpha, beta, p, q, r] x [RC ... LOE] block of a 12-state linearisation.

    Parameters
    ----------
    A, B : numpy.ndarray, shapes (12, 12), (12, 8)
        SixDofAdmire.linearise's Jacobians.

    Returns
    -------
    A5, B5 : numpy.ndarray, shapes (5, 5), (5, 6)
        The paper's model's states and inputs (compared with admire_linear.json).
    """
    return A[np.ix_(REDUCED, REDUCED)], B[np.ix_(REDUCED, range(6))]


#: The 6-DOF PFTC's design model (see pftc_ros/synthesis/sixdof_loop.py): states and tracked outputs.
DESIGN_STATES = ('alpha', 'beta', 'p', 'q', 'r', 'phi')
DESIGN_OUTPUTS = ('alpha', 'phi')


def design_model(model: SixDofAdmire, trim: Trim, states=DESIGN_STATES, outputs=DESIGN_OUTPUTS):
    """The linearisation's block over `states` and the six surfaces: a model for the LMI design.

    Parameters
    ----------
    model : SixDofAdmire
    trim : Trim
        The trim linearised about (linearise's default steps).
    states : sequence of str
        Names of EULER_STATE_NAMES.
    outputs : sequence of str
        Names among `states`; C selects them.

    Returns
    -------
    admire_sim_ros.aircraft.linear_model.LinearModel
        With the trim's alpha (deg), V (m/s) and altitude (m), and the schedule's provenance.

    Raises
    ------
    ValueError
        For an unknown state, or an output not among the states.
    """
    from admire_sim_ros.aircraft.linear_model import INPUT_NAMES, LinearModel
    A, B = model.linearise(trim)
    bad = [s for s in states if s not in EULER_STATE_NAMES] + [o for o in outputs if o not in states]
    if bad:
        raise ValueError(f'design model: unknown state(s) or output(s) not among the states: {bad}')
    idx = [EULER_STATE_NAMES.index(s) for s in states]
    C = np.array([[1.0 if s == o else 0.0 for s in states] for o in outputs])
    return LinearModel(A=A[np.ix_(idx, idx)], B=B[np.ix_(idx, range(6))], C=C,
                       state_names=tuple(states), input_names=INPUT_NAMES,
                       output_names=tuple(outputs),
                       trim={'alpha_deg': math.degrees(trim.x[1]), 'V_mps': float(trim.x[0]),
                             'altitude_m': float(-trim.x[11])},
                       source=f'linearised from the 6-DOF ({model.source[:200]})')


# --- attitude ---------------------------------------------------------------------------------

def _dcm(e0, e1, e2, e3):
    """(N, 3, 3) body-to-NED rotation of unit quaternions (scalar first)."""
    return np.stack([
        np.stack([e0**2 + e1**2 - e2**2 - e3**2, 2 * (e1 * e2 - e0 * e3), 2 * (e1 * e3 + e0 * e2)], -1),
        np.stack([2 * (e1 * e2 + e0 * e3), e0**2 - e1**2 + e2**2 - e3**2, 2 * (e2 * e3 - e0 * e1)], -1),
        np.stack([2 * (e1 * e3 - e0 * e2), 2 * (e2 * e3 + e0 * e1), e0**2 - e1**2 - e2**2 + e3**2], -1),
    ], axis=-2)


def euler_to_quaternion(psi, theta, phi):
    """Unit quaternions (scalar first, body to NED) of yaw-pitch-roll Euler angles.

    Parameters
    ----------
    psi, theta, phi : float or array_like, shape (N,)
        Yaw, pitch and roll (rad).

    Returns
    -------
    numpy.ndarray, shape (N, 4)
        [q0, q1, q2, q3].

    Examples
    --------
    >>> euler_to_quaternion(0.0, 0.0, 0.0)
    array([[1., 0., 0., 0.]])
    """
    psi, theta, phi = (np.atleast_1d(np.asarray(v, dtype=float)) / 2 for v in (psi, theta, phi))
    cy, sy, ct, st, cr, sr = np.cos(psi), np.sin(psi), np.cos(theta), np.sin(theta), np.cos(phi), np.sin(phi)
    return np.stack([cr * ct * cy + sr * st * sy, sr * ct * cy - cr * st * sy,
                     cr * st * cy + sr * ct * sy, cr * ct * sy - sr * st * cy], axis=1)


def to_quaternion_state(x_euler):
    """Quaternion states of Euler-coordinate states (the other entries unchanged).

    Parameters
    ----------
    x_euler : array_like, shape (N, 12) or (12,)
        EULER_STATE_NAMES.

    Returns
    -------
    numpy.ndarray, shape (N, 13)
        STATE_NAMES.
    """
    x_euler = np.atleast_2d(x_euler)
    quat = euler_to_quaternion(x_euler[:, 6], x_euler[:, 7], x_euler[:, 8])
    return np.concatenate([x_euler[:, :6], quat, x_euler[:, 9:12]], axis=1)


def euler_angles(x):
    """The yaw-pitch-roll Euler angles of quaternion states, for output.

    phi and psi lose their meaning as theta nears +-90 deg. The quaternion need not be of unit
    norm.

    Parameters
    ----------
    x : array_like, shape (N, >= 10) or (>= 10,)
        Quaternion states (entries 6 ... 9 the attitude).

    Returns
    -------
    numpy.ndarray, shape (N, 3)
        [psi, theta, phi] (rad): psi and phi in (-pi, pi], theta in [-pi/2, pi/2].
    """
    x = np.atleast_2d(x)
    e0, e1, e2, e3 = (x[:, i] for i in range(6, 10))
    n2 = e0**2 + e1**2 + e2**2 + e3**2
    psi = np.arctan2(2 * (e1 * e2 + e0 * e3), e0**2 + e1**2 - e2**2 - e3**2)
    theta = np.arcsin(np.clip(2 * (e0 * e2 - e1 * e3) / n2, -1.0, 1.0))
    phi = np.arctan2(2 * (e2 * e3 + e0 * e1), e0**2 - e1**2 - e2**2 + e3**2)
    return np.stack([psi, theta, phi], axis=1)


def to_euler_state(x):
    """Euler-coordinate states of quaternion states, for output.

    Parameters
    ----------
    x : array_like, shape (N, >= 13) or (>= 13,)
        Quaternion states (a trailing autothrottle integrator is dropped).

    Returns
    -------
    numpy.ndarray, shape (N, 12)
        [V, alpha, beta, p, q, r, psi, theta, phi, x_N, y_E, z_D] (euler_angles).
    """
    x = np.atleast_2d(x)
    return np.concatenate([x[:, :6], euler_angles(x), x[:, 10:13]], axis=1)


def _wing_and_belly_down(x):
    """(right wing's downward component, belly's downward component) of quaternion states:
    cos theta sin phi and cos theta cos phi."""
    x = np.atleast_2d(x)
    e0, e1, e2, e3 = (x[:, i] for i in range(6, 10))
    n2 = e0**2 + e1**2 + e2**2 + e3**2
    return 2 * (e2 * e3 + e0 * e1) / n2, (e0**2 - e1**2 - e2**2 + e3**2) / n2


def _signed_bank(wing_down, belly_down):
    return np.arcsin(np.clip(np.where(belly_down < 0, -wing_down, wing_down), -1.0, 1.0))


def wing_bank(x):
    """(N,) the bank of the wing line (rad): asin of the right wing's downward component, signed
    as a right roll moves it (a roll about the body x axis changes the downward component at the
    rate p times the belly's downward component, so the sign is the belly's: upright or
    inverted).

    In level flight it is the Euler roll angle phi; unlike phi it stays meaningful through a
    loop: wings kept level in a pull through the vertical keep it at 0 (phi jumps by 180 deg
    over the top). Where the belly passes the horizontal with the wings not level (a loop a
    few degrees off the vertical plane) the sign changes and the value jumps to minus itself.
    A measurement for reports; the loop holds loop_bank.

    Parameters
    ----------
    x : array_like, shape (N, >= 10) or (>= 10,)
        Quaternion states.

    Returns
    -------
    numpy.ndarray, shape (N,)
        In [-pi/2, pi/2] (rad).
    """
    return _signed_bank(*_wing_and_belly_down(x))


#: loop_bank is the Euler roll angle up to this pitch (deg); nearer the vertical, the wing
#: line's tilt with its gain held at 1 / cos(BANK_EULER_DEG).
BANK_EULER_DEG = 70.0
#: loop_bank fades to 0 while the belly is within this angle of the horizontal (deg): there a
#: roll hardly moves the wing line, and the sign (upright or inverted) flips.
BANK_FADE_DEG = 8.0
_COS_EULER = math.cos(math.radians(BANK_EULER_DEG))
_FADE = math.sin(math.radians(BANK_FADE_DEG))


def _held(wing_down, belly_down):
    cos_theta = np.hypot(wing_down, belly_down)
    sin_bank = np.clip(wing_down / np.maximum(cos_theta, _COS_EULER), -1.0, 1.0)
    bank = np.arcsin(np.where(belly_down < 0, -sin_bank, sin_bank))
    return bank * np.minimum(1.0, np.abs(belly_down) / _FADE)


def loop_bank(x):
    """(N,) the bank the 6-DOF PFTC holds (rad), signed as a right roll moves it:

    - |theta| <= BANK_EULER_DEG and outside the fade below: the Euler roll angle phi
      (upright; inverted, phi - 180 deg folded to +-90), the quantity the design model's phi
      is and the criteria measure;
    - nearer the vertical: asin(cos theta sin phi / cos BANK_EULER_DEG), the wing line's tilt
      with the gain 1 / cos theta held at its value at BANK_EULER_DEG (Euler phi's own gain
      grows without bound there);
    - within BANK_FADE_DEG of the belly horizontal: scaled by |cos theta cos phi| /
      sin(BANK_FADE_DEG), so it passes continuously through 0 where the sign flips, instead
      of jumping to minus itself as wing_bank does. That band is the nose near the vertical
      and also a bank near 90 deg (|phi| > 82 deg in level flight, > 66 deg at theta 70 deg):
      there the fade's own rate outweighs the bank's, so the value falls as the bank grows
      (0 at knife-edge) and the hold does not bring the wings back from beyond it. The flown
      scenarios touch the band only for tenths of a second near theta 90 deg, and at banks of
      60 deg and more this aircraft leaves the aerodynamic data's domain within 1-3 s anyway
      (measured from trim with the Theorem 2 PFTC).

    Why Euler phi up to 70 deg, not the wing line: near the vertical a yaw rate tilts the wing
    line (its downward component changes at r sin theta + p cos theta cos phi), which a hold of
    the wing line alone meets with a roll of vanishing effect; Euler phi's rate holds the yaw
    term amplified by tan theta, so holding it rolls against the yaw (p = -r tan theta).
    Measured on Scenario 2, Theorem 2 6-DOF PFTC, F = I / the F of seed 3 (largest |Euler phi|
    while theta < 80 deg; largest wing-line bank; a working surface saturated?):

    | bank held | phi | wing-line bank | saturated |
    |---|---|---|---|
    | wing_bank | 11.8 / 21.4 deg | 8.8 / 11.4 deg | yes / yes (the sign flip at theta 87 deg) |
    | wing_bank faded (8 deg) | 11.8 / 21.4 deg | 7.9 / 9.2 deg | no / no |
    | this, Euler to 65 deg | 8.0 / 8.1 deg | 4.2 / 9.9 deg | no / no |
    | this, Euler to 70 deg | 6.9 / 5.8 deg | 5.1 / 8.7 deg | no / no |
    | this, Euler to 75 deg | 5.7 / 5.8 deg | 7.9 / 7.4 deg | no / no, alpha lost after the failure (F = I) |
    | this, Euler to 80 deg | 5.0 / 5.8 deg | 14.8 / 6.3 deg | yes / no |

    Parameters
    ----------
    x : array_like, shape (N, >= 10) or (>= 10,)
        Quaternion states.

    Returns
    -------
    numpy.ndarray, shape (N,)
        The bank (rad), in [-pi/2, pi/2].
    """
    return _held(*_wing_and_belly_down(x))


def loop_bank_from_euler(theta, phi):
    """loop_bank from Euler angles: what a controller computes from a message that carries
    pitch and roll.

    Parameters
    ----------
    theta, phi : float or array_like
        Euler pitch and roll (rad), of one shape.

    Returns
    -------
    numpy.ndarray
        The bank (rad), the shape of theta and phi.

    Examples
    --------
    Euler phi in level flight; faded near knife-edge; 0 for level wings inverted:

    >>> np.round(np.degrees(loop_bank_from_euler(0.0, np.radians([30.0, 85.0, 180.0]))), 2)
    array([30.  , 53.23, -0.  ])
    """
    theta, phi = np.asarray(theta, dtype=float), np.asarray(phi, dtype=float)
    return _held(np.cos(theta) * np.sin(phi), np.cos(theta) * np.cos(phi))


def altitude(x):
    """The altitude -z_D (m) of quaternion states (N, 13) or (13,): an (N,) array."""
    return -np.atleast_2d(x)[:, Z_D]


def flight_path_angle(x):
    """The climb angle gamma = asin(-z_D' / V) of quaternion states.

    Parameters
    ----------
    x : array_like, shape (N, >= 10) or (>= 10,)
        Quaternion states.

    Returns
    -------
    numpy.ndarray, shape (N,)
        gamma (rad), positive climbing.

    Examples
    --------
    Wings level, pitch 10 deg, alpha 2 deg: gamma = theta - alpha.

    >>> x = np.zeros(12)
    >>> x[0], x[1], x[7] = 150.0, np.radians(2.0), np.radians(10.0)
    >>> np.round(np.degrees(flight_path_angle(to_quaternion_state(x))), 6)
    array([8.])
    """
    x = np.atleast_2d(x)
    R = _dcm(*(x[:, i] for i in range(6, 10)))
    V, a, b = x[:, 0], x[:, 1], x[:, 2]
    vel = np.stack([V * np.cos(a) * np.cos(b), V * np.sin(b), V * np.sin(a) * np.cos(b)], axis=1)
    down = np.einsum('nj,nj->n', R[:, 2], vel)
    return np.arcsin(np.clip(-down / V, -1.0, 1.0))


# --- the closed-loop plant ----------------------------------------------------------------------

@dataclass(frozen=True)
class Autothrottle:
    """Speed hold by the throttle: throttle = tss_trim + k_p (V_ref - V) + k_i xi,
    xi' = V_ref - V (V_ref the trim speed), the throttle limited to [0, max_throttle]; while
    the throttle is at a limit and the error would drive it further, xi is held (conditional
    integration, no wind-up). Gains in 1/(m/s) and 1/m.

    Parameters
    ----------
    k_p : float
        Proportional gain (throttle fraction per m/s), finite, >= 0.
    k_i : float
        Integral gain (throttle fraction per m), finite, >= 0.
    max_throttle : float
        The throttle's upper limit, in (0, 1].

    Raises
    ------
    ValueError
        For a gain or limit outside those ranges, naming it.
    """

    k_p: float = 0.05
    k_i: float = 0.01
    max_throttle: float = 0.78     # the thrust01 table's dry range (tss < 0.78)

    def __post_init__(self):
        for name in ('k_p', 'k_i', 'max_throttle'):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f'autothrottle {name} must be a finite number >= 0, got {v!r}')
        if not 0 < self.max_throttle <= 1:
            raise ValueError(f'autothrottle max_throttle must be in (0, 1], got {self.max_throttle!r}')


#: What the 6-DOF plant can report to a controller (see SixDofAircraft.measure).
MEASURABLE = ('alpha', 'beta', 'p', 'q', 'r', 'phi', 'V')


class SixDofAircraft:
    """The 6-DOF as the closed-loop simulator's plant, around a trim.

    The simulator's input is the six surface deflections as perturbations from the trim ones
    (what the controller commands and the actuators deliver; l * delta under a fault); the plant
    adds the trim deflections and holds the rudder at trim. The throttle stays at trim, or, with
    an Autothrottle, holds the trim speed; its integrator is the state's last entry.

    State (n_states = 13, or 14 with the autothrottle): the model's quaternion state, then xi.
    measure() gives the `measured` signals as perturbations from trim: by default
    [alpha - alpha_trim, beta, p, q, r], what the paper's controllers were designed on; 'phi' is
    the bank the 6-DOF PFTC holds (loop_bank), 'V' the airspeed minus the trim speed.

    Parameters
    ----------
    model : SixDofAdmire
    trim : Trim, optional
        The trim flown about (None: model.trim()).
    uncertainty : admire_sim_ros.scenario.Uncertainty, optional
        D, E1, E2 of the paper's D F (E1 y + E2 u), for runs with an F.
    autothrottle : Autothrottle, optional
        None: the throttle stays at trim.
    measured : sequence of str
        The signals measure() gives, distinct names of MEASURABLE starting with alpha, beta.

    Attributes
    ----------
    n_states : int
        13, or 14 with the autothrottle.
    alpha_trim, V_trim : float
        The trim's alpha (rad) and airspeed (m/s).

    Raises
    ------
    ValueError
        For `measured` not of that form.
    """

    state_names = STATE_NAMES

    def __init__(self, model: SixDofAdmire, trim: Trim | None = None, uncertainty=None, *,
                 autothrottle: Autothrottle | None = None,
                 measured=('alpha', 'beta', 'p', 'q', 'r')):
        self.model = model
        self.trim = trim or model.trim()
        self.autothrottle = autothrottle
        self.n_states = len(STATE_NAMES) + (autothrottle is not None)
        if autothrottle is not None:
            self.state_names = STATE_NAMES + ('xi_V',)
        measured = tuple(measured)
        if measured[:2] != ('alpha', 'beta') or set(measured) - set(MEASURABLE) or \
                len(set(measured)) != len(measured):
            raise ValueError(f'measured must start with alpha, beta and list distinct names of '
                             f'{list(MEASURABLE)}, got {list(measured)}')
        self.measured = measured
        self.alpha_trim = float(self.trim.x[1])
        self.V_trim = float(self.trim.x[0])
        self.uncertainty = uncertainty
        if uncertainty is not None:
            self._D = np.asarray(uncertainty.D, dtype=float)
            self._E1 = np.asarray(uncertainty.E1, dtype=float)
            self._E2 = np.asarray(uncertainty.E2, dtype=float)

    def initial_state(self, n: int) -> np.ndarray:
        """The trim as the state of n runs, (n, n_states): the integrator, if any, at 0."""
        x = to_quaternion_state(self.trim.x)[0]
        if self.autothrottle is not None:
            x = np.append(x, 0.0)
        return np.repeat(x[None], n, axis=0)

    def throttle(self, x):
        """The throttle of states x, and the autothrottle integrator's rate.

        Parameters
        ----------
        x : numpy.ndarray, shape (N, n_states)

        Returns
        -------
        throttle, xi_dot : numpy.ndarray, shape (N,)
            The autothrottle's law (Autothrottle) and xi' (m/s; 0 while held at a limit), or
            the trim throttle and 0 without one.
        """
        tss = self.trim.u[7]
        if self.autothrottle is None:
            return np.full(x.shape[0], tss), np.zeros(x.shape[0])
        at = self.autothrottle
        e = self.V_trim - x[:, 0]
        raw = tss + at.k_p * e + at.k_i * x[:, -1]
        th = np.clip(raw, 0.0, at.max_throttle)
        held = ((raw > at.max_throttle) & (e > 0)) | ((raw < 0.0) & (e < 0))
        return th, np.where(held, 0.0, e)

    def derivative(self, x, u, F=None, gust=None):
        """x_dot for perturbation deflections u (N, 6). With an uncertainty and F, the paper's
        D F (E1 y + E2 u) is added to the derivatives of [alpha, beta, p, q, r] (y those five
        perturbations). gust (N, 6): SixDofAdmire.derivative's. The domain is not checked
        here (the simulator checks it, outside_domain).

        Parameters
        ----------
        x : numpy.ndarray, shape (N, n_states)
        u : numpy.ndarray, shape (N, 6)
            The delivered deflections, perturbations from the trim ones (rad).
        F : numpy.ndarray, shape (N, p, q), optional
            The uncertainty's realisation per run.
        gust : numpy.ndarray, shape (N, 6), optional

        Returns
        -------
        numpy.ndarray, shape (N, n_states)

        Raises
        ------
        ValueError
            For an F given to a plant without an uncertainty.
        """
        absolute = np.repeat(self.trim.u[None], x.shape[0], axis=0)
        absolute[:, :6] += u
        th, xi_dot = self.throttle(x)
        absolute[:, 7] = th
        n = len(STATE_NAMES)
        dx = self.model.derivative(x[:, :n], absolute, check=False, gust=gust)
        if F is not None:
            if self.uncertainty is None:
                raise ValueError('an uncertainty realisation F was given but the plant has none')
            y5 = x[:, 1:6].copy()
            y5[:, 0] -= self.alpha_trim
            w = y5 @ self._E1.T + u @ self._E2.T
            dx[:, 1:6] += np.einsum('ij,nj->ni', self._D, np.einsum('njk,nk->nj', F, w))
        if self.autothrottle is not None:
            dx = np.concatenate([dx, xi_dot[:, None]], axis=1)
        return dx

    def measure(self, x):
        """The `measured` signals of states x, perturbations from trim.

        Parameters
        ----------
        x : numpy.ndarray, shape (N, n_states)

        Returns
        -------
        numpy.ndarray, shape (N, len(measured))
            rad, rad/s; m/s for 'V'.
        """
        cols = []
        for name in self.measured:
            if name == 'alpha':
                cols.append(x[:, 1] - self.alpha_trim)
            elif name == 'phi':
                cols.append(loop_bank(x))
            elif name == 'V':
                cols.append(x[:, 0] - self.V_trim)
            else:
                cols.append(x[:, STATE_NAMES.index(name)])
        return np.stack(cols, axis=1)

    def outside_domain(self, x):
        """SixDofAdmire.outside_domain of states (N, n_states): (N,) bool."""
        return self.model.outside_domain(x[:, :len(STATE_NAMES)])

    def domain_reason(self, x_row) -> str:
        """SixDofAdmire.domain_reason of a state (n_states,)."""
        return self.model.domain_reason(x_row[:len(STATE_NAMES)])
