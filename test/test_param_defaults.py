"""The graph's defaults live in one place, config/ros/graph.yaml (the params file launch.sh
gives every node), and agree with what each node declares: every key of a node's section (and
of `/**`, for the nodes that take it) is a parameter the node declares, with the same default,
and every parameter a node declares is listed there. So a node run alone (`ros2 run`) behaves
as in launch.sh, and a misspelt key in the file cannot be silently ignored."""
import ast
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
NODES = {
    'plant': 'admire_sim_ros/admire_sim_ros/ros/plant_node.py',
    'actuators': 'admire_sim_ros/admire_sim_ros/ros/actuators_node.py',
    'sensors': 'admire_sim_ros/admire_sim_ros/ros/sensors_node.py',
    'controller': 'pftc_ros/pftc_ros/ros/controller_node.py',
    'recorder': 'pftc_ros/pftc_ros/ros/recorder_node.py',
    'fault_injector': 'fault_injector_ros/fault_injector_ros/ros/injector_node.py',
    'viz_bridge': 'viz_bridge_ros/viz_bridge_ros/ros/bridge_node.py',
    'flightgear_bridge': 'viz_bridge_ros/viz_bridge_ros/ros/flightgear_node.py',
}
HELPERS = ROOT / 'admire_sim_ros/admire_sim_ros/ros/graph/params.py'
BUILT_IN = {'use_sim_time'}         # declared by rclpy itself
COMPUTED = object()


def _declares(tree) -> dict:
    """name -> default of every `declare(node, 'name', default, ...)` call in a module."""
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'declare' \
                and len(node.args) >= 3 and isinstance(node.args[1], ast.Constant):
            try:
                out[node.args[1].value] = ast.literal_eval(node.args[2])
            except ValueError:                    # an expression: presence checked, not value
                out[node.args[1].value] = COMPUTED
    return out


def _helper_declares() -> dict:
    """function name -> the parameters it declares, for ros.params' helpers (declare_key...)."""
    tree = ast.parse(HELPERS.read_text())
    return {f.name: _declares(f) for f in tree.body
            if isinstance(f, ast.FunctionDef) and f.name != 'declare' and _declares(f)}


def declared(node_name: str) -> dict:
    tree = ast.parse((ROOT / NODES[node_name]).read_text())
    out = _declares(tree)
    helpers = _helper_declares()
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, 'id', None) in helpers:
            out.update(helpers[call.func.id])
    return out


def file_defaults(node_name: str) -> tuple:
    data = yaml.safe_load((ROOT / 'config/ros/graph.yaml').read_text())
    common = data['/**']['ros__parameters']
    own = data.get(f'/**/{node_name}', {}).get('ros__parameters', {})
    return common, own


@pytest.mark.parametrize('node_name', sorted(NODES))
def test_params_file_and_declared_parameters_agree(node_name):
    params = declared(node_name)
    assert params, f'no declare() calls found in {NODES[node_name]}'
    common, own = file_defaults(node_name)
    unknown = set(own) - set(params) - BUILT_IN
    assert not unknown, f'graph.yaml /**/{node_name} sets {sorted(unknown)}, which the node ' \
                        f'does not declare'
    effective = {k: v for k, v in common.items() if k in params}
    effective.update({k: v for k, v in own.items() if k not in BUILT_IN})
    missing = set(params) - set(effective)
    assert not missing, f'{node_name} declares {sorted(missing)}, not listed in graph.yaml'
    differ = {k: (params[k], v) for k, v in effective.items()
              if params[k] is not COMPUTED and not (v == params[k] and type(v) is type(params[k]))}
    assert not differ, f'{node_name}: code default vs graph.yaml differ: {differ}'


def test_the_scan_sees_a_helper_declared_parameter():
    # the actuators' key_file comes from ros.params.declare_key, not a declare() of their own
    assert 'key_file' in declared('actuators') and 'allow_unauthenticated' in declared('actuators')


def test_graph_parameters_are_every_parameter_the_nodes_declare():
    """params.graph_parameters (what a key under /** may be, read from graph.yaml) is the
    union of the nodes' declared parameters."""
    from admire_sim_ros.ros.graph.params import graph_parameters
    union = set().union(*(declared(n) for n in NODES))
    known = graph_parameters() - BUILT_IN
    assert known == union, (sorted(union - known), sorted(known - union))
