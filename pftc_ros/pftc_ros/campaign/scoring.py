"""The score of a campaign's runs, taken while they fly.

Each run is scored by `Scorer` while it flies (nothing is kept per sample): stayed in the
model's domain (else lost, with when and why), saturated or not, the time after each fault until
both outputs are back in the band (|y_j - r_j| <= 5 % of the manoeuvre's largest amplitude,
max_j,t |r_j(t)|) for good before the next fault, peak tracking deviations and
surface deflections, and the peak of the design's performance output z_a = C_z x_a + D_z L delta
(L delta the delivered deflections) against gamma times the peak of ||y_r||.
"""
from __future__ import annotations

import math

import numpy as np

from admire_sim_ros.aircraft.linear_model import INPUT_NAMES
from pftc_ros.sim import kernels


class Scorer:
    """Observer (pftc_ros.sim.simulate.run_batch) scoring a batch of runs while they fly; rows()
    gives one dict per run. Per sample, while a run is in the domain (pftc_ros.sim.kernels'
    score_sample does the pass over the batch):

        peak_z        max |z_a|, z_a = C_z [xi; y] + D_z (l delta), the design's
                      performance output (its certificate bounds it by gamma max ||y_ref||)
        peak_<surf>   max |delta| per surface;  saturated_time: samples with a command beyond
                      the limit, times T
        peak_dev_*    max |alpha_ref - alpha|, |beta_ref - beta| from the first fault's onset
        return_times  per fault window (from an onset to the next): the time from the onset
                      to the sample after the last one with alpha or beta outside the band
                      (band x the reference's amplitude), i.e. back inside for good; 0 if
                      never out, NaN if still out at the window's end or lost.

    On the 6-DOF (n_states >= 13) also the 6-DOF criteria (sixdof_loop.criteria's, after every
    fault), from what the batch gives per sample, nothing kept per time step:

        alpha_return_s, beta_return_s   the largest over the fault windows of the time back
                      into the output's own band for good (band x max_t |r_j(t)|, the
                      campaign's band where the output's reference is 0); inf if not back by
                      the window's end or lost; 0 without a fault
        beta_holdable whether the surfaces working at the end hold the sideslip reference at
                      the end with level wings (sixdof_loop.sideslip_holdable); if not, the
                      criterion is peak |beta| from the first onset <= BETA_BOUND_DEG instead
        peak_phi      max |Euler phi| while |theta| < THETA_VERTICAL_DEG, up to the first
                      sample it reaches it
        saturated_working   a working surface (effectiveness > 0) commanded beyond its limit
    crit_* each criterion's verdict, criteria_met all of them and in the domain."""

    def __init__(self, claims, band: float, return_within: float, linearisation=None,
                 holdable_cache: dict | None = None):
        """claims: the Claim of each run (runs of one controller best kept together);
        linearisation: the 6-DOF's (A_12, B_12) at trim, for sideslip_holdable."""
        self.claims, self.band_fraction, self.return_within = list(claims), band, return_within
        self.linearisation = linearisation
        self.holdable_cache = {} if holdable_cache is None else holdable_cache

    def start(self, runs, t, refs, n_states):
        """A batch begins (the observer protocol of pftc_ros.sim.simulate.run_batch): the
        bands, the reference peaks, the fault windows and the running scores, zero."""
        N = len(runs)
        self.sixdof = n_states >= 13
        self.runs, self.t, self.T = runs, t, t[1] - t[0]
        # per distinct reference (pftc_ros.sim.simulate.References): its amplitude max |y_ref| sets
        # the band, its peak max ||y_ref(t)|| the certified bound gamma * peak
        Y = refs.distinct
        self.band = self.band_fraction * np.max(np.abs(Y), axis=(1, 2))[refs.index]
        self.ref_peak = np.sqrt(np.max(np.einsum('nki,nki->nk', Y, Y), axis=1))[refs.index]
        n_f = self._fault_windows(runs)
        self.window = np.zeros(N, dtype=np.int64)              # faults begun so far
        self.last_out = np.full((N, n_f), -1, dtype=np.int64)   # last sample out of band
        self.peak_dev = np.zeros((N, 2))                   # |alpha, beta - reference|
        self.peak_defl = np.zeros((N, 6))
        self.peak_z = np.zeros(N)                          # of |z_a|^2
        self.sat_count = np.zeros(N, dtype=np.int64)
        self.lost = [None] * N
        self._performance_output()
        if self.sixdof:
            self._start_criteria(Y, refs.index, n_f)

    def _fault_windows(self, runs) -> int:
        """Each run's fault windows, from each onset (the period it takes effect) to the next;
        returns the most windows of a run (at least 1)."""
        self.onset_k, self.window_starts = [], {}
        for j, r in enumerate(runs):
            ks = sorted({int(math.ceil(f.start / self.T - 1e-9)) for f in r.scenario.faults})
            self.onset_k.append(ks)
            for k in ks:
                self.window_starts.setdefault(k, []).append(j)
        return max([len(o) for o in self.onset_k] + [1])

    def _performance_output(self):
        """z_a = [C_z, D_z] [xi; y; l delta] per controller, each by its nonzero entries (a
        weighted selection of errors and inputs), each run's controller as an index."""
        names = [cl.name for cl in self.claims]
        order = list(dict.fromkeys(names))
        first = [names.index(name) for name in order]
        self.z_group = np.array([order.index(name) for name in names], dtype=np.int64)
        # a 6-DOF PFTC (x_a = [int e; 6 design states]) flies a batch of its own
        if any(self.claims[j].sixdof for j in first) and len(first) > 1:
            raise ValueError('Scorer: a 6-DOF PFTC flies in a batch of its own')
        widths = {self.claims[j].C_z.shape[1] + self.claims[j].D_z.shape[1] for j in first}
        if len(widths) > 1:
            raise ValueError('Scorer: the controllers batched together must share their '
                             f'performance output\'s inputs, got widths {sorted(widths)}')
        self.z_width = widths.pop()                     # [xi; y; l delta]
        ptr, rows, cols, vals = [0], [], [], []
        for j in first:
            cl = self.claims[j]
            M = np.hstack([cl.C_z, cl.D_z])
            r, col = np.nonzero(M)
            rows += r.tolist()
            cols += col.tolist()
            vals += M[r, col].tolist()
            ptr.append(len(rows))
        self.z_sparse = (np.array(ptr, dtype=np.int64), np.array(rows, dtype=np.int64),
                         np.array(cols, dtype=np.int64), np.array(vals, dtype=float),
                         max(self.claims[j].C_z.shape[0] for j in first))

    def _start_criteria(self, Y, index, n_f: int):
        """The 6-DOF criteria's running values, zero; Y the distinct references, index each
        run's."""
        N = len(self.runs)
        # per output: its own band (the campaign's where its reference is 0)
        amp = np.max(np.abs(Y), axis=1)[index]                              # (N, 2)
        self.band2 = self.band_fraction * np.where(amp > 0, amp, np.max(amp, axis=1,
                                                                      keepdims=True))
        self.last_ab = np.full((N, n_f, 2), -1, dtype=np.int64)
        self.peak_beta = np.zeros(N)
        self.peak_phi = np.zeros(N)
        self.vertical = np.zeros(N, dtype=bool)
        self.sat_work = np.zeros(N, dtype=bool)
        self.eff_end = np.ones((N, 6))
        self.beta_ref_end = Y[:, -1, 1][index]
        from pftc_ros.synthesis.sixdof_loop import THETA_VERTICAL_DEG
        self.theta_vertical = math.radians(THETA_VERTICAL_DEG)

    def sample(self, k, s):
        """Sample k of the batch (a pftc_ros.sim.simulate.Sample): the running scores advanced by
        the compiled passes (pftc_ros.sim.kernels)."""
        started = self.window_starts.get(k)
        if started:
            self.window[started] += 1
        if k == 0 and s.xi.shape[1] + s.y.shape[1] + s.delta.shape[1] != self.z_width:
            raise ValueError(f'Scorer: the performance output takes {self.z_width} inputs '
                             f'[xi; y; l delta], the batch gives {s.xi.shape[1]} + '
                             f'{s.y.shape[1]} + {s.delta.shape[1]}')
        kernels.score_sample(k, s.y_ref, s.y, s.xi, s.delta, s.effectiveness, s.saturated,
                             s.alive, self.z_group, *self.z_sparse, self.window, self.band,
                             self.peak_defl, self.peak_z, self.sat_count, self.peak_dev,
                             self.last_out)
        if self.sixdof:
            kernels.criteria_sample(k, s.y_ref, s.y, s.x, s.effectiveness, s.saturated,
                                    s.alive, self.window, self.band2, self.last_ab,
                                    self.peak_beta, self.peak_phi, self.vertical,
                                    self.sat_work, self.theta_vertical)
            if k == len(self.t) - 1:
                self.eff_end = np.array(s.effectiveness, dtype=float)

    def _holdable(self, j) -> bool:
        from pftc_ros.synthesis.sixdof_loop import sideslip_requirement
        beta = float(self.beta_ref_end[j])
        if beta == 0.0:
            return True
        l = self.eff_end[j]
        key = l.tobytes()
        if key not in self.holdable_cache:
            # the requirement is linear in the sideslip: kept per unit sideslip (rad)
            A, B = self.linearisation
            self.holdable_cache[key] = sideslip_requirement(A, B, l, beta=1.0)
        return self.holdable_cache[key] * abs(beta) <= self.runs[j].scenario.actuators.limit

    def _criteria_row(self, j) -> dict:
        from pftc_ros.synthesis.sixdof_loop import BETA_BOUND_DEG, PHI_LIMIT_DEG, RETURN_S
        ks, n_end, lost = self.onset_k[j], len(self.t), self.lost[j] is not None
        back = []
        for c in range(2):
            times = []
            for i, k0 in enumerate(ks):
                last = self.last_ab[j, i, c]
                k1 = ks[i + 1] if i + 1 < len(ks) else n_end
                times.append(math.inf if lost or last >= k1 - 1 else
                             0.0 if last < 0 else float(self.t[last + 1] - self.t[k0]))
            back.append(max(times, default=0.0))
        holdable = self._holdable(j)
        peak_beta = float(self.peak_beta[j])
        verdict = {'crit_alpha': back[0] <= RETURN_S,
                   'crit_beta': back[1] <= RETURN_S if holdable else
                   peak_beta <= math.radians(BETA_BOUND_DEG),
                   'crit_phi': float(self.peak_phi[j]) <= math.radians(PHI_LIMIT_DEG),
                   'crit_no_saturation': not bool(self.sat_work[j]),
                   'crit_in_domain': not lost}
        names = {'crit_alpha': 'alpha not back', 'crit_beta': 'beta not back' if holdable else
                 '|beta| beyond bound', 'crit_phi': '|phi| beyond limit',
                 'crit_no_saturation': 'working surface saturated',
                 'crit_in_domain': 'left the domain'}
        row = {'alpha_return_s': back[0], 'beta_return_s': back[1], 'beta_holdable': holdable,
               'peak_beta_after_fault': peak_beta, 'peak_phi': float(self.peak_phi[j]),
               'saturated_working': bool(self.sat_work[j])}
        row.update(verdict)
        row['criteria_met'] = all(verdict.values())
        row['criteria_failed'] = '; '.join(names[k] for k, v in verdict.items() if not v)
        return row

    def stopped(self, j, t, reason):
        """Run j left the model's domain at time t, for `reason`: lost."""
        self.lost[j] = (t, reason)

    def rows(self):
        """One dict of scores per run, in the batch's order (the columns of the class docstring)."""
        out = []
        n_end = len(self.t)
        peak_z = np.sqrt(self.peak_z)
        for j, run in enumerate(self.runs):
            returns = []
            ks = self.onset_k[j]
            for i, k0 in enumerate(ks):
                k1 = ks[i + 1] if i + 1 < len(ks) else n_end
                last = self.last_out[j, i]
                if self.lost[j] is not None:
                    returns.append(math.nan)
                elif last < 0:
                    returns.append(0.0)
                elif last >= k1 - 1:
                    returns.append(math.nan)                      # still out at the window's end
                else:
                    returns.append(float(self.t[last + 1] - self.t[k0]))
            returned = all(math.isfinite(r) for r in returns)
            ok = self.lost[j] is None and returned and \
                all(r <= self.return_within for r in returns)
            row = {'in_domain': self.lost[j] is None,
                   'lost_at': math.nan if self.lost[j] is None else self.lost[j][0],
                   'lost_reason': '' if self.lost[j] is None else self.lost[j][1],
                   'saturated': bool(self.sat_count[j] > 0),
                   'saturated_time': float(self.sat_count[j] * self.T),
                   'returned': returned, 'return_times': returns,
                   'max_return_time': max(returns) if returns and returned else
                   (math.nan if returns else 0.0),
                   'survived': ok,
                   'peak_dev_alpha': float(self.peak_dev[j, 0]),
                   'peak_dev_beta': float(self.peak_dev[j, 1]),
                   'ref_peak': float(self.ref_peak[j]), 'peak_z': float(peak_z[j])}
            row.update({f'peak_{a}': float(self.peak_defl[j, i])
                        for i, a in enumerate(INPUT_NAMES)})
            if self.sixdof:
                row.update(self._criteria_row(j))
            out.append(row)
        return out

