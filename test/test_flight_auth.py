"""The flight topics' tags in the graph (ros.graph.flight_auth): every receiver refuses an
untagged, a wrongly tagged and a replayed message on each topic it acts on, counts it, and goes
on; in lockstep a forger publishing 300 plausible next-period messages on each loop topic
moves nothing, and the run reports the attempts; a node without a key refuses to start."""
import secrets

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from test_graph import KEY_FILE, _params, run_graph

from admire_sim_ros.fault_auth import load_key
from admire_sim_ros.flight_tags import TopicTagger

SCENARIO = 'config/scenarios/scenario1.yaml'
OTHER_KEY = secrets.token_bytes(32)


def _sealed(key, topic, period, raw):
    return TopicTagger(key, topic).seal_cdr(period, raw)


def _subscription(node, topic):
    subs = [s for s in node.subscriptions if s.topic_name == topic]
    assert subs, (topic, [s.topic_name for s in node.subscriptions])
    return subs[0]


def _aero(t, alpha=0.07):
    from admire_sim_ros.ros.graph.messages import aero_state_msg
    return serialize_message(aero_state_msg(np.array([alpha - 0.06, 0, 0, 0, 0]), 0.06, t))


def _commands(t, c=0.01):
    from admire_sim_ros.ros.graph.messages import surface_commands_msg
    return serialize_message(surface_commands_msg([c] * 6, [0.0, 0.0], t))


def _positions(t, p=0.01):
    from admire_sim_ros.ros.graph.messages import surface_positions_msg
    return serialize_message(surface_positions_msg([p] * 6, t))


def _stages(t, substeps=2, c=0.0):
    from admire_sim_ros.ros.graph.messages import to_time
    from pftc_interfaces.msg import SurfaceStages
    m = SurfaceStages(period=0.01, substeps=substeps, stage_effective=[c] * (substeps * 24))
    m.header.stamp = to_time(t)
    m.faults.effectiveness = [1.0] * 6
    m.lanes, m.lane_in = 1, [1, 0, 0]
    return serialize_message(m)


def _telemetry(t):
    from admire_sim_ros.ros.graph.messages import fill_telemetry_bytes, telemetry_layout
    return fill_telemetry_bytes(telemetry_layout().buffer(), _aero(t))


def _progress(t, name='/recorder'):
    from admire_sim_ros.ros.graph.messages import set_time
    from pftc_interfaces.msg import ListenerProgress
    m = ListenerProgress(listener=name)
    set_time(m.header.stamp, t)
    return serialize_message(m)


def _condition(t):
    from admire_sim_ros.ros.graph.messages import set_time
    from pftc_interfaces.msg import FlightCondition
    m = FlightCondition(mach=0.45, altitude_m=3000.0, airspeed_m_s=148.0)
    set_time(m.header.stamp, t)
    return serialize_message(m)


def _nodes(ctx, config_dir, tmp_path):
    from admire_sim_ros.ros.actuators_node import ActuatorsNode
    from admire_sim_ros.ros.plant_node import PlantNode
    from admire_sim_ros.ros.sensors_node import SensorsNode
    from fault_injector_ros.ros.injector_node import InjectorNode
    from pftc_ros.ros.controller_node import ControllerNode
    from pftc_ros.ros.recorder_node import RecorderNode
    from viz_bridge_ros.ros.bridge_node import BridgeNode
    ns = {'context': ctx, 'namespace': 'tags'}
    grid = str(config_dir / 'admire' / 'admire_linear_grid.json')
    plant = PlantNode(**ns, parameter_overrides=_params(
        model_file=str(config_dir / 'admire' / 'admire_linear.json'), wait_for_subscribers=0,
        listeners=1))
    plant.waiting = False
    return {
        'sensors': SensorsNode(**ns, parameter_overrides=_params()),
        'controller': ControllerNode(**ns, parameter_overrides=_params(
            gains_file=str(config_dir / 'gains' / 'pftc_schedule.json'), grid_file=grid,
            model_file=str(config_dir / 'admire' / 'admire_linear.json'))),
        'actuators': ActuatorsNode(**ns, parameter_overrides=_params(wait_for_fault_list=False)),
        'plant': plant,
        'recorder': RecorderNode(**ns, parameter_overrides=_params(
            record_file=str(tmp_path / 'tags.npz'))),
        'viz_bridge': BridgeNode(**ns, parameter_overrides=_params(record_file='')),
        'fault_injector': InjectorNode(**ns, parameter_overrides=_params(claim_wait=0.0)),
    }


#: (node, topic it takes, a message of period k's start time t)
RECEIVERS = [
    ('sensors', 'aero_state', _aero),
    ('fault_injector', 'aero_state', _aero),
    ('controller', 'measured_state', _aero),
    ('controller', 'surface_positions', _positions),
    ('controller', 'flight_condition', _condition),
    ('actuators', 'surface_commands', _commands),
    ('actuators', 'surface_positions', _positions),
    ('plant', 'surface_stages', _stages),
    ('plant', 'listener_progress', _progress),
    ('recorder', 'telemetry', _telemetry),
    ('viz_bridge', 'telemetry', _telemetry),
]


def test_every_receiver_refuses_untagged_wrongly_tagged_and_replayed_messages(ctx, config_dir,
                                                                               tmp_path):
    """On each topic each node acts on: an untagged message, one tagged with another key, one
    tagged for another topic, one whose stamp was changed after tagging, and a genuine one
    sent again after a later one are refused and counted by reason; the genuine ones in
    between are taken (the node goes on); a bitwise repeat of the last one taken is no
    replay."""
    key = load_key(KEY_FILE)
    nodes = _nodes(ctx, config_dir, tmp_path)
    try:
        for name, topic, make in RECEIVERS:
            node = nodes[name]
            fq = f'/tags/{topic}'
            take = _subscription(node, fq).callback
            counts = node.auth.counts[fq]
            before = dict(counts)
            take(make(0.0))                                        # untagged
            take(_sealed(OTHER_KEY, fq, 0, make(0.0)))             # another key
            take(_sealed(key, '/tags/other_topic', 0, make(0.0)))  # another topic's tag
            forged = bytearray(_sealed(key, fq, 0, make(0.0)))
            assert forged[4:8] == bytes(4)                         # stamp.sec at 0
            forged[4] = 1                                          # stamped 1 s later
            take(bytes(forged))
            genuine0 = _sealed(key, fq, 0, make(0.0))
            take(genuine0)
            take(genuine0)                                         # a repeat: not refused
            take(_sealed(key, fq, 1, make(0.01)))
            take(genuine0)                                         # replayed
            got = {r: counts[r] - before[r] for r in counts}
            assert got == {'untagged': 1, 'bad tag': 3, 'replay': 1, 'wrong period': 0}, \
                (name, topic, got)
            if topic != 'listener_progress':                      # one inbox per listener
                assert node.auth.inboxes[(fq, '')].guard.accepted == 2, (name, topic)
    finally:
        for n in nodes.values():
            n.destroy_node()


def test_a_listener_that_fell_behind_takes_the_flight_after_the_gap(ctx, config_dir, tmp_path):
    """A listener stopped longer than the topic's depth (1,000 samples) gets, once it runs again,
    its backlog and then the flight's periods after a gap, all at once: tagged, each is taken
    (periods 0-486, then 643-700: every one reaches the recorder and the viz bridge). Untagged
    (allow_unauthenticated), a period that far past the latest is still refused (Reach)."""
    from viz_bridge_ros.ros.bridge_node import BridgeNode
    key = load_key(KEY_FILE)
    nodes = _nodes(ctx, config_dir, tmp_path)
    open_bridge = BridgeNode(context=ctx, namespace='open', parameter_overrides=[
        Parameter('record_file', value=''), Parameter('allow_unauthenticated', value=True),
        Parameter('key_file', value='')])
    periods = list(range(487)) + list(range(643, 701))
    try:
        for name in ('recorder', 'viz_bridge'):
            take = _subscription(nodes[name], '/tags/telemetry').callback
            for k in periods:
                take(_sealed(key, '/tags/telemetry', k, _telemetry(0.01 * k)))
            assert nodes[name].flight_messages == len(periods), name
            assert nodes[name].auth.counts['/tags/telemetry']['replay'] == 0
        take = _subscription(open_bridge, '/open/telemetry').callback
        for k in periods:
            take(_telemetry(0.01 * k))
        assert open_bridge.flight_messages == 487
    finally:
        open_bridge.destroy_node()
        for n in nodes.values():
            n.destroy_node()


def test_the_refusals_reach_diagnostics_and_the_recorder(ctx, config_dir, tmp_path):
    """A refusal is on /diagnostics within a second (the node's 'flight tags' status, WARN,
    one value per topic and reason), and the recorder's summary adds them up per topic."""
    import time

    from rclpy.executors import SingleThreadedExecutor
    nodes = _nodes(ctx, config_dir, tmp_path)
    ex = SingleThreadedExecutor(context=ctx)
    for n in nodes.values():
        ex.add_node(n)
    try:
        take = _subscription(nodes['sensors'], '/tags/aero_state').callback
        for i in range(3):
            take(_aero(0.01 * i))
        take = _subscription(nodes['actuators'], '/tags/surface_commands').callback
        take(_sealed(OTHER_KEY, '/tags/surface_commands', 0, _commands(0.0)))
        t0 = time.monotonic()
        rec = nodes['recorder']
        while time.monotonic() - t0 < 5 and len(rec.refusal_summary()) < 2:
            ex.spin_once(timeout_sec=0.05)
        summary = rec.refusal_summary()
        assert summary[('/tags/aero_state', 'untagged')] == 3
        assert summary[('/tags/surface_commands', 'bad tag')] == 1
    finally:
        for n in nodes.values():
            ex.remove_node(n)
            n.destroy_node()


def test_a_node_without_a_key_refuses_to_start_unless_told(ctx):
    from admire_sim_ros.ros.graph.params import ParameterError
    from admire_sim_ros.ros.sensors_node import SensorsNode
    with pytest.raises(ParameterError, match='no key file given.*allow_unauthenticated'):
        SensorsNode(context=ctx)
    node = SensorsNode(context=ctx, parameter_overrides=[
        Parameter('allow_unauthenticated', value=True)])
    assert node.auth.key is None                       # untagged, and takes anything
    node.destroy_node()


def test_a_forger_publishing_300_next_period_messages_moves_nothing(ctx, config_dir, tmp_path,
                                                                    admire):
    """In lockstep, with every period of a 3 s flight a forger that knows the message formats
    but not the key publishes the next period's state, measurement, command, stages and
    telemetry (plausible values, tagged with a key of its own) and replays the genuine state
    of the period before: 300 of each. The flight equals the batch simulator's (and so the
    unattacked graph's) to 1e-9, and the nodes count every attempt, which the recorder's
    summary reports per topic."""
    from rclpy.node import Node

    from admire_sim_ros.aircraft.linear_model import LinearAircraft
    from admire_sim_ros.ros.graph.cdr import stamp_ns
    from admire_sim_ros.ros.graph.messages import aero_layout, take
    from admire_sim_ros.ros.graph.topics import flight_qos
    from admire_sim_ros.scenario import load_scenario
    from pftc_interfaces.msg import AeroState, SurfaceCommands, SurfaceStages, Telemetry
    from pftc_ros.sim.simulate import Run, simulate
    from pftc_ros.synthesis.gains import load_gains
    forger = Node('forger', context=ctx)
    qos = flight_qos()
    kinds = {'aero_state': AeroState, 'measured_state': AeroState,
             'surface_commands': SurfaceCommands, 'surface_stages': SurfaceStages,
             'telemetry': Telemetry}
    pubs = {name: forger.create_publisher(kind, name, qos) for name, kind in kinds.items()}
    sent = {name: 0 for name in kinds}
    sent['replay'] = 0
    seen = {}
    own = TopicTagger(OTHER_KEY, '/aero_state')

    def on_state(raw):
        raw = bytes(raw)
        k = int(round(stamp_ns(take(raw, aero_layout())) * 1e-9 / 0.01))
        if own.check_cdr(k, raw) is None:
            return                                           # its own forgery
        if k in seen or k >= 300:
            return
        seen[k] = raw
        t = (k + 1) * 0.01
        made = {'aero_state': _aero(t, 0.08), 'measured_state': _aero(t, 0.08),
                'surface_commands': _commands(t, 0.05), 'surface_stages': _stages(t, c=0.05),
                'telemetry': _telemetry(t)}
        for name, raw_msg in made.items():
            pubs[name].publish(_sealed(OTHER_KEY, f'/{name}', k + 1, raw_msg))
            sent[name] += 1
        if k - 2 in seen:
            pubs['aero_state'].publish(seen[k - 2])          # a genuine state, replayed
            sent['replay'] += 1
    forger.create_subscription(AeroState, 'aero_state', on_state, qos, raw=True)
    ended = {}

    def on_end(nodes, executor):
        import time
        for n in nodes:
            if hasattr(n, 'auth'):
                n.auth.report(force=True)
        t0 = time.monotonic()
        while time.monotonic() - t0 < 1.0:
            executor.spin_once(timeout_sec=0.02)
        ended['summary'] = nodes[0].refusal_summary()
        ended['counts'] = {n.get_name(): {t: dict(c) for t, c in n.auth.counts.items()}
                           for n in nodes if hasattr(n, 'auth')}
    plant, rec, _ = run_graph(ctx, config_dir, tmp_path, 3.0, extra_nodes=(forger,),
                              timeout=90, on_end=on_end)
    assert plant.k == 300 and all(v == 300 for k, v in sent.items() if k != 'replay'), sent
    assert sent['replay'] == 298
    s1 = load_scenario(config_dir / 'scenarios' / 'scenario1.yaml').with_changes(duration=3.0)
    K = load_gains(config_dir / 'gains' / 'pftc_theorem1.json', admire).K
    batch = simulate(LinearAircraft(admire), [Run('batch', s1, K)])[0]
    np.testing.assert_allclose(rec['y'], batch.y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec['u_cmd'][:-1], batch.u_cmd[:-1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec['delta'][:-1], batch.delta[:-1], rtol=0, atol=1e-9)
    summary = ended['summary']
    counts = ended['counts']
    # each receiver refused every forged message of its topic
    assert counts['sensors']['/aero_state']['bad tag'] >= 300
    assert counts['sensors']['/aero_state']['replay'] >= 298
    assert counts['controller']['/measured_state']['bad tag'] >= 300
    assert counts['actuators']['/surface_commands']['bad tag'] >= 300
    assert counts['plant']['/surface_stages']['bad tag'] >= 300
    assert counts['recorder']['/telemetry']['bad tag'] >= 300
    for topic in ('/aero_state', '/measured_state', '/surface_commands', '/surface_stages',
                  '/telemetry'):
        assert summary[(topic, 'bad tag')] >= 300, (topic, summary)
