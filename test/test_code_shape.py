"""The shape of the code: short, single-purpose functions a newcomer can read in one screen, and
command lines that only the command lines import.

Every function and method of the four packages' modules is at most MAX_LINES lines long (from
its `def` to its last line, docstring included), and a ROS node class's __init__ at most
MAX_NODE_INIT lines (a node's set-up reads as a list of steps, each a method of its own),
unless the allow-list below names it with the length it may not exceed. The allow-list only
shrinks: an entry whose function is gone or short enough now fails too, so that it is removed.
"""
import ast
import functools
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ('admire_sim_ros', 'pftc_ros', 'fault_injector_ros', 'viz_bridge_ros')
MAX_LINES = 60
MAX_NODE_INIT = 30

#: 'path::qualified name' -> the length it may not exceed, for functions longer than the limit.
#: Every entry is in a module its owner has not split yet; the length is today's, so that none
#: grows while it waits.
ALLOWED = {
    # The batch simulator: the closed loop's period in the order the nodes take its steps
    # (measure, control, actuate, integrate, check the domain), in one place.
    'pftc_ros/pftc_ros/sim/simulate.py::run_batch': 75,
    # The compiled 6-DOF period: numba compiles one loop nest over the runs; split into calls,
    # the per-run state would cross function boundaries in the innermost loop.
    'pftc_ros/pftc_ros/sim/sixdof_kernels.py::_rigid_body': 63,
    'pftc_ros/pftc_ros/sim/sixdof_kernels.py::period': 212,
    'pftc_ros/pftc_ros/sim/sixdof_kernels.py::run_batch': 94,
    # The turbulence model: parsing and the Dryden filters, the standard's cases side by side.
    'admire_sim_ros/admire_sim_ros/aircraft/turbulence.py::dryden_parameters': 64,
    'admire_sim_ros/admire_sim_ros/aircraft/turbulence.py::parse_turbulence': 74,
    'admire_sim_ros/admire_sim_ros/aircraft/turbulence.py::shaping_filters': 63,
    # The lane voter: one period's vote and a lane fault's checks, each a sequence of cases.
    'admire_sim_ros/admire_sim_ros/voting.py::LaneFault.__post_init__': 61,
    'admire_sim_ros/admire_sim_ros/voting.py::Voter.vote': 68,
}


def _is_node_class(cls: ast.ClassDef) -> bool:
    """A class deriving from rclpy's Node (by the base's name, as the nodes import it)."""
    return any((isinstance(b, ast.Name) and b.id == 'Node')
               or (isinstance(b, ast.Attribute) and b.attr == 'Node') for b in cls.bases)


@functools.lru_cache(maxsize=1)
def functions() -> tuple:
    """(key, lines, limit) of every function of the packages, nested ones included."""
    out = []
    for package in PACKAGES:
        for path in sorted((ROOT / package / package).rglob('*.py')):
            rel = path.relative_to(ROOT).as_posix()
            tree = ast.parse(path.read_text(), str(path))
            out += _walk(tree, rel, '', None)
    return tuple(out)


def _walk(node, rel, prefix, cls):
    out = []
    for child in ast.iter_child_nodes(node):
        if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
            name = prefix + child.name
            lines = child.end_lineno - child.lineno + 1
            node_init = cls is not None and child.name == '__init__' and _is_node_class(cls)
            out.append((f'{rel}::{name}', lines, MAX_NODE_INIT if node_init else MAX_LINES))
            out += _walk(child, rel, name + '.', None)
        elif isinstance(child, ast.ClassDef):
            out += _walk(child, rel, prefix + child.name + '.', child)
        else:
            out += _walk(child, rel, prefix, cls)
    return out


def test_no_function_is_longer_than_the_limit():
    too_long = [f'{key}: {lines} lines (limit {limit})' for key, lines, limit in functions()
                if lines > max(limit, ALLOWED.get(key, 0))]
    assert not too_long, ('split these into functions of one purpose each (or, where one must '
                          'stay longer, say why in test/test_code_shape.py ALLOWED):\n  '
                          + '\n  '.join(too_long))


def test_the_allow_list_only_names_functions_still_too_long():
    found = {key: (lines, limit) for key, lines, limit in functions()}
    stale = [f'{key}: ' + ('no such function' if key not in found else
                           f'{found[key][0]} lines now, within the limit')
             for key in ALLOWED if key not in found or found[key][0] <= found[key][1]]
    assert not stale, 'remove these from ALLOWED:\n  ' + '\n  '.join(stale)


def test_the_scan_sees_methods_nested_functions_and_node_inits():
    names = {key for key, _, _ in functions()}
    assert 'pftc_ros/pftc_ros/control_law.py::ControlLaw.step' in names
    assert 'pftc_ros/pftc_ros/sim/metrics.py::worst.longest' in names
    limits = {key: limit for key, _, limit in functions()}
    assert limits['pftc_ros/pftc_ros/ros/controller_node.py::ControllerNode.__init__'] == \
        MAX_NODE_INIT


def test_no_core_module_imports_a_command_line():
    """pftc_ros/cli/ holds one module per command (argument parsing and printing); the work is
    in the core, which never imports a command line."""
    found = []
    for package in PACKAGES:
        for path in sorted((ROOT / package / package).rglob('*.py')):
            rel = path.relative_to(ROOT).as_posix()
            if rel.startswith('pftc_ros/pftc_ros/cli/'):
                continue
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                         [node.module or ''] if isinstance(node, ast.ImportFrom) else [])
                found += [f'{rel}: {n}' for n in names if n.startswith('pftc_ros.cli')]
    assert not found, 'core modules importing a command line:\n  ' + '\n  '.join(found)
