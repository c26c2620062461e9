"""pftc-container: several nodes of the graph in one process, on one executor.

ROS 2's composition, done by hand (rclpy has no component container): the nodes are the same
classes the single-node executables run, with the same names, parameters and topics, but the
messages between them stay inside the process (Fast DDS delivers them without waking another
process), so a lockstep cycle through plant, sensors, controller and actuators is several times
faster than across four processes. The paper's Unit 1 (aircraft, actuators, sensors and the
controller on one computer) is this container:

    pftc-container plant actuators sensors controller --ros-args --params-file config/ros/graph.yaml

and `launch.sh --compose` runs the viz bridge and the recorder as a second one (Unit 2: one
listening process instead of two; the graph ran 7.6x real time that way against 6.2x). A container with the
recorder or the bridge drains what is on its way before closing on Ctrl-C / SIGTERM.

`pftc-container --check NODE ...` builds the nodes and stops there: exit 0 when all would
start, 2 with the message of the first refusal otherwise; they open no output file
(launch.sh checks the whole graph this way before it starts anything).

Every `--ros-args` argument applies to all the nodes it hosts (`/**/plant:` sections of a
params file still reach only the plant). The process ends when the plant ends its run, on
Ctrl-C or SIGTERM.
"""
from __future__ import annotations

import importlib
import sys

# node name -> (module, class); imported only when hosted, so a missing package is named
NODES = {
    'plant': ('admire_sim_ros.ros.plant_node', 'PlantNode'),
    'actuators': ('admire_sim_ros.ros.actuators_node', 'ActuatorsNode'),
    'sensors': ('admire_sim_ros.ros.sensors_node', 'SensorsNode'),
    'controller': ('pftc_ros.ros.controller_node', 'ControllerNode'),
    'recorder': ('pftc_ros.ros.recorder_node', 'RecorderNode'),
    'fault_injector': ('fault_injector_ros.ros.injector_node', 'InjectorNode'),
    'viz_bridge': ('viz_bridge_ros.ros.bridge_node', 'BridgeNode'),
    'flightgear_bridge': ('viz_bridge_ros.ros.flightgear_node', 'FlightGearBridgeNode'),
}
LISTENERS = ('recorder', 'viz_bridge')       # they drain what is on its way when stopped
USAGE = ('usage: pftc-container [--check] NODE [NODE ...] [--ros-args ...]\n'
         f'NODE: one of {", ".join(NODES)}; each at most once')


def node_classes(names):
    """The node classes for `names`, checked: ValueError naming what is wrong otherwise."""
    if not names:
        raise ValueError('no node named')
    unknown = [n for n in names if n not in NODES]
    if unknown:
        raise ValueError(f'unknown node(s) {", ".join(unknown)}')
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f'node(s) named twice: {", ".join(twice)} (node names must be unique)')
    classes = []
    for name in names:
        module, cls = NODES[name]
        try:
            classes.append(getattr(importlib.import_module(module), cls))
        except ImportError as exc:
            raise ValueError(f'node {name!r} needs {module.split(".")[0]}, which is not '
                             f'installed ({exc})') from None
    return classes


def main(args=None):
    from rclpy.utilities import remove_ros_args

    from admire_sim_ros.ros.graph.runner import run
    argv = sys.argv if args is None else args
    names = remove_ros_args(argv)[1:]
    if any(n in ('-h', '--help') for n in names):
        print(__doc__.strip() + '\n\n' + USAGE)
        return 0
    check = '--check' in names
    names = [n for n in names if n != '--check']
    try:
        classes = node_classes(names)
    except ValueError as exc:
        print(f'pftc-container: {exc}\n{USAGE}', file=sys.stderr)
        return 2
    argv = [a for a in argv if a != '--check']
    if 'viz_bridge' in names:
        from viz_bridge_ros.flight_log import keep_pandas_out
        keep_pandas_out()
    return run(classes, argv, drain=any(n in LISTENERS for n in names), check=check)


if __name__ == '__main__':
    raise SystemExit(main())
