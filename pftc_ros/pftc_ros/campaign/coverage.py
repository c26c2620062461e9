"""The controllers of a campaign and what their certificates claim, run by run.

What the certificate covers (`coverage`): Theorem 1 (and 2) bound the peak with a
parameter-dependent Lyapunov function, so they speak for a fault case constant from the start, in
the convex hull of the design's vertices, with F inside its bound (Theorem 2: ||F|| <= 1, also
time-varying, its Lyapunov function does not depend on F; Theorem 1: F = 0), not across a switch
from one case to another. The classical peak-to-peak design's common Lyapunov matrix covers
arbitrary switching inside the hull. Both assume the linear plant and an unsaturated (linear)
loop; an H-infinity gamma (lq_hinf) bounds no peak. For a covered run peak(z_a) <= gamma
peak(y_r) must hold: a violation (or a covered run lost) is a defect. For the others the ratio
peak(z_a) / (gamma peak(y_r)) is reported as a figure.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pftc_ros.campaign.spec import Campaign, CampaignError
from pftc_ros.synthesis.augmented import AugmentedPlant, PerformanceWeights
from pftc_ros.synthesis.gains import GainsFileError, load_gains

#: Lyapunov function behind each design method's gamma
LYAPUNOV = {'theorem1': 'parameter-dependent', 'theorem2': 'parameter-dependent',
            'p2p': 'common', 'lq_hinf': 'common'}


@dataclass(frozen=True)
class Claim:
    """A design and what its certificate claims: gamma (peak-to-peak or H-infinity), which
    Lyapunov function stands behind it, the vertices of its fault set, whether it was designed
    against the uncertainty, and its performance output z_a = C_z x_a + D_z L u."""

    name: str
    path: str
    K: np.ndarray
    method: str
    gamma: float
    gamma_kind: str
    lyapunov: str
    vertices: np.ndarray
    robust: bool
    C_z: np.ndarray
    D_z: np.ndarray
    #: a 6-DOF PFTC (sixdof_loop.is_sixdof_design of its design model): it flies the 6-DOF
    #: with its loop structure (sixdof_loop.gains_structure), measuring the design model's
    #: states (sixdof_loop.sixdof_plant), without anti-windup (sixdof_loop.ANTI_WINDUP)
    sixdof: bool = False
    structure: object = None


def _designed_for(path, payload_model: dict, models) -> tuple:
    """The model (of `models`) a gains file was designed for, by its checksum."""
    want = payload_model.get('checksum')
    for m in models:
        if m is not None and m.checksum() == want:
            return m
    return models[0]


def load_claims(campaign: Campaign, model, design_model=None) -> list:
    """The Claim of every controller: each gains file loaded against the model it was
    designed for, the campaign's linear model or (a 6-DOF PFTC) the 6-DOF design model."""
    from pftc_ros.synthesis import sixdof_loop
    claims = []
    for i, p in enumerate(campaign.controllers):
        try:
            payload_model = json.loads(Path(p).read_text()).get('model', {}) or {}
        except (OSError, ValueError, AttributeError):
            payload_model = {}
        m = _designed_for(p, payload_model if isinstance(payload_model, dict) else {},
                          (model, design_model))
        try:
            g = load_gains(p, m)
        except GainsFileError as exc:
            raise CampaignError(f'{campaign.path}: controllers[{i}]: {exc}') from None
        sixdof = sixdof_loop.is_sixdof_design(m)
        w = g.payload.get('performance_weights') or {}
        try:
            plant = AugmentedPlant(m, PerformanceWeights(w['integral_error'], w['outputs'],
                                                         w['deflections'], w.get('states', ())))
            structure = sixdof_loop.gains_structure(m, g) if sixdof else None
        except (KeyError, TypeError, ValueError) as exc:
            raise CampaignError(f'{p}: performance_weights or loop unusable ({exc})') from None
        if sixdof and campaign.plant.values != ('sixdof',):
            raise CampaignError(f'{campaign.path}: controllers[{i}]: {g.name} is a 6-DOF PFTC: '
                                f'it flies plant sixdof only, but plant draws '
                                f'{list(campaign.plant.values)} (set plant: sixdof)')
        kind = g.payload.get('certificate', {}).get('gamma_kind') or \
            ('hinf' if g.method == 'lq_hinf' else 'peak_to_peak')
        claims.append(Claim(
            name=g.name, path=str(p), K=np.array(g.K), method=g.method, gamma=g.gamma,
            gamma_kind=kind, lyapunov=LYAPUNOV.get(g.method, 'unknown'),
            vertices=np.array([l for _, l in g.fault_cases], dtype=float).reshape(-1, 6),
            robust=g.method == 'theorem2' and g.payload.get('uncertainty') is not None,
            C_z=plant.C_z, D_z=plant.D_z, sixdof=sixdof, structure=structure))
    names = [c.name for c in claims]
    if len(set(names)) != len(names):
        raise CampaignError(f'{campaign.path}: controllers: two gains files share a name '
                            f'({names})')
    return claims


def in_hull(vertices, l, tol=1e-9, *, residual=1e-7) -> bool:
    """Whether l is a convex combination of the vertices (rows), to `residual` (largest
    component of the miss): decided without an LP where it can be (l a vertex; l outside the
    vertices' bounding box, which holds the hull; two vertices: the distance from l to their
    segment), else a feasibility LP (lp_in_hull: the same residual, on top of the solver's
    own tolerance, so a point within about 1e-7 of the hull may be decided differently)."""
    V = np.asarray(vertices, dtype=float)
    l = np.asarray(l, dtype=float)
    if np.any(np.all(np.abs(V - l) <= tol, axis=1)):
        return True
    if np.any(l < V.min(axis=0) - residual) or np.any(l > V.max(axis=0) + residual):
        return False
    if len(V) == 2:
        d = V[1] - V[0]
        dd = float(np.dot(d, d))
        s = 0.0 if dd == 0 else min(1.0, max(0.0, float(np.dot(l - V[0], d)) / dd))
        return float(np.max(np.abs(V[0] + s * d - l))) <= residual
    return lp_in_hull(V, l, residual)


def lp_in_hull(V, l, residual=1e-7) -> bool:
    """in_hull by the feasibility LP alone: l = V^T w, sum w = 1, w >= 0."""
    import scipy.optimize
    A_eq = np.vstack([V.T, np.ones(len(V))])
    res = scipy.optimize.linprog(np.zeros(len(V)), A_eq=A_eq, b_eq=np.append(l, 1.0),
                                 bounds=[(0, None)] * len(V), method='highs')
    return res.status == 0 and np.max(np.abs(A_eq @ res.x - np.append(l, 1.0))) <= residual


def effectiveness_cases(faults) -> list:
    """The distinct effectiveness vectors a run goes through (from t = 0), in order."""
    times = sorted({0.0} | {t for f in faults for t in (f.start, f.end) if math.isfinite(t)})
    cases = []
    for t in times:
        l = np.ones(6)
        for f in faults:
            if f.start <= t < f.end:
                if f.type == 'outage':
                    l[f.actuator] = 0.0
                elif f.type == 'loss_of_effectiveness':
                    l[f.actuator] = f.value
        if not cases or not np.array_equal(cases[-1], l):
            cases.append(l)
    return cases


def coverage(claim: Claim, plant: str, faults, uncertainty: str, saturated: bool,
             hull_cache: dict | None = None) -> tuple:
    """(covered, reason): whether the design's certificate speaks for this run, and why."""
    if plant != 'linear':
        return False, 'the 6-DOF: the certificate is for the linear model'
    if claim.gamma_kind != 'peak_to_peak':
        return False, f'gamma is an {claim.gamma_kind} bound, not a peak-to-peak one'
    if claim.lyapunov == 'unknown':
        return False, f'no coverage rule for method {claim.method}'
    odd = sorted({f.type for f in faults} & {'stuck', 'hardover'})
    if odd:
        return False, f'{" and ".join(odd)}: not an effectiveness fault'
    if uncertainty != 'none' and not claim.robust:
        return False, 'F != 0, but the design assumed no uncertainty'
    if claim.lyapunov == 'parameter-dependent':
        if any(f.start > 0 or math.isfinite(f.end) for f in faults):
            return False, ('the fault case switches mid-run: the parameter-dependent Lyapunov '
                           'function covers a case constant from the start')
    hull_cache = {} if hull_cache is None else hull_cache
    for l in effectiveness_cases(faults):
        key = (claim.name, l.tobytes())
        if key not in hull_cache:
            hull_cache[key] = in_hull(claim.vertices, l)
        if not hull_cache[key]:
            return False, 'effectiveness outside the hull of the design\'s vertices'
    if saturated:
        return False, 'a command saturated: the certified loop is linear'
    if claim.lyapunov == 'common' and len(effectiveness_cases(faults)) > 1:
        return True, 'switching inside the hull (common Lyapunov matrix)'
    return True, 'constant fault case inside the hull' + (', ||F|| <= 1' if uncertainty != 'none'
                                                          else '')


def linear_certificate(claim: Claim, faults, uncertainty: str,
                       hull_cache: dict | None = None) -> tuple:
    """What the design's linear certificate says of a run's fault case, whatever the run flies:
    ('covered' | 'not covered' | 'no certificate', reason). The fault case is the faults, their
    timing and F, judged by `coverage` as if on the linear plant with the loop unsaturated
    (saturation is what the flight did, not the case). 'no certificate': the design has no
    peak-to-peak bound (an H-infinity gamma) or no coverage rule. The axes no linear
    certificate speaks for at all (the 6-DOF, turbulence, gusts, sensor errors) are listed
    apart (uncertified_axes): a run is then covered in its fault case only."""
    if claim.gamma_kind != 'peak_to_peak' or claim.lyapunov == 'unknown':
        return 'no certificate', coverage(claim, 'linear', faults, uncertainty, False,
                                          hull_cache)[1]
    ok, why = coverage(claim, 'linear', faults, uncertainty, False, hull_cache)
    return ('covered' if ok else 'not covered'), why


def uncertified_axes(d) -> str:
    """The axes of a drawn run that no linear certificate speaks for ('; '-joined, '' for none):
    the 6-DOF itself, Dryden turbulence, a discrete gust, sensor errors."""
    axes = ['6-DOF'] if d.plant == 'sixdof' else []
    if d.turbulence != 'none':
        axes.append('turbulence')
    if d.gust != 'none':
        axes.append('gust')
    if d.noise_scale > 0 or d.bias_scale != 0 or d.delay_steps > 0:
        axes.append('sensor errors')
    return '; '.join(axes)
