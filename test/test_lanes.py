"""Lanes in one process: N sensing-and-control lanes (each its own sensors and controller, in
namespaces lane1 ... laneN) fed by the one plant and voted by the one actuators node
(ros.lane_vote), in lockstep, against the batch simulator."""
import time

import numpy as np
import pytest
from rclpy.experimental import EventsExecutor
from test_graph import KEY_FILE, _params

from admire_sim_ros.aircraft.linear_model import LinearAircraft
from admire_sim_ros.scenario import load_scenario
from pftc_ros.sim.simulate import Run, simulate
from pftc_ros.synthesis.gains import load_gains

#: what a lane's nodes take from the aircraft's namespace (launch.sh remaps the same)
SHARED = ('aero_state', 'surface_positions', 'flight_condition', 'surface_stages')


def lane_nodes(ctx, config_dir, lane, **controller):
    from admire_sim_ros.ros.sensors_node import SensorsNode
    from pftc_ros.ros.controller_node import ControllerNode
    remaps = ['--ros-args'] + [a for t in SHARED for a in ('-r', f'{t}:=/{t}')]
    kw = {'context': ctx, 'namespace': f'lane{lane}', 'cli_args': remaps}
    scenario = str(config_dir / 'scenarios' / 'scenario1.yaml')
    return [SensorsNode(**kw, parameter_overrides=_params(lane=lane)),
            ControllerNode(**kw, parameter_overrides=_params(
                gains_file=str(config_dir / 'gains' / 'pftc_theorem1.json'),
                model_file=str(config_dir / 'admire' / 'admire_linear.json'),
                scenario_file=scenario, lane=lane, watchdog_timeout=0.3, **controller))]


def lanes_graph(ctx, config_dir, tmp_path, lanes, duration, lane_deadline=0.0):
    from admire_sim_ros.ros.actuators_node import ActuatorsNode
    from admire_sim_ros.ros.plant_node import PlantNode
    from fault_injector_ros.ros.injector_node import InjectorNode
    from pftc_ros.ros.recorder_node import RecorderNode
    scenario = str(config_dir / 'scenarios' / 'scenario1.yaml')
    g = {'recorder': RecorderNode(context=ctx, parameter_overrides=_params(
        record_file=str(tmp_path / f'lanes{lanes}.npz'), scenario_file=scenario))}
    for i in range(1, lanes + 1):
        g[f'sensors{i}'], g[f'controller{i}'] = lane_nodes(ctx, config_dir, i)
    g['actuators'] = ActuatorsNode(context=ctx, parameter_overrides=_params(
        scenario_file=scenario, lanes=lanes, lane_deadline=lane_deadline))
    g['injector'] = InjectorNode(context=ctx, parameter_overrides=_params(
        scenario_file=scenario, claim_wait=0.0))
    g['plant'] = PlantNode(context=ctx, parameter_overrides=_params(
        model_file=str(config_dir / 'admire' / 'admire_linear.json'), duration=duration,
        listeners=1, wait_for_subscribers=lanes))
    executor = EventsExecutor(context=ctx)
    for n in g.values():
        executor.add_node(n)
    return g, executor


def inject_lane_fault(injector, kind: str, start: float, duration: float, value: float = 0.0):
    """A lane fault signed and sent as fault-inject sends it (type 'lane<i>:<kind>', all
    surfaces) through the injector's service handler; it must be accepted."""
    from admire_sim_ros.fault_auth import load_key, sign_request
    from pftc_interfaces.srv import InjectFault
    request = InjectFault.Request(actuators=['all'], type=kind, value=float(value),
                                  start_now=False, start_time=start, duration=float(duration))
    sign_request(load_key(KEY_FILE), injector.resolve_service_name('inject_fault'), request)
    response = injector.on_inject(request, InjectFault.Response())
    assert response.success, response.message


def matched_before_spinning(controller, timeout=20.0):
    """Wait (the flight held: nothing spins) until a new lane controller's measurements, the
    stages and its commands' listener are matched, so that it joins the flight where it was
    added, however long the middleware takes to match it."""
    t0 = time.monotonic()
    subs = [s for s in controller.subscriptions
            if s.topic_name.endswith(('/measured_state', '/surface_stages'))]
    pubs = [p for p in controller.publishers if p.topic_name.endswith('/surface_commands')]
    assert len(subs) == 2 and len(pubs) == 1, ([s.topic_name for s in subs], pubs)
    while not (all(s.get_publisher_count() for s in subs) and pubs[0].get_subscription_count()):
        assert time.monotonic() - t0 < timeout, 'the new controller was not matched'
        time.sleep(0.01)


def spin_until(executor, done, timeout):
    t0 = time.monotonic()
    while not done() and time.monotonic() - t0 < timeout:
        executor.spin_once(timeout_sec=0.05)


def teardown(g, executor):
    for _ in range(50):
        executor.spin_once(timeout_sec=0.01)
    rec = g['recorder'].arrays()
    for n in g.values():
        executor.remove_node(n)
        n.destroy_node()
    executor.shutdown()
    return rec


def batch_run(config_dir, admire, duration):
    s1 = load_scenario(config_dir / 'scenarios' / 'scenario1.yaml').with_changes(
        duration=duration)
    K = load_gains(config_dir / 'gains' / 'pftc_theorem1.json', admire).K
    return simulate(LinearAircraft(admire), [Run('batch', s1, K)])[0]


@pytest.mark.parametrize('lanes', [2, 3])
def test_lanes_with_ideal_sensors_fly_the_one_lane_flight(ctx, config_dir, tmp_path, admire,
                                                          lanes):
    """Lockstep, ideal sensors, Scenario 1 to 12 s (the elevon outage at 10 s included): the
    lanes are bitwise equal, the vote selects their command (mid value of three, mean of two:
    the same bits), and the flight is the one-lane graph's, which is the batch simulator's,
    to 1e-9; every lane in the vote every period, as the record's lane series says."""
    g, ex = lanes_graph(ctx, config_dir, tmp_path, lanes, 12.0)
    spin_until(ex, lambda: g['plant'].done, 180)
    plant = g['plant']
    rec = teardown(g, ex)
    assert plant.done and plant.k == 1200
    batch = batch_run(config_dir, admire, 12.0)
    np.testing.assert_allclose(rec['y'], batch.y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec['u_cmd'][:-1], batch.u_cmd[:-1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec['delta'][:-1], batch.delta[:-1], rtol=0, atol=1e-9)
    lanes_rec = rec['lanes'][:-1]
    assert np.all(lanes_rec[:, 0] == lanes)
    assert np.all(lanes_rec[:, 1:1 + lanes] == 1) and np.all(lanes_rec[:, 4:4 + lanes] == 0)


def test_a_silent_lane_is_voted_out_and_a_restarted_one_rejoins_bumplessly(ctx, config_dir,
                                                                           tmp_path, admire):
    """Three lanes, lockstep: lane 2's controller is removed at about period 150; the vote
    waits for it lane_deadline (0.2 s here) once, in the first period it misses, not in the
    next (it missed the period before), votes it out after P = 5 periods ('missing'), and the
    flight goes on on the other two, still the batch run to 1e-9 (they are equal). A new
    lane-2 controller joins: it equalises its integrator from the command in force (the
    stages'), so its first command is within TOL of the vote's, and after P agreeing periods
    it is back in the vote."""
    from admire_sim_ros.voting import TOL
    # 12 s: the new controller joins a flight that runs at 10x in this process or faster
    g, ex = lanes_graph(ctx, config_dir, tmp_path, 3, 12.0, lane_deadline=0.2)
    plant, act = g['plant'], g['actuators']
    spin_until(ex, lambda: plant.k >= 150, 60)
    old = g.pop('controller2')
    ex.remove_node(old)
    old.destroy_node()
    spin_until(ex, lambda: any(e[1] == 'out' for e in act.vote_lanes.events), 30)
    out = [e for e in act.vote_lanes.events if e[1] == 'out']
    assert out and out[0][2] == 2 and out[0][3] == 'missing', act.vote_lanes.events
    assert act.vote_lanes.by_deadline == 1      # one deadline for the silent lane, not P
    k_out = out[0][0]
    spin_until(ex, lambda: plant.k >= k_out + 50, 30)
    _, new = lane_nodes(ctx, config_dir, 2)
    matched_before_spinning(new)
    g['controller2'] = new
    ex.add_node(new)
    spin_until(ex, lambda: any(e[1] == 'rejoin' for e in act.vote_lanes.events), 60)
    rejoin = [e for e in act.vote_lanes.events if e[1] == 'rejoin']
    assert rejoin and rejoin[0][2] == 2, act.vote_lanes.events
    spin_until(ex, lambda: plant.done, 120)
    rec = teardown(g, ex)
    assert plant.done and plant.k == 1200
    lanes_rec = rec['lanes']
    k_back = rejoin[0][0]
    assert np.all(lanes_rec[k_out + 1:k_back, 2] == 0) and lanes_rec[k_out - 1, 2] == 1
    assert np.all(lanes_rec[k_back + 1:-1, 2] == 1)
    # voted out after exactly P periods missing
    miss = np.flatnonzero(lanes_rec[:, 5] == 1)
    assert k_out - miss[0] + 1 == 5, (miss[:8], k_out)
    batch = batch_run(config_dir, admire, 12.0)
    # until lane 2 is back the other two fly: the batch run exactly
    np.testing.assert_allclose(rec['y'][:k_back], batch.y[:k_back], rtol=0, atol=1e-9)
    # the rejoined lane's commands were within TOL of the vote's (bumpless)
    assert np.all(lanes_rec[k_back - 4:k_back + 1, 5] == 0)
    assert np.max(np.abs(rec['y'] - batch.y)) < np.radians(0.5)
    del TOL


def test_the_votes_wait_for_a_silent_lane_does_not_trip_the_actuators_watchdog(ctx, config_dir,
                                                                               tmp_path):
    """Lockstep, three lanes, the vote's deadline 0.8 s (the lockstep default is 1 s, both
    above the actuators' command_timeout of 0.5 s): lane 2's controller removed at period 100,
    the vote waits the deadline for it once while lanes 1 and 3's commands are in - commands
    still flow, so the actuators' watchdog does not trip (it allows command_timeout and the
    deadline); lane 2 is voted out and the flight ends."""
    g, ex = lanes_graph(ctx, config_dir, tmp_path, 3, 2.0, lane_deadline=0.8)
    plant, act = g['plant'], g['actuators']
    assert act.watchdog_timeout()[0] == pytest.approx(act.config.command_timeout + 0.8)
    spin_until(ex, lambda: plant.k >= 100, 60)
    old = g.pop('controller2')
    ex.remove_node(old)
    old.destroy_node()
    spin_until(ex, lambda: plant.done, 120)
    events = list(act.vote_lanes.events)
    teardown(g, ex)
    assert plant.done and plant.k == 200
    assert [e[1:3] for e in events] == [('out', 2)], events
    assert act.vote_lanes.by_deadline == 1 and act.trips == 0


def test_a_lane_whose_sensors_come_back_equalises_and_rejoins_bumplessly(ctx, config_dir,
                                                                         tmp_path, admire):
    """Three lanes, lockstep: lane 2's sensors are removed at period 120, while alpha still
    climbs to its 1 s step (its integrator moves every period); lane 2's controller holds its
    last command once its watchdog (0.3 s) sees no measurement, and the vote takes lane 2 out.
    A new lane-2 sensors node joins: the controller, which missed the periods the other lanes
    flew, equalises its integrator from the voted command in force (the stages) before it
    answers again, so that every command it sends from then on is within TOL of the vote's
    ('ok'), and it rejoins P periods after its first. Its integrator as it was would be the
    tracking error of the missed periods off."""
    from admire_sim_ros.ros.sensors_node import SensorsNode
    from admire_sim_ros.voting import P
    g, ex = lanes_graph(ctx, config_dir, tmp_path, 3, 5.0)
    plant, act, controller = g['plant'], g['actuators'], g['controller2']
    spin_until(ex, lambda: plant.k >= 120, 60)
    old = g.pop('sensors2')
    ex.remove_node(old)
    spin_until(ex, lambda: plant.k >= 125, 30)     # the events queued for it run out
    old.destroy_node()
    spin_until(ex, lambda: controller.stale and plant.k >= 200, 30)
    assert controller.stale and any(e[1] == 'out' and e[2] == 2 for e in act.vote_lanes.events)
    kw = {'context': ctx, 'namespace': 'lane2', 'cli_args': ['--ros-args'] + [
        a for t in SHARED for a in ('-r', f'{t}:=/{t}')]}
    g['sensors2'] = SensorsNode(**kw, parameter_overrides=_params(lane=2))
    ex.add_node(g['sensors2'])
    spin_until(ex, lambda: any(e[1] == 'rejoin' for e in act.vote_lanes.events), 60)
    events = list(act.vote_lanes.events)
    spin_until(ex, lambda: plant.done, 120)
    rec = teardown(g, ex)
    assert plant.done and plant.k == 500
    rejoin = [e for e in events if e[1] == 'rejoin']
    assert rejoin and rejoin[0][2] == 2, events
    checks = rec['lanes'][:, 5]
    k_out = [e for e in events if e[1] == 'out'][0][0]
    back = k_out + 1 + int(np.flatnonzero(checks[k_out + 1:] != 1)[0])   # its first answer
    assert rejoin[0][0] == back + P - 1, (back, rejoin, checks[back - 2:back + P + 2])
    assert np.all(checks[back:-1] == 0), checks[back:back + 20]
    assert np.all(rec['lanes'][rejoin[0][0] + 1:-1, 2] == 1)
    assert np.max(np.abs(rec['y'] - batch_run(config_dir, admire, 5.0).y)) < np.radians(0.5)


@pytest.mark.parametrize('kind, value', [('biased', np.radians(2.0)), ('scaled', 3.0),
                                         ('erratic', 0.1), ('silent', 0.0), ('stuck', 0.0)])
def test_each_lane_fault_injected_is_outvoted_within_p_periods(ctx, config_dir, tmp_path,
                                                               admire, kind, value):
    """A lane fault signed and sent as fault-inject sends it (type 'lane2:<kind>' through the
    injector's service and its signed list) acts on lane 2's command where the actuators take
    it, from 1.5 s: lane 2 is voted out within P = 5 periods of its first failing check (for
    all but a stuck lane that is the fault's first period; a stuck lane fails once the healthy
    commands have moved TOL from where it stuck), and the flight, the mid value and then the
    mean of the two healthy lanes, is the batch run's to 1e-9."""
    from admire_sim_ros.voting import P
    g, ex = lanes_graph(ctx, config_dir, tmp_path, 3, 3.0, lane_deadline=0.05)
    inject_lane_fault(g['injector'], f'lane2:{kind}', 1.5, float('inf'), value)
    plant, act = g['plant'], g['actuators']
    spin_until(ex, lambda: plant.done, 120)
    events = list(act.vote_lanes.events)
    rec = teardown(g, ex)
    assert plant.done and plant.k == 300
    out = [e for e in events if e[1] == 'out']
    assert out and out[0][2] == 2, events
    checks = rec['lanes'][:, 5]
    first = int(np.flatnonzero(checks > 0)[0])
    assert first >= 150 and out[0][0] - first + 1 == P, (first, out[0], checks[145:170])
    if kind != 'stuck':
        assert first == 150
    assert np.all(rec['lanes'][out[0][0] + 1:-1, 2] == 0)             # out for good
    batch = batch_run(config_dir, admire, 3.0)
    np.testing.assert_allclose(rec['y'], batch.y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec['u_cmd'][:-1], batch.u_cmd[:-1], rtol=0, atol=1e-9)


def test_a_lane_fault_that_comes_back_latches_the_lane_out_at_its_third_vote_out(
        ctx, config_dir, tmp_path, admire):
    """Lane 2 biased by 2 deg three times (0.2 s each, from 0.5, 1.0 and 1.5 s, signed lane
    faults through the injector): voted out in each, back in after the first two, latched out
    at the third (lane_latch 3, the default) and out to the end although it agrees again from
    1.7 s; the flight is the batch run's to 1e-9 throughout."""
    from admire_sim_ros.voting import P
    g, ex = lanes_graph(ctx, config_dir, tmp_path, 3, 2.5, lane_deadline=0.05)
    for start in (0.5, 1.0, 1.5):
        inject_lane_fault(g['injector'], 'lane2:biased', start, 0.2, np.radians(2.0))
    plant, act = g['plant'], g['actuators']
    spin_until(ex, lambda: plant.done, 120)
    events = [(k, kind, lane) for k, kind, lane, _ in act.vote_lanes.events]
    assert act.vote_lanes.summary().startswith('6 vote-out/latch/rejoin event(s) (lane 2 latched out);')
    rec = teardown(g, ex)
    assert plant.done and plant.k == 250
    outs = [50 + P - 1, 100 + P - 1, 150 + P - 1]
    assert events == [(outs[0], 'out', 2), (70 + P - 1, 'rejoin', 2), (outs[1], 'out', 2),
                      (120 + P - 1, 'rejoin', 2), (outs[2], 'out', 2),
                      (outs[2], 'latched', 2)], events
    assert np.all(rec['lanes'][outs[2] + 1:-1, 2] == 0)             # out to the end
    assert np.all(rec['lanes'][175:-1, 5] == 0)                     # though its check is ok
    batch = batch_run(config_dir, admire, 2.5)
    np.testing.assert_allclose(rec['y'], batch.y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec['u_cmd'][:-1], batch.u_cmd[:-1], rtol=0, atol=1e-9)


def test_every_lane_silenced_for_a_while_holds_the_surfaces_and_the_flight_goes_on(
        ctx, config_dir, tmp_path):
    """Lockstep, two lanes, both silenced from 1.0 s for 0.2 s (signed lane faults): the
    flight does not stand still at 1.0 s (a silenced command still answers its period, with
    nothing): both lanes are voted out P periods in, the surfaces hold the last command
    selected while no lane gives one, the lanes rejoin after the fault, and the flight ends."""
    from admire_sim_ros.voting import P
    g, ex = lanes_graph(ctx, config_dir, tmp_path, 2, 3.0, lane_deadline=0.05)
    for lane in (1, 2):
        inject_lane_fault(g['injector'], f'lane{lane}:silent', 1.0, 0.2)
    plant, act = g['plant'], g['actuators']
    spin_until(ex, lambda: plant.done, 120)
    events = [(k, kind, lane) for k, kind, lane, _ in act.vote_lanes.events]
    rec = teardown(g, ex)
    assert plant.done and plant.k == 300
    assert events[:2] == [(100 + P - 1, 'out', 1), (100 + P - 1, 'out', 2)], events
    rejoined = {lane: k for k, kind, lane in events if kind == 'rejoin'}
    assert set(rejoined) == {1, 2} and all(120 <= k <= 120 + 2 * P for k in rejoined.values())
    np.testing.assert_array_equal(rec['u_cmd'][100:120], np.repeat(rec['u_cmd'][99:100], 20, 0))
    assert np.all(rec['lanes'][100:120, 4:6] == 1)                 # missing, both
    assert np.all(np.isfinite(rec['y'])) and np.all(rec['lanes'][-2, 1:3] == 1)


class _VotingNode:
    """What LaneVote asks of the actuators node, and a record of what it follows: commands
    handed in as (period, command, reference), every period ready."""

    period = 0.01
    last_command, last_reference, lane_block = np.zeros(6), np.zeros(2), None

    def __init__(self):
        import logging
        from types import SimpleNamespace
        self.config = SimpleNamespace(lanes=3, lane_deadline=1e-9, mode='lockstep', lane_latch=3)
        self.followed = []
        self.auth = SimpleNamespace(inbox=lambda topic: None)
        self.answers = SimpleNamespace(repeat=lambda k: None,
                                       reach=SimpleNamespace(beyond=lambda k: False))
        self._log = logging.getLogger('lane-vote-test')

    def create_subscription(self, msg_type, topic, callback, qos, raw=False):
        from types import SimpleNamespace
        return SimpleNamespace(topic_name='/' + topic)

    def create_timer(self, *args, **kwargs):
        return None

    def decode_command(self, raw, inbox):
        return raw

    def ready(self, k):
        return True

    def follow(self, k, command, reference):
        self.followed.append(k)

    def report(self, level, text):
        pass

    def get_logger(self):
        log = self._log
        from types import SimpleNamespace
        return SimpleNamespace(warning=lambda m, **kw: log.warning(m),
                               info=lambda m, **kw: log.info(m))


def test_a_silent_lanes_late_command_does_not_make_the_vote_wait_for_it():
    """Lane 2 silent from t = 0: once it is voted out, its command of a period that comes
    after that period's vote is dropped like the others (the fault acts on every command of
    the lane), so the next period is voted as soon as lanes 1 and 3 are in, with no deadline
    to wait (taken for a sign of life, it would make every other vote wait the deadline)."""
    from admire_sim_ros.ros.lane_vote import LaneVote
    from admire_sim_ros.voting import LaneFault, LaneFaults, P
    node = _VotingNode()
    vote = LaneVote(node, None, None)
    vote.set_faults([LaneFaults(), LaneFaults([LaneFault('silent', 0.0, lane=1)]), LaneFaults()])
    cmd, ref = np.zeros(6), np.zeros(2)
    vote.on_command(0, (0, cmd, ref))
    vote.on_command(2, (0, cmd, ref))
    assert node.followed == []             # the first period waits for every lane in the vote
    vote.on_timer()
    assert node.followed == [0] and vote.by_deadline == 1
    for k in range(1, P):                  # lane 2 missed the period before: not waited for
        vote.on_command(0, (k, cmd, ref))
        vote.on_command(2, (k, cmd, ref))
        assert node.followed[-1] == k
    assert vote.by_deadline == 1
    assert not vote.voter.states[1].in_vote
    for k in range(P, P + 6):
        vote.on_command(0, (k, cmd, ref))
        vote.on_command(2, (k, cmd, ref))
        assert node.followed[-1] == k, f'period {k} waits for the silent lane'
        vote.on_command(1, (k, cmd, ref))         # lane 2's command, after its period's vote
    assert vote.late == [0, 0, 0]


def test_a_lane_that_missed_a_period_is_waited_for_again_once_it_answers():
    """Three lanes: lane 2 misses period 1 (voted at the deadline); period 2 is voted as soon
    as lanes 1 and 3 are in, lane 2's command of it after the vote counted late; that late
    command shows it alive, so period 3 waits for it again, and its command, in time, is in
    the vote. One deadline in all; lane 2 never voted out (missing 2 periods of P)."""
    from admire_sim_ros.ros.lane_vote import LaneVote
    from admire_sim_ros.voting import P
    node = _VotingNode()
    vote = LaneVote(node, None, None)
    cmd, ref = np.zeros(6), np.zeros(2)
    for i in range(3):
        vote.on_command(i, (0, cmd, ref))
    assert node.followed == [0]            # all in: voted at once
    vote.on_command(0, (1, cmd, ref))
    vote.on_command(2, (1, cmd, ref))
    assert node.followed == [0]            # waits for lane 2, which answered period 0
    vote.on_timer()
    assert node.followed == [0, 1] and vote.by_deadline == 1
    vote.on_command(0, (2, cmd, ref))
    vote.on_command(2, (2, cmd, ref))
    assert node.followed == [0, 1, 2]      # lane 2 missed period 1: not waited for
    vote.on_command(1, (2, cmd, ref))      # after period 2's vote
    assert vote.late == [0, 1, 0]
    vote.on_command(0, (3, cmd, ref))
    vote.on_command(2, (3, cmd, ref))
    assert node.followed == [0, 1, 2]      # alive again: period 3 waits for it
    vote.on_command(1, (3, cmd, ref))
    assert node.followed == [0, 1, 2, 3] and vote.by_deadline == 1
    assert vote.voter.states[1].in_vote and P > 2
    assert node.lane_block[2][:3] == (0, 0, 0)     # period 3: every lane's check ok


def test_a_lanes_controller_answers_no_period_the_vote_has_flown_past(ctx, config_dir):
    """In realtime a lane's controller that starts beside a flight, or whose sensors come
    back, can be handed at once every measurement the middleware held for it meanwhile. It
    answers none of a period before the stages' (the vote in force): started, it waits for
    the stages through periods 190-195, skips 196-199 once they say period 200, and answers
    from 200 on, equalised there; gone stale and back, with the stages at period 300, it
    answers from 300, not from the first measurement of its held backlog (290)."""
    from test_flight_auth import _aero, _sealed, _stages, _subscription

    from admire_sim_ros.fault_auth import load_key
    from pftc_ros.ros.controller_node import ControllerNode
    key = load_key(KEY_FILE)
    node = ControllerNode(context=ctx, namespace='lane2', parameter_overrides=_params(
        gains_file=str(config_dir / 'gains' / 'pftc_theorem1.json'),
        model_file=str(config_dir / 'admire' / 'admire_linear.json'),
        scenario_file=str(config_dir / 'scenarios' / 'scenario1.yaml'), lane=2,
        mode='realtime', wait_for_subscribers=0))
    try:
        node.peers = lambda: True                   # the actuators listen (PeersReady)
        answered, answer = [], node.answers.answer
        node.answers.answer = lambda k, m: (answered.append(k), answer(k, m))
        substeps = node.scenario.integration_substeps

        def measured(k):
            fq = '/lane2/measured_state'
            _subscription(node, fq).callback(_sealed(key, fq, k, _aero(k * 0.01, 0.07)))

        def stages(k):
            fq = '/lane2/surface_stages'
            _subscription(node, fq).callback(_sealed(key, fq, k, _stages(k * 0.01, substeps)))
        for k in range(190, 196):
            measured(k)
        assert answered == []                       # waiting for the vote's command
        stages(200)
        for k in range(196, 206):
            measured(k)
        assert answered == list(range(200, 206)) and node.first_k == 200
        node.last_wall -= 10.0                      # no measurement for 10 s: stale
        node.on_watchdog()
        assert node.stale
        stages(300)
        for k in range(290, 306):
            measured(k)
        assert answered == list(range(200, 206)) + list(range(300, 306))
        assert not node.stale
    finally:
        node.destroy_node()


@pytest.mark.parametrize('lanes', [1, 2])
def test_lane_faults_of_a_lane_the_graph_does_not_fly_are_ignored_saying_so(ctx, config_dir,
                                                                            lanes, capfd):
    """A list with faults of lanes 2 and 3: with two lanes, lane 2's acts and lane 3's is
    ignored; with one lane both are; the log names the lanes ignored and the lanes flown."""
    from admire_sim_ros.ros.actuators_node import ActuatorsNode
    from admire_sim_ros.ros.graph.messages import fault_list_msg
    from admire_sim_ros.voting import validate_lane_fault
    entries = validate_lane_fault(['rc'], 'lane2:biased', 1.0, 1.0, 0.01) + \
        validate_lane_fault(['lc'], 'lane3:stuck', 1.0, 1.0)
    act = ActuatorsNode(context=ctx, parameter_overrides=_params(
        scenario_file=str(config_dir / 'scenarios' / 'scenario1.yaml'), lanes=lanes,
        allow_unauthenticated=True, key_file=''))
    try:
        act.on_fault_list(fault_list_msg(dict(enumerate(entries, start=1)), 0.0))
        err = capfd.readouterr().err
        ignored = '3' if lanes == 2 else '2, 3'
        assert (f'lane fault entries in the list for lane(s) {ignored}: this graph flies '
                f'{lanes} lane(s) (launch.sh --lanes), ignored') in err, err
        if lanes == 2:
            assert [f.kind for f in act.vote_lanes.faults[1].faults] == ['biased']
    finally:
        act.destroy_node()
