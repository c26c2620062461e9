"""Each package's package.xml lists exactly what its modules import (exec_depend), so that
rosdep and colcon see the real dependency graph: an import missing from package.xml, or a
dependency nothing imports any more, fails here with the package and the module named."""
import ast
import os
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ('admire_sim_ros', 'pftc_ros', 'fault_injector_ros', 'viz_bridge_ros')

#: Python distributions from PyPI, by import name, and their rosdep keys (the "-pip" keys are
#: rosdep's convention for packages that only pip provides).
PYPI_KEYS = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
             'matplotlib': 'python3-matplotlib', 'cvxpy': 'python3-cvxpy-pip',
             'threadpoolctl': 'python3-threadpoolctl', 'rerun': 'python3-rerun-sdk-pip',
             'dask': 'python3-dask', 'distributed': 'python3-distributed',
             'pyarrow': 'python3-pyarrow', 'pandas': 'python3-pandas', 'tqdm': 'python3-tqdm',
             'numba': 'python3-numba', 'mcap': 'python3-mcap-pip'}

#: Needed at run time without an import of their own: clarabel is the solver cvxpy calls by
#: name (cp.CLARABEL) in the design step.
NOT_IMPORTED = {'pftc_ros': {'python3-clarabel-pip'}}


def _ros_packages() -> set:
    from ament_index_python.packages import get_packages_with_prefixes
    os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    return set(get_packages_with_prefixes()) | set(PACKAGES) | {'pftc_interfaces'}


def imported_keys(package: str, core_only: bool = False) -> dict:
    """rosdep key -> the first module that needs it, from every import in the package's code
    (core_only: the modules outside its ros/ subpackage)."""
    ros = _ros_packages()
    keys = {}
    for path in sorted((ROOT / package / package).rglob('*.py')):
        if core_only and 'ros' in path.relative_to(ROOT / package / package).parts[:-1]:
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split('.')[0]
                if top in sys.stdlib_module_names or top == '__future__' or top == package:
                    continue
                if top in ros:
                    key = top
                elif top in PYPI_KEYS:
                    key = PYPI_KEYS[top]
                else:
                    raise AssertionError(f'{path.relative_to(ROOT)} imports {top!r}, neither a ROS '
                                         f'package nor in PYPI_KEYS: add its rosdep key there')
                keys.setdefault(key, str(path.relative_to(ROOT)))
    return keys


def declared(package: str, tag: str = 'exec_depend') -> set:
    root = ET.parse(ROOT / package / 'package.xml').getroot()
    return {e.text.strip() for e in root.iter(tag)} | {e.text.strip() for e in root.iter('depend')}


@pytest.mark.parametrize('package', PACKAGES)
def test_package_xml_lists_what_the_package_imports(package):
    needed = imported_keys(package)
    have = declared(package)
    missing = {k: v for k, v in needed.items() if k not in have}
    assert not missing, f'{package}/package.xml lacks exec_depend for: ' + ', '.join(
        f'{k} (imported by {v})' for k, v in sorted(missing.items()))
    unused = have - set(needed) - NOT_IMPORTED.get(package, set())
    assert not unused, f'{package}/package.xml declares {sorted(unused)}, which nothing imports'


@pytest.mark.parametrize('package', PACKAGES)
def test_the_core_imports_no_ros(package):
    """Everything outside <package>/ros/ is usable without ROS (a notebook, the batch tools):
    it imports neither rclpy nor any message package, only numpy & co and other cores."""
    ros_only = _ros_packages() - set(PACKAGES)
    leaks = {k: v for k, v in imported_keys(package, core_only=True).items() if k in ros_only}
    assert not leaks, f'{package} core imports ROS: ' + ', '.join(
        f'{k} (in {v})' for k, v in sorted(leaks.items()))


def test_the_import_scan_sees_imports_inside_functions():
    # the controller node imports FlightCondition inside __init__; the scan must see it
    assert 'pftc_interfaces' in imported_keys('pftc_ros')


def test_no_node_loads_numba():
    """The campaign's compiled kernels (numba, llvmlite: about 50 MB in a process) stay out of
    every ROS node's process: importing each node module, and the simulator and recorder
    modules a node may import later, loads neither."""
    import subprocess
    modules = ['admire_sim_ros.ros.plant_node', 'admire_sim_ros.ros.actuators_node',
               'admire_sim_ros.ros.sensors_node', 'fault_injector_ros.ros.injector_node',
               'pftc_ros.ros.controller_node', 'pftc_ros.ros.recorder_node',
               'pftc_ros.ros.container', 'viz_bridge_ros.ros.bridge_node', 'pftc_ros.sim.simulate',
               'pftc_ros.sim.record']
    code = ('import sys, importlib\n'
            f'for m in {modules!r}: importlib.import_module(m)\n'
            'print(sorted(m for m in ("numba", "llvmlite") if m in sys.modules))')
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        str(ROOT / p) for p in PACKAGES) + os.pathsep + os.environ.get('PYTHONPATH', ''))
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == '[]', out.stdout
    # and the check can fail: the campaign does load it
    out = subprocess.run([sys.executable, '-c', 'import sys, pftc_ros.campaign.execute; '
                          'print("numba" in sys.modules)'], env=env, capture_output=True,
                         text=True, timeout=120)
    assert out.stdout.strip() == 'True', out.stderr
