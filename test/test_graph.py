"""The node graph in one process: plant, actuators, sensors, controller and recorder on one
executor, in lockstep simulated time, against the batch simulator."""

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter

from admire_sim_ros.aircraft.linear_model import LinearAircraft
from admire_sim_ros.scenario import load_scenario
from pftc_ros.sim.simulate import Run, simulate
from pftc_ros.synthesis.gains import load_gains


def _key_file():
    """The module's run key (0600), as launch.sh gives every node: flight messages tagged."""
    import tempfile

    from admire_sim_ros.fault_auth import write_key
    path = f'{tempfile.mkdtemp(prefix="pftc-key-")}/fault.key'
    write_key(path)
    return path


KEY_FILE = _key_file()


def _params(**values):
    """Parameters of a node; the module's key unless the test runs the nodes unauthenticated
    (allow_unauthenticated: its own hand-made messages are untagged)."""
    if not values.get('allow_unauthenticated'):
        values.setdefault('key_file', KEY_FILE)
    return [Parameter(k, value=v) for k, v in values.items()]




def run_graph(ctx, config_dir, tmp_path, duration, gains='pftc_theorem1.json', plant='linear',
              timeout=120.0, extra_nodes=(), plant_params=None,
              controller_model='admire_linear.json', unauthenticated=False, on_end=None,
              scenario=None, every_node=None):
    from admire_sim_ros.ros.actuators_node import ActuatorsNode
    from admire_sim_ros.ros.plant_node import PlantNode
    from admire_sim_ros.ros.sensors_node import SensorsNode
    from fault_injector_ros.ros.injector_node import InjectorNode
    from pftc_ros.ros.controller_node import ControllerNode
    from pftc_ros.ros.recorder_node import RecorderNode
    scenario = str(scenario or config_dir / 'scenarios' / 'scenario1.yaml')
    model = str(config_dir / 'admire' / 'admire_linear.json')
    # the run's key, as launch.sh gives it: the scenario's faults go through signed lists,
    # every flight message is tagged
    key_file = KEY_FILE
    if unauthenticated:           # the test's own messages untagged, taken as the nodes' own
        def _params(**values):
            values.pop('key_file', None)
            return [Parameter(k, value=v) for k, v in dict(values, allow_unauthenticated=True)
                    .items()]
    else:
        _params = globals()['_params']
    if every_node:                # parameters for every node of the graph
        def _params(own=_params, **values):
            return own(**every_node, **values)
    nodes = [
        RecorderNode(context=ctx, parameter_overrides=_params(
            record_file=str(tmp_path / 'run.npz'), scenario_file=scenario)),
        ControllerNode(context=ctx, parameter_overrides=_params(
            gains_file=str(config_dir / 'gains' / gains),
            model_file=str(config_dir / 'admire' / controller_model), scenario_file=scenario,
            grid_file=str(config_dir / 'admire' / 'admire_linear_grid.json'))),
        SensorsNode(context=ctx, parameter_overrides=_params()),
        ActuatorsNode(context=ctx, parameter_overrides=_params(scenario_file=scenario,
                                                               key_file=key_file)),
        # the scenario's faults (the elevon outage at 10 s) reach the actuators from the injector
        InjectorNode(context=ctx, parameter_overrides=_params(scenario_file=scenario,
                                                              claim_wait=0.0, key_file=key_file)),
        *extra_nodes,
        PlantNode(context=ctx, parameter_overrides=_params(
            plant=plant, model_file=model, duration=duration, scenario_file=scenario,
            aero_schedule_file=str(config_dir / 'admire' / 'aero_schedule.json'),
            grid_file=str(config_dir / 'admire' / 'admire_linear_grid.json'), listeners=1,
            **(plant_params or {}))),
    ]
    # the nodes' own executor (ros.runner): the SingleThreadedExecutor is 4-5x slower with seven
    executor = EventsExecutor(context=ctx)
    for n in nodes:
        executor.add_node(n)
    import time
    t0 = time.monotonic()
    plant_node = nodes[-1]
    while not plant_node.done and time.monotonic() - t0 < timeout:
        executor.spin_once(timeout_sec=0.05)
    # let the last messages reach the recorder
    for _ in range(50):
        executor.spin_once(timeout_sec=0.01)
    if on_end is not None:                 # the nodes, before they go
        on_end(nodes, executor)
    rec = nodes[0].arrays()
    for n in nodes:
        executor.remove_node(n)
        n.destroy_node()
    executor.shutdown()
    return plant_node, rec, time.monotonic() - t0


def test_lockstep_graph_matches_the_batch_simulator(ctx, config_dir, tmp_path, admire):
    plant, rec, wall = run_graph(ctx, config_dir, tmp_path, duration=12.0)
    assert plant.done and plant.k == 1200
    s1 = load_scenario(config_dir / 'scenarios' / 'scenario1.yaml').with_changes(duration=12.0)
    K = load_gains(config_dir / 'gains' / 'pftc_theorem1.json', admire).K
    batch = simulate(LinearAircraft(admire), [Run('batch', s1, K)])[0]
    assert rec['y'].shape == batch.y.shape
    # the same physics code in both: equal to rounding
    np.testing.assert_allclose(rec['y'], batch.y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec['delta'][:-1], batch.delta[:-1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec['u_cmd'][:-1], batch.u_cmd[:-1], rtol=0, atol=1e-9)
    assert np.all(rec['effectiveness'][1100, 2:] == 0) and np.all(rec['effectiveness'][900] == 1)
    # all of it came in the telemetry, one message per period, the last one included
    np.testing.assert_allclose(rec['y_ref'], batch.y_ref, rtol=0, atol=1e-12)
    assert np.isfinite(rec['delta']).all() and np.isfinite(rec['u_cmd']).all()


def test_lockstep_6dof_in_turbulence_matches_the_batch_simulator(ctx, config_dir, tmp_path):
    """Moderate Dryden turbulence and a 1-cosine gust on the 6-DOF: the plant node meets the
    same air as the batch simulator (aircraft.turbulence.FlightGusts / flight_gusts), to 1e-9."""
    import yaml

    from admire_sim_ros.aircraft.sixdof import SixDofAdmire
    from pftc_ros.synthesis.sixdof_loop import load_design_model, sixdof_plant, sixdof_runs
    data = yaml.safe_load((config_dir / 'scenarios' / 'scenario1.yaml').read_text())
    data['turbulence'] = {'intensity': 'moderate', 'seed': 7,
                          'gusts': [{'start_s': 1.0, 'length_m': 80.0, 'amplitude_mps': 4.0,
                                     'axis': 'w'}]}
    path = tmp_path / 'turbulent.yaml'
    path.write_text(yaml.safe_dump(data))
    plant, rec, _ = run_graph(ctx, config_dir, tmp_path, duration=3.0, scenario=path,
                              gains='sixdof_theorem1.json', plant='sixdof',
                              plant_params={'autothrottle': True},
                              controller_model='admire_sixdof_design.json')
    assert plant.done and plant.k == 300
    dm = load_design_model(config_dir)
    s = load_scenario(path).with_changes(duration=3.0)
    six = SixDofAdmire(config_dir / 'admire' / 'aero_schedule.json')
    g = load_gains(config_dir / 'gains' / 'sixdof_theorem1.json', dm)
    batch = simulate(sixdof_plant(six, six.trim()), sixdof_runs(s, g, dm))[0]
    still = simulate(sixdof_plant(six, six.trim()),
                     sixdof_runs(s.with_changes(turbulence=type(s.turbulence)()), g, dm))[0]
    np.testing.assert_allclose(rec['y'], batch.y[:, :5], rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec['u_cmd'][:-1], batch.u_cmd[:-1], rtol=0, atol=1e-9)
    assert np.max(np.abs(batch.y[:, 0] - still.y[:, 0])) > np.radians(0.05)


@pytest.mark.parametrize('gains', ['sixdof_theorem1.json', 'sixdof_theorem2.json'])
def test_lockstep_6dof_pftc_matches_the_batch_simulator(ctx, config_dir, tmp_path, gains):
    """./launch.sh --plant sixdof's loop: the 6-DOF with the autothrottle, the 6-DOF PFTC
    computing the bank it holds (sixdof.loop_bank) from the state's pitch and roll and its
    set-point trim from the gains file (the two designs' differ); equal to the batch run."""
    from admire_sim_ros.aircraft.sixdof import SixDofAdmire
    from pftc_ros.synthesis.sixdof_loop import load_design_model, sixdof_plant, sixdof_runs
    plant, rec, _ = run_graph(ctx, config_dir, tmp_path, duration=3.0,
                              gains=gains, plant='sixdof',
                              plant_params={'autothrottle': True},
                              controller_model='admire_sixdof_design.json')
    assert plant.done and plant.k == 300 and plant.plant.autothrottle is not None
    dm = load_design_model(config_dir)
    s1 = load_scenario(config_dir / 'scenarios' / 'scenario1.yaml').with_changes(duration=3.0)
    six = SixDofAdmire(config_dir / 'admire' / 'aero_schedule.json')
    g = load_gains(config_dir / 'gains' / gains, dm)
    batch = simulate(sixdof_plant(six, six.trim()), sixdof_runs(s1, g, dm))[0]
    # the bank from Euler angles against the quaternion's: equal to rounding
    np.testing.assert_allclose(rec['y'], batch.y[:, :5], rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec['u_cmd'][:-1], batch.u_cmd[:-1], rtol=0, atol=1e-9)
    assert np.max(np.abs(batch.y[:, 1])) > np.radians(0.5)      # the sideslip was flown


def test_clock_and_surface_positions_reach_a_listener_every_period(ctx, config_dir, tmp_path):
    """The plant publishes /clock and surface_positions only while somebody listens (no node
    of the graph does, once joined): a listener there from the start gets every period of
    both, in order, the positions the plant's own."""
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from admire_sim_ros.ros.graph.messages import from_time, surfaces_of
    from admire_sim_ros.ros.graph.topics import flight_qos, latched_qos
    from pftc_interfaces.msg import SurfacePositions
    clock, positions = [], []
    listener = Node('listener', context=ctx)
    listener.create_subscription(Clock, '/clock', lambda m: clock.append(from_time(m.clock)),
                                 flight_qos())
    listener.create_subscription(SurfacePositions, 'surface_positions', lambda m: positions.append(
        (from_time(m.header.stamp), surfaces_of(m))), latched_qos())
    plant, rec, _ = run_graph(ctx, config_dir, tmp_path, 2.0, extra_nodes=(listener,))
    periods = np.round(np.array(clock) / 0.01).astype(int)
    assert plant.k == 200
    # every period once (the kick re-publishes a waiting period: repeats only, never a gap)
    assert periods[0] == 0 and periods[-1] == 200 and np.all(np.diff(periods) >= 0)
    assert set(periods) == set(range(201))
    stamps = np.round(np.array([t for t, _ in positions]) / 0.01).astype(int)
    assert set(stamps) == set(range(201))
    assert np.abs(positions[-1][1]).max() > 1e-3          # the surfaces have moved
    np.testing.assert_array_equal(positions[-1][1], plant.position)


def test_scheduled_gains_fly_the_plant_at_an_off_design_point(ctx, config_dir, tmp_path):
    """The linear plant at Mach 0.6 / 5000 m reports its condition; the controller flies the
    gain schedule's K there; the lockstep graph equals the batch run with that model and K."""
    from admire_sim_ros.aircraft.flight_envelope import load_flight_grid
    from pftc_ros.synthesis.gains import load_gain_schedule
    plant, rec, _ = run_graph(ctx, config_dir, tmp_path, duration=4.0,
                              gains='pftc_schedule.json',
                              plant_params={'flight_condition': 'M0.6_h5000'})
    assert plant.done and plant.k == 400
    grid = load_flight_grid(config_dir / 'admire' / 'admire_linear_grid.json')
    schedule = load_gain_schedule(config_dir / 'gains' / 'pftc_schedule.json', grid)
    K = schedule.gain_at(0.6, 5000.0)
    assert not np.allclose(K, schedule.gain_at(0.45, 3000.0))
    s1 = load_scenario(config_dir / 'scenarios' / 'scenario1.yaml').with_changes(duration=4.0)
    batch = simulate(LinearAircraft(grid.by_name('M0.6_h5000').model), [Run('b', s1, K)])[0]
    np.testing.assert_allclose(rec['y'], batch.y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec['u_cmd'][:-1], batch.u_cmd[:-1], rtol=0, atol=1e-9)


def test_flight_condition_outside_the_grid_is_refused(ctx, config_dir):
    import pytest

    from admire_sim_ros.ros.graph.params import ParameterError
    from admire_sim_ros.ros.plant_node import PlantNode
    from pftc_interfaces.msg import FlightCondition
    from pftc_ros.ros.controller_node import ControllerNode
    grid = str(config_dir / 'admire' / 'admire_linear_grid.json')
    with pytest.raises(ParameterError, match="no grid point named 'M0.9_h3000'; accepted: M0.3_h1000"):
        PlantNode(context=ctx, parameter_overrides=_params(flight_condition='M0.9_h3000',
                                                           grid_file=grid))
    node = ControllerNode(context=ctx, parameter_overrides=_params(
        gains_file=str(config_dir / 'gains' / 'pftc_schedule.json'), grid_file=grid,
        model_file=str(config_dir / 'admire' / 'admire_linear.json'),
        scenario_file=str(config_dir / 'scenarios' / 'scenario1.yaml'),
        allow_unauthenticated=True))
    try:
        msg = FlightCondition(mach=0.9, altitude_m=3000.0)
        node.on_condition(msg)
        assert node.condition is None                      # refused: no control yet
        node.on_condition(FlightCondition(mach=0.55, altitude_m=4000.0))
        assert node.condition == (0.55, 4000.0)
        np.testing.assert_allclose(node.law.K_e[0], node.schedule.gain_at(0.55, 4000.0)[:, :2])
        np.testing.assert_allclose(node.law.K_x[0], node.schedule.gain_at(0.55, 4000.0)[:, 2:])
        K = node.law.K_e.copy()
        node.on_condition(FlightCondition(mach=float('nan'), altitude_m=4000.0))
        assert node.condition == (0.55, 4000.0)            # refused: the gain in use kept
        np.testing.assert_array_equal(node.law.K_e, K)
    finally:
        node.destroy_node()


def test_plant_reports_its_flight_condition(ctx, config_dir):
    """The 6-DOF its trim (Mach 0.45 / 3000 m); the single-point linear model its grid point;
    a linear model that is no grid point NaN (a schedule refuses it)."""
    import math

    from admire_sim_ros.ros.plant_node import PlantNode
    grid = str(config_dir / 'admire' / 'admire_linear_grid.json')
    made = []
    try:
        six = PlantNode(context=ctx, parameter_overrides=_params(
            plant='sixdof', grid_file=grid,
            model_file=str(config_dir / 'admire' / 'admire_linear.json'),
            aero_schedule_file=str(config_dir / 'admire' / 'aero_schedule.json')))
        made.append(six)
        msg = six._condition_msg(None)
        assert msg.mach == pytest.approx(0.45, abs=1e-4) and msg.altitude_m == pytest.approx(3000)
        lin = PlantNode(context=ctx, parameter_overrides=_params(
            model_file=str(config_dir / 'admire' / 'admire_linear.json'), grid_file=grid))
        made.append(lin)
        assert lin._condition_msg(_grid_point_of_plant(lin, grid)).grid_point == 'M0.45_h3000'
        assert math.isnan(lin._condition_msg(None).mach)
    finally:
        for n in made:
            n.destroy_node()


def _grid_point_of_plant(node, grid):
    from admire_sim_ros.ros.plant_node import _grid_point_of
    return _grid_point_of(node.plant.model, grid)


#: The controller's gains and model, and the plant's parameters, per plant kind.
GRAPHS = {
    'linear': ('pftc_theorem1.json', 'admire_linear.json', {}),
    'sixdof': ('sixdof_theorem2.json', 'admire_sixdof_design.json',
               {'plant': 'sixdof', 'autothrottle': True}),
}


def controller_params(config_dir, plant='linear'):
    gains, model, _ = GRAPHS[plant]
    return _params(gains_file=str(config_dir / 'gains' / gains),
                   model_file=str(config_dir / 'admire' / model),
                   scenario_file=str(config_dir / 'scenarios' / 'scenario1.yaml'),
                   watchdog_timeout=0.3)


def _graph(ctx, config_dir, tmp_path, ns, duration, plant='linear'):
    from admire_sim_ros.ros.actuators_node import ActuatorsNode
    from admire_sim_ros.ros.plant_node import PlantNode
    from admire_sim_ros.ros.sensors_node import SensorsNode
    from pftc_ros.ros.controller_node import ControllerNode
    from pftc_ros.ros.recorder_node import RecorderNode
    scenario = str(config_dir / 'scenarios' / 'scenario1.yaml')
    model = str(config_dir / 'admire' / 'admire_linear.json')
    kw = {'context': ctx, 'namespace': ns}
    return {
        'recorder': RecorderNode(**kw, parameter_overrides=_params(
            record_file=str(tmp_path / f'{ns}.npz'), scenario_file=scenario)),
        'controller': ControllerNode(**kw, parameter_overrides=controller_params(config_dir,
                                                                                 plant)),
        'sensors': SensorsNode(**kw, parameter_overrides=_params()),
        # runs shorter than the scenario's failure at 10 s: no fault injector, no faults
        'actuators': ActuatorsNode(**kw, parameter_overrides=_params(
            scenario_file=scenario, wait_for_fault_list=False)),
        'plant': PlantNode(**kw, parameter_overrides=_params(
            model_file=model, duration=duration, linger=0.0, listeners=1,
            aero_schedule_file=str(config_dir / 'admire' / 'aero_schedule.json'),
            **GRAPHS[plant][2])),
    }


def test_two_aircraft_side_by_side_in_namespaces(ctx, config_dir, tmp_path):
    """Two graphs in one domain, /uav1 and /uav2: each runs its own lockstep to the end (any
    cross-talk would break the lockstep or the agreement between them)."""
    import time
    graphs = [_graph(ctx, config_dir, tmp_path, ns, 3.0) for ns in ('uav1', 'uav2')]
    executor = EventsExecutor(context=ctx)       # as the nodes spin
    for g in graphs:
        for n in g.values():
            executor.add_node(n)
    t0 = time.monotonic()
    while not all(g['plant'].done for g in graphs) and time.monotonic() - t0 < 60:
        executor.spin_once(timeout_sec=0.05)
    assert all(g['plant'].k == 300 for g in graphs)
    np.testing.assert_array_equal(graphs[0]['plant'].x, graphs[1]['plant'].x)
    assert graphs[0]['plant'].get_fully_qualified_name() == '/uav1/plant'
    for g in graphs:
        for n in g.values():
            executor.remove_node(n)
            n.destroy_node()
    executor.shutdown()


def test_watchdog_holds_when_the_sensors_stop_and_resumes_when_they_return(ctx, config_dir,
                                                                           tmp_path):
    import time

    from diagnostic_msgs.msg import DiagnosticArray

    from admire_sim_ros.ros.sensors_node import SensorsNode
    g = _graph(ctx, config_dir, tmp_path, 'wd', 4.0)
    executor = SingleThreadedExecutor(context=ctx)
    for n in g.values():
        executor.add_node(n)
    diags = []
    listener = rclpy.create_node('diag_listener', context=ctx)
    listener.create_subscription(DiagnosticArray, '/diagnostics',
                                 lambda m: diags.extend(s.message for s in m.status), 10)
    executor.add_node(listener)
    plant, controller = g['plant'], g['controller']
    t0 = time.monotonic()
    while plant.k < 100 and time.monotonic() - t0 < 30:
        executor.spin_once(timeout_sec=0.05)
    assert plant.k >= 100 and not controller.stale
    # the sensors node dies: no measurements, the lockstep waits, the watchdog holds the command
    executor.remove_node(g['sensors'])
    g['sensors'].destroy_node()
    k_stop = plant.k
    t1 = time.monotonic()
    while time.monotonic() - t1 < 1.0:
        executor.spin_once(timeout_sec=0.02)
    assert controller.stale
    assert plant.k <= k_stop + 1
    assert any('no measurement for 0.3 s: holding the last command' in d for d in diags)
    # a new sensors node: measurements return, control resumes, the run completes
    sensors = SensorsNode(context=ctx, namespace='wd', parameter_overrides=_params())
    executor.add_node(sensors)
    t2 = time.monotonic()
    while not plant.done and time.monotonic() - t2 < 60:
        executor.spin_once(timeout_sec=0.05)
    assert plant.done and plant.k == 400 and not controller.stale
    assert any('measurements back; control resumed' in d for d in diags)
    for n in [listener, sensors] + [n for k, n in g.items() if k != 'sensors']:
        executor.remove_node(n)
        n.destroy_node()
    executor.shutdown()


def test_realtime_mode_steps_on_the_wall_clock(ctx, config_dir, tmp_path):
    import time
    g = _graph(ctx, config_dir, tmp_path, 'rt', 1.0)
    plant = g['plant']
    g['plant'].destroy_node()
    from admire_sim_ros.ros.plant_node import PlantNode
    plant = PlantNode(context=ctx, namespace='rt', parameter_overrides=_params(
        model_file=str(config_dir / 'admire' / 'admire_linear.json'), duration=1.0, linger=0.0,
        mode='realtime', listeners=1))
    g['plant'] = plant
    executor = SingleThreadedExecutor(context=ctx)
    for n in g.values():
        executor.add_node(n)
    t0 = time.monotonic()
    while not plant.done and time.monotonic() - t0 < 20:
        executor.spin_once(timeout_sec=0.01)
    wall = time.monotonic() - t0
    assert plant.done and plant.k == 100
    assert 0.9 < wall < 5.0                       # paced by the wall clock, not as fast as possible
    # the controller got measurements and commanded the surfaces
    assert g['controller'].last_k > 50
    # and the telemetry was recorded: every state the plant published (those before the
    # controller's first command, or whose stages came too late, alone), and each command in
    # the row of the state it answered
    t0 = time.monotonic()              # the last states went out alone at the end
    while len(g['recorder'].arrays()['t']) < 101 and time.monotonic() - t0 < 20:
        executor.spin_once(timeout_sec=0.01)
    rec = g['recorder'].arrays()
    assert len(rec['t']) == 101 and np.isfinite(rec['y']).all()
    answered = np.isfinite(rec['u_cmd'][:, 0])
    assert answered.sum() > 20, answered.sum()
    np.testing.assert_array_equal(answered, np.isfinite(rec['delta'][:, 0]))
    for n in g.values():
        executor.remove_node(n)
        n.destroy_node()
    executor.shutdown()


def test_reference_from_a_topic(ctx, config_dir, tmp_path):
    """reference_source:=topic: the controller tracks the latest reference_command
    (ReferenceCommand, tagged with the run's key), and refuses one beyond +-20 deg of trim."""
    import time

    from admire_sim_ros.fault_auth import load_key
    from pftc_interfaces.msg import ReferenceCommand
    from pftc_ros.ros.controller_node import ControllerNode
    from pftc_ros.ros.reference_cli import reference_bytes
    g = _graph(ctx, config_dir, tmp_path, 'ref', 4.0)
    g['controller'].destroy_node()
    g['controller'] = ControllerNode(context=ctx, namespace='ref', parameter_overrides=_params(
        gains_file=str(config_dir / 'gains' / 'pftc_theorem1.json'),
        model_file=str(config_dir / 'admire' / 'admire_linear.json'),
        scenario_file=str(config_dir / 'scenarios' / 'scenario1.yaml'),
        reference_source='topic'))
    pub_node = rclpy.create_node('reference_source', namespace='ref', context=ctx)
    pub = pub_node.create_publisher(ReferenceCommand, 'reference_command', 10)
    key = load_key(KEY_FILE)
    executor = SingleThreadedExecutor(context=ctx)
    for n in list(g.values()) + [pub_node]:
        executor.add_node(n)
    t0 = time.monotonic()
    while pub.get_subscription_count() == 0 and time.monotonic() - t0 < 10:
        executor.spin_once(timeout_sec=0.05)
    pub.publish(reference_bytes(np.radians(2.0), np.radians(-0.5), time.time_ns(), key,
                                pub.topic_name))
    beyond = 0
    while not g['plant'].done and time.monotonic() - t0 < 60:
        executor.spin_once(timeout_sec=0.05)
        if g['plant'].k == 50:                      # tagged, but refused: beyond +-20 deg
            pub.publish(reference_bytes(np.radians(45.0), 0.0, time.time_ns(), key,
                                        pub.topic_name))
            beyond += 1
    y = g['plant'].plant.measure(g['plant'].x)[0]
    assert abs(y[0] - np.radians(2.0)) < np.radians(0.1) and abs(y[1] + np.radians(0.5)) < np.radians(0.05)
    np.testing.assert_array_equal(g['controller'].commanded, np.radians([2.0, -0.5]))
    # the refused ones verified (no tag refusal): the range refused them
    assert beyond > 0 and not any(g['controller'].auth.counts['/ref/reference_command'].values())
    for n in list(g.values()) + [pub_node]:
        executor.remove_node(n)
        n.destroy_node()
    executor.shutdown()


def test_a_lockstep_graph_with_every_node_on_sim_time_flies(ctx, config_dir, tmp_path, admire):
    """use_sim_time: true on every node (a user's params file may turn it on): the plant's
    timers run on wall time, so the lockstep flight goes on as without it, equal to the
    batch run."""
    plant, rec, _ = run_graph(ctx, config_dir, tmp_path, duration=2.0, timeout=90.0,
                              every_node={'use_sim_time': True})
    assert plant.done and plant.k == 200
    s1 = load_scenario(config_dir / 'scenarios' / 'scenario1.yaml').with_changes(duration=2.0)
    K = load_gains(config_dir / 'gains' / 'pftc_theorem1.json', admire).K
    batch = simulate(LinearAircraft(admire), [Run('batch', s1, K)])[0]
    np.testing.assert_allclose(rec['y'], batch.y, rtol=0, atol=1e-9)


def test_sensor_dropout_withholds_a_sample_and_its_re_publications(ctx):
    """A dropped sample stays dropped when the plant re-publishes it; the next sample goes
    out, and its re-publication repeats it. The first period a node answers is never dropped
    (a realtime plant re-publishes period 0 until the loop answers it: dropped for good, the
    flight would never start)."""
    from admire_sim_ros.ros.graph.messages import aero_state_msg
    from admire_sim_ros.ros.sensors_node import SensorsNode
    node = SensorsNode(context=ctx, parameter_overrides=_params(
        dropout=0.5, mode='realtime', allow_unauthenticated=True))
    node.dropout = 1.0                      # every sample it may withhold, withheld
    sent = []
    from rclpy.serialization import deserialize_message

    from pftc_interfaces.msg import AeroState

    def publish(raw):                       # the node publishes bytes (ros.cdr)
        msg = deserialize_message(raw, AeroState)
        sent.append((msg.header.stamp.nanosec, msg.alpha))
    node.answers.publish = publish
    first = aero_state_msg(np.array([0.01, 0, 0, 0, 0]), 0.06, 0.0)
    node.on_state(first)
    assert sent == [(0, pytest.approx(0.07))]
    sent.clear()
    state = aero_state_msg(np.array([0.01, 0, 0, 0, 0]), 0.06, 0.01)
    node.on_state(state)
    node.on_state(state)                    # the plant's re-publication of period 1
    assert sent == []
    node.dropout = 0.0
    later = aero_state_msg(np.array([0.02, 0, 0, 0, 0]), 0.06, 0.02)
    node.on_state(later)
    node.on_state(later)
    assert sent == [(20_000_000, 0.08), (20_000_000, 0.08)]
    node.destroy_node()


@pytest.mark.parametrize('params, message', [
    ({'noise_std': [1e308, 0.0, 0.0, 0.0, 0.0]},
     r"sensor noise_std needs 5 finite values for alpha, beta, p, q, r, each in \[0, 1\] rad "
     r"or rad/s, got \[1e\+308, "),
    ({'noise_std': [float('nan')] * 5}, 'sensor noise_std needs 5 finite values'),
    ({'noise_std': [-0.1, 0.0, 0.0, 0.0, 0.0]}, 'sensor noise_std needs'),
    ({'bias': [0.0, 0.0, 5.0, 0.0, 0.0]}, r"sensor bias needs .* each in \[-1, 1\]"),
    ({'noise_std': [0.0] * 4}, 'sensor noise_std needs 5 finite values'),
    ({'dropout': 1.0}, r"'dropout' = 1 in lockstep: simulated time waits"),
    ({'dropout': 0.01}, r"'dropout' = 0.01 in lockstep"),
    ({'dropout': 0.9, 'mode': 'realtime'}, r"'dropout' = 0.9: at most 0.5"),
])
def test_sensor_errors_that_cannot_fly_are_refused(ctx, params, message):
    """Values that pass their types but cannot be flown: noise or bias beyond 1 rad (or
    rad/s) per channel or not finite (1e308: the controller's command overflows), dropout in
    lockstep (the first sample withheld stops simulated time) or above 0.5 in realtime."""
    from admire_sim_ros.ros.graph.params import ParameterError
    from admire_sim_ros.ros.sensors_node import SensorsNode
    with pytest.raises(ParameterError, match=message):
        SensorsNode(context=ctx, parameter_overrides=_params(allow_unauthenticated=True,
                                                             **params))


def frame_of(msg):
    from admire_sim_ros.ros.graph.messages import frame_of
    return frame_of(msg)


def _telemetry(t, state_t=None, y=(0.0,) * 5):
    """A Telemetry of period t as the plant sends it (zero commands, positions; no fault)."""
    from admire_sim_ros.ros.graph.messages import aero_state_msg, set_time
    from pftc_interfaces.msg import Telemetry
    msg = Telemetry()
    set_time(msg.header.stamp, t)
    msg.state = aero_state_msg(np.array(y), 0.06, t if state_t is None else state_t)
    msg.frame = True
    msg.faults.effectiveness = [1.0] * 6
    return msg


def test_recorder_counts_the_periods_a_topic_did_not_deliver(ctx, config_dir, tmp_path, capsys):
    from pftc_ros.ros.recorder_node import RecorderNode
    node = RecorderNode(context=ctx, parameter_overrides=_params(
        record_file=str(tmp_path / 'r.npz'),
        scenario_file=str(config_dir / 'scenarios' / 'scenario1.yaml')))
    for k in range(6):
        if k != 2:                   # one period's telemetry lost
            node.on_telemetry(frame_of(_telemetry(k * 0.01, y=(0.001 * k, 0, 0, 0, 0))))
    rec = node.arrays()
    assert len(rec['t']) == 6 and np.isnan(rec['u_cmd'][2]).all() and np.isnan(rec['y'][2]).all()
    assert rec['y'][5, 0] == pytest.approx(0.005) and (rec['effectiveness'][4] == 1.0).all()
    assert node.missing(rec) == {'y': 1, 'y_ref': 1, 'u_cmd': 1, 'delta': 1, 'effectiveness': 1}
    node.close()
    said = capsys.readouterr().out
    assert 'periods missing (NaN in the record): telemetry 1' in said, said
    assert '(0.02-0.02 s; y 1, y_ref 1' in said, said
    # 0.05 s of Scenario 1: nothing to compare before and after the failure at 10 s
    assert "no metrics: the run ended at 0.05 s, before the scenario's failure at 10.00 s" in said
    assert np.isnan(np.load(tmp_path / 'r.npz')['u_cmd'][2]).all()
    node.destroy_node()


def test_the_recorder_files_the_state_under_its_own_stamp(ctx, config_dir, tmp_path):
    """Realtime: a period's telemetry may carry an earlier state; each lands at its period."""
    from pftc_ros.ros.recorder_node import RecorderNode
    node = RecorderNode(context=ctx, parameter_overrides=_params(
        record_file=str(tmp_path / 'r.npz'), scenario_file=''))
    node.on_telemetry(frame_of(_telemetry(0.03, state_t=0.01, y=(0.02, 0, 0, 0, 0))))
    rec = node.arrays()
    assert len(rec['t']) == 2 and rec['y'][1, 0] == pytest.approx(0.02)
    assert np.isnan(rec['y'][0]).all()
    node.close()
    node.destroy_node()


# Lockstep only in the suite: in realtime the aircraft (open-loop unstable, +1.76 1/s) must be
# caught within about a wall second of the kill, so the outcome depends on how fast the machine
# restarts a node; it failed 2 of 4 suite runs here (lost at 2.5-3.2 s) and passed when run alone.
@pytest.mark.parametrize('mode,plant_kind,kill_k', [('lockstep', 'linear', 200),
                                                   ('lockstep', 'sixdof', 200),
                                                   ('lockstep', 'sixdof', 105)])
def test_controller_killed_and_restarted_takes_over_bumplessly(ctx, config_dir, tmp_path, mode,
                                                               plant_kind, kill_k):
    """The controller dies 1 s after the reference steps (its integrator far from zero): the
    actuators' watchdog trips (ERROR on /diagnostics; realtime: the surfaces hold), a new
    controller starts from the surface positions, and its first command continues them; a
    controller started from xi = 0 would have jumped by several degrees. On the 6-DOF too (the
    design model's state there has the bank), also killed 0.05 s after the reference step,
    where the sideslip set-point's lag is far from its reference: replayed from the scenario
    (from the reference in force it jumped 14.0 deg; now 1.55 deg, the surfaces lagging the
    command there by about as much: measured 2026-12-18)."""
    import time

    from diagnostic_msgs.msg import DiagnosticArray

    from admire_sim_ros.ros.plant_node import PlantNode
    from pftc_ros.ros.controller_node import ControllerNode
    ns = f'restart_{mode}_{plant_kind}_{kill_k}'
    g = _graph(ctx, config_dir, tmp_path, ns, 4.0, plant_kind)
    if mode == 'realtime':
        g['plant'].destroy_node()
        g['plant'] = PlantNode(context=ctx, namespace=ns, parameter_overrides=_params(
            model_file=str(config_dir / 'admire' / 'admire_linear.json'), duration=4.0,
            linger=0.0, mode='realtime'))
        g['actuators'].destroy_node()
        from admire_sim_ros.ros.actuators_node import ActuatorsNode
        g['actuators'] = ActuatorsNode(context=ctx, namespace=ns, parameter_overrides=_params(
            scenario_file=str(config_dir / 'scenarios' / 'scenario1.yaml'), mode='realtime',
            wait_for_fault_list=False))
    executor = SingleThreadedExecutor(context=ctx)
    for n in g.values():
        executor.add_node(n)
    diags, stamped = [], []

    def on_diag(m):
        diags.extend(s.message for s in m.status)
        stamped.extend((m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, s.message)
                       for s in m.status)
    listener = rclpy.create_node(f'diag_listener_{mode}_{plant_kind}_{kill_k}', context=ctx)
    listener.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    executor.add_node(listener)
    plant, old = g['plant'], g['controller']

    def spin_until(cond, limit):
        t0 = time.monotonic()
        while not cond() and time.monotonic() - t0 < limit:
            executor.spin_once(timeout_sec=0.01)
    spin_until(lambda: plant.k >= kill_k, 30)
    executor.remove_node(old)
    old.destroy_node()
    k_kill = plant.k
    spin_until(lambda: False, 1.0)                        # the watchdog's 0.5 s, and more
    assert any('actuator watchdog: no surface command' in d for d in diags), diags
    # what the integrator added to the command when the controller died: xi = 0 loses it
    naive = np.abs(old.law._times(0, old.law.xi)).max()
    new = ControllerNode(context=ctx, namespace=ns,
                         parameter_overrides=controller_params(config_dir, plant_kind))
    executor.add_node(new)
    spin_until(lambda: plant.done, 60)
    assert plant.done and plant.k == 400
    assert any('bumpless' in d for d in diags), diags
    assert any('surface commands back' in d for d in diags), diags
    rec = g['recorder'].arrays()
    # the new controller's first command, against the surfaces it found and what xi = 0 gives
    first = new.first_k
    # /diagnostics carry the aircraft's time, the joining controller's too (not 0)
    T = plant.period
    joined = [t for t, d in stamped if 'bumpless' in d]
    assert joined and abs(joined[0] - first * T) <= 2 * T + 1e-9, (joined, first * T)
    tripped = [t for t, d in stamped if 'actuator watchdog: no surface command' in d]
    assert tripped and abs(tripped[0] - k_kill * T) <= 2 * T + 1e-9, (tripped, k_kill * T)
    jump = np.abs(rec['u_cmd'][first] - rec['delta'][first]).max()
    assert np.degrees(naive) > 3.0, np.degrees(naive)        # there was a bump to avoid
    if kill_k > 150:
        assert jump < naive / 5, (np.degrees(jump), np.degrees(naive))
    else:             # just after the step: the integrator holds little, the surfaces lag
        assert np.degrees(jump) < 2.0, (np.degrees(jump), np.degrees(naive))
    if mode == 'realtime':
        # without commands the surfaces held the last command, the aircraft stayed in the domain
        held = rec['delta'][k_kill + 5:first - 1]
        held = held[np.isfinite(held).all(axis=1)]       # the periods the actuators stamped
        assert len(held) > 20 and np.abs(held - held[0]).max() < np.radians(0.5)
    else:
        # lockstep: simulated time waited; the flight goes on as if nothing happened
        assert np.isfinite(rec['u_cmd'][:399]).all()
        assert np.abs(np.degrees(rec['y'][-1, 0]) - 5.0) < 0.5
    assert np.degrees(np.abs(rec['u_cmd'][first:399]).max()) < 25.0       # no surface saturated
    for n in list(g.values())[:-1] + [new, listener]:
        if n is not old:
            executor.remove_node(n)
            n.destroy_node()
    executor.remove_node(g['plant'])
    g['plant'].destroy_node()
    executor.shutdown()


@pytest.mark.parametrize('name', ['actuators', 'sensors'])
def test_actuators_or_sensors_killed_and_restarted_fly_on_as_if_nothing_happened(
        ctx, config_dir, tmp_path, admire, name):
    """Lockstep: the actuators (or sensors) node dies 0.5 s after the reference steps and a new
    one starts 1 s of wall time later. Simulated time waits meanwhile; the new actuators take
    the surfaces from where the plant has them, so the flight is the uninterrupted one (the
    batch simulator's) to rounding. Before, restarted actuators began at trim: every surface
    jumped in one period (LC -2.3 -> 0 deg here)."""
    import time

    from admire_sim_ros.ros.actuators_node import ActuatorsNode
    from admire_sim_ros.ros.sensors_node import SensorsNode
    ns = f'restart_{name}'
    g = _graph(ctx, config_dir, tmp_path, ns, 4.0)
    executor = SingleThreadedExecutor(context=ctx)
    for n in g.values():
        executor.add_node(n)
    plant = g['plant']

    def spin_until(cond, limit):
        t0 = time.monotonic()
        while not cond() and time.monotonic() - t0 < limit:
            executor.spin_once(timeout_sec=0.01)
    spin_until(lambda: plant.k >= 150, 30)
    old = g[name]
    executor.remove_node(old)
    old.destroy_node()
    k_kill = plant.k
    spin_until(lambda: False, 1.0)
    assert plant.k <= k_kill + 1                   # simulated time waited for the new node
    scenario = str(config_dir / 'scenarios' / 'scenario1.yaml')
    g[name] = (ActuatorsNode(context=ctx, namespace=ns, parameter_overrides=_params(
        scenario_file=scenario, wait_for_fault_list=False))
        if name == 'actuators' else SensorsNode(context=ctx, namespace=ns, parameter_overrides=_params()))
    executor.add_node(g[name])
    spin_until(lambda: plant.done, 60)
    assert plant.done and plant.k == 400
    # the last period's telemetry (its stages answer the final state) still on its way
    spin_until(lambda: g['recorder'].flight_messages >= 401, 10)
    rec = g['recorder'].arrays()
    s1 = load_scenario(scenario).with_changes(duration=4.0)
    K = load_gains(config_dir / 'gains' / 'pftc_theorem1.json', admire).K
    batch = simulate(LinearAircraft(admire), [Run('batch', s1, K)])[0]
    np.testing.assert_allclose(rec['y'], batch.y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec['delta'][:-1], batch.delta[:-1], rtol=0, atol=1e-9)
    assert np.abs(batch.delta[k_kill]).max() > np.radians(1.0)   # there was a jump to avoid
    for n in g.values():
        executor.remove_node(n)
        n.destroy_node()
    executor.shutdown()


def test_surface_positions_beyond_the_limits_are_refused_by_a_joining_node(ctx, config_dir):
    """Surface positions are taken only if finite and inside +-25 deg: a foreign one at 1 rad
    (or NaN) must not become where a restarted actuators node puts the surfaces, nor what a
    restarted controller starts from (unauthenticated here: the tags are test_flight_auth's)."""
    import math

    from admire_sim_ros.ros.actuators_node import ActuatorsNode
    from admire_sim_ros.ros.graph.messages import surface_positions_msg as joint_state
    from pftc_ros.ros.controller_node import ControllerNode
    scenario = str(config_dir / 'scenarios' / 'scenario1.yaml')
    act = ActuatorsNode(context=ctx, namespace='limits', parameter_overrides=_params(
        scenario_file=scenario, wait_for_fault_list=False, allow_unauthenticated=True))
    con = ControllerNode(context=ctx, namespace='limits', parameter_overrides=_params(
        gains_file=str(config_dir / 'gains' / 'pftc_theorem1.json'),
        model_file=str(config_dir / 'admire' / 'admire_linear.json'), scenario_file=scenario,
        allow_unauthenticated=True))
    try:
        for bad in ([1.0, 0, 0, 0, 0, 0], [0, 0, math.nan, 0, 0, 0], [0, 0, 0, 0, 0, -0.44]):
            act.on_positions(joint_state(bad, 1.0))
            con.on_position(joint_state(bad, 1.0))
            assert act.position is None and con.position is None, bad
        good = [0.1, -0.2, 0.0, math.radians(25.0), 0.0, -0.3]
        act.on_positions(joint_state(good, 1.0))
        con.on_position(joint_state(good, 1.0))
        assert act.position[0] == 100 and act.position[1].tolist() == good
        assert con.position.tolist() == good
        # stamped far ahead of the flight (a foreign publisher's 1000 s): not taken, waited for
        act.on_positions(joint_state(good, 1000.0))
        assert act.position[0] == 100000 and not act.take_over(150)
        act.on_positions(joint_state(good, 1.5))
        assert act.take_over(150) and act.delta[0].tolist() == good
    finally:
        act.destroy_node()
        con.destroy_node()


@pytest.mark.parametrize('topic', ['telemetry', 'surface_commands'])
def test_the_recorder_reports_a_foreign_publisher(ctx, config_dir, tmp_path, topic):
    """Two publishers on a flight topic in one namespace (another plant, a second controller):
    the recorder names them, for information (the flight tags keep a publisher without the
    run's key out: test_flight_auth.py), and its exit status stays 0."""
    import time

    from pftc_interfaces.msg import SurfaceCommands, Telemetry
    from pftc_ros.ros.recorder_node import RecorderNode
    ns = f'foreign_{topic}'
    rec = RecorderNode(context=ctx, namespace=ns, parameter_overrides=_params(
        record_file=str(tmp_path / 'f.npz'),
        scenario_file=str(config_dir / 'scenarios' / 'scenario1.yaml')))
    kind = {'telemetry': Telemetry, 'surface_commands': SurfaceCommands}[topic]
    others = [rclpy.create_node(f'pub{i}', namespace=ns, context=ctx) for i in range(2)]
    pubs = [n.create_publisher(kind, topic, 10) for n in others]
    t0 = time.monotonic()
    while rec.foreign is None and time.monotonic() - t0 < 20:
        time.sleep(0.1)
        rec.check_publishers()
    assert rec.foreign == (topic, 2)
    rec.close()
    assert rec.exit_status == 0
    del pubs
    for n in others + [rec]:
        n.destroy_node()


def test_two_endpoints_of_one_node_name_count_once_they_stay(ctx, config_dir, tmp_path):
    """A node killed and respawned (launch.sh --respawn: respawn_grace 30 s) leaves its old
    endpoint until DDS sees it gone: two endpoints of one name are no rival at first, but are
    reported once both have stayed respawn_grace (a second node started under the same name).
    Without respawns (respawn_grace 0) they count at once (a same-name rival flew a 10 s run
    unflagged: helper-18), and on the plant's topics always (the plant is never respawned)."""
    import time

    from pftc_interfaces.msg import SurfaceCommands, Telemetry
    from pftc_ros.ros.recorder_node import RecorderNode

    def recorder(name, grace):
        return RecorderNode(context=ctx, namespace='twins', parameter_overrides=_params(
            record_file=str(tmp_path / f'{name}.npz'), respawn_grace=grace,
            scenario_file=str(config_dir / 'scenarios' / 'scenario1.yaml')))

    def flagged_within(rec, limit):
        t0 = time.monotonic()
        while rec.foreign is None and time.monotonic() - t0 < limit:
            time.sleep(0.05)
            rec.check_publishers()
        return rec.foreign
    twins = [rclpy.create_node('controller', namespace='twins', context=ctx) for _ in range(2)]
    pubs = [n.create_publisher(SurfaceCommands, 'surface_commands', 10) for n in twins]
    t0 = time.monotonic()
    lenient = recorder('lenient', 1.0)
    while len(lenient.get_publishers_info_by_topic('surface_commands')) < 2 and \
            time.monotonic() - t0 < 20:
        time.sleep(0.05)
    lenient.check_publishers()
    seen = time.monotonic()
    assert lenient.foreign is None                # not yet: it may be a respawn's old endpoint
    assert flagged_within(lenient, 20) == ('surface_commands', 2)
    assert time.monotonic() - seen >= 0.9
    strict = recorder('strict', 0.0)
    assert flagged_within(strict, 5) == ('surface_commands', 2)
    plants = [rclpy.create_node('plant', namespace='twins', context=ctx) for _ in range(2)]
    tele = [n.create_publisher(Telemetry, 'telemetry', 10) for n in plants]
    del pubs
    for n in twins:
        n.destroy_node()
    plant_side = recorder('plants', 30.0)
    assert flagged_within(plant_side, 5) == ('telemetry', 2)
    del tele
    for n in plants + [lenient, strict, plant_side]:
        if hasattr(n, 'close'):
            n.close()
        n.destroy_node()


def test_a_repeated_command_gets_the_same_stages_and_an_older_one_none(ctx, config_dir):
    """The lockstep repeat rule (ros.topics.Answers) in the actuators: the plant's re-publication
    of the period it waits at reaches the actuators as a repeated command; they answer it with
    the same stages (a lost stages message is made good) and do not integrate it twice."""
    from admire_sim_ros.ros.actuators_node import ActuatorsNode
    from admire_sim_ros.ros.graph.messages import surface_commands_msg
    node = ActuatorsNode(context=ctx, namespace='repeat', parameter_overrides=_params(
        scenario_file=str(config_dir / 'scenarios' / 'scenario1.yaml'),
        wait_for_fault_list=False, allow_unauthenticated=True))
    node.peers_stages = lambda: True
    sent = []
    from rclpy.serialization import deserialize_message

    from pftc_interfaces.msg import SurfaceStages

    def publish(raw):                       # the node publishes bytes (ros.cdr)
        m = deserialize_message(raw, SurfaceStages)
        sent.append((m.header.stamp.nanosec, tuple(m.position_end), tuple(m.command),
                     tuple(m.reference)))
    node.answers.publish = publish
    cmd = [0.1, -0.1, 0.05, 0.0, 0.0, 0.02]
    for k in (0, 1, 1, 0, 2):
        node.on_command(surface_commands_msg(cmd, [0.08, 0.01], k * node.period))
    assert [s[0] for s in sent] == [0, 10_000_000, 10_000_000, 20_000_000]
    assert sent[1] == sent[2] and sent[1][2] == tuple(cmd) and sent[1][3] == (0.08, 0.01)
    assert node.last_k == 2 and sent[3][1] != sent[2][1]          # period 2 integrated once
    node.destroy_node()


def test_the_plant_ignores_stages_with_a_non_finite_frame(ctx, config_dir):
    """Well-formed stages from anyone in the domain, with a NaN command (or reference, position,
    effectiveness): refused whole, so neither the integration nor the telemetry takes them;
    the period's genuine stages then go through."""
    from admire_sim_ros.ros.graph.messages import to_time
    from admire_sim_ros.ros.plant_node import PlantNode
    from pftc_interfaces.msg import SurfaceStages
    plant = PlantNode(context=ctx, namespace='nanframe', parameter_overrides=_params(
        model_file=str(config_dir / 'admire' / 'admire_linear.json'), wait_for_subscribers=0,
        allow_unauthenticated=True))
    plant.waiting = False
    sent = []
    from rclpy.serialization import deserialize_message

    from pftc_interfaces.msg import Telemetry
    plant.pub_telemetry.publish = lambda raw: sent.append(
        deserialize_message(raw, Telemetry).header.stamp.nanosec)

    def stages(**bad):
        m = SurfaceStages()
        m.header.stamp = to_time(0.0)
        m.period, m.substeps = plant.period, plant.substeps
        m.stage_effective = [0.0] * (plant.substeps * 24)
        m.faults.effectiveness = [1.0] * 6
        for name, value in bad.items():
            setattr(m, name, value)
        return m
    for field, size in (('command', 6), ('reference', 2), ('position_start', 6)):
        value = np.zeros(size)
        value[1] = np.nan
        plant.on_stages(stages(**{field: value}))
    assert plant.k == 0 and sent == []
    plant.on_stages(stages())
    assert plant.k == 1 and sent == [0]
    plant.destroy_node()


def test_messages_stamped_beyond_reach_are_refused_and_the_flight_goes_on(ctx, config_dir,
                                                                          tmp_path, capfd):
    """Anyone in the domain may publish on the loop's topics. A message stamped far ahead of
    the flight (2^31 s; 100 periods) was answered, after which every real period looked old
    and the lockstep loop stalled; a telemetry message stamped so sized the record at 1.5 TiB.
    Now they are refused (topics.Reach), as a non-finite state one period ahead is by the
    sensors: injected at period 50 of a 3 s flight, the flight ends, every period recorded."""
    from rclpy.node import Node
    from rclpy.serialization import serialize_message

    from admire_sim_ros.ros.graph.cdr import stamp_ns
    from admire_sim_ros.ros.graph.messages import (
        aero_layout,
        aero_state_msg,
        fill_telemetry_bytes,
        surface_commands_msg,
        take,
        telemetry_layout,
    )
    from admire_sim_ros.ros.graph.topics import flight_qos
    from pftc_interfaces.msg import AeroState, SurfaceCommands, Telemetry
    hostile = Node('hostile', context=ctx)
    qos = flight_qos()
    pubs = {name: hostile.create_publisher(kind, name, qos) for name, kind in (
        ('aero_state', AeroState), ('measured_state', AeroState),
        ('surface_commands', SurfaceCommands), ('telemetry', Telemetry))}
    fired = []

    def on_state(raw):
        record = take(raw, aero_layout())
        k = int(round(stamp_ns(record) * 1e-9 / 0.01))
        if k != 50 or fired:
            return
        fired.append(k)
        far = (2**31 - 1) * 1.0
        y = np.array([0.01, 0.0, 0.0, 0.0, 0.0])
        pubs['aero_state'].publish(aero_state_msg(y, 0.06, far))
        pubs['aero_state'].publish(aero_state_msg(y * np.nan, 0.06, 0.51))   # one ahead, NaN
        pubs['measured_state'].publish(aero_state_msg(y, 0.06, 1.50))          # 100 periods
        pubs['surface_commands'].publish(surface_commands_msg([0.1] * 6, [0.0, 0.0], far))
        state = serialize_message(aero_state_msg(y, 0.06, far))
        pubs['telemetry'].publish(fill_telemetry_bytes(telemetry_layout().buffer(), state))
    hostile.create_subscription(AeroState, 'aero_state', on_state, qos, raw=True)
    plant, rec, _ = run_graph(ctx, config_dir, tmp_path, 3.0, extra_nodes=(hostile,), timeout=60,
                              unauthenticated=True)
    assert fired == [50]
    assert plant.k == 300 and len(rec['t']) == 301
    assert np.all(np.isfinite(rec['y'])) and np.all(np.isfinite(rec['u_cmd'][:-1]))
    err = capfd.readouterr().err
    for what in ('aero_state', 'measured_state', 'surface command', 'telemetry'):
        assert f'{what} for period ' in err and 'beyond what the aircraft can have reached' \
            in err, what
    assert 'aero_state of period 51 not finite: ignored' in err


def test_bytes_that_are_no_message_or_of_other_sizes_are_refused_and_the_node_goes_on(
        ctx, config_dir, capfd):
    """The loop's nodes take their topics raw (ros.cdr): anyone in the domain may publish any
    bytes there. Garbage, a truncated message and one of another stage count are refused
    (logged, nothing published, nothing integrated); a message with a frame_id set is read
    (its values); after all of it the genuine messages still go through."""
    from rclpy.serialization import serialize_message

    from admire_sim_ros.ros.actuators_node import ActuatorsNode
    from admire_sim_ros.ros.graph.messages import aero_state_msg, surface_commands_msg, to_time
    from admire_sim_ros.ros.plant_node import PlantNode
    from admire_sim_ros.ros.sensors_node import SensorsNode
    from pftc_interfaces.msg import SurfaceStages
    garbage = [b'', b'\x00\x01\x00\x00' + b'\xff' * 60, bytes(range(256)) * 3]
    scenario = str(config_dir / 'scenarios' / 'scenario1.yaml')
    sensors = SensorsNode(context=ctx, namespace='raw', parameter_overrides=_params(
        allow_unauthenticated=True))
    actuators = ActuatorsNode(context=ctx, namespace='raw', parameter_overrides=_params(
        scenario_file=scenario, wait_for_fault_list=False, allow_unauthenticated=True))
    actuators.peers_stages = lambda: True
    plant = PlantNode(context=ctx, namespace='raw', parameter_overrides=_params(
        model_file=str(config_dir / 'admire' / 'admire_linear.json'), wait_for_subscribers=0,
        allow_unauthenticated=True))
    plant.waiting = False
    sent = {'sensors': [], 'actuators': [], 'plant': []}
    sensors.answers.publish = sent['sensors'].append
    actuators.answers.publish = sent['actuators'].append
    plant.pub_telemetry.publish = sent['plant'].append
    state = serialize_message(aero_state_msg(np.array([0.01, 0, 0, 0, 0]), 0.06, 0.0))
    command = serialize_message(surface_commands_msg([0.01] * 6, [0.0, 0.0], 0.0))

    def stages(n):
        m = SurfaceStages(period=plant.period, substeps=plant.substeps, stage_effective=[0.0] * n)
        m.header.stamp = to_time(0.0)
        m.faults.effectiveness = [1.0] * 6
        return serialize_message(m)
    for raw in garbage:
        sensors.on_state(raw)
        actuators.on_command(raw)
        plant.on_stages(raw)
    sensors.on_state(state[:-8])                            # each its own type, truncated
    actuators.on_command(command[:-8])
    plant.on_stages(stages(plant.substeps * 24)[:-8])
    plant.on_stages(stages(plant.substeps * 24 - 24))
    assert sent == {'sensors': [], 'actuators': [], 'plant': []} and plant.k == 0
    assert actuators.last_k == -1
    err = capfd.readouterr().err
    assert 'aero_state of an unexpected layout: ignored' in err
    assert 'surface command refused: not of the SurfaceCommands layout' in err
    assert f'surface stages with {plant.substeps * 24 - 24} values' in err
    from rclpy.serialization import deserialize_message
    huge = deserialize_message(stages(plant.substeps * 24), SurfaceStages)
    huge.stage_effective = [1e300] * (plant.substeps * 24)       # finite, and absurd
    plant.on_stages(serialize_message(huge))
    assert plant.k == 0 and 'beyond the +-0.4363 rad the surfaces can reach' in \
        capfd.readouterr().err
    framed = aero_state_msg(np.array([0.01, 0, 0, 0, 0]), 0.06, 0.0)
    framed.header.frame_id = 'base_link'                    # another publisher's habit
    sensors.on_state(serialize_message(framed))
    actuators.on_command(command)
    plant.on_stages(stages(plant.substeps * 24))
    assert len(sent['sensors']) == 1 and len(sent['actuators']) == 1 and plant.k == 1
    # a command stamped far ahead: refused, and the aircraft's time (diagnostics) stays
    actuators.on_command(serialize_message(surface_commands_msg([0.01] * 6, [0.0, 0.0], 1e6)))
    assert actuators.last_k == 0 and actuators.seen_k == 0 and len(sent['actuators']) == 1
    assert 'surface command for period 100000000' in capfd.readouterr().err
    for node in (sensors, actuators, plant):
        node.destroy_node()


def test_reach_refuses_periods_the_aircraft_cannot_have_reached():
    """topics.Reach: the first period may be any (joining a flight); then at most AHEAD past
    the latest, plus one per control period of wall time since it came; older periods and
    repeats are within reach and leave the latest alone."""
    from admire_sim_ros.ros.graph import topics
    now = [100.0]
    reach = topics.Reach(0.01, clock=lambda: now[0])
    assert reach.beyond(7_000) == 0 and reach.k == 7_000           # a node joining at 70 s
    assert reach.beyond(7_000 + topics.AHEAD + 1) == topics.AHEAD + 1
    assert reach.beyond(7_000 + topics.AHEAD) == 0 and reach.k == 7_002
    assert reach.beyond(6_990) == 0 and reach.k == 7_002            # older: not the latest
    now[0] += 0.5                                                   # 50 periods of wall time
    assert reach.beyond(7_002 + 53) == 53
    assert reach.beyond(7_002 + 52) == 0 and reach.k == 7_054
    assert reach.beyond(2**31) == 2**31 - 7_054


def test_tagged_realtime_reach_takes_the_flight_after_a_gap_lockstep_still_the_next_period():
    """Reach(tagged=True), the node checking the tags first: in realtime a later period is
    within reach however far (a node stopped longer than its topic's depth takes its backlog,
    then periods after a gap, at once: 0-486 then 643 in the same instant); older periods
    still leave the latest alone. In lockstep tagged or not, only the next period."""
    from admire_sim_ros.ros.graph import topics
    reach = topics.Reach(0.01, clock=lambda: 100.0, tagged=True)
    assert [reach.beyond(k) for k in range(487)] == [0] * 487 and reach.k == 486
    assert reach.beyond(643) == 0 and reach.k == 643
    assert reach.beyond(600) == 0 and reach.k == 643
    untagged = topics.Reach(0.01, clock=lambda: 100.0)
    assert [untagged.beyond(k) for k in (486, 643)] == [0, 157]
    locked = topics.Reach(0.01, clock=lambda: 0.0, lockstep=True, tagged=True)
    assert locked.beyond(50) == 0 and locked.beyond(52) == 2 and locked.k == 50


def test_lockstep_reach_is_the_next_period_and_nothing_resynchronises_beyond_it():
    """In lockstep nothing past the next period can be real (simulated time waits for the
    loop), however many such messages come in a row (three forged aero_state messages k + 5,
    k + 6, k + 7 stalled the sensors when a run of three was followed: helper-18)."""
    from admire_sim_ros.ros.graph import topics
    reach = topics.Reach(0.01, clock=lambda: 0.0, lockstep=True)
    assert reach.beyond(50) == 0 and reach.beyond(52) == 2 and reach.k == 50
    assert reach.beyond(51) == 0 and reach.beyond(52) == 0 and reach.k == 52
    assert reach.beyond(40) == 0 and reach.k == 52                 # older: not the latest
    assert [reach.beyond(k) for k in range(57, 67)] == list(range(5, 15)) and reach.k == 52
    assert reach.beyond(53) == 0 and reach.k == 53                  # the real next period


def test_a_lockstep_node_that_found_its_input_lost_takes_it_again_when_it_comes_back():
    """Reach.forget (a lane's controller whose watchdog saw no measurement while the other
    lanes flew on): the next message of a later period may be of any period, as for a node
    joining the flight; an older one (a replay of a recorded message) leaves the latest
    alone, so that it cannot put the real ones out of reach; after a later one, only the next
    period again."""
    from admire_sim_ros.ros.graph import topics
    reach = topics.Reach(0.01, clock=lambda: 0.0, lockstep=True)
    assert reach.beyond(120) == 0 and reach.beyond(500) == 380 and reach.k == 120
    reach.forget()
    assert reach.beyond(40) == 0 and reach.k == 120                 # a replay: nothing moves
    assert reach.beyond(500) == 0 and reach.k == 500                # back: joining again
    assert reach.beyond(502) == 2 and reach.beyond(501) == 0 and reach.k == 501


def test_a_message_stamped_for_the_period_after_the_next_does_not_stall_lockstep(
        ctx, config_dir, tmp_path, admire, capfd):
    """A well-formed command or measurement stamped ahead of the period the plant waits at
    made the node answer it, the real period look old, and the plant wait for good
    (helper-16's probe: one command stamped k + 1 while the actuators were at k - 1). In
    lockstep a node takes at most the next period: published as soon as aero_state k is seen
    (no node can be past k then), messages for k + 2 are refused, and the flight is the batch
    simulator's to rounding. (One for k + 1 may be taken as that period's, if the node is at k
    already: the loop's topics carry no authentication; docs/node_graph.md.)"""
    from rclpy.node import Node

    from admire_sim_ros.ros.graph.cdr import stamp_ns
    from admire_sim_ros.ros.graph.messages import aero_layout, aero_state_msg, surface_commands_msg, take
    from admire_sim_ros.ros.graph.topics import flight_qos
    from pftc_interfaces.msg import AeroState, SurfaceCommands
    hostile = Node('forger', context=ctx)
    qos = flight_qos()
    cmd = hostile.create_publisher(SurfaceCommands, 'surface_commands', qos)
    meas = hostile.create_publisher(AeroState, 'measured_state', qos)
    fired = []

    def on_state(raw):
        k = int(round(stamp_ns(take(raw, aero_layout())) * 1e-9 / 0.01))
        if k in (50, 120) and k not in fired:
            fired.append(k)
            t = (k + 2) * 0.01
            cmd.publish(surface_commands_msg([0.05] * 6, [0.0, 0.0], t))
            meas.publish(aero_state_msg(np.array([0.02, 0, 0, 0, 0]), 0.06, t))
    hostile.create_subscription(AeroState, 'aero_state', on_state, qos, raw=True)
    plant, rec, _ = run_graph(ctx, config_dir, tmp_path, 2.0, extra_nodes=(hostile,), timeout=60,
                              unauthenticated=True)
    assert fired == [50, 120] and plant.k == 200
    err = capfd.readouterr().err
    assert 'surface command for period 52, ' in err, err[-2000:]
    assert 'measured_state for period 52, ' in err, err[-2000:]
    s1 = load_scenario(config_dir / 'scenarios' / 'scenario1.yaml').with_changes(duration=2.0)
    K = load_gains(config_dir / 'gains' / 'pftc_theorem1.json', admire).K
    batch = simulate(LinearAircraft(admire), [Run('batch', s1, K)])[0]
    np.testing.assert_allclose(rec['u_cmd'][:-1], batch.u_cmd[:-1], rtol=0, atol=1e-9)


def test_the_viz_bridge_and_the_recorder_do_not_overwrite_a_recording(ctx, config_dir, tmp_path):
    """viz-bridge run by hand with record_file naming a finished run's recording (the default,
    reports/run.rrd, is launch.sh's link to the latest run's) replaced it with an empty one
    (helper-16): refused, naming the file and overwrite:=true."""
    from admire_sim_ros.ros.graph.params import ParameterError
    from viz_bridge_ros.ros.bridge_node import BridgeNode
    old = tmp_path / 'run.rrd'
    old.write_bytes(b'a finished run')
    link = tmp_path / 'latest.rrd'
    link.symlink_to(old)
    for path in (old, link):
        with pytest.raises(ParameterError, match="holds a recording .it is not overwritten.; "
                                                 "give a new file, or overwrite:=true"):
            BridgeNode(context=ctx, namespace='viz_exists', parameter_overrides=_params(
                record_file=str(path),
                scenario_file=str(config_dir / 'scenarios' / 'scenario1.yaml')))
    assert old.read_bytes() == b'a finished run'
    node = BridgeNode(context=ctx, namespace='viz_exists', parameter_overrides=_params(
        record_file=str(old), overwrite=True,
        scenario_file=str(config_dir / 'scenarios' / 'scenario1.yaml')))
    node.log.close()
    node.destroy_node()
    assert old.read_bytes() != b'a finished run'
    # the recorder likewise (it rewrote a finished run's run.npz); an empty file, as launch.sh
    # claims each run's, is taken
    from pftc_ros.ros.recorder_node import RecorderNode
    npz = tmp_path / 'run.npz'
    npz.write_bytes(b'a finished record')
    with pytest.raises(ParameterError, match='holds a recording'):
        RecorderNode(context=ctx, namespace='rec_exists', parameter_overrides=_params(
            record_file=str(npz), scenario_file=''))
    assert npz.read_bytes() == b'a finished record'
    claimed = tmp_path / 'claimed.npz'
    claimed.touch()
    rec = RecorderNode(context=ctx, namespace='rec_exists', parameter_overrides=_params(
        record_file=str(claimed), scenario_file=''))
    rec.close()
    rec.destroy_node()
