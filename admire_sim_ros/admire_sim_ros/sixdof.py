"""Nonlinear flat-earth 6-DOF ADMIRE near Mach 0.45 / 3000 m, from config/admire/aero_schedule.json.

State (SI, radians; REP 103 body axes x forward, y right, z down; NED position):

    x = [V, alpha, beta, p, q, r, psi, theta, phi, x_N, y_E, z_D]      (z_D = -altitude)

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
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.optimize

from .linear_model import ALPHA_RANGE, BETA_LIMIT, RATE_LIMIT

STATE_NAMES = ('V', 'alpha', 'beta', 'p', 'q', 'r', 'psi', 'theta', 'phi', 'x_N', 'y_E', 'z_D')
INPUT_NAMES = ('RC', 'LC', 'ROE', 'RIE', 'LIE', 'LOE', 'rudder', 'throttle')
COEFFS = ('CX', 'CY', 'CZ', 'Cl', 'Cm', 'Cn')
_SURFACE_KEYS = ('drc', 'dlc', 'droe', 'drie', 'dlie', 'dloe', 'dr')
TANGENT_ZONE = math.radians(0.25)
ALTITUDE_RANGE = (0.0, 11000.0)      # m: the ISA troposphere the atmosphere model covers


class OutOfDomain(ValueError):
    """A state outside what the aerodynamic data cover."""


def isa(h):
    """The C model's ISA troposphere: (rho kg/m^3, speed of sound m/s) at altitude h (m)."""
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
    """A trimmed flight condition: state x (12,) and absolute inputs u (8,)."""

    x: np.ndarray
    u: np.ndarray
    cost: float
    xdot: np.ndarray


class SixDofAdmire:
    """The 6-DOF model; `derivative` is vectorised over a batch of states and inputs."""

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

    # --- the model ---------------------------------------------------------------------------

    def _interp(self, tab, alpha):
        """Linear interpolation in alpha of (..., nodes) tables at (N,) alphas: (N, ...)."""
        i = np.clip(np.searchsorted(self.nodes, alpha) - 1, 0, len(self.nodes) - 2)
        w = ((alpha - self.nodes[i]) / (self.nodes[i + 1] - self.nodes[i]))
        lo, hi = np.take(tab, i, axis=-1), np.take(tab, i + 1, axis=-1)   # (..., N)
        out = lo + (hi - lo) * w
        return np.moveaxis(out, -1, 0)

    def coefficients(self, V, alpha, beta, p, q, r, delta):
        """(N, 6) coefficients [CX, CY, CZ, Cl, Cm, Cn] for (N,) states and (N, 7) surfaces."""
        vars_ = np.stack([beta, np.abs(beta), p * self.b / (2 * V), q * self.c / (2 * V),
                          r * self.b / (2 * V)], axis=1)                  # (N, 5)
        C = self.static(alpha)
        C = C + np.einsum('nj,njk->nk', vars_, self._interp(self.state_tables, alpha))
        surf = self._interp(self.surface_tables, alpha)                    # (N, 7, 6)
        return C + np.einsum('nj,njk->nk', delta - self.delta_trim, surf)

    def outside_domain(self, x):
        """(N,) bool: where a state leaves the data's domain (or is not finite)."""
        with np.errstate(invalid='ignore'):
            ok = (np.all(np.isfinite(x), axis=1) & (x[:, 0] > 0)
                  & (x[:, 1] >= ALPHA_RANGE[0]) & (x[:, 1] <= ALPHA_RANGE[1])
                  & (np.abs(x[:, 2]) <= BETA_LIMIT)
                  & np.all(np.abs(x[:, 3:6]) <= RATE_LIMIT, axis=1)
                  & (-x[:, 11] >= ALTITUDE_RANGE[0]) & (-x[:, 11] <= ALTITUDE_RANGE[1]))
        return ~ok

    def domain_reason(self, x_row) -> str:
        if not np.all(np.isfinite(x_row)):
            return 'non-finite state'
        if x_row[0] <= 0:
            return f'airspeed {x_row[0]:.1f} m/s <= 0'
        if not ALPHA_RANGE[0] <= x_row[1] <= ALPHA_RANGE[1]:
            return f'alpha {math.degrees(x_row[1]):.1f} deg outside -4 ... 20 deg'
        if abs(x_row[2]) > BETA_LIMIT:
            return f'beta {math.degrees(x_row[2]):.1f} deg beyond +-20 deg'
        if not ALTITUDE_RANGE[0] <= -x_row[11] <= ALTITUDE_RANGE[1]:
            return f'altitude {-x_row[11]:.0f} m outside the ISA troposphere 0 ... 11000 m'
        i = int(np.argmax(np.abs(x_row[3:6])))
        return f'{STATE_NAMES[3 + i]} {x_row[3 + i]:.2f} rad/s beyond +-{RATE_LIMIT} rad/s'

    def derivative(self, x, u, check=True):
        """x_dot for states x (N, 12) or (12,) and absolute inputs u (N, 8) or (8,)."""
        single = np.ndim(x) == 1
        x, u = np.atleast_2d(np.asarray(x, dtype=float)), np.atleast_2d(np.asarray(u, dtype=float))
        if check:
            bad = self.outside_domain(x)
            if np.any(bad):
                j = int(np.flatnonzero(bad)[0])
                raise OutOfDomain(f'6-DOF state {j} outside the model domain: '
                                  f'{self.domain_reason(x[j])} (data cover alpha -4 ... 20 deg)')
        V, alpha, beta, p, q, r, psi, theta, phi = (x[:, i] for i in range(9))
        # a run leaving the domain is stopped by the caller; intermediate RK stages may overflow
        with np.errstate(invalid='ignore', over='ignore'):
            return self._derivative(x, u, V, alpha, beta, p, q, r, psi, theta, phi, single)

    def _derivative(self, x, u, V, alpha, beta, p, q, r, psi, theta, phi, single):
        rho, a = isa(-x[:, 11])
        qbar = 0.5 * rho * V**2
        C = self.coefficients(V, alpha, beta, p, q, r, u[:, :7])
        Xa, Ya, Za = (qbar * self.S * C[:, i] for i in range(3))
        ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
        uu, vv, ww = V * ca * cb, V * sb, V * sa * cb
        T = self.T_trim + self.dT_dM * (uu / a - self.Mxb_trim) + self.dT_dtss * (u[:, 7] - self.tss_trim)
        # moments about the CG: aerodynamic moments moved from the reference point, thrust line
        L = qbar * self.S * self.b * C[:, 3] - self.z_ref * Ya
        M = qbar * self.S * self.c * C[:, 4] + self.z_ref * Xa + self.z_eng * T
        N = qbar * self.S * self.b * C[:, 5]
        g, m = self.g, self.m
        st, ct, sp, cp = np.sin(theta), np.cos(theta), np.sin(phi), np.cos(phi)
        u_dot = r * vv - q * ww - g * st + (Xa + T) / m
        v_dot = p * ww - r * uu + g * ct * sp + Ya / m
        w_dot = q * uu - p * vv + g * ct * cp + Za / m
        V_dot = (uu * u_dot + vv * v_dot + ww * w_dot) / V
        alpha_dot = (uu * w_dot - ww * u_dot) / (uu**2 + ww**2)
        beta_dot = (V * v_dot - vv * V_dot) / (V**2 * cb)
        Ix, Iy, Iz, Ixz = self.Ix, self.Iy, self.Iz, self.Ixz
        G = Ix * Iz - Ixz**2
        p_dot = (((Iy - Iz) * Iz - Ixz**2) * q * r + (Ix - Iy + Iz) * Ixz * p * q + Iz * L + Ixz * N) / G
        q_dot = ((Iz - Ix) * p * r - Ixz * (p**2 - r**2) + M) / Iy
        r_dot = ((Ix * (Ix - Iy) + Ixz**2) * p * q - (Ix - Iy + Iz) * Ixz * q * r + Ixz * L + Ix * N) / G
        psi_dot = (q * sp + r * cp) / ct
        theta_dot = q * cp - r * sp
        phi_dot = p + np.tan(theta) * (q * sp + r * cp)
        cs, ss = np.cos(psi), np.sin(psi)
        # body -> NED (yaw-pitch-roll)
        xN = ct * cs * uu + (sp * st * cs - cp * ss) * vv + (cp * st * cs + sp * ss) * ww
        yE = ct * ss * uu + (sp * st * ss + cp * cs) * vv + (cp * st * ss - sp * cs) * ww
        zD = -st * uu + sp * ct * vv + cp * ct * ww
        out = np.stack([V_dot, alpha_dot, beta_dot, p_dot, q_dot, r_dot, psi_dot, theta_dot,
                        phi_dot, xN, yE, zD], axis=1)
        return out[0] if single else out

    # --- trim and linearisation --------------------------------------------------------------

    def selector_inputs(self, k, throttle=None):
        """Absolute inputs on the FCS pitch selector line for selector variable k (rad)."""
        s = self.selector
        canard = s['canard_offset_rad'] + s['canard_per_k'] * k
        elevon = s['elevon_offset_rad'] + s['elevon_per_k'] * k
        return np.array([canard, canard, elevon, elevon, elevon, elevon, 0.0,
                         self.tss_trim if throttle is None else throttle])

    def level_state(self, alpha, V=None, h=None):
        """Straight and level: theta = alpha, wings level, no rates, heading north."""
        x = np.zeros(12)
        x[0] = self.V_trim if V is None else V
        x[1] = x[7] = alpha
        x[11] = -(self.h_trim if h is None else h)
        return x

    def trim_cost(self, alpha, k):
        """ADMIRE's trim cost (admc_cost_sl): 0.1 CD^2 + 14 alpha_dot^2 + 22 q_dot^2
        + 1e-6 Ztot^2 + 10 q^2 + 1e-6 Mtot^2, with Ztot the body-z force (aero + gravity, N) and
        Mtot the pitching moment about the CG (N m); q = 0 in level flight."""
        x, u = self.level_state(alpha), self.selector_inputs(k)
        xd = self.derivative(x, u)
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
        k 0); speed not trimmed (V_dot != 0)."""
        res = scipy.optimize.minimize(lambda z: self.trim_cost(z[0], z[1]),
                                      x0=[math.radians(3.0), 0.0], method='Nelder-Mead',
                                      options={'xatol': 1e-12, 'fatol': 1e-20, 'maxiter': 20000,
                                               'maxfev': 40000})
        alpha, k = res.x
        x, u = self.level_state(alpha), self.selector_inputs(k)
        return Trim(x=x, u=u, cost=float(res.fun), xdot=self.derivative(x, u))

    def linearise(self, trim: Trim, state_step=1e-3, input_step=0.1):
        """One-sided Jacobians (12 x 12, 12 x 8) at a trim, ADMIRE's linmod recipe."""
        f0 = self.derivative(trim.x, trim.u)
        A = np.empty((12, 12))
        B = np.empty((12, 8))
        for i in range(12):
            x = trim.x.copy()
            x[i] += state_step
            A[:, i] = (self.derivative(x, trim.u) - f0) / state_step
        for j in range(8):
            u = trim.u.copy()
            u[j] += input_step
            B[:, j] = (self.derivative(trim.x, u) - f0) / input_step
        return A, B


REDUCED = (1, 2, 3, 4, 5)      # alpha, beta, p, q, r in the 12-state vector


def reduced(A, B):
    """The [alpha, beta, p, q, r] x [RC ... LOE] block of a 12-state linearisation."""
    return A[np.ix_(REDUCED, REDUCED)], B[np.ix_(REDUCED, range(6))]


class SixDofAircraft:
    """The 6-DOF as the closed-loop simulator's plant, around a trim.

    The simulator's input is the six surface deflections as perturbations from the trim ones
    (what the controller commands and the actuators deliver; l * delta under a fault); the plant
    adds the trim deflections and holds rudder and throttle at trim. measure() gives
    [alpha - alpha_trim, beta, p, q, r], what the controller was designed on.
    """

    state_names = STATE_NAMES

    def __init__(self, model: SixDofAdmire, trim: Trim | None = None, uncertainty=None):
        self.model = model
        self.trim = trim or model.trim()
        self.n_states = 12
        self.alpha_trim = float(self.trim.x[1])
        self.uncertainty = uncertainty
        if uncertainty is not None:
            self._D = np.asarray(uncertainty.D, dtype=float)
            self._E1 = np.asarray(uncertainty.E1, dtype=float)
            self._E2 = np.asarray(uncertainty.E2, dtype=float)

    def initial_state(self, n: int) -> np.ndarray:
        return np.repeat(self.trim.x[None], n, axis=0)

    def derivative(self, x, u, F=None):
        """x_dot for perturbation deflections u (N, 6). With an uncertainty and F, the paper's
        D F (E1 y + E2 u) is added to the derivatives of [alpha, beta, p, q, r], y = measure(x)."""
        absolute = np.repeat(self.trim.u[None], x.shape[0], axis=0)
        absolute[:, :6] += u
        dx = self.model.derivative(x, absolute, check=False)
        if F is not None:
            if self.uncertainty is None:
                raise ValueError('an uncertainty realisation F was given but the plant has none')
            w = self.measure(x) @ self._E1.T + u @ self._E2.T
            dx[:, 1:6] += np.einsum('ij,nj->ni', self._D, np.einsum('njk,nk->nj', F, w))
        return dx

    def measure(self, x):
        y = x[:, 1:6].copy()
        y[:, 0] -= self.alpha_trim
        return y

    def outside_domain(self, x):
        return self.model.outside_domain(x)

    def domain_reason(self, x_row) -> str:
        return self.model.domain_reason(x_row)
