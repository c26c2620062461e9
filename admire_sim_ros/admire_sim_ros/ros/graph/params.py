"""Node parameters: declared with descriptors (description, range, choices) and checked at
start-up, so that a bad value stops the node with one line naming it (exit 2, ros.runner)."""

from __future__ import annotations

import math
from pathlib import Path

#: The graph's params file: every parameter a node of the graph declares is listed there with
#: its default (test_param_defaults checks both ways)
GRAPH_FILE = 'config/ros/graph.yaml'


def graph_parameters() -> frozenset:
    """Every parameter a node of the graph declares: the keys of GRAPH_FILE (found through the
    share folders); empty when it cannot be read."""
    import yaml

    from admire_sim_ros.ros.graph.share import resolve
    try:
        with open(resolve(GRAPH_FILE)) as f:
            data = yaml.load(f, Loader=yaml.BaseLoader) or {}
    except (OSError, yaml.YAMLError):
        return frozenset()
    return frozenset(str(k) for section in data.values() if isinstance(section, dict)
                     for k in (section.get('ros__parameters') or {}))


class ParameterError(ValueError):
    """A node parameter outside what is accepted, naming it."""


def declare(node, name, default, description, *, low=None, high=None, choices=None,
            read_only=True):
    """Declare a parameter with a descriptor (description, range) and return its value, checked:
    a value outside [low, high] or not among `choices` raises ParameterError naming it. A
    parameter whose default is a project file (`config/...`) is resolved through the share
    folders when the path given does not exist from the working folder."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
    desc = ParameterDescriptor(description=description, read_only=read_only)
    # a float parameter also takes an integer (`-p duration:=12`); it is converted below
    desc.dynamic_typing = isinstance(default, float)
    if low is not None and isinstance(default, float):
        desc.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high))]
    elif low is not None and isinstance(default, int) and not isinstance(default, bool):
        desc.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
    if choices:
        desc.additional_constraints = 'one of: ' + ', '.join(choices)
    try:
        value = node.declare_parameter(name, default, desc).value
    except Exception as exc:          # rclpy raises its own types for out-of-range / wrong type
        raise ParameterError(f'parameter {name!r}: {exc} (expected {description})') from None
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f'parameter {name!r} must be a number ({description}), got '
                                 f'{value!r}')
        value = float(value)
    if isinstance(value, float) and not math.isfinite(value):
        raise ParameterError(f'parameter {name!r} must be finite, got {value}')
    if low is not None and not (low <= value <= high):
        raise ParameterError(f'parameter {name!r} = {value} outside [{low}, {high}]')
    if choices and value not in choices:
        raise ParameterError(f'parameter {name!r} = {value!r}; accepted: {", ".join(choices)}')
    if isinstance(default, str) and default.startswith('config/'):
        # one of the project's files: found from any folder (admire_sim_ros.ros.graph.share)
        from admire_sim_ros.ros.graph.share import resolve
        value = resolve(value)
    return value


def declare_scenario(node, description: str, optional: bool = False):
    """The node's scenario_file parameter (default the paper's Scenario 1) and its Scenario;
    a missing or bad file is a ParameterError naming the parameter. optional: '' is accepted
    too, as no scenario (None)."""
    from admire_sim_ros.scenario import ScenarioError, load_scenario
    path = declare(node, 'scenario_file', 'config/scenarios/scenario1.yaml', description)
    if optional and path == '':
        return path, None
    if not Path(path).is_file():
        raise ParameterError(f'parameter scenario_file: file {path!r} not found')
    try:
        return path, load_scenario(path)
    except ScenarioError as exc:
        raise ParameterError(f'parameter scenario_file: {exc}') from None


MODES = ('lockstep', 'realtime')


def declare_mode(node) -> str:
    """The graph's mode, parameter `mode` (every node of the loop has it; launch.sh gives it
    to all): lockstep (the plant owns simulated time, which waits for the loop) or realtime
    (the plant steps on the wall clock)."""
    return declare(node, 'mode', 'lockstep', 'the graph\'s mode: lockstep (simulated time '
                   'waits for the loop) or realtime (the plant steps on the wall clock)',
                   choices=MODES)


def check_output(node, name: str, path: str) -> str:
    """The file parameter `name` a node writes (a recording), with the parameter `overwrite`:
    a file there already with something in it (a finished run's; reports/run.*, the defaults,
    are launch.sh's links to the latest run's) is refused unless overwrite is true. An empty
    one is taken: launch.sh claims each run's files, empty, before the nodes start."""
    import os
    overwrite = declare(node, 'overwrite', False, 'replace a record_file that holds a '
                        'recording')
    if path and not overwrite and os.path.exists(path) and os.path.getsize(path) > 0:
        raise ParameterError(f'parameter {name}: {path!r} holds a recording (it is not '
                             f'overwritten); give a new file, or overwrite:=true')
    return path


def declare_timing(node, scenario):
    """(control_rate Hz, substeps) of a node: the scenario's timing (control_rate,
    integration_substeps), which parameters control_rate and substeps may repeat (0, the
    default: the scenario's) but not contradict - a graph at another rate than its scenario
    would fly a different experiment without a word. With no scenario (None) the parameters
    are used, 0 meaning 100 Hz and 2 substeps."""
    rate = declare(node, 'control_rate', 0.0, 'control rate, Hz (0: the scenario\'s)',
                   low=0.0, high=10000.0)
    substeps = declare(node, 'substeps', 0, 'RK4 steps per control period (0: the '
                       'scenario\'s)', low=0, high=1000)
    if 0.0 < rate < 1.0:
        raise ParameterError(f'parameter \'control_rate\' = {rate} Hz: 0 (the scenario\'s) '
                             f'or 1 ... 10000 Hz accepted')
    if scenario is None:
        return rate or 100.0, substeps or 2
    for name, value, own in (('control_rate', rate, scenario.control_rate),
                             ('substeps', substeps, scenario.integration_substeps)):
        if value and abs(value - own) > 1e-9 * max(1.0, own):
            key = 'control_rate' if name == 'control_rate' else 'integration_substeps'
            raise ParameterError(f'parameter {name!r} = {value:g} contradicts the scenario '
                                 f'{scenario.name!r} ({key}: {own:g}): give 0 (the '
                                 f'scenario\'s) or {own:g}, or a scenario with that timing')
    return float(scenario.control_rate), int(scenario.integration_substeps)


def declare_key(node, purpose: str = 'fault requests, fault lists and flight messages are '
                                     'not authenticated: anyone in the ROS domain may inject '
                                     'faults and write the flight topics'):
    """The run's key of a node (parameters key_file, the run's 0600 key file launch.sh makes,
    and allow_unauthenticated): the fault injector and the actuators sign and check fault
    lists with it, every node of the flight its flight topics' tags (ros.graph.flight_auth).
    Returns the key, or None when key_file is '' and allow_unauthenticated is true; no key file
    and no such permission raises ParameterError, so that no node runs without authentication
    by accident. Declared once per node: a second call returns the same key."""
    from admire_sim_ros.fault_auth import KeyFileError, load_key
    if hasattr(node, '_pftc_run_key'):
        return node._pftc_run_key
    key_file = declare(node, 'key_file', '', "the run's key file (mode 0600; launch.sh "
                       "writes log/launch/<run>/fault.key): fault lists and flight topics are "
                       "signed with it; '' for none")
    allow = declare(node, 'allow_unauthenticated', False, "with no key_file: run without "
                    "authentication (anyone in the ROS domain may inject faults and write the "
                    "flight topics)")
    key = None
    if key_file:
        try:
            key = load_key(key_file)
        except KeyFileError as exc:
            raise ParameterError(f'parameter key_file: {exc}') from None
    elif not allow:
        raise ParameterError('parameter key_file: no key file given; give the run\'s key '
                             '(-p key_file:=log/launch/<run>/fault.key), or -p '
                             'allow_unauthenticated:=true to run unauthenticated (anyone in '
                             'the ROS domain may then inject faults and write the flight '
                             'topics)')
    else:
        node.get_logger().warning(f'no key file (allow_unauthenticated): {purpose}')
    node._pftc_run_key = key
    return key


_CHECKING = []


def checking() -> bool:
    """True while run(check=True) builds the nodes only to check their parameters: a node then
    opens no output file (a refused launch writes nothing)."""
    return bool(_CHECKING)
