"""The lanes' voter and the lane faults (admire_sim_ros.voting), on hand-made cases."""
import math

import numpy as np
import pytest

from admire_sim_ros.voting import (
    LATCH,
    LATCHED,
    MISSING,
    NON_FINITE,
    OK,
    OUT_OF_TOLERANCE,
    TOL,
    LaneFault,
    LaneFaultError,
    LaneFaults,
    P,
    Voter,
    apply,
    choose,
    erratic_noise,
    mid_value,
    pair_mean,
    validate_lane_fault,
)

DEG = math.radians(1.0)


def cmd(*values):
    """A six-surface command: the values given, then zeros."""
    out = np.zeros(6)
    out[:len(values)] = values
    return out


def bits(a):
    return np.asarray(a, dtype=float).tobytes()


# --- the pure functions ----------------------------------------------------------------------

def test_mid_value_is_the_middle_one_per_surface():
    a, b, c = cmd(1, 5, 9, -1, 0, 2), cmd(2, 4, 7, -3, 0, 2), cmd(3, 6, 8, -2, 0, 2)
    for x, y, z in ((a, b, c), (c, a, b), (b, c, a), (c, b, a)):
        assert np.array_equal(mid_value(x, y, z), cmd(2, 5, 8, -2, 0, 2))
    rng = np.random.default_rng(0)
    v = rng.normal(size=(1000, 3, 6))
    m = mid_value(v[:, 0], v[:, 1], v[:, 2])
    assert np.array_equal(m, np.median(v, axis=1))
    assert ((m == v[:, 0]) | (m == v[:, 1]) | (m == v[:, 2])).all()     # one of the values


def test_mid_of_three_equal_and_mean_of_two_equal_floats_are_that_float_bitwise():
    rng = np.random.default_rng(1)
    values = np.concatenate([rng.normal(size=6000) * 10.0 ** rng.integers(-300, 300, 6000),
                             [5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
                              -1.7976931348623157e308, 0.0, -0.0, 0.1, 1 / 3]])
    assert bits(mid_value(values, values, values)) == bits(values)
    assert bits(pair_mean(values, values)) == bits(values)
    # and the mean otherwise, without overflow at the largest finite values
    assert pair_mean(1.0, 3.0) == 2.0
    assert pair_mean(1.7976931348623157e308, 1.7976931348623155e308) == pytest.approx(
        1.7976931348623156e308)


def test_three_identical_lanes_give_the_lanes_command_bitwise():
    """Lockstep, ideal sensors: three copies of the law on one measurement, voted, give the
    one lane's command exactly, every period; two lanes and one lane too."""
    from pftc_ros.control_law import ControlLaw
    K = np.random.default_rng(2).normal(size=(6, 7)) * 10
    laws = [ControlLaw(K, 0.01, math.radians(25), 1) for _ in range(3)]
    voters = {n: Voter(n) for n in (1, 2, 3)}
    rng = np.random.default_rng(3)
    for k in range(300):
        y_ref, x = rng.normal(size=(1, 2)) * 0.1, rng.normal(size=(1, 5)) * 0.1
        u = [law.step(y_ref, x)[0][0] for law in laws]
        assert bits(u[0]) == bits(u[1]) == bits(u[2])
        for n, voter in voters.items():
            vote = voter.vote(u[:n], k)
            assert bits(vote.command) == bits(u[0])
            assert vote.mode == {1: 'single', 2: 'mean', 3: 'mid'}[n]
            assert vote.checks == (OK,) * n and vote.events == ()


def test_choose_between_two_disagreeing_lanes():
    a, b = cmd(0.10), cmd(0.10 + 3 * DEG)
    # no history: the nearer the previous selection; none either: the first
    assert choose(a, b, TOL) == (0, 'nearer')
    assert choose(a, b, TOL, previous=cmd(0.10 + 2.5 * DEG)) == (1, 'nearer')
    # stale: b bitwise its previous command while a moved
    assert choose(a, b, TOL, None, (cmd(0.095),), (b.copy(),)) == (0, 'stale')
    # abrupt: b jumped off its straight line, a did not
    assert choose(a, b, TOL, cmd(0.15), (cmd(0.099), cmd(0.098)),
                  (cmd(0.099), cmd(0.098))) == (0, 'abrupt')
    assert choose(b, a, TOL, cmd(0.15), (cmd(0.099), cmd(0.098)),
                  (cmd(0.099), cmd(0.098))) == (1, 'abrupt')


# --- the voter -------------------------------------------------------------------------------

def test_two_lanes_agreeing_fly_their_mean():
    v = Voter(2)
    vote = v.vote([cmd(0.1, 0.2), cmd(0.1 + 0.5 * DEG, 0.2)], 0)
    assert vote.mode == 'mean' and vote.used == (0, 1)
    assert vote.command == pytest.approx(cmd(0.1 + 0.25 * DEG, 0.2))
    assert vote.deviation == pytest.approx((0.25 * DEG, 0.25 * DEG))
    with pytest.raises(ValueError):
        vote.command[0] = 1.0                       # read-only


@pytest.mark.parametrize('bad, reason', [(None, MISSING), (cmd(np.nan), NON_FINITE),
                                         (cmd(0, 0, 0, np.inf), NON_FINITE),
                                         ([0.0] * 5, MISSING), ('garbage', MISSING),
                                         (cmd(0.05 + 1.01 * DEG), OUT_OF_TOLERANCE)])
def test_a_failing_lane_is_voted_out_after_exactly_p_periods(bad, reason):
    v = Voter(3)
    good = cmd(0.05)
    for k in range(P - 1):                          # P - 1 failing periods: still in
        vote = v.vote([good, good, bad], k)
        assert vote.checks[2] == reason and vote.events == () and vote.lanes_in == (True,) * 3
        assert bits(vote.command) == bits(good)
    vote = v.vote([good, good, good], P - 1)        # one good period: the count starts again
    assert vote.checks == (OK,) * 3 and v.states[2].count == 0
    for k in range(P, 2 * P):
        vote = v.vote([good, good, bad], k)
        assert bits(vote.command) == bits(good)
        if k < 2 * P - 1:
            assert vote.events == ()
    assert vote.events == (('out', 2, reason),)
    assert vote.lanes_in == (True, True, False) and v.lanes_in == (0, 1)
    assert v.states[2].reason == reason


def test_rejoin_after_p_agreeing_periods_not_before():
    v = Voter(3)
    good, off = cmd(0.05), cmd(0.05 + 2 * DEG)
    for k in range(P):
        vote = v.vote([good, good, off], k)
    assert vote.events == (('out', 2, OUT_OF_TOLERANCE),)
    k = P
    for _ in range(P - 1):                          # back within TOL for P - 1 periods
        vote = v.vote([good, good, cmd(0.05 + 0.5 * DEG)], k)
        k += 1
        assert vote.events == () and not vote.lanes_in[2]
        assert bits(vote.command) == bits(good)     # the out lane takes no part
    vote = v.vote([good, good, off], k)             # one disagreeing period: starts again
    k += 1
    assert v.states[2].count == 0
    for i in range(P):
        vote = v.vote([good, good, cmd(0.05 + 0.5 * DEG)], k)
        k += 1
        assert vote.lanes_in[2] == (i == P - 1)
    assert vote.events == (('rejoin', 2),)
    vote = v.vote([good, good, cmd(0.05 + 0.5 * DEG)], k)
    assert vote.mode == 'mid' and vote.used == (0, 1, 2)


def test_two_lanes_left_then_one_then_none():
    v = Voter(3)
    a, b = cmd(0.1), cmd(0.1 + 0.4 * DEG)
    for k in range(P):
        vote = v.vote([a, b, None], k)
        assert vote.mode == 'mean'
    assert vote.events == (('out', 2, MISSING),)
    k = P
    vote = v.vote([a, b, None], k)                  # two left: their mean
    assert vote.mode == 'mean' and vote.command == pytest.approx(cmd(0.1 + 0.2 * DEG))
    for i in range(P):
        k += 1
        vote = v.vote([a, None, None], k)           # one present: that lane
        assert vote.mode == 'single' and bits(vote.command) == bits(a)
    assert vote.events == (('out', 1, MISSING),) and v.lanes_in == (0,)
    for i in range(P):
        k += 1
        vote = v.vote([None, None, None], k)        # none: the caller holds the surfaces
        assert vote.command is None and vote.mode == 'none' and vote.used == ()
    assert vote.events == (('out', 0, MISSING),) and v.lanes_in == ()
    # with no lane in, nothing to compare with: present and finite for P periods rejoins
    for i in range(P):
        k += 1
        vote = v.vote([None, cmd(0.2), cmd(np.nan)], k)
        assert vote.command is None
    assert vote.events == (('rejoin', 1),)
    k += 1
    vote = v.vote([None, cmd(0.2), cmd(np.nan)], k)
    assert vote.mode == 'single' and bits(vote.command) == bits(cmd(0.2))


def test_out_lanes_cannot_rejoin_while_the_lanes_in_give_no_selection():
    v = Voter(2)
    for k in range(P):
        v.vote([cmd(0.1), None], k)
    assert v.lanes_in == (0,)
    k = P
    for i in range(P - 1):
        v.vote([cmd(0.1), cmd(0.1)], k)
        k += 1
    v.vote([None, cmd(0.1)], k)                     # lane 0 in but missing: no selection
    assert v.states[1].count == 0 and not v.states[1].in_vote


def test_two_disagreeing_lanes_keep_the_healthy_one_and_vote_the_other_out():
    """A bias sets in on lane 1 while both move smoothly: lane 0 is kept (abrupt) from the
    first period of the disagreement, and lane 1 is out after P periods."""
    v = Voter(2)
    ramp = [cmd(0.01 * k, -0.005 * k) for k in range(40)]
    for k in range(10):
        assert v.vote([ramp[k], ramp[k]], k).mode == 'mean'
    for k in range(10, 10 + P):
        vote = v.vote([ramp[k], ramp[k] + cmd(0, -2 * DEG)], k)
        assert vote.mode == 'kept' and vote.kept == (0, 'abrupt')
        assert bits(vote.command) == bits(ramp[k])
    assert vote.events == (('out', 1, OUT_OF_TOLERANCE),)
    vote = v.vote([ramp[15], ramp[15] + cmd(0, -2 * DEG)], 15)
    assert vote.mode == 'single'


def test_two_disagreeing_lanes_keep_the_moving_one_against_a_stale_one():
    """Lane 0 stuck (the same bits every period) while the flight moves: once they disagree,
    lane 1 is kept (stale) although lane 0 is nearer the previous selection."""
    v = Voter(2)
    stuck = cmd(0.0)
    k = 0
    while True:
        moving = cmd(0.3 * DEG * k)
        vote = v.vote([stuck, moving], k)
        if vote.mode == 'kept':
            break
        k += 1
    assert vote.kept == (1, 'stale') and bits(vote.command) == bits(moving)
    first = k
    for k in range(first + 1, first + P):
        vote = v.vote([stuck, cmd(0.3 * DEG * k)], k)
    assert vote.events == (('out', 0, OUT_OF_TOLERANCE),)


def test_two_lanes_that_agree_again_within_p_periods_both_stay():
    v = Voter(2)
    a = cmd(0.1)
    v.vote([a, a], 0)
    for k in range(1, P):
        assert v.vote([a, a + cmd(3 * DEG)], k).mode == 'kept'
    vote = v.vote([a, a + cmd(0.5 * DEG)], P)
    assert vote.mode == 'mean' and vote.events == () and v.lanes_in == (0, 1)


def test_tolerance_per_surface():
    tol = np.full(6, TOL)
    tol[5] = 5 * DEG
    v = Voter(3, tol=tol)
    good = cmd()
    for k in range(P):
        vote = v.vote([good, good, cmd(0, 0, 0, 0, 0, 4 * DEG)], k)
        assert vote.checks[2] == OK
    for k in range(P, 2 * P):
        vote = v.vote([good, good, cmd(0, 0, 0, 0, 2 * DEG, 0)], k)
    assert vote.events == (('out', 2, OUT_OF_TOLERANCE),)


@pytest.mark.parametrize('kwargs, field', [({'lanes': 0}, 'lanes'), ({'lanes': 4}, 'lanes'),
                                           ({'lanes': True}, 'lanes'),
                                           ({'lanes': 3, 'tol': 0.0}, 'tol'),
                                           ({'lanes': 3, 'tol': np.nan}, 'tol'),
                                           ({'lanes': 3, 'tol': [TOL] * 5}, 'tol'),
                                           ({'lanes': 3, 'periods': 0}, 'periods'),
                                           ({'lanes': 3, 'periods': 2.0}, 'periods'),
                                           ({'lanes': 3, 'latch': -1}, 'latch'),
                                           ({'lanes': 3, 'latch': 1.0}, 'latch'),
                                           ({'lanes': 3, 'latch': True}, 'latch')])
def test_voter_arguments_are_checked(kwargs, field):
    with pytest.raises(ValueError, match=f'^{field}:'):
        Voter(**kwargs)


def _fly(voter, lanes_commands, first):
    """Vote the periods first, first + 1, ... with the commands given per period; the events
    of each vote that had any, with its period."""
    out = []
    for k, commands in enumerate(lanes_commands, start=first):
        events = voter.vote(commands, k).events
        if events:
            out.append((k, events))
    return out


@pytest.mark.parametrize('latch', [LATCH, 0])
def test_a_lane_that_keeps_failing_is_latched_out_at_its_latch_th_vote_out(latch):
    """A lane biased now and then (P + 2 periods on, 3 P off, LATCH + 1 times): voted out at
    each burst's P-th period and back P periods after it; its LATCH-th vote-out latches it,
    and agreeing for 50 periods after does not bring it back. latch 0: it rejoins each time."""
    good = cmd(2 * DEG, -DEG, 0.5 * DEG)
    v = Voter(3, latch=latch)
    burst = [[good, good, good + 3 * DEG]] * (P + 2) + [[good, good, good]] * (3 * P)
    events = _fly(v, burst * (LATCH + 1) + [[good, good, good]] * 50, 0)
    kinds = [e for _, es in events for e in es]
    outs = [e for e in kinds if e[0] == 'out']
    assert outs == [('out', 2, OUT_OF_TOLERANCE)] * (LATCH + 1 if latch == 0 else LATCH)
    if latch:
        assert kinds[-2:] == [('out', 2, OUT_OF_TOLERANCE), ('latched', 2)]
        assert kinds.count(('rejoin', 2)) == LATCH - 1 and v.lanes_in == (0, 1)
        assert v.states[2].latched and v.states[2].outs == LATCH
    else:
        assert kinds.count(('rejoin', 2)) == LATCH + 1 and v.lanes_in == (0, 1, 2)
        assert ('latched', 2) not in kinds and not v.states[2].latched


def test_a_latched_lane_comes_back_only_while_no_lane_is_in_the_vote():
    """Two lanes, latch 2: the second biased twice, latched at its second vote-out, stays out
    while the first flies; the first falls silent (out after P, its first vote-out): no lane
    in, so the latched one rejoins after P present commands and flies alone; the first comes
    back and rejoins after P agreeing periods, and the latched lane goes out again (LATCHED)."""
    def good(k):                    # a moving command (a healthy lane is not stale)
        return cmd(DEG * (1 + 0.01 * k), DEG)

    def periods(first, n, lane0, lane1):
        return [[lane0(k), lane1(k)] for k in range(first, first + n)]

    def biased(k):
        return good(k) + 2 * DEG

    def silent(k):
        return None

    v = Voter(2, latch=2)
    flight = periods(0, P, good, biased) + periods(P, P, good, good) + \
        periods(2 * P, P, good, biased)
    assert _fly(v, flight, 0) == [(P - 1, (('out', 1, OUT_OF_TOLERANCE),)),
                                  (2 * P - 1, (('rejoin', 1),)),
                                  (3 * P - 1, (('out', 1, OUT_OF_TOLERANCE), ('latched', 1)))]
    assert _fly(v, periods(3 * P, 20, good, good), 3 * P) == []   # agrees, stays out
    assert v.lanes_in == (0,)
    k = 3 * P + 20
    assert _fly(v, periods(k, 2 * P, silent, biased), k) == [
        (k + P - 1, (('out', 0, MISSING),)), (k + 2 * P - 1, (('rejoin', 1),))]
    assert v.lanes_in == (1,) and v.vote([None, biased(100)], 100).command[0] == biased(100)[0]
    assert _fly(v, periods(101, P, good, good), 101) == [
        (101 + P - 1, (('rejoin', 0), ('out', 1, LATCHED)))]
    assert v.lanes_in == (0,) and v.states[1].latched and not v.states[0].latched


def test_vote_arguments_are_checked():
    v = Voter(2)
    with pytest.raises(ValueError, match='one per lane'):
        v.vote([cmd()], 0)
    v.vote([cmd(), cmd()], 5)
    for period in (5, 4):
        with pytest.raises(ValueError, match='not later than the last voted'):
            v.vote([cmd(), cmd()], period)
    with pytest.raises(ValueError, match='an integer'):
        v.vote([cmd(), cmd()], 6.0)


def test_the_vote_does_not_keep_the_callers_arrays():
    v = Voter(1)
    c = cmd(0.1)
    vote = v.vote([c], 0)
    c[0] = 9.0
    assert vote.command[0] == 0.1


# --- lane faults -----------------------------------------------------------------------------

def healthy(k):
    """A healthy lane's command at period k: a moving manoeuvre of a few degrees."""
    t = 0.01 * k
    return np.radians([5 * math.sin(t), -5 * math.sin(t), 3 * math.cos(t), 2.0, -2.0, 1.0]) \
        + np.radians(4.0) * min(max(t - 1.0, 0.0), 0.5) * np.array([1, 1, -1, -1, -1, -1])


FAULTS = [LaneFault('biased', 1.0, value=2 * DEG), LaneFault('biased', 1.0, value=-2 * DEG,
                                                               surfaces='loe'),
          LaneFault('stuck', 1.0), LaneFault('scaled', 1.0, value=1.5),
          LaneFault('scaled', 1.0, value=0.0), LaneFault('erratic', 1.0, value=5 * DEG, seed=7),
          LaneFault('silent', 1.0)]


@pytest.mark.parametrize('lanes', [3, 2])
@pytest.mark.parametrize('fault', FAULTS, ids=lambda f: f'{f.kind}-{f.value}-{f.surfaces}')
def test_each_lane_fault_is_outvoted_within_p_periods(fault, lanes):
    """Lane 0 faulty from 1 s, the others healthy with their own small noise: lane 0 is voted
    out P periods after its command first leaves TOL of the healthy ones (from the fault's
    first period for all but a stuck lane, which must first be left behind), no healthy lane
    is voted out, and the selection is never further than TOL from a healthy command."""
    rng = np.random.default_rng(11)
    faults = LaneFaults([fault])
    v = Voter(lanes)
    first_beyond, out_at = None, None
    for k in range(300):
        u = healthy(k)
        cmds = [u + 1e-4 * rng.standard_normal(6) for _ in range(lanes)]
        cmds[0] = faults.apply(cmds[0], 0.01 * k, k)
        vote = v.vote(cmds, k)
        if first_beyond is None and (cmds[0] is None or (np.min(
                np.abs(cmds[0] - np.array(cmds[1:])), axis=0) > TOL).any()):
            first_beyond = k                         # beyond TOL of every healthy lane
        for e in vote.events:
            assert e[1] == 0, e                          # no healthy lane voted out
            if e[0] == 'out':
                out_at = k
        assert vote.command is not None
        for c in cmds[1:]:
            assert np.max(np.abs(vote.command - c)) <= TOL
        if out_at is not None:
            break
    assert first_beyond is not None
    if fault.kind == 'stuck':
        assert first_beyond > 100
    else:
        assert first_beyond == 100
    assert out_at == first_beyond + P - 1


def test_lane_fault_effects():
    c = cmd(0.1, 0.2, 0.3, 0.4, 0.5, 0.6)
    b = LaneFault('biased', 1.0, 0.5, value=0.01, surfaces=('rc', 'loe'))
    assert b.surfaces == (0, 5) and b.end == 1.5
    assert bits(apply(b, c, 0.99, 99)) == bits(c)                     # not yet
    assert apply(b, c, 1.0, 100) == pytest.approx(c + cmd(0.01, 0, 0, 0, 0, 0.01))
    assert bits(apply(b, c, 1.5, 150)) == bits(c)                     # ended
    assert apply(b, c, 1.0, 100) is not c and c[0] == 0.1            # the input unchanged
    assert apply(LaneFault('scaled', 0.0, value=-2.0), c, 0.0, 0) == pytest.approx(-2 * c)
    assert apply(LaneFault('silent', 0.0), c, 3.0, 300) is None
    assert apply(b, None, 1.0, 100) is None                          # nothing stays nothing
    # erratic: reproducible per seed and period, and different from period to period
    e = LaneFault('erratic', 0.0, value=0.02, seed=5, surfaces='canards')
    x1, x2 = apply(e, c, 0.5, 50), apply(e, c, 0.5, 50)
    assert bits(x1) == bits(x2) and np.array_equal(x1[2:], c[2:])
    assert x1[:2] - c[:2] == pytest.approx(erratic_noise(5, 50, 0.02, 2), abs=1e-15)
    assert not np.array_equal(apply(e, c, 0.51, 51), x1)
    assert not np.array_equal(apply(LaneFault('erratic', 0.0, value=0.02, seed=6,
                                              surfaces='canards'), c, 0.5, 50), x1)
    noise = np.array([erratic_noise(5, k, 0.02) for k in range(4000)])
    assert noise.std() == pytest.approx(0.02, rel=0.05) and abs(noise.mean()) < 0.002


def test_stuck_holds_the_command_of_its_first_period_then_lets_go():
    f = LaneFaults([LaneFault('stuck', 0.1, 0.05, surfaces='elevons')])
    out = [f.apply(cmd(*[0.01 * k] * 6), 0.01 * k, k) for k in range(20)]
    assert out[9] == pytest.approx(cmd(*[0.09] * 6))
    for k in range(10, 15):                                  # 0.10 .. 0.14 s: stuck at 0.10
        assert out[k] == pytest.approx(cmd(0.01 * k, 0.01 * k, 0.1, 0.1, 0.1, 0.1))
    assert out[15] == pytest.approx(cmd(*[0.15] * 6))        # ended: follows again
    assert apply(LaneFault('stuck', 0.0), cmd(0.3), 1.0, 100) == pytest.approx(cmd(0.3))


@pytest.mark.parametrize('kwargs, field, text', [
    ({'kind': 'bent', 'start': 0.0}, 'kind', "'bent'; accepted: biased, stuck"),
    ({'kind': 'biased', 'start': -1.0, 'value': 0.1}, 'start', 'got -1.0'),
    ({'kind': 'biased', 'start': math.nan, 'value': 0.1}, 'start', 'got nan'),
    ({'kind': 'biased', 'start': 0.0, 'duration': 0.0, 'value': 0.1}, 'duration', 'got 0.0'),
    ({'kind': 'biased', 'start': 0.0, 'duration': math.nan, 'value': 0.1}, 'duration', 'nan'),
    ({'kind': 'biased', 'start': 0.0}, 'value', 'needs a finite value, got None'),
    ({'kind': 'biased', 'start': 0.0, 'value': 2.0}, 'value', 'got 2 rad'),
    ({'kind': 'scaled', 'start': 0.0, 'value': math.inf}, 'value', 'got inf'),
    ({'kind': 'scaled', 'start': 0.0, 'value': 1000.0}, 'value', 'within +-100'),
    ({'kind': 'erratic', 'start': 0.0, 'value': 0.0}, 'value', 'in (0, 1.5708] rad is expected, '
                                                               'got 0 rad'),
    ({'kind': 'stuck', 'start': 0.0, 'value': 0.1}, 'value', 'takes no value'),
    ({'kind': 'silent', 'start': 0.0, 'value': 'x'}, 'value', "takes no value (give none or 0), "
                                                              "got 'x'"),
    ({'kind': 'stuck', 'start': 0.0, 'lane': 3}, 'lane', 'lane index 0 to 2 is expected, got 3'),
    ({'kind': 'stuck', 'start': 0.0, 'lane': 1.5}, 'lane', 'got 1.5'),
    ({'kind': 'stuck', 'start': 0.0, 'surfaces': 'flap'}, 'surfaces', "unknown actuator 'flap'"),
    ({'kind': 'stuck', 'start': 0.0, 'surfaces': (0, 6)}, 'surfaces', 'indices 0 to 5'),
    ({'kind': 'erratic', 'start': 0.0, 'value': 0.1, 'seed': -1}, 'seed', 'got -1'),
])
def test_lane_fault_validation_names_the_field_and_what_is_accepted(kwargs, field, text):
    with pytest.raises(LaneFaultError) as info:
        LaneFault(**kwargs)
    assert info.value.field == field
    assert str(info.value).startswith(f'{field}: ')
    assert text in str(info.value)


@pytest.mark.parametrize('type_', ['outage', None, 3, 'lane'])
def test_a_request_whose_type_is_no_lane_fault_names_the_type(type_):
    with pytest.raises(LaneFaultError) as info:
        validate_lane_fault(None, type_, 1.0)
    assert info.value.field == 'type' and 'lane<1-3>:<' in str(info.value)


def test_lane_faults_of_one_lane_must_not_overlap_on_a_surface():
    LaneFaults([LaneFault('stuck', 0.0, 1.0, surfaces='rc'),
                LaneFault('biased', 0.5, 1.0, value=0.1, surfaces='lc'),
                LaneFault('scaled', 1.0, 1.0, value=2.0, surfaces='rc')])
    with pytest.raises(LaneFaultError, match='overlap'):
        LaneFaults([LaneFault('stuck', 0.0, 1.0), LaneFault('silent', 0.5)])
    with pytest.raises(LaneFaultError, match='^lane: faults of one lane'):
        LaneFaults([LaneFault('stuck', 0.0, lane=0), LaneFault('silent', 5.0, lane=1)])
