"""Voting among redundant sensing-and-control lanes, and the lane faults that exercise it
(ROS-free, numpy only).

Up to three lanes (each its own sensors and controller) send a command for every control
period: the six surface deflections, rad, in INPUT_NAMES order. The actuators take one command
per period from `Voter.vote`, given each lane's command for the period, or None where it is
missing (not come, or past the period's deadline).

Selection, per surface, among the lanes that are in the vote and whose command is present and
finite this period (the candidates):

    3 candidates   the mid value (the middle one of the three; always one of the given values)
    2 candidates   agreeing (|a - b| <= TOL on every surface): the mean 0.5 a + 0.5 b, exactly
                   a where a == b; disagreeing: one of them, kept (below)
    1 candidate    that lane
    0 candidates   none (Vote.command None): the caller holds the surfaces

The mid value of three always lies between the two healthy lanes' commands when one lane is
faulty, so it is never further from a healthy command than the healthy pair's own spread.

Checks, per lane and period: 'missing' (None, or not six values), 'non-finite', 'out of
tolerance' (further than TOL from the selection on some surface), or 'ok'. A lane in the vote
whose check fails for P consecutive votes is voted out (event ('out', lane, reason), the reason
the check of that P-th vote). A lane out of the vote rejoins (event ('rejoin', lane)) after P
consecutive votes that are 'ok' against the selection made without it: present, finite and
within TOL on every surface. With no lane in the vote there is nothing to compare with: a lane
rejoins after P consecutive votes with a present, finite command. While lanes are in the vote
but none gives a selection, an out lane cannot show agreement and its count starts again.
Consecutive means consecutive calls of `vote`: the caller votes every control period (a period
with no command from anyone is a vote with every command None).

Latch (LATCH = 3): a lane's LATCH-th vote-out of the flight holds it out for good (event
('latched', lane) after that 'out'), as flight-control voters latch a lane that keeps failing
rather than readmit it each time it agrees again for a while: a lane stuck near the healthy
commands, or one whose fault comes and goes, otherwise goes out and back in for as long as the
fault lasts (a realtime flight of a stuck lane beside noisy healthy ones: 12 vote-outs and 11
rejoins). The vote-outs before the LATCH-th are forgiven (a lane killed and respawned, one
voted out on late messages). A latched lane comes back only when no lane is in the vote - a
command from a latched lane is then better than holding the surfaces - and is latched out
again when another lane rejoins. latch 0: no latch, every lane that agrees again for P
periods rejoins.

Two lanes that disagree, with no third to arbitrate: comparison alone cannot tell which is
wrong. At the first period of the disagreement `choose` picks one, which is then kept while
the disagreement lasts (so the selection does not switch between them from period to period);
the other's check is 'out of tolerance', and after P periods it is voted out and the kept lane
flies alone. If they agree again within P periods, both stay and the mean is flown again.
`choose` looks, on the surfaces where they disagree, for (1) a stale lane: its command bitwise
its own previous one while the other's changed (a stuck lane); (2) an abrupt lane: its command
more than TOL from the straight line through its previous two while the other's is not (a bias,
a scale factor or erratic noise setting in); (3) failing both, it keeps the lane nearer the
previous selection. Why in this order: the law's command is smooth except at a reference
step, which moves both lanes alike (in the replay of Scenario 1 a healthy lane leaves its
extrapolation by more than TOL only at the 1 s step, by 2.3 deg; elsewhere by at most 0.32 deg),
so a lane that jumps on its own is the faulty one. A stuck lane is often revealed by such a
step, when the healthy lane jumps and it does not: the abrupt test would then keep the stuck
lane (measured: 0.248 rad, 14 deg, from the healthy command), which the stale test prevents.
What remains ambiguous: noise-free and at rest, a healthy lane is stale too, and a bias setting
in then looks like the healthy lane being stuck; the biased lane is kept (measured: 2 deg from
the healthy command, the bias). Keeping a biased lane flies a constant offset, which the lane's
own integrators then act on through the tracking error; keeping a stuck lane flies no control
at all, hence this order. With sensor noise no healthy lane repeats itself bitwise, and the
ambiguity goes. Only a third lane, or a monitor inside each lane, removes it.

TOL and P (defaults TOL = 1 deg = 0.01745 rad, P = 5 periods = 50 ms at 100 Hz; every figure
from bench/voter_tolerance.py):

- Spread of healthy lanes. Two lanes measuring one state with independent sensor noise command
  u_a - u_b = K_x (n_a - n_b) + K_e (xi_a - xi_b), the integrators xi summing T times the
  measured error, so their difference is a random walk: for a noise of sigma on every channel
  the difference on a surface has the standard deviation sigma sqrt(S_p^2 + S_i^2 t), t the
  time since the lanes' integrators were last equal. For pftc_theorem1 (the graph's default)
  S_p = 55.6 and S_i = 7.93 s^-1/2 on the canards (its largest surfaces): 82.9 sigma at 60 s,
  the longest scenario. Every committed scenario has noise_std 0, and the lanes of one plant
  are then bitwise equal: the spread of the configured noise is 0 (replay of Scenario 1 for
  60 s with the committed gains: 0.0 rad between lanes, all bitwise equal). TOL is therefore
  set by the faults it must catch and the noise it must stand.
- TOL = 1 deg is half the 2 deg bias that must be caught, so that a healthy lane and a lane
  biased by 2 deg lie equally far on either side of it (with three lanes the faulty lane lies
  b from the mid value, a healthy one at most the healthy spread). With TOL six standard
  deviations above the spread, a healthy lane crosses it on a given surface and period with
  probability 2 Q(6) = 2.0e-9; over six surfaces and the two other lanes at most 2.4e-8 a
  period, 1.4e-4 in a 60 s flight taking no credit for P. Six standard deviations at 60 s hold
  for sensor noise up to sigma = TOL / (6 x 82.9) = 3.5e-5 rad (0.002 deg, or rad/s) on every
  channel with pftc_theorem1 (2.4e-5 with pftc_envelope, 2.5e-4 with nominal_p2p); with the
  lanes' integrators equalised, which removes the random walk, up to 5.2e-5. Monte Carlo, 100
  flights of three lanes (replay of Scenario 1 for 60 s): at that noise no lane-period beyond
  TOL and no vote-out; at twice it 5.4e-5 of the lane-periods beyond TOL, no vote-out; at three
  times 3 flights of 100 with a vote-out, at four times 22. A noisier lane set needs a larger
  TOL, or the lanes' integrators equalised.
- P = 5: the proportional part of the spread is white, so P consecutive crossings have
  probability (2.4e-8)^5 a period; the integrator part changes slowly, so P gives it little and
  the 6-sigma margin covers it. P is what stands late or lost messages: a lane whose command is
  late with probability d a period, independently, is voted out wrongly with probability d^P a
  period (1e-10 for d = 1 %, 6e-7 in a 60 s flight; 0.002 a flight for d = 5 %), and rejoins P
  periods later. Measured on the replay, a fault on one lane from 5 s: a bias of 1.5 or 2 deg
  (on all surfaces or one), a scale factor of 1.5 or 0, erratic noise of 2 deg, a silent lane:
  each out after exactly P = 5 periods (50 ms, one actuator time constant), with three lanes
  and with two; meanwhile the mid value of three never left the healthy pair's range, and two
  lanes flew the healthy one. A stuck lane is out once the healthy commands move more than TOL
  from where it stuck (16 periods for one stuck just before the 1 s step; never for one stuck
  at 5 s, the commands staying within TOL of it there); erratic noise of 0.5 deg crosses TOL
  only now and then and took 643 periods, while the selection stayed within 0.5 deg of the
  healthy command.

Lane faults (what the fault injector does to one lane's command, `LaneFault`, `apply`):
biased (adds `value` rad), stuck (holds the command of the fault's first period), scaled
(multiplies by `value`), erratic (adds gaussian noise of standard deviation `value` rad, drawn
from the fault's seed and the period, so a run is reproducible), silent (no command); each on
the named surfaces (default all) from `start` s for `duration` s (PERMANENT: for good), acting
at the periods whose start time t has start <= t < start + duration (to 1 ns: t = k T in
floating point).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from admire_sim_ros.actuators import (
    MAX_FAULT_TIME,
    MIN_FAULT_DURATION,
    PERMANENT,
    FaultSpecError,
    resolve_actuators,
    shorten,
)
from admire_sim_ros.aircraft.linear_model import INPUT_NAMES
from admire_sim_ros.checks import is_number

#: The default tolerance between a lane's command and the selection, per surface (rad).
TOL = math.radians(1.0)
#: The default number of consecutive periods that vote a lane out, and that bring it back.
P = 5
#: The default vote-out of the flight that latches a lane out (0: none).
LATCH = 3
#: The most lanes the voter takes.
MAX_LANES = 3
#: Surfaces per command.
SURFACES = len(INPUT_NAMES)

#: A lane's check in one period.
OK, MISSING, NON_FINITE, OUT_OF_TOLERANCE = 'ok', 'missing', 'non-finite', 'out of tolerance'
#: Why a latched lane that came back with no lane in the vote goes out when another rejoins.
LATCHED = 'latched'
#: How a vote selected its command.
MODES = ('mid', 'mean', 'kept', 'single', 'none')


# --- the pure functions ----------------------------------------------------------------------

def mid_value(a, b, c):
    """The middle of three values, per element.

    Parameters
    ----------
    a, b, c : array_like
        Three commands of one shape (rad).

    Returns
    -------
    numpy.ndarray
        max(min(a, b), min(max(a, b), c)) elementwise: one of the three values exactly (no
        arithmetic), so three equal commands give that command bitwise.

    Examples
    --------
    >>> mid_value([1.0, 5.0], [3.0, 2.0], [2.0, 9.0])
    array([2., 5.])
    """
    a, b, c = (np.asarray(v, dtype=float) for v in (a, b, c))
    return np.maximum(np.minimum(a, b), np.minimum(np.maximum(a, b), c))


def pair_mean(a, b):
    """The mean of two commands, per element: 0.5 a + 0.5 b (no overflow for finite values),
    and exactly a where a == b.

    Parameters
    ----------
    a, b : array_like
        Two commands of one shape (rad).

    Returns
    -------
    numpy.ndarray
        The elementwise mean.

    Examples
    --------
    >>> pair_mean([0.1, 0.2], [0.1, 0.3])
    array([0.1 , 0.25])
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return np.where(a == b, a, 0.5 * a + 0.5 * b)


def deviation(command, selected) -> float:
    """The largest surface difference |command - selected| (rad); nan when either is None.

    Parameters
    ----------
    command, selected : array_like or None
        A lane's command and the selection (rad), of one shape.

    Returns
    -------
    float
    """
    if command is None or selected is None:
        return math.nan
    return float(np.max(np.abs(np.asarray(command) - np.asarray(selected))))


def within(command, selected, tol) -> bool:
    """True when |command - selected| <= tol on every surface.

    Parameters
    ----------
    command, selected : array_like
        A lane's command and the selection (rad), of one shape.
    tol : float or array_like
        The tolerance (rad), a scalar or one per surface.

    Returns
    -------
    bool
    """
    return bool(np.all(np.abs(np.asarray(command) - np.asarray(selected)) <= tol))


def classify(command, surfaces: int = SURFACES):
    """A lane's command as (check, values), the check of its form alone.

    Parameters
    ----------
    command : array_like or None
        What the lane sent for the period.
    surfaces : int
        The number of values a command has.

    Returns
    -------
    tuple
        (MISSING, None) for None or anything that is not `surfaces` numbers, (NON_FINITE, None)
        for a nan or an infinity, else (OK, a float array of its own, so that the caller's
        later changes do not reach the vote).

    Examples
    --------
    >>> classify([0.0] * 5)
    ('missing', None)
    >>> classify([float('nan')] * 6)
    ('non-finite', None)
    """
    if command is None:
        return MISSING, None
    try:
        values = np.array(command, dtype=float)
    except (TypeError, ValueError):
        return MISSING, None
    if values.shape != (surfaces,):
        return MISSING, None
    if not np.isfinite(values).all():
        return NON_FINITE, None
    return OK, values


def choose(a, b, tol, previous=None, history_a=(), history_b=()):
    """Which of two disagreeing commands to keep, with no third lane to arbitrate.

    On the surfaces where they disagree (|a - b| > tol), in this order:

    1. stale: a lane whose command there is bitwise its own previous one is the suspect when
       the other's changed (a stuck lane sends the same bits while the flight moves on; with
       sensor noise no healthy lane repeats itself exactly);
    2. abrupt: a lane whose command there left its own straight-line extrapolation from its
       previous two (c - 2 c_1 + c_2) by more than tol is the suspect when the other did not
       (the law's command is smooth between reference steps, and a reference step moves both
       lanes alike; a bias, an erratic lane, a scale factor setting in jump);
    3. nearer: the lane nearer the previous selection (largest surface difference); a tie, or
       no previous selection, keeps a.

    Parameters
    ----------
    a, b : numpy.ndarray
        The two commands (rad).
    tol : float or numpy.ndarray
    previous : numpy.ndarray, optional
        The previous selection.
    history_a, history_b : sequence of numpy.ndarray
        Each lane's own commands of the previous periods, latest first: step 1 needs one,
        step 2 two, of both lanes.

    Returns
    -------
    tuple
        (0 to keep a or 1 to keep b, the step that decided: 'stale', 'abrupt' or 'nearer').
    """
    split = np.abs(a - b) > tol
    if split.any() and len(history_a) >= 1 and len(history_b) >= 1:
        stale_a = bool((a[split] == history_a[0][split]).all())
        stale_b = bool((b[split] == history_b[0][split]).all())
        if stale_a != stale_b:
            return (1 if stale_a else 0), 'stale'
        if len(history_a) >= 2 and len(history_b) >= 2:
            tol_split = np.broadcast_to(tol, split.shape)[split]
            abrupt_a, abrupt_b = (bool((np.abs(c - 2 * h[0] + h[1])[split] > tol_split).any())
                                  for c, h in ((a, history_a), (b, history_b)))
            if abrupt_a != abrupt_b:
                return (1 if abrupt_a else 0), 'abrupt'
    if previous is not None and deviation(b, previous) < deviation(a, previous):
        return 1, 'nearer'
    return 0, 'nearer'


def select(candidates: dict, tol, previous=None, trusted=None, history=None):
    """The selection among the candidates of one period (see the module docstring).

    Parameters
    ----------
    candidates : dict
        lane index -> command (float array), the lanes in the vote with a present, finite
        command; at most three.
    tol : float or numpy.ndarray
        The tolerance (rad), a scalar or one per surface.
    previous : numpy.ndarray, optional
        The previous selection.
    trusted : tuple, optional
        (lane, step, pair) kept in a two-lane disagreement already going on between the
        lanes `pair`; kept while the candidates are that pair and still disagree.
    history : dict, optional
        lane index -> its own commands of the previous periods, latest first (for
        `choose`).

    Returns
    -------
    tuple
        (command or None, mode (one of MODES), lanes used (tuple), trusted (lane, step,
        pair) or None).

    Raises
    ------
    ValueError
        With more than three candidates.
    """
    lanes = sorted(candidates)
    if len(lanes) > MAX_LANES:
        raise ValueError(f'candidates: at most {MAX_LANES} lanes, got {len(lanes)}')
    if not lanes:
        return None, 'none', (), None
    if len(lanes) == 1:
        return candidates[lanes[0]], 'single', (lanes[0],), None
    if len(lanes) == 3:
        return mid_value(*(candidates[j] for j in lanes)), 'mid', tuple(lanes), None
    a, b = (candidates[j] for j in lanes)
    if within(a, b, tol):
        return pair_mean(a, b), 'mean', tuple(lanes), None
    if trusted is None or trusted[2] != tuple(lanes):
        history = history or {}
        pick, step = choose(a, b, tol, previous, history.get(lanes[0], ()),
                            history.get(lanes[1], ()))
        trusted = (lanes[pick], step, tuple(lanes))
    return candidates[trusted[0]], 'kept', (trusted[0],), trusted


# --- the voter -------------------------------------------------------------------------------

@dataclass
class LaneState:
    """One lane in the voter: in the vote or not, and its count of consecutive checks.

    Attributes
    ----------
    in_vote : bool
        Whether the lane is in the vote.
    count : int
        Consecutive failing checks (in the vote) or consecutive agreeing ones (out of it).
    reason : str or None
        The check that voted it out; None if never voted out, or rejoined.
    outs : int
        Its vote-outs so far.
    latched : bool
        Whether it is latched out (its `latch`-th vote-out): it rejoins only a vote with no
        lane in.
    """

    in_vote: bool = True
    count: int = 0
    reason: str | None = None          # why it was voted out (None: never, or rejoined)
    outs: int = 0
    latched: bool = False


@dataclass(frozen=True)
class Vote:
    """The outcome of one period's vote.

    Attributes
    ----------
    period : int
    command : numpy.ndarray or None
        The selected command (rad, read-only), None when no lane gives one.
    mode : str
        How it was selected (one of MODES).
    used : tuple
        The lanes it was selected from.
    checks : tuple
        Each lane's check this period (OK, MISSING, NON_FINITE, OUT_OF_TOLERANCE).
    deviation : tuple
        Each lane's largest surface difference from the selection (rad; nan without one).
    lanes_in : tuple
        Each lane in the vote after this period (bool).
    events : tuple
        ('out', lane, reason), ('latched', lane) after the out that latches it, and
        ('rejoin', lane), in lane order.
    kept : tuple or None
        With two disagreeing lanes: (the lane kept, the step of `choose` that decided).
    """

    period: int
    command: np.ndarray | None
    mode: str
    used: tuple
    checks: tuple
    deviation: tuple
    lanes_in: tuple
    events: tuple = field(default=())
    kept: tuple | None = None


class Voter:
    """The lanes' states and the vote of each period.

    Parameters
    ----------
    lanes : int
        1, 2 or 3.
    tol : float or array_like
        The tolerance (rad), a scalar or one per surface (> 0, finite).
    periods : int
        P, the consecutive periods that vote a lane out and bring it back (>= 1).
    latch : int
        The vote-out that latches a lane out (>= 1; 0: none; see the module docstring).

    Attributes
    ----------
    states : list of LaneState
        Each lane's state.
    previous : numpy.ndarray or None
        The last selection made.

    Raises
    ------
    ValueError
        For a number of lanes, a tolerance, a P or a latch outside what is accepted.

    Examples
    --------
    Three lanes, the third biased by 0.1 rad: the mid value flies the healthy pair's range,
    and the biased lane is voted out at its P-th failing check:

    >>> voter = Voter(3)
    >>> good = np.full(6, 0.02)
    >>> votes = [voter.vote([good, good + 0.001, good + 0.1], k) for k in range(P)]
    >>> votes[0].mode, votes[0].checks, float(votes[0].command[0])
    ('mid', ('ok', 'ok', 'out of tolerance'), 0.021)
    >>> votes[-1].events, voter.lanes_in
    ((('out', 2, 'out of tolerance'),), (0, 1))
    """

    def __init__(self, lanes: int, tol=TOL, periods: int = P, latch: int = LATCH):
        if isinstance(lanes, bool) or not isinstance(lanes, int) or not 1 <= lanes <= MAX_LANES:
            raise ValueError(f'lanes: 1 to {MAX_LANES} lanes, got {shorten(lanes)}')
        tol_arr = np.array(tol, dtype=float)
        if tol_arr.shape not in ((), (SURFACES,)) or not np.all(np.isfinite(tol_arr)) \
                or not np.all(tol_arr > 0):
            raise ValueError(f'tol: a finite tolerance > 0 rad, or {SURFACES} of them (one per '
                             f'surface), got {shorten(tol)}')
        if isinstance(periods, bool) or not isinstance(periods, int) or periods < 1:
            raise ValueError(f'periods: an integer >= 1, got {shorten(periods)}')
        if isinstance(latch, bool) or not isinstance(latch, int) or latch < 0:
            raise ValueError(f'latch: an integer >= 1, or 0 for no latch, got {shorten(latch)}')
        self.lanes, self.tol, self.periods, self.latch = lanes, tol_arr, periods, latch
        self.states = [LaneState() for _ in range(lanes)]
        self.previous = None           # the last selection made (None: none yet)
        self.trusted = None            # (lane, step, pair) kept in a two-lane disagreement
        self.history = {}              # lane -> its commands of the last two periods
        self.last_period = None

    @property
    def lanes_in(self) -> tuple:
        """The lanes in the vote (their indices)."""
        return tuple(j for j, s in enumerate(self.states) if s.in_vote)

    def _count(self, j, state, check, selected: bool, anyone_in: bool) -> list:
        """Lane j's counts after its check of this vote; its events (out, latched, rejoin)."""
        if state.in_vote:
            state.count = state.count + 1 if check != OK else 0
            if state.count < self.periods:
                return []
            state.in_vote, state.count, state.reason = False, 0, check
            state.outs += 1
            if self.latch and state.outs >= self.latch and not state.latched:
                state.latched = True
                return [('out', j, check), ('latched', j)]
            return [('out', j, check)]
        agreeing = check == OK and (selected or not anyone_in) and \
            (not state.latched or not anyone_in)
        state.count = state.count + 1 if agreeing else 0
        if state.count < self.periods:
            return []
        state.in_vote, state.count, state.reason = True, 0, None
        return [('rejoin', j)]

    def vote(self, commands, period: int) -> Vote:
        """Vote one control period.

        Parameters
        ----------
        commands : sequence
            One entry per lane: its command for the period (six values, rad), or None when
            it is missing.
        period : int
            The control period (later than the last one voted).

        Returns
        -------
        Vote

        Raises
        ------
        ValueError
            When `commands` has not one entry per lane, or `period` is not later than the last
            period voted.
        """
        if len(commands) != self.lanes:
            raise ValueError(f'commands: one per lane ({self.lanes}), got {len(commands)}')
        if isinstance(period, bool) or not isinstance(period, (int, np.integer)):
            raise ValueError(f'period: an integer, got {shorten(period)}')
        period = int(period)
        if self.last_period is not None and period <= self.last_period:
            raise ValueError(f'period: {period} is not later than the last voted '
                             f'({self.last_period})')
        self.last_period = period
        classified = [classify(c) for c in commands]
        candidates = {j: v for j, ((_, v), s) in enumerate(zip(classified, self.states))
                      if v is not None and s.in_vote}
        selected, mode, used, self.trusted = select(candidates, self.tol, self.previous,
                                                    self.trusted, self.history)
        self.history = {j: (v,) + self.history.get(j, ())[:1]
                        for j, (_, v) in enumerate(classified) if v is not None}
        kept = self.trusted[:2] if mode == 'kept' else None
        anyone_in = any(s.in_vote for s in self.states)
        checks, devs, events = [], [], []
        for j, ((check, value), state) in enumerate(zip(classified, self.states)):
            if value is None or selected is None:
                devs.append(math.nan)
            else:
                diff = np.abs(value - selected)
                devs.append(float(diff.max()))
                if not (diff <= self.tol).all():
                    check = OUT_OF_TOLERANCE
            checks.append(check)
            events.extend(self._count(j, state, check, selected is not None, anyone_in))
        if any(e[0] == 'rejoin' and not self.states[e[1]].latched for e in events):
            for j, state in enumerate(self.states):   # a lane back that is not latched:
                if state.latched and state.in_vote:     # the latched ones go out again
                    state.in_vote, state.count, state.reason = False, 0, LATCHED
                    events.append(('out', j, LATCHED))
        if self.trusted is not None and not self.states[self.trusted[0]].in_vote:
            self.trusted = None
        if selected is not None:
            self.previous = selected
            selected = selected.copy()
            selected.flags.writeable = False
        return Vote(period, selected, mode, used, tuple(checks), tuple(devs),
                    tuple(s.in_vote for s in self.states), tuple(events), kept)


# --- lane faults -----------------------------------------------------------------------------

LANE_FAULT_KINDS = ('biased', 'stuck', 'scaled', 'erratic', 'silent')
#: Kinds that take a value: biased (rad added), scaled (factor), erratic (standard deviation,
#: rad).
VALUED_KINDS = ('biased', 'scaled', 'erratic')
#: The largest bias and erratic standard deviation (rad), and the largest |scale factor|.
MAX_BIAS = math.pi / 2
MAX_SCALE = 100.0
#: The tolerance on a fault's window (s): t = k T is computed in floating point.
TIME_TOL = 1e-9


class LaneFaultError(FaultSpecError):
    """A lane fault that cannot be applied: `field` names it (kind, lane, start, duration,
    value, surfaces, seed, type, faults), `reason` says what was given and what is accepted;
    str() is 'field: reason'."""




@dataclass(frozen=True)
class LaneFault:
    """A fault of one lane's command (see the module docstring), checked when made.

    Parameters
    ----------
    kind : str
        One of LANE_FAULT_KINDS.
    start : float
        s, finite, in [0, MAX_FAULT_TIME].
    duration : float
        s, in [MIN_FAULT_DURATION, MAX_FAULT_TIME], or PERMANENT (+inf).
    value : float, optional
        biased: the bias (rad, |value| <= pi/2); scaled: the factor (finite, |value| <=
        MAX_SCALE); erratic: the standard deviation (rad, in (0, pi/2]); stuck and silent
        take none (None or 0).
    lane : int
        The lane it acts on, 0 .. MAX_LANES - 1 (what the injector files it under).
    surfaces : str or sequence of str, optional
        Surface names or groups (as for actuator faults: 'rc', 'elevons', ...); None for all
        six. Stored as a tuple of indices into INPUT_NAMES. A silent lane sends nothing, for
        all surfaces.
    seed : int
        The erratic noise's seed, 0 .. 2**63 - 1.

    Raises
    ------
    LaneFaultError
        Naming the field, the value given and what is accepted.
    """

    kind: str
    start: float
    duration: float = PERMANENT
    value: float | None = None
    lane: int = 0
    surfaces: tuple | None = None
    seed: int = 0

    def __post_init__(self):
        kind, value = self.kind, self.value
        if not isinstance(kind, str) or kind not in LANE_FAULT_KINDS:
            raise LaneFaultError('kind', f'unknown lane fault kind {shorten(kind)}; accepted: '
                                         f'{", ".join(LANE_FAULT_KINDS)}')
        if not is_number(self.lane) or int(self.lane) != self.lane or \
                not 0 <= self.lane < MAX_LANES:
            raise LaneFaultError('lane', f'a lane index 0 to {MAX_LANES - 1} is expected, got '
                                         f'{shorten(self.lane)}')
        if not is_number(self.start) or not math.isfinite(self.start) or \
                not 0 <= self.start <= MAX_FAULT_TIME:
            raise LaneFaultError('start', f'a time in [0, {MAX_FAULT_TIME:g}] s is expected, '
                                          f'got {shorten(self.start)}')
        d = self.duration
        if not is_number(d) or math.isnan(d) or (
                d != PERMANENT and not MIN_FAULT_DURATION <= d <= MAX_FAULT_TIME):
            raise LaneFaultError('duration', f'a time in [{MIN_FAULT_DURATION:g}, '
                                             f'{MAX_FAULT_TIME:g}] s, or inf for good, is '
                                             f'expected, got {shorten(d)}')
        if kind in VALUED_KINDS:
            if not is_number(value) or not math.isfinite(value):
                raise LaneFaultError('value', f'a {kind} lane fault needs a finite value, got '
                                              f'{shorten(value)}')
            if kind == 'biased' and abs(value) > MAX_BIAS:
                raise LaneFaultError('value', f'a bias within +-{MAX_BIAS:.4f} rad is '
                                              f'expected, got {value:g} rad')
            if kind == 'scaled' and abs(value) > MAX_SCALE:
                raise LaneFaultError('value', f'a scale factor within +-{MAX_SCALE:g} is '
                                              f'expected, got {value:g}')
            if kind == 'erratic' and not 0 < value <= MAX_BIAS:
                raise LaneFaultError('value', f'a standard deviation in (0, {MAX_BIAS:.4f}] '
                                              f'rad is expected, got {value:g} rad')
            value = float(value)
        elif value is None or (is_number(value) and value == 0):
            value = None
        else:
            raise LaneFaultError('value', f'a {kind} lane fault takes no value (give none or '
                                          f'0), got {shorten(value)}')
        if self.surfaces is None or kind == 'silent':
            surfaces = tuple(range(SURFACES))
        else:
            names = self.surfaces
            if isinstance(names, (list, tuple)) and names and all(
                    is_number(i) and not isinstance(i, float) for i in names):
                if not all(0 <= i < SURFACES for i in names):
                    raise LaneFaultError('surfaces', f'surface indices 0 to {SURFACES - 1} are '
                                                     f'expected, got {shorten(names)}')
                surfaces = tuple(sorted(set(int(i) for i in names)))
            else:
                try:
                    surfaces = resolve_actuators(names)
                except FaultSpecError as exc:
                    raise LaneFaultError('surfaces', exc.reason) from None
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or \
                not 0 <= self.seed < 2 ** 63:
            raise LaneFaultError('seed', f'an integer in [0, 2**63) is expected, got '
                                         f'{shorten(self.seed)}')
        for name, v in (('start', float(self.start)), ('duration', float(d)),
                        ('value', value), ('lane', int(self.lane)), ('surfaces', surfaces),
                        ('seed', int(self.seed))):
            object.__setattr__(self, name, v)

    @property
    def end(self) -> float:
        """start + duration (s; inf for good)."""
        return self.start + self.duration

    def active(self, t: float) -> bool:
        """Whether the fault acts on the period starting at t (s): start <= t < end, to TIME_TOL.

        Parameters
        ----------
        t : float
            The period's start time (s).

        Returns
        -------
        bool
        """
        return self.start - TIME_TOL <= t < self.end - TIME_TOL


def erratic_noise(seed: int, period: int, sigma: float, size: int = SURFACES) -> np.ndarray:
    """The erratic fault's noise of one period, the same for the same seed and period whatever
    was drawn before.

    Parameters
    ----------
    seed : int
        The fault's seed.
    period : int
        The control period, >= 0.
    sigma : float
        The standard deviation (rad).
    size : int
        The number of values (the fault's surfaces).

    Returns
    -------
    numpy.ndarray, shape (size,)
        Gaussian values (rad) from numpy's default generator seeded with [seed, period].

    Raises
    ------
    ValueError
        For a period that is not an integer >= 0.
    """
    if isinstance(period, bool) or not isinstance(period, (int, np.integer)) or period < 0:
        raise ValueError(f'period: an integer >= 0, got {shorten(period)}')
    return sigma * np.random.default_rng([int(seed), int(period)]).standard_normal(size)


def apply(fault: LaneFault, lane_command, t: float, period: int, held=None):
    """One lane's command after `fault`, for the period starting at t.

    Parameters
    ----------
    fault : LaneFault
    lane_command : array_like or None
        The lane's command (six values, rad); None when the lane sends none.
    t : float
        The period's start time (s).
    period : int
        The control period (the erratic noise's draw).
    held : array_like, optional
        For a stuck fault: the command of its first active period (LaneFaults keeps it);
        None at that first period, when the command itself is held.

    Returns
    -------
    numpy.ndarray or None
        A new array (the given one is not changed), or None for a silent lane (and for a
        missing command).
    """
    if lane_command is None:
        return None
    command = np.array(lane_command, dtype=float)
    if not fault.active(t):
        return command
    idx = list(fault.surfaces)
    if fault.kind == 'silent':
        return None
    if fault.kind == 'biased':
        command[idx] += fault.value
    elif fault.kind == 'scaled':
        command[idx] *= fault.value
    elif fault.kind == 'erratic':
        command[idx] += erratic_noise(fault.seed, period, fault.value, len(idx))
    elif held is not None:                      # stuck
        command[idx] = np.asarray(held, dtype=float)[idx]
    return command


class LaneFaults:
    """The faults of one lane, applied in order each period, holding what stuck faults hold.

    Parameters
    ----------
    faults : sequence of LaneFault
        Faults of one lane; two sharing a surface must not overlap in time.

    Raises
    ------
    LaneFaultError
        For faults of different lanes, or two overlapping on a surface.
    """

    def __init__(self, faults=()):
        self.faults = tuple(faults)
        for f in self.faults:
            if not isinstance(f, LaneFault):
                raise LaneFaultError('faults', f'LaneFault expected, got {shorten(f)}')
        lanes = {f.lane for f in self.faults}
        if len(lanes) > 1:
            raise LaneFaultError('lane', f'faults of one lane are expected, got lanes '
                                         f'{sorted(lanes)}')
        for i, f in enumerate(self.faults):
            for g in self.faults[i + 1:]:
                if set(f.surfaces) & set(g.surfaces) and f.start < g.end and g.start < f.end:
                    raise LaneFaultError('start', f'{f.kind} from {f.start:g} s and {g.kind} '
                                                  f'from {g.start:g} s overlap on a surface')
        self.held = [None] * len(self.faults)

    def apply(self, lane_command, t: float, period: int):
        """The lane's command after its faults, for the period starting at t (see `apply`).

        A stuck fault holds the command it meets at its first active period, until it ends.

        Parameters
        ----------
        lane_command : array_like or None
            The lane's command (six values, rad); None when the lane sends none.
        t : float
            The period's start time (s).
        period : int
            The control period (the erratic noise's draw).

        Returns
        -------
        numpy.ndarray or None
            A new array, or None when silent (or missing).
        """
        command = lane_command
        for i, f in enumerate(self.faults):
            if not f.active(t):
                self.held[i] = None
                continue
            if f.kind == 'stuck' and self.held[i] is None and command is not None:
                self.held[i] = np.array(command, dtype=float)
            command = apply(f, command, t, period, self.held[i])
        return None if command is None else np.array(command, dtype=float)


# --- lane faults on the fault path (injector, fault-inject, FaultList) -----------------------

#: The fault type a lane fault travels as in a request and a FaultList: 'lane<i>:<kind>', i the
#: lane (1-based, as launch.sh names them); signed and checked like any fault (fault_auth).
LANE_TYPE_FORM = 'lane<1-3>:<' + '|'.join(LANE_FAULT_KINDS) + '>'


def lane_type(type) -> tuple | None:
    """The lane and kind of a lane fault's type 'lane<i>:<kind>' (LANE_TYPE_FORM).

    Parameters
    ----------
    type : str
        A fault type of the fault path.

    Returns
    -------
    tuple or None
        (lane index, 0-based; kind), or None for a type that is not a string, does not start
        with 'lane' or holds no ':' (an actuator fault's type).

    Raises
    ------
    LaneFaultError
        For a 'lane...:...' type with a lane outside 1 ... MAX_LANES or an unknown kind.

    Examples
    --------
    >>> lane_type('lane2:stuck'), lane_type('outage')
    ((1, 'stuck'), None)
    """
    if not isinstance(type, str) or not type.startswith('lane') or ':' not in type:
        return None
    head, _, kind = type.partition(':')
    number = head[4:]
    if not number.isdigit() or not 1 <= int(number) <= MAX_LANES or kind not in LANE_FAULT_KINDS:
        raise LaneFaultError('type', f'unknown lane fault {shorten(type)}; accepted: '
                                     f'{LANE_TYPE_FORM}')
    return int(number) - 1, kind


def validate_lane_fault(actuators, type, start, duration=PERMANENT, value=None, *, now=None):
    """A lane fault request as the fault path's entries, checked as a LaneFault.

    Parameters
    ----------
    actuators : str or sequence of str or None
        Surface names or groups (None: all six; a silent lane is silent on all, and its
        entries name the surfaces given).
    type : str
        The lane fault's type, 'lane<i>:<kind>' (LANE_TYPE_FORM).
    start : float
        s; not before `now` when given.
    duration : float
        s, or PERMANENT.
    value : float, optional
        As LaneFault's.
    now : float, optional
        The current time (s).

    Returns
    -------
    tuple of admire_sim_ros.actuators.ActuatorFault
        One per surface, of type `type`.

    Raises
    ------
    LaneFaultError
        Naming the field (LaneFault's checks, a type that is no lane fault's, a start in
        the past).
    FaultSpecError
        For a silent lane's surface names that resolve_actuators refuses.
    """
    from admire_sim_ros.actuators import ActuatorFault
    parsed = lane_type(type)
    if parsed is None:
        raise LaneFaultError('type', f'{type!r:.40} is not a lane fault; accepted: '
                             f'{LANE_TYPE_FORM}')
    lane, kind = parsed
    if now is not None and is_number(start) and start < now:
        raise LaneFaultError('start', f'{start:g} s is in the past (now {now:.3f} s)')
    fault = LaneFault(kind, start, duration, value, lane, surfaces=actuators)
    # the entries name the surfaces given (a silent lane is silent on all, whichever named)
    named = fault.surfaces if kind != 'silent' else resolve_actuators(actuators)
    return tuple(ActuatorFault(a, type, fault.start, fault.duration, fault.value)
                 for a in named)


def lane_faults_of(entries, lanes: int = MAX_LANES) -> list:
    """The LaneFaults of each lane from the fault path's entries of lane types.

    The surfaces of one request, which share type, start, end and value, make one LaneFault
    (its erratic seed from its start and lane). Entries of actuator faults, and of lanes beyond
    `lanes`, are ignored.

    Parameters
    ----------
    entries : iterable of admire_sim_ros.actuators.ActuatorFault
        validate_lane_fault's entries, or a FaultList's.
    lanes : int
        The lanes flown.

    Returns
    -------
    list of LaneFaults
        One per lane, lane 0 first.

    Raises
    ------
    LaneFaultError
        For entries that do not make valid LaneFaults (an unknown lane type, faults of one
        lane overlapping on a surface).
    """
    groups = {}
    for f in entries:
        parsed = lane_type(f.type)
        if parsed is None or parsed[0] >= lanes:
            continue
        groups.setdefault((parsed, f.start, f.end, f.value), []).append(f.actuator)
    per_lane = [[] for _ in range(lanes)]
    for ((lane, kind), start, end, value), surfaces in sorted(groups.items(), key=lambda g: (
            g[0][0], g[0][1])):
        duration = PERMANENT if end == PERMANENT else end - start
        if duration != PERMANENT:
            duration = max(duration, MIN_FAULT_DURATION)
        per_lane[lane].append(LaneFault(kind, start, duration, value, lane, tuple(surfaces),
                                        seed=int(start * 1e6) % 2 ** 62 + lane))
    return [LaneFaults(faults) for faults in per_lane]
