"""Shared fixtures: paths into the repository and the ADMIRE model."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

from admire_sim_ros.aircraft.linear_model import load_linear_model

# Under pytest-xdist each worker (gw0, gw1, ...) gets a ROS domain of its own, so that graphs
# of tests running side by side never meet: the run's domain plus the worker's number.
# A plain `pytest` gets one as scripts/test.sh gives it (100-199 at random), so that launch.sh
# and the commands a test runs beside its graph (fault-inject, pftc-reference) meet in one.
if os.environ.get('PYTEST_XDIST_WORKER', '').startswith('gw'):
    _base = int(os.environ.get('ROS_DOMAIN_ID', '150'))
    os.environ['ROS_DOMAIN_ID'] = str((_base + int(os.environ['PYTEST_XDIST_WORKER'][2:])) % 230)
elif not os.environ.get('ROS_DOMAIN_ID'):
    import random
    os.environ['ROS_DOMAIN_ID'] = str(random.randrange(100, 200))

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config'

# What scripts/env.sh exports (its owner: the graph's Fast DDS profile and discovery range, the
# ament prefix, rerun's telemetry), taken from it for a plain `pytest` run from the venv; under
# scripts/test.sh it is sourced already and gives the same again.
_EXPORTS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'AMENT_PREFIX_PATH',
            'RERUN_TELEMETRY_ENABLED')
_sourced = subprocess.run(
    ['bash', '-c', 'source scripts/env.sh && printf "%s\\0" ' + ' '.join(f'"${n}"' for n in _EXPORTS)],
    cwd=ROOT, env=dict(os.environ, PFTC_VENV=os.environ.get('PFTC_VENV', sys.prefix)),
    capture_output=True, text=True, timeout=60, check=True).stdout.split('\0')
os.environ.update(zip(_EXPORTS, _sourced))


@pytest.fixture(scope='session')
def root():
    return ROOT


@pytest.fixture(scope='session')
def config_dir():
    return CONFIG


@pytest.fixture(scope='session')
def admire():
    return load_linear_model(CONFIG / 'admire' / 'admire_linear.json')


@pytest.fixture
def ctx():
    """A fresh rclpy context per test, in this run's ROS_DOMAIN_ID."""
    import rclpy
    from rclpy.context import Context
    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '150')) % 230)
    yield context
    # a node the test left alive (a failed assertion keeps its frame's nodes in the traceback)
    # would keep its DDS participant and publishers in this worker's domain after shutdown,
    # where later tests' graphs see them (an injector then refuses to start: a rival)
    import gc

    from rclpy.node import Node

    def ours(o):
        try:
            return isinstance(o, Node) and o.context is context
        except ReferenceError:      # a weakref.proxy whose object is gone (seen in the suite)
            return False
    for node in [o for o in gc.get_objects() if ours(o)]:
        try:
            node.destroy_node()
        except Exception:           # noqa: BLE001 - already destroyed
            pass
    rclpy.shutdown(context=context)


@pytest.fixture(scope='session')
def sixdof(config_dir):
    """The nonlinear 6-DOF ADMIRE of the committed aerodynamic schedule."""
    from admire_sim_ros.aircraft.sixdof import SixDofAdmire
    return SixDofAdmire(config_dir / 'admire' / 'aero_schedule.json')


@pytest.fixture(scope='session')
def trim(sixdof):
    """Its straight-and-level trim."""
    return sixdof.trim()
