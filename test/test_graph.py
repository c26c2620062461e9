"""The node graph in one process: plant, actuators, sensors, controller and recorder on one
executor, in lockstep simulated time, against the batch simulator."""
import os

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from admire_sim_ros.linear_model import LinearAircraft
from admire_sim_ros.scenario import load_scenario
from pftc_ros.gains import load_gains
from pftc_ros.metrics import run_metrics
from pftc_ros.simulate import Run, simulate


def _params(**values):
    return [Parameter(k, value=v) for k, v in values.items()]


@pytest.fixture
def ctx():
    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '150')) % 230)
    yield context
    rclpy.shutdown(context=context)


def run_graph(ctx, config_dir, tmp_path, duration, gains='pftc_theorem1.json', plant='linear',
              timeout=120.0, extra_nodes=()):
    from admire_sim_ros.actuators_node import ActuatorsNode
    from admire_sim_ros.plant_node import PlantNode
    from admire_sim_ros.sensors_node import SensorsNode
    from pftc_ros.controller_node import ControllerNode
    from pftc_ros.recorder_node import RecorderNode
    scenario = str(config_dir / 'scenarios' / 'scenario1.yaml')
    model = str(config_dir / 'admire' / 'admire_linear.json')
    nodes = [
        RecorderNode(context=ctx, parameter_overrides=_params(
            record_file=str(tmp_path / 'run.npz'), scenario_file=scenario)),
        ControllerNode(context=ctx, parameter_overrides=_params(
            gains_file=str(config_dir / 'gains' / gains), model_file=model, scenario_file=scenario)),
        SensorsNode(context=ctx),
        ActuatorsNode(context=ctx, parameter_overrides=_params(scenario_file=scenario)),
        PlantNode(context=ctx, parameter_overrides=_params(
            plant=plant, model_file=model, duration=duration,
            aero_schedule_file=str(config_dir / 'admire' / 'aero_schedule.json'))),
    ]
    executor = SingleThreadedExecutor(context=ctx)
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
    assert wall < 60
