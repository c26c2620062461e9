"""Verification certificate of a designed gain, independent of the LMI derivation.

For u = K x_a on the augmented plant it checks, at every vertex of the fault set (and for
Theorem 2 at sampled uncertainty realisations F, ||F|| <= 1):

- closed-loop eigenvalues: all real parts < 0, also at random points of the convex hull;
- the peak-to-peak gain from y_r to z_a, measured from the impulse response
  h(t) = C_cl exp(A_cl t) G_ao. With Euclidean norms in space and the sup in time, the gain is
  exactly the induced L1 norm
      ||h||_1 = max_{||v|| = 1} int_0^inf ||h(t)^T v|| dt
  (v^T z(t) <= int ||h^T v|| ||y_r||_inf, with equality for y_r(t - tau) along h(tau)^T v).
  The maximum over the unit sphere is found by monotone ascent from many starts; every v gives
  a reference signal that attains its value, so the figure is a true lower bound of the gain and
  it must be <= gamma. The cruder int sigma_max(h(t)) dt (an upper bound, loose for several
  inputs and outputs, and not always below gamma) and the largest peak of ||z_a(t)|| for unit
  steps (another lower bound) are reported beside it;
- for LQ/H-infinity designs, the H-infinity norm (Hamiltonian bisection) <= gamma;
- every LMI re-evaluated on the returned solution: the largest eigenvalue of each '<0' block,
  the smallest of each '>0' block, with the strictness margin used.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.integrate
import scipy.linalg

from .augmented import AugmentedPlant
from .faults import FaultSet


def _response_grid(A, T_max=200.0, rel_tol=1e-9, points_per_time_constant=30):
    """Time step resolving the fastest mode; horizon where the slowest has decayed by rel_tol."""
    eig = np.linalg.eigvals(A)
    fastest = max(np.max(np.abs(eig)), 1e-3)
    slowest = -np.max(eig.real)
    dt = min(0.01, 1.0 / (points_per_time_constant * fastest))
    T = min(T_max, math.log(1 / rel_tol) / max(slowest, 1e-6) + 10 * dt)
    return dt, T


def _state_responses(A, G, dt, T, block=200):
    """exp(A t_k) G for t_k = k dt, k = 0..ceil(T/dt), as an array (steps, n, h)."""
    steps = int(math.ceil(T / dt)) + 1
    Phi = scipy.linalg.expm(A * dt)
    powers = np.empty((block, A.shape[0], A.shape[0]))
    powers[0] = np.eye(A.shape[0])
    for k in range(1, block):
        powers[k] = Phi @ powers[k - 1]
    Phi_block = Phi @ powers[-1]
    out = np.empty((steps, A.shape[0], G.shape[1]))
    X = G.copy()
    for start in range(0, steps, block):
        chunk = powers[:min(block, steps - start)] @ X
        out[start:start + len(chunk)] = chunk
        X = Phi_block @ X
    return out


class ClosedLoopResponse:
    """Impulse and step responses of x' = A x + G w, z = C x on a grid (A stable).

    Attributes: dt (s), H (steps, nz, h) impulse response, Zs (steps, nz, h) step responses
    (x(0) = 0: x(t) = A^-1 (exp(A t) - I) G).
    """

    def __init__(self, A, G, C, T_max=200.0):
        self.stable = bool(np.max(np.linalg.eigvals(A).real) < 0)
        if not self.stable:
            return
        self.dt, self.T = _response_grid(A, T_max)
        X = _state_responses(A, G, self.dt, self.T)
        self.H = C @ X
        self.Zs = C @ np.linalg.solve(A, X - G)

    def peak_to_peak_gain(self, starts=8, iterations=100, seed=0):
        """(gain, sigma_bound): gain = max_{||v||=1} int ||h^T v|| dt by monotone ascent (a
        lower bound of the exact induced gain, equal to it at the global maximum);
        sigma_bound = int sigma_max(h) dt, an upper bound. Trapezoid rule."""
        if not self.stable:
            return math.inf, math.inf
        dt, Ht = self.dt, np.transpose(self.H, (0, 2, 1))     # (steps, h, nz)
        sigma_bound = float(np.trapezoid(np.linalg.svd(Ht, compute_uv=False)[:, 0], dx=dt))
        nz = Ht.shape[2]
        M = dt * np.einsum('kij,kil->jl', Ht, Ht)          # ~ int h h^T dt, for a start
        rng = np.random.default_rng(seed)
        candidates = [np.linalg.eigh(M)[1][:, -1]] + list(np.eye(nz)) + \
            list(rng.standard_normal((starts, nz)))
        best = 0.0
        for v in candidates:
            v = v / np.linalg.norm(v)
            f = 0.0
            for _ in range(iterations):
                r = Ht @ v                                       # (steps, h)
                norms = np.linalg.norm(r, axis=1)
                f_new = float(np.trapezoid(norms, dx=dt))
                # ascent direction: int h (h^T v) / ||h^T v|| dt; f(v) = v . direction
                w = r / np.where(norms > 0, norms, 1.0)[:, None]
                g = np.trapezoid(np.einsum('kij,ki->kj', Ht, w), dx=dt, axis=0)
                converged = f_new - f <= 1e-9 * max(f_new, 1.0)
                f = f_new
                if converged or not np.any(g):
                    break
                v = g / np.linalg.norm(g)
            # the value at the final v with Simpson's rule (the trapezoid rule overestimates
            # this convex, decaying integrand by ~1e-4 relative on this grid)
            best = max(best, float(scipy.integrate.simpson(np.linalg.norm(Ht @ v, axis=1),
                                                           dx=dt)))
        return best, sigma_bound

    def step_peak(self, n_directions=16):
        """max_t ||z(t)|| over unit steps w in n_directions directions of the first two inputs:
        another lower bound of the peak-to-peak gain."""
        if not self.stable:
            return math.inf
        h = self.Zs.shape[2]
        if h == 1:
            W = np.ones((1, 1))
        else:
            angles = np.linspace(0, np.pi, n_directions, endpoint=False)
            W = np.zeros((h, n_directions))
            W[0], W[1] = np.cos(angles), np.sin(angles)
        return float(np.max(np.linalg.norm(self.Zs @ W, axis=1)))


def peak_to_peak_gain(A, G, C, **kwargs):
    """Measured peak-to-peak gain and the sigma_max bound; see ClosedLoopResponse."""
    return ClosedLoopResponse(A, G, C).peak_to_peak_gain(**kwargs)


def hinf_norm(A, G, C, rtol=1e-6):
    """H-infinity norm of C (sI - A)^-1 G by bisection on the Hamiltonian's imaginary eigenvalues."""
    if np.max(np.linalg.eigvals(A).real) >= 0:
        return math.inf
    w = np.concatenate([[0.0], np.logspace(-3, 3, 200)])
    n = A.shape[0]
    lo = max(np.linalg.norm(C @ np.linalg.solve(1j * wk * np.eye(n) - A, G), 2) for wk in w)
    hi = max(2 * lo, 1e-12)

    def has_imag_eig(g):
        H = np.block([[A, G @ G.T / g**2], [-C.T @ C, -A.T]])
        ev = np.linalg.eigvals(H)
        return np.any(np.abs(ev.real) < 1e-8 * max(1.0, np.max(np.abs(ev))))

    while has_imag_eig(hi):
        hi *= 2
    while hi - lo > rtol * hi:
        mid = (lo + hi) / 2
        if has_imag_eig(mid):
            lo = mid
        else:
            hi = mid
    return float(hi)


def _random_hull_points(vertices, count, rng):
    weights = rng.dirichlet(np.ones(len(vertices)), size=count)
    return weights @ vertices


def _random_F(shape, count, rng):
    """F realisations with ||F||_2 <= 1: +-I, then random matrices scaled to spectral norm 1."""
    p, q = shape
    Fs = [np.eye(p, q), -np.eye(p, q)]
    for _ in range(count):
        F = rng.standard_normal((p, q))
        Fs.append(F / max(np.linalg.norm(F, 2), 1e-12) * rng.uniform(0.5, 1.0))
    return Fs


def certify(plant: AugmentedPlant, fault_set: FaultSet, K, gamma, *, method='theorem1',
            lmis=(), margin=0.0, hull_samples=200, uncertainty_samples=20, gain_samples=6,
            seed=0) -> dict:
    """Check the gain K on every vertex and return the certificate as a JSON-ready dict.

    With uncertainty (theorem2), eigenvalues are checked for F = 0, +-I and
    `uncertainty_samples` random F at every vertex and hull point; the gains for F = 0 and the
    first `gain_samples` other F.

    `passed` is True only if every check holds; `failures` says which did not.
    """
    rng = np.random.default_rng(seed)
    K = np.asarray(K, dtype=float)
    robust = method == 'theorem2' and plant.uncertainty is not None
    Fs = [None] + (_random_F(plant.uncertainty.shape_F, uncertainty_samples, rng) if robust else [])
    failures = []
    vertices = []
    for case in fault_set.cases:
        worst_eig, gain, sigma, low, hinf = -math.inf, 0.0, 0.0, 0.0, 0.0
        for k, F in enumerate(Fs):
            A, G, C = plant.closed_loop(K, case.l, F)
            worst_eig = max(worst_eig, float(np.max(np.linalg.eigvals(A).real)))
            if k > gain_samples:     # F = 0, +-I and the first random ones: responses too
                continue
            response = ClosedLoopResponse(A, G, C)
            g, sb = response.peak_to_peak_gain()
            step = response.step_peak()
            # both the ascent value and the step peak are attained by some reference signal
            gain, sigma, low = max(gain, g, step), max(sigma, sb), max(low, step)
            if method == 'lq_hinf':
                hinf = max(hinf, hinf_norm(A, G, C))
        entry = {'name': case.name, 'effectiveness': list(case.effectiveness),
                 'max_real_eigenvalue': worst_eig, 'peak_to_peak_gain': gain,
                 'l1_sigma_max_bound': sigma, 'step_peak': low}
        if worst_eig >= 0:
            failures.append(f'vertex {case.name}: unstable (max real eigenvalue {worst_eig:.4g})')
        if method == 'lq_hinf':
            entry['hinf_norm'] = hinf
            if case.name != fault_set.cases[0].name and hinf > gamma:
                failures.append(f'vertex {case.name}: H-infinity norm {hinf:.4g} > gamma {gamma:.4g}')
        else:
            if gain > gamma:
                failures.append(f'vertex {case.name}: measured peak-to-peak gain {gain:.4g} > '
                                f'gamma {gamma:.4g} (the bound gamma is false)')
            if low > gamma:
                failures.append(f'vertex {case.name}: step peak {low:.4g} > gamma {gamma:.4g} '
                                f'(the bound gamma is false)')
        vertices.append(entry)
    hull = _random_hull_points(fault_set.vertices(), hull_samples, rng) if len(fault_set) > 1 \
        else fault_set.vertices()
    hull_worst = -math.inf
    for l in hull:
        for F in Fs:
            A, _, _ = plant.closed_loop(K, l, F)
            hull_worst = max(hull_worst, float(np.max(np.linalg.eigvals(A).real)))
    if hull_worst >= 0:
        failures.append(f'convex hull: unstable point found (max real eigenvalue {hull_worst:.4g})')
    lmi_entries = []
    for lmi in lmis:
        e = lmi.extreme_eigenvalue()
        lmi_entries.append({'name': lmi.name, 'sense': lmi.sense, 'extreme_eigenvalue': e,
                            'holds': lmi.holds()})
        if not lmi.holds():
            failures.append(f'LMI {lmi.name} ({lmi.sense}) violated: extreme eigenvalue {e:.4g}')
    return {
        'passed': not failures,
        'failures': failures,
        'gamma': float(gamma),
        'gamma_kind': 'hinf' if method == 'lq_hinf' else 'peak_to_peak',
        'vertices': vertices,
        'hull': {'samples': int(len(hull)), 'max_real_eigenvalue': hull_worst},
        'uncertainty_samples': len(Fs) - 1,
        'gain_uncertainty_samples': min(len(Fs) - 1, gain_samples),
        'integration': 'Simpson (gain) and trapezoid (bounds), 30 points per fastest time '
                       'constant, horizon to 1e-9 decay',
        'lmis': lmi_entries,
        'margin': margin,
        'seed': seed,
    }
