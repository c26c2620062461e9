"""Shared fixtures: paths into the repository and the ADMIRE model."""
import os
import random
import subprocess
import sys
import time
from pathlib import Path

import pytest

from admire_sim_ros.aircraft.linear_model import load_linear_model

# Every test runs in a ROS domain of its own, ROS_DOMAIN_ID set for it (the ctx fixture's
# context, launch.sh and every command a test runs beside its graph meet there). A participant
# that a test leaves behind - a process it SIGKILLed announces no leaving and stays visible
# until its lease runs out (Fast DDS: 20 s) - then never meets a later test's graph: a later
# fault injector would take it for a rival and not serve, a later bag would hold its latched
# messages. The suite's domains are SUITE_DOMAINS; under pytest-xdist each worker takes every
# n-th of them (n workers), so that tests running side by side never share one, starting from
# the run's ROS_DOMAIN_ID (scripts/test.sh picks it at random, so that two runs on one machine
# seldom meet). A domain in which a test ran for more than QUICK s is not handed out again for
# QUIET s (longer than the lease); quick tests (pure functions, argument errors) start no flight
# and may reuse one at once.
SUITE_DOMAINS = range(100, 200)
QUICK, QUIET = 0.5, 30.0


class SuiteDomains:
    """This process's share of SUITE_DOMAINS, handed out a test at a time (`take`), each back
    with how long its test ran (`give_back`)."""

    def __init__(self, start: int, worker: int, workers: int):
        share = len(SUITE_DOMAINS) // workers
        span = share * workers
        self.domains = [SUITE_DOMAINS[(start + worker + workers * i) % span] for i in range(share)]
        self.free_at = [0.0] * share
        self.next = 0

    def take(self) -> int:
        """The next domain in turn that is quiet, or failing any, the one quiet soonest."""
        now = time.monotonic()
        order = [(self.next + j) % len(self.domains) for j in range(len(self.domains))]
        i = next((i for i in order if self.free_at[i] <= now),
                 min(order, key=self.free_at.__getitem__))
        self.next, self.free_at[i] = i + 1, float('inf')
        return self.domains[i]

    def give_back(self, domain: int, lasted: float):
        i = self.domains.index(domain)
        self.free_at[i] = time.monotonic() + (QUIET if lasted > QUICK else 0.0)


_worker = os.environ.get('PYTEST_XDIST_WORKER', '')
_DOMAINS = SuiteDomains(
    start=int(os.environ.get('ROS_DOMAIN_ID') or random.randrange(100, 200)) % len(SUITE_DOMAINS),
    worker=int(_worker[2:]) if _worker.startswith('gw') else 0,
    workers=int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1')) if _worker.startswith('gw') else 1)


@pytest.fixture(autouse=True)
def ros_domain(monkeypatch):
    """This test's ROS domain (int), exported as ROS_DOMAIN_ID while it runs."""
    domain, started = _DOMAINS.take(), time.monotonic()
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    yield domain
    _DOMAINS.give_back(domain, time.monotonic() - started)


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
def ctx(ros_domain):
    """A fresh rclpy context per test, in the test's ROS domain."""
    import rclpy
    from rclpy.context import Context
    context = Context()
    rclpy.init(context=context, domain_id=ros_domain)
    yield context
    # a node the test left alive (a failed assertion keeps its frame's nodes in the traceback)
    # would keep its DDS participant and publishers in this worker's domain after shutdown,
    # until its lease ends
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
