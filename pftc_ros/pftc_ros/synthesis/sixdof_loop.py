"""The 6-DOF PFTC loop: the paper's Theorem 1 / Theorem 2 PFTC designed on a model linearised
from the nonlinear 6-DOF, with the bank held and an autothrottle, and its certificate.

Why not the paper's 5-state loop: its model has no bank angle, pitch angle or speed, so its
steady state for alpha +5 deg / beta +1 deg is a steady roll (p = -0.15 rad/s) and a pull-up;
on the 6-DOF the roll rolls the aircraft over. The loop here:

    design model   x = [alpha, beta, p, q, r, phi] (config/admire/admire_sixdof_design.json,
                   admire-linearise --design-model), u = the six surfaces, faults on them
    integrated     e = [alpha_ref - alpha, 0 - phi]: alpha tracked, the wings held level
    sideslip       a set-point, not an integrator: u = K_e xi + K_x (x - R_x y_r), R_x putting
                   c beta_ref on the beta entry, c = 1 / (the normal vertex's steady-state beta
                   per unit set-point), so that beta_ref is reached in the normal case; the
                   set-point through a 0.3 s lag and a bounded trim (TRIM, per design). An
                   integrator on beta is what rolls the aircraft over once the elevons are out:
                   with only the canards no deflection balances the roll and yaw moments of a
                   steady sideslip (differential canard gives them in one fixed ratio; with
                   the rudder as well 1 deg needs about 55 deg: sideslip_requirement), so level
                   wings and beta = 1 deg cannot both hold; the loop keeps the wings level and
                   lets beta go.
    speed          the Autothrottle (admire_sim_ros.aircraft.sixdof), a PI on airspeed, part of the
                   plant the PFTC sees
    bank measured  as sixdof.loop_bank: Euler phi up to 70 deg of pitch, the wing line's
                   tilt with a bounded gain nearer the vertical (so that a pull through the
                   vertical asks for no roll), faded through 0 where the belly passes the
                   horizontal, where the sign flips

Certificate of the loop as flown (certify_loop): the linearisation of the 6-DOF in [V, alpha,
beta, p, q, r, phi] plus the autothrottle integrator and the PFTC's integrators, closed with
K and the autothrottle, at every fault vertex and at random points of the hull: all
eigenvalues in the left half-plane. theta, psi and position are not fed back (the aircraft
flies the loop alpha asks for); they are outputs, not modes of the regulated loop.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from admire_sim_ros.aircraft.linear_model import LinearModel, load_model
from admire_sim_ros.aircraft.sixdof import (
    EULER_STATE_NAMES,
    Autothrottle,
    SixDofAdmire,
    SixDofAircraft,
    altitude,
    euler_angles,
    flight_path_angle,
    wing_bank,
)
from pftc_ros.control_law import LoopStructure
from pftc_ros.synthesis.augmented import augment

#: The 6-DOF PFTC's design model, relative to the config folder.
DESIGN_MODEL_FILE = Path('admire') / 'admire_sixdof_design.json'
#: The autothrottle flown with the 6-DOF PFTC, Autothrottle's defaults (the plant node's too):
#: k_p 0.05 per m/s, k_i 0.01 per m (throttle fraction); with dT/dtss = 55.4 kN and m = 9100 kg
#: the speed loop's poles are near -0.19 +- 0.16j 1/s (time constant about 5 s), slower than
#: the PFTC's (decay > 0.65 1/s).
AUTOTHROTTLE = Autothrottle()
#: The scenario's references (alpha, beta) -> the integrated outputs (alpha, phi).
REFERENCE_MATRIX = np.array([[1.0, 0.0], [0.0, 0.0]])


def is_sixdof_design(model: LinearModel) -> bool:
    """Whether a design model is the 6-DOF PFTC's: its states include the bank phi.

    Parameters
    ----------
    model : LinearModel

    Returns
    -------
    bool
    """
    return 'phi' in model.state_names


def load_design_model(config_dir) -> LinearModel:
    """The 6-DOF PFTC's design model, DESIGN_MODEL_FILE under the config folder.

    Parameters
    ----------
    config_dir : str or pathlib.Path
        The config folder (the repository's config/).

    Returns
    -------
    LinearModel
        x = [alpha, beta, p, q, r, phi], u the six surfaces, y = [alpha, phi].

    Raises
    ------
    admire_sim_ros.aircraft.linear_model.ModelError
        For a missing or malformed file, naming it.
    """
    return load_model(Path(config_dir) / DESIGN_MODEL_FILE)


#: Time constant of the sideslip set-point's lag (s): a 1 deg step through K_x alone would
#: command about 40 deg of surface at once.
SETPOINT_TIME = 0.3


#: The set-point trim (LoopStructure), the default of a 6-DOF design (its config's
#: loop.trim, kept in the gains file as setpoint_trim): rate (1/s), authority (fraction of the
#: set-point, below 1 so the set-point never vanishes or reverses) and band (the trim
#: integrates only while beta is within band x its reference of it; null: always). So it trims
#: the model's error and stops, not winds up, where the reference is out of reach, as beta
#: with the elevons out. The design model's set-point leaves beta about 6 % short on the 6-DOF
#: (at alpha 8.7 deg its lateral derivatives are not those at trim); the default trim removes
#: that within 3 s. Theorem 2's design gives it the authority the paper's uncertainty needs
#: (config/design/sixdof/theorem2.yaml).
TRIM = {'rate_per_s': 1.0, 'limit': 0.1, 'band': None}


def setpoint_trim(settings=None) -> dict:
    """The set-point trim settings of a design config's loop.trim or a gains file's
    setpoint_trim, checked, with TRIM's values for the keys not given.

    Parameters
    ----------
    settings : dict, optional
        Any of rate_per_s (1/s, finite, >= 0), limit (a fraction of the set-point, in [0, 1))
        and band (a fraction of the reference, > 0, or None for no band); None (a gains file
        without the field) gives TRIM.

    Returns
    -------
    dict
        rate_per_s, limit and band, as floats (band None for no band).

    Raises
    ------
    ValueError
        For settings that are not a mapping of those keys, or a value outside what is
        accepted; the message names the key, what is expected and what was given.

    Examples
    --------
    >>> setpoint_trim()
    {'rate_per_s': 1.0, 'limit': 0.1, 'band': None}
    >>> setpoint_trim({'rate_per_s': 2})
    {'rate_per_s': 2.0, 'limit': 0.1, 'band': None}
    >>> setpoint_trim({'limit': 1.5})
    Traceback (most recent call last):
    ...
    ValueError: set-point trim limit: expected a number >= 0 and < 1 (a fraction of the set-point), got 1.5
    """
    if settings is None:
        return dict(TRIM)
    if not isinstance(settings, dict) or set(settings) - set(TRIM):
        raise ValueError(f'the set-point trim must be a mapping of {sorted(TRIM)}, got '
                         f'{settings!r}')
    out = dict(TRIM, **settings)
    accepted = {'rate_per_s': ('a finite number >= 0 (1/s)', lambda v: v >= 0),
                'limit': ('a number >= 0 and < 1 (a fraction of the set-point)',
                          lambda v: 0 <= v < 1),
                'band': ('a number > 0 (a fraction of the reference) or null (no band)',
                         lambda v: v > 0)}
    for k, v in out.items():
        if k == 'band' and v is None:
            continue
        what, ok = accepted[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                or not ok(v):
            raise ValueError(f'set-point trim {k}: expected {what}, got {v!r}')
        out[k] = float(v)
    return out


#: The 6-DOF PFTC runs without back-calculation anti-windup: after the elevon outage the dead
#: elevons' commands go beyond the limit (harmless: they have no effect), and K_e^+ would
#: pass that excess into the alpha integrator and bleed it (measured on Scenario 1: alpha
#: 4.61 deg at 20 s with it, 4.83 without). The working surfaces stay inside their limits.
ANTI_WINDUP = 'none'


def loop_structure(model: LinearModel, K, setpoint_time: float = SETPOINT_TIME,
                   trim: dict | None = None) -> LoopStructure:
    """The loop structure of a 6-DOF PFTC (module docstring): C, R_e, R_x and its set-point.

    C is the design model's output matrix (alpha and phi integrated), R_e = REFERENCE_MATRIX
    (alpha_ref to alpha's integrator, nothing to phi's), R_x the beta set-point c beta_ref on
    the beta entry, c = 1 / (the normal vertex's steady-state beta per unit set-point, closed
    with K on the design model).

    Parameters
    ----------
    model : LinearModel
        The design model (states include beta; outputs alpha, phi).
    K : array_like, shape (6, h + n)
        The gain on [xi; x] (h integrated outputs, n design states).
    setpoint_time : float
        The time constant of the set-point's lag (s).
    trim : dict, optional
        The set-point trim settings (setpoint_trim; None: TRIM).

    Returns
    -------
    pftc_ros.control_law.LoopStructure

    Raises
    ------
    ValueError
        When K cannot steer beta in the normal case (its steady-state beta per unit set-point
        within 1e-3 of 0), or for trim settings setpoint_trim refuses.
    """
    K = np.asarray(K, dtype=float)
    A_ao, B_ao, _ = augment(model)
    h = model.n_outputs
    ib = model.state_names.index('beta')
    A_cl = A_ao + B_ao @ K
    # steady state for a unit beta set-point: 0 = A_cl x_a - B_ao K_x e_beta
    x_ss = np.linalg.solve(A_cl, B_ao @ K[:, h + ib])
    gain = float(x_ss[h + ib])
    if not abs(gain) > 1e-3:
        raise ValueError(f'the beta set-point has steady-state gain {gain:.3g}: K cannot steer '
                         f'beta in the normal case')
    R_x = np.zeros((model.n_states, 2))
    R_x[ib, 1] = 1.0 / gain
    t = setpoint_trim(trim)
    return LoopStructure(model.C, REFERENCE_MATRIX, R_x, setpoint_time, t['rate_per_s'],
                         t['limit'], math.inf if t['band'] is None else t['band'])


def gains_structure(model: LinearModel, gains) -> LoopStructure:
    """The loop structure of a 6-DOF PFTC gains file: loop_structure of its K and setpoint_trim.

    Parameters
    ----------
    model : LinearModel
        The design model.
    gains : pftc_ros.synthesis.gains.Gains
        A 6-DOF PFTC's gains file, loaded; a file without setpoint_trim flies TRIM.

    Returns
    -------
    pftc_ros.control_law.LoopStructure

    Raises
    ------
    ValueError
        For a setpoint_trim that setpoint_trim refuses, or a K that cannot steer beta.
    """
    return loop_structure(model, gains.K, trim=gains.payload.get('setpoint_trim'))


def sixdof_plant(sixdof: SixDofAdmire, trim=None, uncertainty=None,
                 autothrottle: Autothrottle = AUTOTHROTTLE) -> SixDofAircraft:
    """The 6-DOF as the 6-DOF PFTC's plant: with the autothrottle, measuring the design states.

    Parameters
    ----------
    sixdof : SixDofAdmire
    trim : Trim, optional
        The trim flown about (None: sixdof.trim()).
    uncertainty : admire_sim_ros.scenario.Uncertainty, optional
        For runs with an F (the paper's D F (E1 y + E2 u)).
    autothrottle : Autothrottle

    Returns
    -------
    SixDofAircraft
        Measuring [alpha - alpha_trim, beta, p, q, r, phi] (phi: loop_bank).
    """
    return SixDofAircraft(sixdof, trim, uncertainty, autothrottle=autothrottle,
                          measured=('alpha', 'beta', 'p', 'q', 'r', 'phi'))


def sideslip_requirement(A_12, B_12, effectiveness, beta=math.radians(1.0), rudder=False,
                         turning=False):
    """The largest surface deflection (rad) a steady sideslip `beta` needs, balancing its roll
    and yaw moments with the surfaces of effectiveness > 0 (and the rudder if `rudder`), on the
    linearised 6-DOF in Euler coordinates (the min-norm deflections); inf when none does.

    Straight flight (turning False): wings level and p = q = r = 0; the canards alone cannot
    (differential canard gives roll and yaw in one fixed ratio). turning True also lets the
    aircraft turn steadily: p, r and the bank are free, beta_dot, p_dot, r_dot and phi_dot
    held at 0 (the yaw-rate damping then adds a second ratio; with the canards alone that
    steady state is unique, as differential canard enters no longitudinal equation).

    Parameters
    ----------
    A_12, B_12 : numpy.ndarray, shapes (12, 12), (12, 8)
        The 6-DOF's linearisation at trim in Euler coordinates (SixDofAdmire.linearise).
    effectiveness : array_like, shape (6,)
        The surfaces' effectiveness; those > 0 may deflect.
    beta : float
        The sideslip to hold (rad).
    rudder, turning : bool
        Whether the rudder may deflect too; whether the aircraft may turn (above).

    Returns
    -------
    float
        The largest |deflection| (rad), inf when no deflection balances the sideslip (to 1e-6
        relative).
    """
    ip, ir, ib, iphi = (EULER_STATE_NAMES.index(n) for n in ('p', 'r', 'beta', 'phi'))
    cols = [j for j in range(6) if effectiveness[j] > 0] + ([6] if rudder else [])
    rows = [ip, ir] + ([ib, iphi] if turning else [])
    free = [ip, ir, iphi] if turning else []
    D = B_12[np.ix_(rows, cols)]
    rhs = -A_12[rows, ib] * beta
    # the free states take what they can: the deflections (min-norm) balance the rest
    P = np.eye(len(rows))
    if free:
        F = A_12[np.ix_(rows, free)]
        P -= F @ np.linalg.pinv(F)
    u = np.linalg.lstsq(P @ D, P @ rhs, rcond=None)[0]
    if np.linalg.norm(P @ (D @ u - rhs)) > 1e-6 * np.linalg.norm(rhs):
        return math.inf
    return float(np.max(np.abs(u)))


def loop_matrices(sixdof: SixDofAdmire, trim, model: LinearModel, K, structure: LoopStructure,
                  l, autothrottle: Autothrottle = AUTOTHROTTLE):
    """The loop as flown, linearised: the 6-DOF closed with K, its set-point and the autothrottle.

    The state is [xi (h), V, alpha, beta, p, q, r, phi, xi_V] (perturbations from trim: the
    PFTC's integrators, the 6-DOF's Euler-coordinate states the design model has, with the
    airspeed, and the autothrottle's integrator), x' = A_cl x + B_ref [alpha_ref, beta_ref].

    Parameters
    ----------
    sixdof : SixDofAdmire
    trim : Trim
        The trim linearised about.
    model : LinearModel
        The design model.
    K : numpy.ndarray, shape (6, h + n)
        The PFTC's gain on [xi; design states].
    structure : pftc_ros.control_law.LoopStructure
        Its C, R_e and R_x (loop_structure).
    l : array_like, shape (6,)
        The surfaces' effectiveness.
    autothrottle : Autothrottle

    Returns
    -------
    A_cl : numpy.ndarray, shape (h + n + 2, h + n + 2)
    B_ref : numpy.ndarray, shape (h + n + 2, 2)
        The response to (alpha_ref, beta_ref) (rad).
    """
    A12, B12 = sixdof.linearise(trim)
    names = ('V',) + model.state_names
    idx = [EULER_STATE_NAMES.index(n) for n in names]
    A = A12[np.ix_(idx, idx)]
    Bs = B12[np.ix_(idx, range(6))] @ np.diag(l)
    bth = B12[idx, 7]
    n, h = len(names), model.n_outputs
    N = h + n + 1
    Acl = np.zeros((N, N))
    Bref = np.zeros((N, 2))
    sx = slice(h, h + n)
    design_cols = [h + 1 + i for i in range(model.n_states)]   # design states in the loop state
    # integrators: xi' = R_e y_r - C x_design
    Acl[:h][:, design_cols] = -structure.C
    Bref[:h] = structure.R_e
    # aircraft: A x + B_s l (K_e xi + K_x (x_d - R_x y_r)) + b_th throttle
    Acl[sx, sx] = A
    Acl[sx, :h] += Bs @ K[:, :h]
    Acl[np.ix_(range(h, h + n), design_cols)] += Bs @ K[:, h:]
    Bref[sx] = -Bs @ K[:, h:] @ structure.R_x
    # autothrottle: throttle = -k_p dV + k_i xi_V, xi_V' = -dV
    Acl[sx, h] += -autothrottle.k_p * bth
    Acl[sx, N - 1] += autothrottle.k_i * bth
    Acl[N - 1, h] = -1.0
    return Acl, Bref


def certify_loop(sixdof, trim, model, K, fault_set, structure=None, hull_samples=200, seed=0,
                 autothrottle: Autothrottle = AUTOTHROTTLE) -> dict:
    """The certificate of the loop as flown: its eigenvalues at every vertex and in the hull.

    loop_matrices at every fault vertex and at `hull_samples` random points of the hull
    (Dirichlet weights of the vertices), and each vertex's steady state for alpha_ref 5 deg,
    beta_ref 1 deg; it passes when every largest real part is < 0.

    Parameters
    ----------
    sixdof : SixDofAdmire
    trim : Trim
    model : LinearModel
        The design model.
    K : numpy.ndarray, shape (6, h + n)
    fault_set : pftc_ros.synthesis.faults.FaultSet
        The vertices.
    structure : pftc_ros.control_law.LoopStructure, optional
        None: loop_structure(model, K).
    hull_samples : int
        Random points of the hull (none with a single vertex).
    seed : int
        The hull points' seed.
    autothrottle : Autothrottle

    Returns
    -------
    dict
        vertices (per vertex: name, max_real_eigenvalue (1/s), steady_state_5_1_deg, the
        steady-state perturbations of V (m/s), alpha, beta (rad), p, q, r (rad/s) and phi
        (rad)), hull (samples, max_real_eigenvalue; -inf without samples), passed, failures
        (text, one per unstable vertex or the hull).
    """
    structure = structure or loop_structure(model, K)
    rng = np.random.default_rng(seed)
    out = {'vertices': [], 'passed': True, 'failures': []}
    h = model.n_outputs
    for case in fault_set.cases:
        A, Bref = loop_matrices(sixdof, trim, model, K, structure, case.l, autothrottle)
        eig = float(np.max(np.linalg.eigvals(A).real))
        ss = -np.linalg.solve(A, Bref @ np.radians([5.0, 1.0]))
        names = ('V',) + model.state_names
        steady = {n: float(ss[h + i]) for i, n in enumerate(names)}
        out['vertices'].append({'name': case.name, 'max_real_eigenvalue': eig,
                                'steady_state_5_1_deg': steady})
        if eig >= 0:
            out['passed'] = False
            out['failures'].append(f'vertex {case.name}: loop unstable ({eig:.4g})')
    V = fault_set.vertices()
    worst = -math.inf
    if len(V) > 1:
        for w in rng.dirichlet(np.ones(len(V)), size=hull_samples):
            A, _ = loop_matrices(sixdof, trim, model, K, structure, w @ V, autothrottle)
            worst = max(worst, float(np.max(np.linalg.eigvals(A).real)))
    out['hull'] = {'samples': hull_samples if len(V) > 1 else 0, 'max_real_eigenvalue': worst}
    if worst >= 0:
        out['passed'] = False
        out['failures'].append(f'hull: unstable point ({worst:.4g})')
    return out


# --- flying it ----------------------------------------------------------------------------------

def sixdof_runs(scenario, gains, model: LinearModel, name=None, labels=None):
    """The runs of a 6-DOF PFTC gains file on a scenario, with its loop structure and ANTI_WINDUP.

    Parameters
    ----------
    scenario : admire_sim_ros.scenario.Scenario
    gains : pftc_ros.synthesis.gains.Gains
        A 6-DOF PFTC's gains file, loaded.
    model : LinearModel
        The design model.
    name : str, optional
        The runs' name prefix (None: the gains file's name).
    labels : dict, optional
        Tags for every run; each run's F index is added as F.

    Returns
    -------
    list of pftc_ros.sim.simulate.Run
        One per F realisation of the scenario (one run without uncertainty), named
        '<name>/<scenario>[/<F>]'.

    Raises
    ------
    ValueError
        For a gains file whose loop structure cannot be made (gains_structure).
    """
    from pftc_ros.sim.simulate import Run
    structure = gains_structure(model, gains)
    scenario = scenario.with_changes(anti_windup=ANTI_WINDUP)
    reals = scenario.realisations or (None,)
    runs = []
    for j, real in enumerate(reals):
        tag = name or gains.name
        runs.append(Run(f'{tag}/{scenario.name}' + (f'/{real.name}' if real is not None else ''),
                        scenario, gains.K, realisation=real, labels=dict(labels or {}, F=j),
                        structure=structure))
    return runs


def band_time(t, y, ref, t0, t1, tol=0.05):
    """Seconds after t0 until y stays within tol |ref| of ref up to t1.

    Parameters
    ----------
    t, y : numpy.ndarray, shape (n,)
        Sample times (s) and the signal (rad).
    ref : float
        The reference value (rad).
    t0, t1 : float
        The window [t0, t1) (s).
    tol : float
        The band, a fraction of |ref|.

    Returns
    -------
    float
        The time from t0 to the sample after the last one outside the band (s); 0 if no
        sample of the window is outside, inf if the window's last sample is.

    Examples
    --------
    >>> t = np.arange(0.0, 10.0, 0.1)
    >>> y = 0.1 * (1.0 - np.exp(-t))
    >>> band_time(t, y, 0.1, 0.0, 10.0), band_time(t, y, 0.1, 0.0, 2.0), band_time(t, y, 0.1, 5.0, 10.0)
    (3.0, inf, 0.0)
    """
    sl = (t >= t0) & (t < t1)
    out = np.abs(y[sl] - ref) > tol * abs(ref)
    if not out.any():
        return 0.0
    last = np.flatnonzero(out)[-1]
    if last == out.size - 1:
        return math.inf
    return float(t[sl][last + 1] - t0)


#: The 6-DOF criteria's limits: times into the 5 % band (s), the bound on |beta| after an
#: outage that leaves no surface able to hold a sideslip with level wings (deg), the wings-level
#: bound on |Euler phi| (deg) while |theta| stays below THETA_VERTICAL_DEG, the wing-line bank (deg).
RETURN_S = 3.0
BETA_BOUND_DEG = 1.5
PHI_LIMIT_DEG = 10.0
THETA_VERTICAL_DEG = 80.0


@dataclass(frozen=True)
class Criterion:
    """One 6-DOF criterion of a run: its measured value against its limit.

    Attributes
    ----------
    name : str
    value : float
        The measured value (in `unit`; inf for a time never reached; 0 or 1 for a yes/no
        criterion).
    limit : float
        The largest value for which it holds.
    unit : str
        's', 'deg', or '' for a yes/no criterion.
    holds : bool
        value <= limit (criteria sets it).
    """

    name: str
    value: float
    limit: float
    unit: str
    holds: bool

    def text(self) -> str:
        """The criterion as text: its value, the limit and whether it is met.

        Returns
        -------
        str

        Examples
        --------
        >>> Criterion('alpha failure', 1.25, 3.0, 's', True).text()
        'alpha failure 1.25 s (<= 3 s): met'
        >>> Criterion('beta step', math.inf, 3.0, 's', False).text()
        'beta step never (<= 3 s): not met'
        >>> Criterion('saturated', 0.0, 0.0, '', True).text()
        'saturated: no (met)'
        """
        verdict = 'met' if self.holds else 'not met'
        if not self.unit:                      # a yes/no criterion: 0 holds
            return f'{self.name}: {"yes" if self.value else "no"} ({verdict})'
        value = 'never' if math.isinf(self.value) else f'{self.value:.2f} {self.unit}'
        return f'{self.name} {value} (<= {self.limit:g} {self.unit}): {verdict}'


def sideslip_holdable(A_12, B_12, effectiveness, beta_ref, limit) -> bool:
    """Whether the surfaces of effectiveness > 0 can hold the sideslip beta_ref (rad) with the
    wings level within their deflection limit (rad): sideslip_requirement's straight flight.

    Parameters
    ----------
    A_12, B_12 : numpy.ndarray, shapes (12, 12), (12, 8)
        The 6-DOF's linearisation at trim in Euler coordinates.
    effectiveness : array_like, shape (6,)
    beta_ref : float
        The sideslip reference (rad); 0 needs nothing.
    limit : float
        The surfaces' deflection limit (rad).

    Returns
    -------
    bool
    """
    if beta_ref == 0.0:
        return True
    return sideslip_requirement(A_12, B_12, np.asarray(effectiveness, dtype=float),
                                beta=abs(beta_ref)) <= limit


def holdable_after_failure(result, A_12, B_12) -> bool:
    """sideslip_holdable for a simulated run: the surfaces working at its end, its scenario's
    sideslip reference at its end and deflection limit.

    Parameters
    ----------
    result : pftc_ros.sim.simulate.Result
    A_12, B_12 : numpy.ndarray, shapes (12, 12), (12, 8)
        The 6-DOF's linearisation at trim in Euler coordinates.

    Returns
    -------
    bool
    """
    s = result.run.scenario
    ref = s.reference(np.array([s.duration]))[0]
    return sideslip_holdable(A_12, B_12, result.effectiveness[-1], float(ref[1]),
                             s.actuators.limit)


def criteria(t, y, ref, theta, phi, t_step, t_fail, period, beta_holdable=True,
             saturated_working=False, in_domain=True) -> list:
    """The 6-DOF criteria of one run, each a Criterion, in order:

    alpha step, beta step   seconds from the reference step into the 5 % band, before the
                            failure (<= RETURN_S)
    alpha failure           seconds from the failure back into alpha's band (<= RETURN_S)
    beta failure            where the surfaces left can hold the sideslip with level wings
                            (beta_holdable): seconds back into beta's band (<= RETURN_S);
                            where they cannot (the paper's elevon outage: the canards alone),
                            beta bounded instead: max |beta| after the failure <= BETA_BOUND_DEG
    wings level             max |Euler phi| while |theta| < THETA_VERTICAL_DEG, up to the first
                            time the pitch reaches it (past the vertical phi flips by 180 deg)
    saturated, in domain    0 / 1 against 0 (no working surface commanded beyond its limit;
                            the run stayed in the aerodynamic data's domain)

    Parameters
    ----------
    t, y : numpy.ndarray, shapes (n,), (n, >= 2)
        Sample times (s) and the measured signals [alpha, beta, ...] (rad).
    ref : array_like, shape (2,)
        [alpha_ref, beta_ref] after the step (rad).
    theta, phi : numpy.ndarray
        Euler pitch and roll (rad) of the run's finite states (fewer than n for a run stopped
        out of the domain).
    t_step, t_fail, period : float
        The reference step and the failure time (s; t_fail None without failure); the control
        period (s), the run ending one period after its last sample.
    beta_holdable, saturated_working, in_domain : bool
        Whether the surfaces left can hold the sideslip with level wings (sideslip_holdable),
        whether a working surface was commanded beyond its limit, and whether the run stayed
        in the domain.

    Returns
    -------
    list of Criterion
    """
    t_end = t[-1] + period
    t_f = t_fail if t_fail is not None else t_end
    out = [Criterion('alpha step', band_time(t, y[:, 0], ref[0], t_step, t_f), RETURN_S, 's', False),
           Criterion('beta step', band_time(t, y[:, 1], ref[1], t_step, t_f), RETURN_S, 's', False)]
    if t_fail is not None:
        out.append(Criterion('alpha failure', band_time(t, y[:, 0], ref[0], t_fail, t_end),
                             RETURN_S, 's', False))
        if beta_holdable:
            out.append(Criterion('beta failure', band_time(t, y[:, 1], ref[1], t_fail, t_end),
                                 RETURN_S, 's', False))
        else:
            after = t >= t_fail
            peak = float(np.degrees(np.nanmax(np.abs(y[after, 1])))) if after.any() else 0.0
            out.append(Criterion('|beta| after failure', peak, BETA_BOUND_DEG, 'deg', False))
    high = np.flatnonzero(np.abs(theta) >= math.radians(THETA_VERTICAL_DEG))
    upto = high[0] if high.size else theta.size
    out.append(Criterion('|phi|', float(np.degrees(np.max(np.abs(phi[:upto])))) if upto else 0.0,
                         PHI_LIMIT_DEG, 'deg', False))
    out.append(Criterion('saturated', float(bool(saturated_working)), 0.0, '', False))
    out.append(Criterion('out of domain', float(not in_domain), 0.0, '', False))
    return [Criterion(c.name, c.value, c.limit, c.unit, bool(c.value <= c.limit)) for c in out]


def criteria_line(items) -> str:
    """The criteria after the failure in one line, each with its value and whether it holds.

    Parameters
    ----------
    items : sequence of Criterion
        As criteria gives them; the step criteria are left out.

    Returns
    -------
    str
        'after the failure: ' and each Criterion.text(), separated by '; '.
    """
    shown = [c for c in items if c.name not in ('alpha step', 'beta step')]
    return 'after the failure: ' + '; '.join(c.text() for c in shown)


def acceptance(result, linearisation, scenario=None) -> dict:
    """The 6-DOF criteria of a run (criteria()), with its flight's ranges, for the reports.

    Parameters
    ----------
    result : pftc_ros.sim.simulate.Result
        A run on the 6-DOF; its finite states are judged (all of a run in the domain).
    linearisation : tuple of numpy.ndarray
        The 6-DOF's (A_12, B_12) at trim (SixDofAdmire.linearise), for beta_holdable.
    scenario : Scenario, optional
        The scenario to judge by (None: the run's).

    Returns
    -------
    dict
        alpha_step_s, beta_step_s   s from the reference step into the 5 % band (before the failure)
        alpha_failure_s             the same from the failure (0 without one)
        beta_after_failure_deg, max_beta_failure_deg   beta at the end; max |beta| after the failure
        beta_holdable               the surfaces left can hold the sideslip with level wings
        max_phi_deg                 max |Euler phi| before |theta| first reaches 80 deg
        max_wing_bank_deg           max |wing-line bank| over the whole run
        saturated_working           a working surface (effectiveness > 0) commanded beyond its limit
        in_domain                   the run never left the aerodynamic data's domain
        V_range_mps, theta_range_deg    (min, max) of the airspeed and of the Euler pitch
        altitude_change_m, max_flight_path_deg   last minus first altitude; the largest climb angle
        criteria, passed            the Criterion list; all hold and max_wing_bank_deg <= PHI_LIMIT_DEG
    """
    s = scenario or result.run.scenario
    t, y, x = result.t, result.y, result.x
    ok = np.all(np.isfinite(x), axis=1)
    ref = s.reference(np.array([t[-1]]))[0]
    e = euler_angles(x[ok])
    theta, phi = e[:, 1], e[:, 2]
    working = result.saturated & (result.effectiveness > 0)
    holdable = holdable_after_failure(result, *linearisation)
    items = criteria(t, y, ref, theta, phi, s.step_time, s.failure_time, s.period,
                     holdable, bool(working.any()), result.diverged is None)
    by = {c.name: c.value for c in items}
    after = t[ok] >= (s.failure_time if s.failure_time is not None else math.inf)
    out = {
        'alpha_step_s': by['alpha step'],
        'beta_step_s': by['beta step'],
        'alpha_failure_s': by.get('alpha failure', 0.0),
        'beta_after_failure_deg': float(np.degrees(y[ok][-1, 1])),
        'max_beta_failure_deg': (float(np.degrees(np.max(np.abs(y[ok][after, 1]))))
                                 if after.any() else 0.0),
        'beta_holdable': holdable,
        'max_phi_deg': by['|phi|'],
        'max_wing_bank_deg': float(np.degrees(np.max(np.abs(wing_bank(x[ok]))))),
        'saturated_working': bool(working.any()),
        'in_domain': result.diverged is None,
        'V_range_mps': (float(x[ok, 0].min()), float(x[ok, 0].max())),
        'theta_range_deg': (float(np.degrees(theta.min())), float(np.degrees(theta.max()))),
        'altitude_change_m': float(altitude(x[ok])[-1] - altitude(x[ok])[0]),
        'max_flight_path_deg': float(np.degrees(np.max(flight_path_angle(x[ok])))),
        'criteria': items,
    }
    out['passed'] = all(c.holds for c in items) and out['max_wing_bank_deg'] <= PHI_LIMIT_DEG
    return out
