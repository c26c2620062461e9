"""The metrics of the paper's Tables 2 and 3, computed from recorded signals.

Windows: "normal" is [0, t_f) (before the first fault), "failure" is [t_f, end]; t_s is the
reference step time, t_f the failure time. For an output y with reference r (its value after
the step) and the 5 % band |y - r| <= 0.05 |r|:

- range (normal / failure): [min y, max y] over the window;
- settling time: from t_s until y enters the band for good (within the normal window);
- overshoot (normal): max(0, max sign(r) (y - r)) / |r| over [t_s, t_f), in %;
- returning time: from t_f until y is back in the band for good (0 if it never leaves);
- overshoot (failure): max |y - r| / |r| over the failure window, in % (the paper's
  "overshoot" after the failure is the peak deviation from the reference);
- peak deflection of each surface (normal / failure): the signed position of largest
  magnitude, rad (the paper's "peak RC/LC" are these, in degrees);
- saturated: a working surface (effectiveness > 0 at that sample) commanded beyond the limit or
  at it, in the window; a failed surface's command is not counted (with its effectiveness 0 it
  moves nothing, and where the loop runs without anti-windup its command may run past the limit);
- status after the failure: 'ok'; 'diverged' (the run left the model's domain: when and why);
  'oscillatory' (never back in the band, and the error changes sign at least 3 times);
  'not returned' (never back in the band, without oscillating).

Band crossing times are interpolated linearly between samples. Times are in s, outputs and
deflections in rad (perturbations from trim, as simulate.Result records them), overshoots in %.

Examples
--------
A first-order response to a 0.1 rad step at 1 s enters the 5 % band after ln 20 s; a
disturbance of 0.02 rad at 6 s decays back into it after ln 4 s:

>>> t = np.arange(0.0, 10.001, 0.01)
>>> y = np.where(t < 1.0, 0.0, 0.1 * (1.0 - np.exp(-(t - 1.0))))
>>> y[t >= 6.0] = 0.1 + 0.02 * np.exp(-(t[t >= 6.0] - 6.0))
>>> m = output_metrics(t, y, 0.1, 1.0, 6.0)
>>> round(m.settling_time, 3), round(m.returning_time, 3), round(m.overshoot_failure, 1)
(2.996, 1.386, 20.0)
>>> m.status
'ok'
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from admire_sim_ros.aircraft.linear_model import INPUT_NAMES, OUTPUT_NAMES

#: The settling and returning band, a fraction of the reference step |r|.
BAND = 0.05


@dataclass
class OutputMetrics:
    """The metrics of one output (alpha or beta) of one run (module docstring).

    Attributes
    ----------
    range_normal : tuple of float
        (min y, max y) over the normal window (rad).
    range_failure : tuple of float or None
        (min y, max y) over the failure window (rad), of its finite samples for a run that
        diverged ((nan, nan) when it has none); None without a failure.
    settling_time : float or None
        Seconds from the step time t_s until y is in the band for good within the normal
        window; None when it is not in the band at the window's end.
    overshoot_normal : float
        The overshoot past r in the normal window after the step (%, >= 0).
    returning_time : float or None
        Seconds from the failure time t_f until y is back in the band for good (0 if it never
        leaves); None without a failure, or when it is not back by the end or diverged.
    overshoot_failure : float or None
        max |y - r| / |r| over the failure window (%; over its finite samples for a run that
        diverged, nan when it has none); None without a failure.
    status : str
        'ok', 'not returned', 'oscillatory' or 'diverged' (module docstring); 'ok' without a
        failure.
    """

    range_normal: tuple
    range_failure: tuple | None
    settling_time: float | None
    overshoot_normal: float
    returning_time: float | None
    overshoot_failure: float | None
    status: str


@dataclass
class RunMetrics:
    """The metrics of one run (or the worst case over several, `worst`).

    Attributes
    ----------
    outputs : dict
        Output name ('alpha', 'beta') -> its OutputMetrics.
    peak_normal, peak_failure : dict
        Surface name (INPUT_NAMES) -> the signed position of largest magnitude over the normal
        and the failure window (rad); nan for a window with no finite sample, None in
        peak_failure without a failure.
    saturated_normal, saturated_failure : bool
        Whether a working surface (effectiveness > 0) was commanded beyond the limit or was
        at it in the window (run_metrics); saturated_failure is False without a failure.
    status : str
        The worst output status after the failure ('diverged' for a run that left the domain).
    diverged : tuple or None
        (time s, reason) of a run that left the model's domain, else None.
    """

    outputs: dict          # output name -> OutputMetrics
    peak_normal: dict      # actuator name -> rad
    peak_failure: dict     # actuator name -> rad (None without failure)
    saturated_normal: bool
    saturated_failure: bool
    status: str            # worst output status after the failure
    diverged: tuple | None


def _entry_time(t, inside):
    """Time from which `inside` holds to the end (interpolated), None if it fails at the end."""
    if not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    if outside.size == 0:
        return float(t[0])
    i = outside[-1]
    return float(t[i + 1]) if i + 1 < t.size else None


def _interpolated_entry(t, err, bound):
    """Like _entry_time on |err| <= bound, with the crossing interpolated between samples."""
    inside = np.abs(err) <= bound
    te = _entry_time(t, inside)
    if te is None or te == t[0]:
        return te
    i = int(np.searchsorted(t, te)) - 1          # last sample outside
    e0, e1 = abs(err[i]), abs(err[i + 1])
    if e0 == e1:
        return te
    frac = (e0 - bound) / (e0 - e1)
    return float(t[i] + frac * (t[i + 1] - t[i]))


def output_metrics(t, y, r, t_step, t_fail):
    """Metrics of one output y(t) against its post-step reference value r (module docstring).

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times (s), increasing.
    y : array_like, shape (n,)
        The output at those times (rad); NaN from where a run stopped out of the domain.
    r : float
        The reference's value after the step (rad), nonzero: the band is BAND |r|.
    t_step : float
        The reference step time t_s (s).
    t_fail : float or None
        The failure time t_f (s), None for a run without failure (the normal window is then
        the whole run).

    Returns
    -------
    OutputMetrics

    Raises
    ------
    ValueError
        When r is 0.
    """
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    if r == 0:
        raise ValueError('metrics need a nonzero reference step (the band is 5 % of it)')
    bound = BAND * abs(r)
    end_normal = t_fail if t_fail is not None else t[-1] + 1.0
    normal = t < end_normal
    after_step = normal & (t >= t_step)
    yn = y[normal]
    rng_n = (float(np.nanmin(yn)), float(np.nanmax(yn)))
    ts = _interpolated_entry(t[after_step], y[after_step] - r, bound)
    settling = None if ts is None else ts - t_step
    over_n = max(0.0, float(np.nanmax(np.sign(r) * (y[after_step] - r)))) / abs(r) * 100
    if t_fail is None:
        return OutputMetrics(rng_n, None, settling, over_n, None, None, 'ok')
    fail = t >= t_fail
    tf, yf = t[fail], y[fail]
    finite = np.isfinite(yf)
    if not np.all(finite):                      # the run stopped: diverged
        yv = yf[finite]
        rng_f = (float(yv.min()), float(yv.max())) if yv.size else (math.nan, math.nan)
        dev = float(np.max(np.abs(yv - r))) / abs(r) * 100 if yv.size else math.nan
        return OutputMetrics(rng_n, rng_f, settling, over_n, None, dev, 'diverged')
    rng_f = (float(yf.min()), float(yf.max()))
    over_f = float(np.max(np.abs(yf - r))) / abs(r) * 100
    tr = _interpolated_entry(tf, yf - r, bound)
    if tr is not None:
        return OutputMetrics(rng_n, rng_f, settling, over_n, tr - t_fail, over_f, 'ok')
    err = yf - r
    signs = np.sign(err[np.abs(err) > 1e-12])
    crossings = int(np.count_nonzero(np.diff(signs)))
    status = 'oscillatory' if crossings >= 3 else 'not returned'
    return OutputMetrics(rng_n, rng_f, settling, over_n, None, over_f, status)


def _signed_peak(v):
    v = v[np.isfinite(v)]
    return float(v[np.argmax(np.abs(v))]) if v.size else math.nan


_STATUS_ORDER = ('ok', 'not returned', 'oscillatory', 'diverged')


def run_metrics(result) -> RunMetrics:
    """All the metrics of one recorded run.

    The outputs are result.y's first two columns (alpha, beta) against the last sample of the
    reference; the windows split at the scenario's failure_time; a surface counts as saturated
    where its command was beyond the limit or its position at it (to 1e-9 relative) while its
    effectiveness is > 0.

    Parameters
    ----------
    result : pftc_ros.sim.simulate.Result
        The run's record (its run's scenario gives step_time, failure_time and the actuators'
        limit).

    Returns
    -------
    RunMetrics

    Raises
    ------
    ValueError
        When an output's final reference is 0 (output_metrics).
    """
    s = result.run.scenario
    t, t_step, t_fail = result.t, s.step_time, s.failure_time
    r_final = result.y_ref[-1]
    outputs = {}
    for j, name in enumerate(OUTPUT_NAMES):
        outputs[name] = output_metrics(t, result.y[:, j], float(r_final[j]), t_step, t_fail)
    normal = t < (t_fail if t_fail is not None else math.inf)
    limit = s.actuators.limit
    at_limit = (result.saturated | (np.abs(result.delta) >= limit * (1 - 1e-9))) \
        & ~(np.asarray(result.effectiveness) <= 0)
    peak_n = {a: _signed_peak(result.delta[normal, i]) for i, a in enumerate(INPUT_NAMES)}
    if t_fail is None:
        peak_f, sat_f = {a: None for a in INPUT_NAMES}, False
    else:
        peak_f = {a: _signed_peak(result.delta[~normal, i]) for i, a in enumerate(INPUT_NAMES)}
        sat_f = bool(np.any(at_limit[~normal]))
    status = max((o.status for o in outputs.values()), key=_STATUS_ORDER.index)
    if result.diverged is not None:
        status = 'diverged'
    return RunMetrics(outputs, peak_n, peak_f, bool(np.any(at_limit[normal])), sat_f, status,
                      result.diverged)


def status_line(m: RunMetrics) -> str:
    """The run's status as one line of text, each output's status added where they differ.

    Parameters
    ----------
    m : RunMetrics

    Returns
    -------
    str
        'status after the failure: <status>', followed by ' (alpha <status>, beta <status>)'
        when the outputs' statuses differ and the run did not diverge.
    """
    line = f'status after the failure: {m.status}'
    each = {name: o.status for name, o in m.outputs.items()}
    if m.status != 'diverged' and len(set(each.values())) > 1:
        line += ' (' + ', '.join(f'{name} {st}' for name, st in each.items()) + ')'
    return line


def worst(metrics_list) -> RunMetrics:
    """Per-metric worst case over several runs (uncertainty realisations) of one controller.

    Widest ranges, longest times, largest overshoots, the peaks of largest magnitude (signed),
    the worst status (ok < not returned < oscillatory < diverged), saturated where any run
    saturated, the earliest divergence. A time or range that is None in any run (never settled,
    not returned) is None in the worst case.

    Parameters
    ----------
    metrics_list : sequence of RunMetrics
        At least one.

    Returns
    -------
    RunMetrics
        The worst case; its peaks are None for a surface with no finite peak in any run.
    """
    def longest(values):
        return None if any(v is None for v in values) else max(values)

    def widest(ranges):
        if any(r is None for r in ranges):
            return None
        return (min(r[0] for r in ranges), max(r[1] for r in ranges))

    outputs = {}
    for name in OUTPUT_NAMES:
        os_ = [m.outputs[name] for m in metrics_list]
        over_f = [o.overshoot_failure for o in os_]
        outputs[name] = OutputMetrics(
            widest([o.range_normal for o in os_]), widest([o.range_failure for o in os_]),
            longest([o.settling_time for o in os_]), max(o.overshoot_normal for o in os_),
            longest([o.returning_time for o in os_]),
            None if any(v is None for v in over_f) else max(over_f),
            max((o.status for o in os_), key=_STATUS_ORDER.index))

    def biggest(dicts):
        out = {}
        for a in INPUT_NAMES:
            vals = [d[a] for d in dicts if d[a] is not None and math.isfinite(d[a])]
            out[a] = max(vals, key=abs) if vals else None
        return out

    diverged = [m.diverged for m in metrics_list if m.diverged is not None]
    return RunMetrics(outputs, biggest([m.peak_normal for m in metrics_list]),
                      biggest([m.peak_failure for m in metrics_list]),
                      any(m.saturated_normal for m in metrics_list),
                      any(m.saturated_failure for m in metrics_list),
                      max((m.status for m in metrics_list), key=_STATUS_ORDER.index),
                      min(diverged) if diverged else None)
