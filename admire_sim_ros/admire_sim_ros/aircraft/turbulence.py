"""Atmospheric turbulence for the 6-DOF: Dryden continuous turbulence and the discrete 1-cosine gust.

Pure numpy / scipy; SI units throughout (m, s, m/s, rad, rad/s). The standard's own numbers are
in feet and knots and are converted with the named constants FT (m per ft) and KT (m/s per kt).

Frame convention
----------------
The gust vector is ``[u_g, v_g, w_g, p_g, q_g, r_g]``: the velocity of the air relative to the
earth, in the aircraft's body axes (u_g along x forward, v_g along y right, w_g along z down;
m/s), and the rotary gusts about the same body axes (rad/s). The aerodynamics are evaluated with
the air-relative velocity (u - u_g, v - v_g, w - w_g) and the air-relative rates
(p - p_g, q - q_g, r - r_g); `air_relative` does this for (V, alpha, beta, p, q, r) states.
A positive w_g (air moving down) therefore lowers the angle of attack, and a negative u_g (a
head-wind gust) raises the airspeed.

The rotary gusts are the air's equivalent angular velocity from the velocity gradients over the
airframe (frozen field flown through at speed V, d/dx = (1/V) d/dt along the flight path):

    p_g = dw_g/dy,    q_g = -dw_g/dx,    r_g = +dv_g/dx

These are the signs for which "aircraft rate minus gust rate" is the rate relative to the air
(a pitch rate q and a gradient dw_g/dx both change the local vertical airspeed at a station x
ahead of the centre of gravity by -(q + dw_g/dx) x, so q - q_g with q_g = -dw_g/dx). The
standard's spectra fix only the squares of q_g and r_g, and implementations of MIL-F-8785C differ
in these two signs (q_g = +dw_g/dx, r_g = -dv_g/dx is also in use); a sign flips the correlation
of q_g with w_g (of r_g with v_g), not the spectra.

Dryden spectra (MIL-F-8785C section 3.7, Dryden form; MIL-HDBK-1797, Dryden form)
-----------------------------------------------------------------------------------
`psd` returns one-sided power spectral densities in temporal frequency omega (rad/s), so that
sigma^2 = integral from 0 to infinity of Phi(omega) d omega (the standard states them in spatial
frequency Omega = omega / V, rad/m, with the same one-sided normalisation; Phi(omega) =
Phi(Omega) / V). With V the true airspeed, b the wing span, L_i the scale lengths and sigma_i the
intensities:

    Phi_u(w) = sigma_u^2 (2 L_u / (pi V)) / (1 + (L_u w / V)^2)
    Phi_v(w) = sigma_v^2 (L_v / (pi V)) (1 + 3 (L_v w / V)^2) / (1 + (L_v w / V)^2)^2
    Phi_w(w) = sigma_w^2 (L_w / (pi V)) (1 + 3 (L_w w / V)^2) / (1 + (L_w w / V)^2)^2
    Phi_p(w) = (sigma_w^2 / (V L_w)) 0.8 (pi L_w / (4 b))^(1/3) / (1 + (4 b w / (pi V))^2)
    Phi_q(w) = (w / V)^2 / (1 + (4 b w / (pi V))^2) Phi_w(w)
    Phi_r(w) = (w / V)^2 / (1 + (3 b w / (pi V))^2) Phi_v(w)

MIL-HDBK-1797 writes the lateral and vertical forms with 2 L_v and 2 L_w in place of L_v, L_w
(and halves the scale lengths accordingly: L_u = 2 L_v = 2 L_w = 1750 ft); both give the same
spectra. The shaping filters (unit one-sided white noise in, gust out) are

    H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + (L_u / V) s)
    H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) (L_v / V) s) / (1 + (L_v / V) s)^2
    H_w(s) = same as H_v with sigma_w, L_w
    H_p(s) = sigma_w sqrt(0.8 / V) (pi / (4 b))^(1/6) L_w^(-1/3) / (1 + (4 b / (pi V)) s)
    H_q(s) = -(s / V) / (1 + (4 b / (pi V)) s) H_w(s)       (same noise as w_g)
    H_r(s) = +(s / V) / (1 + (3 b / (pi V)) s) H_v(s)       (same noise as v_g)

u_g, v_g, w_g and p_g are driven by four independent white noises.

Intensities and scale lengths (MIL-F-8785C section 3.7 and figure 7; MIL-HDBK-1797)
------------------------------------------------------------------------------------
Medium / high altitude (h >= 2000 ft): isotropic, L_u = L_v = L_w = 1750 ft and
sigma_u = sigma_v = sigma_w from the probability-of-exceedance curves (8785C figure 7): 'light'
is the 1e-2 curve, 'moderate' 1e-3, 'severe' 1e-5, read off the tabulated points (`POE_TABLE`)
by linear interpolation in altitude.

Low altitude (h <= 1000 ft, h in ft): W20 the wind speed 20 ft above the ground, 15 / 30 / 45 kt
for light / moderate / severe,

    L_w = h,   L_u = L_v = h / (0.177 + 0.000823 h)^1.2                 (ft)
    sigma_w = 0.1 W20,   sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4

Between 1000 and 2000 ft each sigma_i and L_i is interpolated linearly in altitude between its
low-altitude value at 1000 ft and its medium/high-altitude value at 2000 ft. The standard defines
the low-altitude components along the mean wind and the vertical; this module applies them along
the body axes, which is exact for wings-level flight along the wind with alpha = beta = 0 and
close for small angles (at 2000 ft and above the field is isotropic and the axes do not matter).

A given sigma (`TurbulenceSpec.sigma_mps`) is sigma_w; sigma_u and sigma_v follow from the
altitude's ratio sigma_u / sigma_w (1 at medium / high altitude), and the scale lengths from the
altitude as above.

Discrete gust (MIL-F-8785C section 3.7)
---------------------------------------
The 1-cosine shape on one body axis, x = V (t - start) the distance flown since the gust's start,
d_m the gust length (the distance over which it builds up) and V_m its amplitude:

    v = (V_m / 2) (1 - cos(pi x / d_m))     for 0 <= x <= 2 d_m, zero elsewhere

so the gust peaks at V_m at x = d_m and dies away again over a second d_m (8785C itself states
the rising half and holds V_m beyond d_m; the full wave used here is that rise and its mirror).

Realisation
-----------
Each filter is a continuous state-space model x' = A x + B n with n white, E[n(t) n(t')] =
pi delta(t - t') (the intensity for which |H(i w)|^2 is the one-sided spectrum). It is
discretised exactly for the period dt: the state transition is e^(A dt) (the zero-order-hold
transition) and the noise entering over one period is a Gaussian vector of covariance
Q_d = integral_0^dt e^(A s) B pi B^T e^(A^T s) ds (Van Loan's method). The sampled filter state
then has the continuous process's statistics at the sample instants: the continuous variance
exactly, and below Nyquist the continuous spectrum plus its (small) aliases. The initial state is
drawn from the stationary distribution, so the record is stationary from t = 0. Per period the
filter advances one step and the output (with any discrete gust evaluated at the period's start)
is held over the period.

Run k of a batch draws from numpy's PCG64 generator seeded with
SeedSequence(seed, spawn_key=(first_run + k,)), the same stream as
SeedSequence(seed).spawn(n)[first_run + k]: a run's gusts do not depend on the batch size (to
rounding: the matrix products of batches of other sizes round differently, ~1e-15 relative).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.linalg import expm, solve_continuous_lyapunov

from admire_sim_ros.checks import number_problem

# --- units and the standard's constants ------------------------------------------------------

FT = 0.3048                         # m per international foot
KT = 1852.0 / 3600.0                # m/s per knot
LOW_ALTITUDE_FT = 1000.0            # at and below: the low-altitude model
HIGH_ALTITUDE_FT = 2000.0           # at and above: the medium / high-altitude model
MIN_ALTITUDE_FT = 10.0              # the low-altitude scale length L_w = h vanishes at the ground
MAX_ALTITUDE_FT = 80000.0           # the top of the probability-of-exceedance table
HIGH_ALTITUDE_SCALE_FT = 1750.0     # L_u = L_v = L_w above 2000 ft (8785C Dryden form)

INTENSITIES = ('none', 'light', 'moderate', 'severe')
CUSTOM = 'custom'                   # the intensity of a spec given by sigma_mps
W20_KT = {'light': 15.0, 'moderate': 30.0, 'severe': 45.0}   # wind at 20 ft, low altitude
EXCEEDANCE = {'light': 1e-2, 'moderate': 1e-3, 'severe': 1e-5}

# MIL-F-8785C figure 7 (Dryden and von Karman), tabulated: turbulence intensity sigma (ft/s)
# against altitude (ft) for each probability of exceedance.
POE_ALTITUDE_FT = (500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0, 55000.0,
                   65000.0, 75000.0, 80000.0)
POE_TABLE = {
    2e-1: (3.2, 2.2, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    1e-1: (4.2, 3.6, 3.3, 1.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    1e-2: (6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0),
    1e-3: (8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0),
    1e-4: (11.8, 13.0, 16.0, 15.1, 11.6, 9.7, 8.1, 8.2, 7.9, 4.9, 3.2, 2.1),
    1e-5: (15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1),
    1e-6: (18.7, 21.5, 28.4, 30.2, 30.7, 31.0, 25.2, 23.1, 17.5, 10.7, 8.4, 7.2),
}

COMPONENTS = ('u', 'v', 'w', 'p', 'q', 'r')
GUST_AXES = ('u', 'v', 'w')
SIGMA_MAX_MPS = 20.0                # accepted sigma_mps (above the 1e-6 curve's 31 ft/s = 9.4 m/s)
GUST_AMPLITUDE_MAX_MPS = 30.0       # accepted |amplitude_mps| (11 deg of alpha at 150 m/s)
GUST_LENGTH_MAX_M = 10000.0         # accepted length_m
NOISE_INTENSITY = math.pi           # E[n(t) n(t')] = pi delta: |H|^2 is then the one-sided PSD


class TurbulenceError(ValueError):
    """A turbulence specification or filter argument outside what the model accepts."""


# --- validation helpers ------------------------------------------------------------------------

def _number(value, where, low=None, high=None, low_open=False, integer=False):
    """`value` as a float (int if `integer`), finite and within the bounds, else TurbulenceError
    naming `where` (checks.number_problem's words)."""
    problem = number_problem(value, low, high, low_open=low_open, integer=integer)
    if problem is not None:
        raise TurbulenceError(f'{where}: {problem}')
    return int(value) if integer else float(value)


def _mapping(d, where, allowed, required=()):
    if not isinstance(d, dict):
        raise TurbulenceError(f'{where}: expected a mapping with keys {", ".join(allowed)}, '
                              f'got {d!r}')
    unknown = sorted(str(k) for k in set(d) - set(allowed))
    if unknown:
        raise TurbulenceError(f'{where}: unknown key(s) {unknown}; accepted: {", ".join(allowed)}')
    missing = [k for k in required if k not in d]
    if missing:
        raise TurbulenceError(f'{where}: missing key(s) {missing}')
    return d


# --- specification -----------------------------------------------------------------------------

@dataclass(frozen=True)
class Gust:
    """One discrete 1-cosine gust on a body axis (see the module docstring).

    Parameters
    ----------
    start_s : float
        Time of the gust's start (s), >= 0.
    length_m : float
        The gust length d_m (m): distance flown from the start to the peak; the gust lasts
        2 d_m / V. In (0, 10000].
    amplitude_mps : float
        The peak V_m (m/s), signed (a head-wind gust on u is negative); |V_m| <= 30.
    axis : str
        'u', 'v' or 'w': the body-axis air-velocity component the gust adds to.

    Raises
    ------
    TurbulenceError
        A field outside the bounds above.

    Examples
    --------
    >>> Gust(start_s=2.0, length_m=120.0, amplitude_mps=5.0, axis='w').axis
    'w'
    """

    start_s: float
    length_m: float
    amplitude_mps: float
    axis: str

    def __post_init__(self):
        _check_gust(self, 'Gust')


def _check_gust(g, where):
    _number(g.start_s, f'{where}.start_s', low=0.0)
    _number(g.length_m, f'{where}.length_m', low=0.0, low_open=True, high=GUST_LENGTH_MAX_M)
    _number(g.amplitude_mps, f'{where}.amplitude_mps', low=-GUST_AMPLITUDE_MAX_MPS,
            high=GUST_AMPLITUDE_MAX_MPS)
    if g.axis not in GUST_AXES:
        raise TurbulenceError(f'{where}.axis: must be one of {", ".join(GUST_AXES)}, '
                              f'got {g.axis!r}')


@dataclass(frozen=True)
class TurbulenceSpec:
    """What turbulence to fly: a Dryden intensity (or sigma), the seed, and discrete gusts.

    Parameters
    ----------
    intensity : str
        'none', 'light', 'moderate' or 'severe' (the standard's intensities at the flight's
        altitude), or 'custom' when `sigma_mps` is given.
    sigma_mps : float or None
        The vertical intensity sigma_w (m/s) in [0, 20], with intensity 'custom'; None otherwise.
    seed : int
        Seed (>= 0) of the runs' noise streams (see the module docstring).
    gusts : tuple of Gust
        Discrete gusts added to the Dryden output.

    Raises
    ------
    TurbulenceError
        An unknown intensity, a sigma without 'custom' (or 'custom' without a sigma), a bad seed
        or a gust that is not a `Gust`.

    Examples
    --------
    >>> TurbulenceSpec('moderate', seed=3).intensity
    'moderate'
    >>> TurbulenceSpec().quiet
    True
    """

    intensity: str = 'none'
    sigma_mps: float | None = None
    seed: int = 0
    gusts: tuple = field(default_factory=tuple)

    def __post_init__(self):
        where = 'TurbulenceSpec'
        if self.intensity not in INTENSITIES + (CUSTOM,):
            raise TurbulenceError(f'{where}.intensity: must be one of '
                                  f'{", ".join(INTENSITIES + (CUSTOM,))}, got {self.intensity!r}')
        if (self.intensity == CUSTOM) != (self.sigma_mps is not None):
            raise TurbulenceError(f'{where}: sigma_mps goes with intensity {CUSTOM!r} and only '
                                  f'with it, got intensity {self.intensity!r}, sigma_mps '
                                  f'{self.sigma_mps!r}')
        if self.sigma_mps is not None:
            object.__setattr__(self, 'sigma_mps', _number(self.sigma_mps, f'{where}.sigma_mps',
                                                          low=0.0, high=SIGMA_MAX_MPS))
        object.__setattr__(self, 'seed', _number(self.seed, f'{where}.seed', low=0, integer=True))
        gusts = tuple(self.gusts)
        for i, g in enumerate(gusts):
            if not isinstance(g, Gust):
                raise TurbulenceError(f'{where}.gusts[{i}]: must be a Gust, got {g!r}')
        object.__setattr__(self, 'gusts', gusts)

    @property
    def continuous(self) -> bool:
        """True when the spec asks for Dryden turbulence (a named intensity or sigma > 0)."""
        return self.intensity in ('light', 'moderate', 'severe') or bool(self.sigma_mps)

    @property
    def quiet(self) -> bool:
        """True when the spec gives nothing but zeros (no turbulence, no gusts)."""
        return not self.continuous and not self.gusts


_SPEC_KEYS = ('intensity', 'sigma_mps', 'seed', 'gusts')
_GUST_KEYS = ('start_s', 'length_m', 'amplitude_mps', 'axis')


def parse_turbulence(d: dict, where: str) -> TurbulenceSpec:
    """Validate a scenario file's turbulence section and return its `TurbulenceSpec`.

    Parameters
    ----------
    d : dict
        The section, with the optional keys ``intensity`` ('none', 'light', 'moderate',
        'severe'; default 'none'), ``sigma_mps`` (sigma_w in m/s, [0, 20], instead of
        intensity), ``seed`` (integer >= 0, default 0) and ``gusts`` (a list of mappings with
        ``start_s`` (s, >= 0), ``length_m`` (d_m in m, (0, 10000]), ``amplitude_mps`` (m/s,
        [-30, 30]) and ``axis`` ('u', 'v' or 'w'), all four required). ``None`` or an empty
        mapping: no turbulence.
    where : str
        The section's place, for the error messages (e.g. ``'scenario.yaml: turbulence'``).

    Returns
    -------
    TurbulenceSpec

    Raises
    ------
    TurbulenceError
        An unknown key, a missing gust key, a value of the wrong kind, non-finite or outside its
        bounds, an unknown intensity or axis, or both intensity and sigma_mps; the message names
        `where`, the field, the value and what is accepted.

    Examples
    --------
    >>> s = parse_turbulence({'intensity': 'moderate', 'seed': 3, 'gusts': [
    ...     {'start_s': 2.0, 'length_m': 120, 'amplitude_mps': 5.0, 'axis': 'w'}]}, 'turbulence')
    >>> s.intensity, s.seed, s.gusts[0].length_m
    ('moderate', 3, 120.0)
    >>> try:
    ...     parse_turbulence({'intensity': 'strong'}, 'turbulence')
    ... except TurbulenceError as e:
    ...     print(e)
    turbulence.intensity: must be one of none, light, moderate, severe, got 'strong'
    """
    if d is None:
        return TurbulenceSpec()
    _mapping(d, where, _SPEC_KEYS)
    intensity = d.get('intensity', 'none')
    if intensity not in INTENSITIES:
        raise TurbulenceError(f'{where}.intensity: must be one of {", ".join(INTENSITIES)}, '
                              f'got {intensity!r}')
    sigma = None
    if 'sigma_mps' in d:
        if 'intensity' in d:
            raise TurbulenceError(f'{where}: give intensity or sigma_mps, not both (got '
                                  f'intensity {intensity!r}, sigma_mps {d["sigma_mps"]!r})')
        sigma = _number(d['sigma_mps'], f'{where}.sigma_mps', low=0.0, high=SIGMA_MAX_MPS)
        intensity = CUSTOM
    seed = _number(d.get('seed', 0), f'{where}.seed', low=0, integer=True)
    raw = d.get('gusts', [])
    if raw is None:
        raw = []
    if not isinstance(raw, (list, tuple)):
        raise TurbulenceError(f'{where}.gusts: must be a list of gusts (mappings with '
                              f'{", ".join(_GUST_KEYS)}), got {raw!r}')
    gusts = []
    for i, g in enumerate(raw):
        w = f'{where}.gusts[{i}]'
        _mapping(g, w, _GUST_KEYS, required=_GUST_KEYS)
        axis = g['axis']
        if axis not in GUST_AXES:
            raise TurbulenceError(f'{w}.axis: must be one of {", ".join(GUST_AXES)}, got {axis!r}')
        gusts.append(Gust(
            start_s=_number(g['start_s'], f'{w}.start_s', low=0.0),
            length_m=_number(g['length_m'], f'{w}.length_m', low=0.0, low_open=True,
                             high=GUST_LENGTH_MAX_M),
            amplitude_mps=_number(g['amplitude_mps'], f'{w}.amplitude_mps',
                                  low=-GUST_AMPLITUDE_MAX_MPS, high=GUST_AMPLITUDE_MAX_MPS),
            axis=axis))
    return TurbulenceSpec(intensity=intensity, sigma_mps=sigma, seed=seed, gusts=tuple(gusts))


# --- intensities and scale lengths -------------------------------------------------------------

@dataclass(frozen=True)
class DrydenParameters:
    """Intensities and scale lengths of the three linear components (dryden_parameters).

    Attributes
    ----------
    sigma_u, sigma_v, sigma_w : float
        The intensities, standard deviations of u_g, v_g, w_g (m/s).
    L_u, L_v, L_w : float
        The scale lengths (m).
    """

    sigma_u: float
    sigma_v: float
    sigma_w: float
    L_u: float
    L_v: float
    L_w: float


def exceedance_sigma(probability: float, altitude_m: float) -> float:
    """Medium/high-altitude intensity (m/s) of a probability-of-exceedance curve.

    Parameters
    ----------
    probability : float
        One of the tabulated probabilities (keys of `POE_TABLE`: 2e-1, 1e-1, 1e-2 ... 1e-6).
    altitude_m : float
        Altitude (m), 500 ... 80000 ft; linear interpolation between the tabulated altitudes.

    Returns
    -------
    float
        sigma_u = sigma_v = sigma_w (m/s).

    Raises
    ------
    TurbulenceError
        A probability not in the table or an altitude outside it.

    Examples
    --------
    >>> round(exceedance_sigma(1e-3, 3000.0), 4)      # 9.444 ft/s at 9843 ft
    2.8786
    """
    if probability not in POE_TABLE:
        raise TurbulenceError(f'probability: must be one of {sorted(POE_TABLE)}, got {probability!r}')
    h_ft = altitude_m / FT
    if not POE_ALTITUDE_FT[0] <= h_ft <= POE_ALTITUDE_FT[-1]:
        raise TurbulenceError(f'altitude_m: must be in [{POE_ALTITUDE_FT[0] * FT:g}, '
                              f'{POE_ALTITUDE_FT[-1] * FT:g}] m for the exceedance table, '
                              f'got {altitude_m!r}')
    return float(np.interp(h_ft, POE_ALTITUDE_FT, POE_TABLE[probability])) * FT


def _low_altitude(h_ft):
    """(sigma_u / sigma_w, L_u = L_v (ft), L_w (ft)) of the low-altitude model at h (ft)."""
    k = 0.177 + 0.000823 * h_ft
    return 1.0 / k ** 0.4, h_ft / k ** 1.2, h_ft


def dryden_parameters(spec: TurbulenceSpec, altitude_m: float) -> DrydenParameters:
    """The intensities and scale lengths of `spec` at an altitude (module docstring's rules).

    Parameters
    ----------
    spec : TurbulenceSpec
        Its intensity (or sigma_mps, taken as sigma_w).
    altitude_m : float
        Altitude above ground (m), in [10 ft, 80000 ft] = [3.048, 24384] m.

    Returns
    -------
    DrydenParameters
        All sigmas zero for intensity 'none'.

    Raises
    ------
    TurbulenceError
        An altitude outside the range or not a finite number.

    Examples
    --------
    >>> p = dryden_parameters(TurbulenceSpec('moderate'), 3000.0)
    >>> round(p.sigma_w, 4), round(p.L_w, 1)
    (2.8786, 533.4)
    """
    h_m = _number(altitude_m, 'altitude_m', low=MIN_ALTITUDE_FT * FT, high=MAX_ALTITUDE_FT * FT)
    h_ft = h_m / FT

    def high(h):
        """(sigma_w m/s, ratio sigma_u/sigma_w, L_u, L_v, L_w in m) of the medium/high model."""
        if spec.intensity == CUSTOM:
            s = spec.sigma_mps
        elif spec.intensity == 'none':
            s = 0.0
        else:
            s = exceedance_sigma(EXCEEDANCE[spec.intensity], h * FT)
        L = HIGH_ALTITUDE_SCALE_FT * FT
        return s, 1.0, L, L, L

    def low(h):
        ratio, L_uv, L_w = _low_altitude(h)
        if spec.intensity == CUSTOM:
            s = spec.sigma_mps
        elif spec.intensity == 'none':
            s = 0.0
        else:
            s = 0.1 * W20_KT[spec.intensity] * KT
        return s, ratio, L_uv * FT, L_uv * FT, L_w * FT

    if h_ft >= HIGH_ALTITUDE_FT:
        s_w, ratio, L_u, L_v, L_w = high(h_ft)
    elif h_ft <= LOW_ALTITUDE_FT:
        s_w, ratio, L_u, L_v, L_w = low(h_ft)
    else:
        f = (h_ft - LOW_ALTITUDE_FT) / (HIGH_ALTITUDE_FT - LOW_ALTITUDE_FT)
        a, b = np.array(low(LOW_ALTITUDE_FT)), np.array(high(HIGH_ALTITUDE_FT))
        # sigma_u and sigma_v are interpolated, not their ratio to sigma_w
        a[1] *= a[0]
        b[1] *= b[0]
        s_w, s_uv, L_u, L_v, L_w = (1.0 - f) * a + f * b
        ratio = s_uv / s_w if s_w > 0.0 else 1.0
    return DrydenParameters(sigma_u=float(ratio * s_w), sigma_v=float(ratio * s_w),
                            sigma_w=float(s_w), L_u=float(L_u), L_v=float(L_v), L_w=float(L_w))


# --- analytic spectra --------------------------------------------------------------------------

def psd(component: str, omega, params: DrydenParameters, airspeed_mps: float, span_m: float):
    """The analytic one-sided Dryden PSD of a component (module docstring's forms).

    One-sided in temporal frequency: sigma^2 = integral from 0 to infinity of Phi(omega) d omega.

    Parameters
    ----------
    component : str
        'u', 'v', 'w' (PSD in (m/s)^2 / (rad/s)) or 'p', 'q', 'r' (in (rad/s)^2 / (rad/s)).
    omega : array_like
        Frequencies (rad/s), >= 0.
    params : DrydenParameters
        Intensities and scale lengths.
    airspeed_mps : float
        True airspeed V (m/s).
    span_m : float
        Wing span b (m).

    Returns
    -------
    numpy.ndarray
        Phi(omega), the shape of `omega`.

    Raises
    ------
    TurbulenceError
        An unknown component.

    Examples
    --------
    >>> p = DrydenParameters(1.0, 1.0, 1.0, 533.4, 533.4, 533.4)
    >>> float(psd('u', 0.0, p, 150.0, 10.0)) == 2 * 533.4 / (math.pi * 150.0)
    True
    """
    w = np.asarray(omega, dtype=float)
    V, b = float(airspeed_mps), float(span_m)

    def lateral(sigma, L):
        x = (L * w / V) ** 2
        return sigma ** 2 * L / (math.pi * V) * (1.0 + 3.0 * x) / (1.0 + x) ** 2

    if component == 'u':
        return params.sigma_u ** 2 * 2.0 * params.L_u / (math.pi * V) / (1.0 + (params.L_u * w / V) ** 2)
    if component == 'v':
        return lateral(params.sigma_v, params.L_v)
    if component == 'w':
        return lateral(params.sigma_w, params.L_w)
    if component == 'p':
        return (params.sigma_w ** 2 / (V * params.L_w) * 0.8 * (math.pi * params.L_w / (4.0 * b)) ** (1 / 3)
                / (1.0 + (4.0 * b * w / (math.pi * V)) ** 2))
    if component == 'q':
        return (w / V) ** 2 / (1.0 + (4.0 * b * w / (math.pi * V)) ** 2) * lateral(params.sigma_w, params.L_w)
    if component == 'r':
        return (w / V) ** 2 / (1.0 + (3.0 * b * w / (math.pi * V)) ** 2) * lateral(params.sigma_v, params.L_v)
    raise TurbulenceError(f'component: must be one of {", ".join(COMPONENTS)}, got {component!r}')


# --- discrete gust -----------------------------------------------------------------------------

def gust_at(t, gusts, airspeed_mps: float) -> np.ndarray:
    """The discrete gusts' sum at time(s) t, as gust vectors [u_g, v_g, w_g, p_g, q_g, r_g].

    Parameters
    ----------
    t : float or array_like
        Time(s) (s).
    gusts : sequence of Gust
        The gusts; each is (V_m / 2)(1 - cos(pi x / d_m)) on its axis for 0 <= x <= 2 d_m,
        x = V (t - start_s), and zero elsewhere.
    airspeed_mps : float
        V (m/s), the speed at which the gust's distance is flown.

    Returns
    -------
    numpy.ndarray
        Shape ``np.shape(t) + (6,)`` (m/s for the first three; the rotary entries are zero).

    Examples
    --------
    >>> g = Gust(start_s=1.0, length_m=150.0, amplitude_mps=4.0, axis='w')
    >>> float(gust_at(2.0, [g], 150.0)[2])   # x = d_m: the peak
    4.0
    >>> gust_at([0.5, 3.5], [g], 150.0)[:, 2]   # before the start, after 2 d_m
    array([0., 0.])
    """
    tt = np.asarray(t, dtype=float)
    out = np.zeros(tt.shape + (6,))
    for g in gusts:
        x = airspeed_mps * (tt - g.start_s)
        inside = (x >= 0.0) & (x <= 2.0 * g.length_m)
        out[..., GUST_AXES.index(g.axis)] += np.where(
            inside, 0.5 * g.amplitude_mps * (1.0 - np.cos(math.pi * x / g.length_m)), 0.0)
    return out


# --- air-relative state ------------------------------------------------------------------------

def air_relative(V, alpha, beta, p, q, r, gust):
    """The air-relative (V, alpha, beta, p, q, r) of body states in a gust (frame as above).

    u = V cos(alpha) cos(beta), v = V sin(beta), w = V sin(alpha) cos(beta) are the body-axis
    velocity relative to the earth; the air-relative velocity is (u - u_g, v - v_g, w - w_g), of
    magnitude V_a, alpha_a = atan2(w_a, u_a), beta_a = atan2(v_a, sqrt(u_a^2 + w_a^2)) (= asin
    (v_a / V_a)); the rates are p - p_g, q - q_g, r - r_g. A row whose gust is all zeros returns
    its inputs bit for bit (the round trip through u, v, w would differ in the last bit).

    Parameters
    ----------
    V, alpha, beta, p, q, r : array_like, shape (n,)
        Airspeed over the earth (m/s), angle of attack and sideslip (rad), body rates (rad/s).
    gust : array_like, shape (n, 6)
        [u_g, v_g, w_g] (m/s) and [p_g, q_g, r_g] (rad/s) in body axes.

    Returns
    -------
    tuple of numpy.ndarray
        (V_a, alpha_a, beta_a, p_a, q_a, r_a), each of shape (n,).

    Examples
    --------
    >>> z = np.zeros(1)
    >>> Va, a, *_ = air_relative(np.array([150.0]), z, z, z, z, z, np.array([[-5.0, 0, 0, 0, 0, 0]]))
    >>> float(Va[0])
    155.0
    """
    V, alpha, beta, p, q, r = (np.asarray(a, dtype=float) for a in (V, alpha, beta, p, q, r))
    g = np.asarray(gust, dtype=float)
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    ua = V * ca * cb - g[..., 0]
    va = V * sb - g[..., 1]
    wa = V * sa * cb - g[..., 2]
    Va = np.sqrt(ua * ua + va * va + wa * wa)
    alpha_a = np.arctan2(wa, ua)
    beta_a = np.arctan2(va, np.hypot(ua, wa))
    still = np.all(g[..., :3] == 0.0, axis=-1)
    return (np.where(still, V, Va), np.where(still, alpha, alpha_a), np.where(still, beta, beta_a),
            p - g[..., 3], q - g[..., 4], r - g[..., 5])


# --- the filters -------------------------------------------------------------------------------

def shaping_filters(params: DrydenParameters, airspeed_mps: float, span_m: float):
    """The continuous shaping filters as one state-space model x' = A x + B n, gust = C x.

    Four blocks, block-diagonal in A: u_g (1 state), v_g with r_g (3), w_g with q_g (3) and p_g
    (1); states [n_u/(1+T_u s) | z1, z1', v_g/(1+T_r s) | z1, z1', w_g/(1+T_q s) | p], with
    z1 = n/(1 + (L/V) s)^2 in each lateral block. With n white of intensity NOISE_INTENSITY (pi)
    the one-sided spectrum of output i is the sum over j of |(C (i omega I - A)^-1 B)_ij|^2,
    which is `psd`.

    Parameters
    ----------
    params : DrydenParameters
        Intensities (m/s) and scale lengths (m).
    airspeed_mps : float
        True airspeed V (m/s).
    span_m : float
        Wing span b (m).

    Returns
    -------
    A : numpy.ndarray, shape (8, 8)
    B : numpy.ndarray, shape (8, 4)
        Inputs: the white noises of u_g, v_g (and r_g), w_g (and q_g), p_g.
    C : numpy.ndarray, shape (6, 8)
        Outputs [u_g, v_g, w_g, p_g, q_g, r_g] (m/s, rad/s).

    Examples
    --------
    >>> A, B, C = shaping_filters(DrydenParameters(1, 1, 1, 533.4, 533.4, 533.4), 150.0, 10.0)
    >>> A.shape, B.shape, C.shape
    ((8, 8), (8, 4), (6, 8))
    """
    par, V, b = params, float(airspeed_mps), float(span_m)
    A = np.zeros((8, 8))
    B = np.zeros((8, 4))
    C = np.zeros((6, 8))
    # u: H_u = K_u / (1 + T s) with the state n / (1 + T s)
    T = par.L_u / V
    A[0, 0], B[0, 0] = -1.0 / T, 1.0 / T
    C[0, 0] = par.sigma_u * math.sqrt(2.0 * par.L_u / (math.pi * V))

    def lateral(i, n, sigma, L, T_rot, sign, out, out_rot):
        # z1 = n / (1 + T s)^2, z2 = z1', gust = K (z1 + sqrt(3) T z2);
        # z3 = gust / (1 + T_rot s), rotary = sign (s / V) z3 = sign (gust - z3) / (V T_rot)
        T = L / V
        K = sigma * math.sqrt(L / (math.pi * V))
        A[i, i + 1] = 1.0
        A[i + 1, i], A[i + 1, i + 1], B[i + 1, n] = -1.0 / T ** 2, -2.0 / T, 1.0 / T ** 2
        g = np.zeros(8)
        g[i], g[i + 1] = K, K * math.sqrt(3.0) * T
        C[out] = g
        A[i + 2] = g / T_rot
        A[i + 2, i + 2] -= 1.0 / T_rot
        C[out_rot] = sign * (g - np.eye(8)[i + 2]) / (V * T_rot)

    lateral(1, 1, par.sigma_v, par.L_v, 3.0 * b / (math.pi * V), +1.0, 1, 5)
    lateral(4, 2, par.sigma_w, par.L_w, 4.0 * b / (math.pi * V), -1.0, 2, 4)
    # p: H_p = K_p / (1 + T_p s)
    T = 4.0 * b / (math.pi * V)
    A[7, 7], B[7, 3] = -1.0 / T, 1.0 / T
    C[3, 7] = (par.sigma_w * math.sqrt(0.8 / V) * (math.pi / (4.0 * b)) ** (1 / 6)
               / par.L_w ** (1 / 3))
    return A, B, C


def _sqrt_psd(M):
    """A factor F with F F^T = M for a symmetric positive semi-definite M (eigenvalues >= 0)."""
    lam, U = np.linalg.eigh(0.5 * (M + M.T))
    return U * np.sqrt(np.clip(lam, 0.0, None))


def discretise(A, B, dt, intensity=NOISE_INTENSITY):
    """Exact discretisation of x' = A x + B n, E[n(t) n(t')] = intensity delta(t - t'), period dt.

    x_{k+1} = Phi x_k + e_k with e_k ~ N(0, Qd) independent: the sampled state has the continuous
    state's statistics at the sample instants.

    Parameters
    ----------
    A : numpy.ndarray, shape (n, n)
    B : numpy.ndarray, shape (n, m)
    dt : float
        The period (s).
    intensity : float
        The white noise's intensity (pi: `psd`'s one-sided normalisation).

    Returns
    -------
    Phi : numpy.ndarray
        e^(A dt), the zero-order-hold transition.
    Qd : numpy.ndarray
        integral_0^dt e^(A s) B intensity B^T e^(A^T s) ds, by Van Loan's method (the
        exponential of [[-A, B intensity B^T], [0, A^T]] dt).

    Examples
    --------
    >>> Phi, Qd = discretise(np.array([[-1.0]]), np.array([[1.0]]), 0.1, intensity=2.0)
    >>> bool(np.isclose(Qd[0, 0], 1 - np.exp(-0.2)))
    True
    """
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = intensity * B @ B.T
    M[n:, n:] = A.T
    E = expm(M * dt)
    Phi = E[n:, n:].T
    Qd = Phi @ E[:n, n:]
    return Phi, 0.5 * (Qd + Qd.T)


class Dryden:
    """Dryden turbulence plus discrete gusts, advanced one period dt at a time.

    Parameters
    ----------
    spec : TurbulenceSpec
        Intensity (or sigma), seed and gusts.
    altitude_m : float
        Altitude above ground (m), [3.048, 24384] (10 ... 80000 ft); sets sigma and L.
    airspeed_mps : float
        True airspeed V (m/s), > 0: the speed at which the frozen field is flown through.
    span_m : float
        Wing span b (m), > 0 (ADMIRE: reference_constants.b_ref_m of aero_schedule.json,
        `schedule_span_m`).
    dt : float
        The period (s), > 0.
    n_runs : int
        Independent runs in the batch, >= 1.
    first_run : int
        Stream index of the batch's first run (>= 0): run k draws from
        SeedSequence(seed, spawn_key=(first_run + k,)).

    Attributes
    ----------
    params : DrydenParameters
        The intensities and scale lengths in use.
    time_s : float
        Start of the next period (s): steps taken times dt.

    Raises
    ------
    TurbulenceError
        An argument not finite or outside its range, or a spec that is not a TurbulenceSpec.

    Examples
    --------
    >>> d = Dryden(TurbulenceSpec('moderate', seed=3), 3000.0, 147.86, 10.0, 0.01, n_runs=2)
    >>> d.step().shape, d.sample(100).shape
    ((2, 6), (100, 2, 6))
    >>> bool(Dryden(TurbulenceSpec(), 3000.0, 147.86, 10.0, 0.01).sample(3).any())
    False
    """

    def __init__(self, spec: TurbulenceSpec, altitude_m: float, airspeed_mps: float,
                 span_m: float, dt: float, n_runs: int = 1, first_run: int = 0):
        if not isinstance(spec, TurbulenceSpec):
            raise TurbulenceError(f'spec: must be a TurbulenceSpec, got {spec!r}')
        self.spec = spec
        self.V = _number(airspeed_mps, 'airspeed_mps', low=0.0, low_open=True)
        self.b = _number(span_m, 'span_m', low=0.0, low_open=True)
        self.dt = _number(dt, 'dt', low=0.0, low_open=True)
        self.n_runs = _number(n_runs, 'n_runs', low=1, integer=True)
        self.first_run = _number(first_run, 'first_run', low=0, integer=True)
        self.params = dryden_parameters(spec, altitude_m)
        self._k = 0
        self._on = self.params.sigma_w > 0.0
        if not self._on:
            return
        A, B, C = shaping_filters(self.params, self.V, self.b)
        Phi, Qd = discretise(A, B, self.dt)
        P = solve_continuous_lyapunov(A, -NOISE_INTENSITY * B @ B.T)
        self._A, self._B, self._C = A, B, C
        self._PhiT, self._GT, self._CT = Phi.T, _sqrt_psd(Qd).T, C.T
        self._rngs = [np.random.default_rng(np.random.SeedSequence(spec.seed,
                                                                   spawn_key=(self.first_run + k,)))
                      for k in range(self.n_runs)]
        z0 = np.stack([g.standard_normal(8) for g in self._rngs])
        self._x = z0 @ _sqrt_psd(P).T          # the stationary distribution, N(0, P)

    @property
    def time_s(self) -> float:
        """Start of the next period (s): the periods drawn so far times dt."""
        return self._k * self.dt

    def psd(self, component: str, omega):
        """`psd` of this filter's parameters, airspeed and span (one-sided, rad/s).

        Parameters
        ----------
        component : str
            'u', 'v', 'w', 'p', 'q' or 'r'.
        omega : array_like
            Frequencies (rad/s), >= 0.

        Returns
        -------
        numpy.ndarray
            Phi(omega), the shape of `omega` ((m/s)^2 or (rad/s)^2 per rad/s).

        Raises
        ------
        TurbulenceError
            An unknown component.
        """
        return psd(component, omega, self.params, self.V, self.b)

    def _noise(self, n):
        """The next n periods' unit normals, (n, n_runs, 8), each run from its own stream."""
        return np.stack([g.standard_normal((n, 8)) for g in self._rngs], axis=1)

    def step(self) -> np.ndarray:
        """The gust vectors [u_g, v_g, w_g, p_g, q_g, r_g] of the next period, (n_runs, 6).

        Returns
        -------
        numpy.ndarray
            m/s and rad/s, body axes; held over the period [time_s, time_s + dt).

        Examples
        --------
        >>> d = Dryden(TurbulenceSpec('light', seed=1), 3000.0, 147.86, 10.0, 0.01)
        >>> d.step().shape, d.time_s
        ((1, 6), 0.01)
        """
        t = self._k * self.dt
        self._k += 1
        if not self._on:
            out = np.zeros((self.n_runs, 6))
        else:
            out = self._x @ self._CT
            self._x = self._x @ self._PhiT + self._noise(1)[0] @ self._GT
        if self.spec.gusts:
            out += gust_at(t, self.spec.gusts, self.V)
        return out

    def sample(self, n_steps: int) -> np.ndarray:
        """The next n_steps periods at once, (n_steps, n_runs, 6): the same as n_steps step()s.

        Parameters
        ----------
        n_steps : int
            Periods to draw, >= 0.

        Returns
        -------
        numpy.ndarray
            Row k is the gust vector of period k (m/s, rad/s, body axes), for every run.

        Raises
        ------
        TurbulenceError
            n_steps not an integer >= 0.
        """
        return Dryden.sample_together([self], n_steps)[0]

    def _filters(self):
        """What fixes the recurrence: streams with equal filters can advance together."""
        return (self.params, self.V, self.b, self.dt, self._on)

    @staticmethod
    def sample_together(drydens, n_steps: int) -> list:
        """[d.sample(n_steps) for d in drydens] with one matrix product per period for all the
        streams of equal filters (intensity, altitude, airspeed, span and dt): the same gusts
        as separate sample() calls to rounding (matrix products of other shapes, ~1e-15), each
        stream from its own generator.

        Parameters
        ----------
        drydens : sequence of Dryden
        n_steps : int
            Periods to draw, >= 0.

        Returns
        -------
        list of numpy.ndarray
            Each Dryden's (n_steps, n_runs, 6) gusts (m/s, rad/s, body axes).

        Raises
        ------
        TurbulenceError
            n_steps not an integer >= 0, or an element not a Dryden.
        """
        n = _number(n_steps, 'n_steps', low=0, integer=True)
        drydens = list(drydens)
        if not all(isinstance(d, Dryden) for d in drydens):
            raise TurbulenceError('sample_together: Dryden streams are expected')
        groups = {}
        for i, d in enumerate(drydens):
            groups.setdefault(d._filters(), []).append(i)
        out = [None] * len(drydens)
        for members in groups.values():
            for i, gusts in zip(members, Dryden._advance([drydens[i] for i in members], n)):
                out[i] = gusts
        for d, gusts in zip(drydens, out):
            t = (d._k + np.arange(n)) * d.dt
            d._k += n
            if d.spec.gusts:
                gusts += gust_at(t, d.spec.gusts, d.V)[:, None, :]
        return out

    @staticmethod
    def _advance(group, n: int) -> list:
        """The Dryden output of n periods of streams with equal filters, advancing their states:
        x_k+1 = Phi x_k + G w_k (rows: x Phi^T + w G^T), output C x_k, every stream's x side by
        side."""
        first = group[0]
        if not first._on:
            return [np.zeros((n, d.n_runs, 6)) for d in group]
        sizes = np.cumsum([0] + [d.n_runs for d in group])
        X = np.empty((n, sizes[-1], 8))
        x, PhiT = np.concatenate([d._x for d in group]), first._PhiT
        for k0 in range(0, n, 4096):          # noise drawn in blocks: bounded memory
            E = np.concatenate([d._noise(min(4096, n - k0)) for d in group], axis=1) @ first._GT
            for j in range(E.shape[0]):
                X[k0 + j] = x
                x = x @ PhiT + E[j]
        Y = X @ first._CT
        for d, a, b in zip(group, sizes[:-1], sizes[1:]):
            d._x = x[a:b]
        return [Y[:, a:b] for a, b in zip(sizes[:-1], sizes[1:])]


def schedule_span_m(path) -> float:
    """The wing span b (m) of an aero schedule file: reference_constants.b_ref_m.

    Parameters
    ----------
    path : str or pathlib.Path
        config/admire/aero_schedule.json or a file of the same layout.

    Returns
    -------
    float

    Raises
    ------
    TurbulenceError
        The file has no finite positive reference_constants.b_ref_m.
    """
    data = json.loads(Path(path).read_text())
    try:
        b = data['reference_constants']['b_ref_m']
    except (KeyError, TypeError):
        raise TurbulenceError(f'{path}: no reference_constants.b_ref_m') from None
    return _number(b, f'{path}: reference_constants.b_ref_m', low=0.0, low_open=True)


def flight_gusts(spec: TurbulenceSpec, plant, dt: float, n_steps: int) -> np.ndarray:
    """The gusts a 6-DOF flight meets over n_steps periods of dt.

    The Dryden stream of the spec's seed (run 0) at the trim's altitude and airspeed, with the
    plant's wing span, plus the discrete gusts. Every run of a scenario meets the same air: the
    batch simulator and the plant node both take it from here (the node one period at a time,
    FlightGusts).

    Parameters
    ----------
    spec : TurbulenceSpec
    plant : admire_sim_ros.aircraft.sixdof.SixDofAircraft
        The plant, flown around its trim (trim.x in Euler coordinates: airspeed x[0], z_D x[11]).
    dt : float
        The period (s), > 0.
    n_steps : int
        Periods, >= 0.

    Returns
    -------
    numpy.ndarray, shape (n_steps, 6)
        The gust vector [u_g, v_g, w_g, p_g, q_g, r_g] of each period (m/s, rad/s, body axes).

    Raises
    ------
    TurbulenceError
        For an argument outside what Dryden accepts (its altitude range, dt, n_steps).
    """
    return flights_gusts([spec], plant, dt, n_steps)[0]


def flights_gusts(specs, plant, dt: float, n_steps: int) -> list:
    """flight_gusts of several specs: the streams of equal filters advance together
    (Dryden.sample_together).

    Parameters
    ----------
    specs : sequence of TurbulenceSpec
    plant : admire_sim_ros.aircraft.sixdof.SixDofAircraft
    dt : float
        The period (s), > 0.
    n_steps : int
        Periods, >= 0.

    Returns
    -------
    list of numpy.ndarray
        Each spec's (n_steps, 6) gusts (flight_gusts), in the order of `specs`.

    Raises
    ------
    TurbulenceError
        As flight_gusts.
    """
    streams = [FlightGusts(sp, plant, dt).dryden for sp in specs]
    return [g[:, 0, :] for g in Dryden.sample_together(streams, n_steps)]


class FlightGusts:
    """flight_gusts one period at a time: next() is the gust vector (6,) of the next period.

    Parameters
    ----------
    spec : TurbulenceSpec
    plant : admire_sim_ros.aircraft.sixdof.SixDofAircraft
        The plant, flown around its trim (its altitude and airspeed, the model's span).
    dt : float
        The period (s), > 0.

    Attributes
    ----------
    dryden : Dryden
        The stream (one run).

    Raises
    ------
    TurbulenceError
        For an argument outside what Dryden accepts.
    """

    def __init__(self, spec: TurbulenceSpec, plant, dt: float):
        trim = plant.trim
        self.dryden = Dryden(spec, altitude_m=-float(trim.x[11]), airspeed_mps=float(trim.x[0]),
                             span_m=float(plant.model.b), dt=dt)

    def next(self) -> np.ndarray:
        """The gust vector [u_g, v_g, w_g, p_g, q_g, r_g] of the next period, (6,) (m/s, rad/s,
        body axes), held over it."""
        return self.dryden.step()[0]
