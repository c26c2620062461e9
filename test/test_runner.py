"""The node runner (admire_sim_ros.ros.graph.runner.run): a process whose executor never returns
from a callback still ends on SIGTERM, its nodes closed first (nothing recorded is lost)."""
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

# A node whose timer callback blocks for good (as an executor call that never returns would),
# and whose close() writes a file: the record a recorder would have written.
STUCK = textwrap.dedent("""
    import sys, threading
    from rclpy.node import Node
    from admire_sim_ros.ros.graph.runner import run

    class Stuck(Node):
        def __init__(self):
            super().__init__('stuck')
            self.exit_status = 0
            self.create_timer(0.05, self.block)

        def block(self):
            print('blocked', flush=True)
            threading.Event().wait()          # never returns; the GIL is released

        def close(self):
            with open(sys.argv[1], 'w') as f:
                f.write('closed')

    raise SystemExit(run(Stuck, ['stuck']))
""")


def _sigterm_ends_it(tmp_path, script_text, ready, after_signal=None, teardown=False,
                     **environ):
    """Run the script, SIGTERM it once it has printed `ready` (and `after_signal` after the
    signal, if given): it must end with status 0 STOP_GRACE s later, the watchdog saying so,
    its node closed first. teardown=True (the hang is in the teardown, after the nodes are
    closed): the teardown's own bound may end it first (TEARDOWN_GRACE s into it, every
    thread's traceback written), else the watchdog does."""
    from admire_sim_ros.ros.graph.runner import STOP_GRACE
    script, closed = tmp_path / 'node.py', tmp_path / 'closed'
    script.write_text(script_text)
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / 'log'), **environ)
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    proc = subprocess.Popen([sys.executable, str(script), str(closed)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    try:
        assert proc.stdout.readline().strip() == ready
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        if after_signal is not None:
            assert proc.stdout.readline().strip() == after_signal
        status = proc.wait(timeout=STOP_GRACE + 20)
        took = time.monotonic() - t0
    finally:
        proc.kill()
    err = proc.stderr.read()
    assert status == 0, err
    watchdog = 'not shut down within 5 s of the signal' in err and 'closing the nodes' in err
    bound = teardown and 'Timeout (' in err and 'in destroy_node' in err
    assert watchdog or bound, err
    assert closed.read_text() == 'closed'
    assert (STOP_GRACE if watchdog else 3.0) - 0.5 <= took < STOP_GRACE + 15


@pytest.mark.parametrize('executor', ['events', 'single'])
def test_a_process_whose_executor_never_returns_still_ends_on_sigterm(tmp_path, executor):
    # 'blocked': inside the callback for good
    _sigterm_ends_it(tmp_path, STUCK, 'blocked', PFTC_EXECUTOR=executor)


HANGS_IN_TEARDOWN = """
import sys
import threading
from rclpy.node import Node
from admire_sim_ros.ros.graph.runner import run


class Hangs(Node):
    def __init__(self):
        super().__init__('hangs')
        self.exit_status = 0
        self.said = False
        self.create_timer(0.05, self.tick)

    def tick(self):
        if not self.said:
            self.said = True
            print('spinning', flush=True)

    def close(self):
        with open(sys.argv[1], 'w') as f:
            f.write('closed')

    def destroy_node(self):
        print('destroying', flush=True)
        threading.Event().wait()          # never returns; the GIL is released


raise SystemExit(run(Hangs, ['hangs']))
"""


def test_a_process_whose_teardown_hangs_still_ends_on_sigterm(tmp_path):
    """The spin loop ends on SIGTERM, then destroying the node never returns: the process
    still ends with its status, the node closed first - TEARDOWN_GRACE s into the teardown
    (its bound), or STOP_GRACE s after the signal (the watchdog), whichever comes first."""
    _sigterm_ends_it(tmp_path, HANGS_IN_TEARDOWN, 'spinning', after_signal='destroying',
                     teardown=True)


HOLDS_THE_GIL = """
import re
from rclpy.node import Node
from admire_sim_ros.ros.graph.runner import run


class Holds(Node):
    def __init__(self):
        super().__init__('holds')
        self.create_timer(0.05, self.block)

    def block(self):
        print('blocked', flush=True)
        re.match(r'(a+)+$', 'a' * 64 + 'b')    # hours in C with the GIL held: no thread runs


raise SystemExit(run(Holds, ['holds']))
"""


def test_sigusr1_dumps_the_threads_of_a_process_that_holds_the_gil(tmp_path):
    """A process stuck in C with the GIL held (no Python thread can run: neither a signal
    handler nor the watchdog) still says where it is on SIGUSR1, as launch.sh asks before it
    kills a node that did not stop: every thread's traceback, on stderr (its log)."""
    script, err_path = tmp_path / 'node.py', tmp_path / 'stderr'
    script.write_text(HOLDS_THE_GIL)
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / 'log'))
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    with open(err_path, 'w') as err:
        proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE,
                                stderr=err, text=True, env=env)
    line = next(i for i, t in enumerate(HOLDS_THE_GIL.splitlines(), 1) if 're.match' in t)
    want = f'node.py", line {line} in block'
    try:
        assert proc.stdout.readline().strip() == 'blocked'
        # 'blocked' is read while print() may still be returning (a dump then shows the print
        # line): ask again, each dump appended, until one shows the line the process is stuck in
        deadline = time.monotonic() + 10
        text = ''
        while want not in text and time.monotonic() < deadline:
            size = len(text)
            proc.send_signal(signal.SIGUSR1)
            wait_until = time.monotonic() + 2      # for this dump to start appearing
            while len(text) == size and time.monotonic() < wait_until:
                time.sleep(0.05)
                text = err_path.read_text()
            time.sleep(0.1)                        # and to be written out
            text = err_path.read_text()
        assert proc.poll() is None                 # a dump, not an end
    finally:
        proc.kill()
        proc.wait()
    assert want in text, text
    assert 'Thread 0x' in text and 'most recent call first' in text, text


def test_a_plant_stopped_by_a_signal_before_its_flight_ends_says_so_and_exits_1(tmp_path):
    """SIGTERM to a plant whose flight (duration 100 s) has not ended: not a normal end - the
    log says where it stopped, exit status 1 (launch.sh then reports the run as failed)."""
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / 'log'))
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    err_path = tmp_path / 'stderr'
    with open(err_path, 'w') as err:
        proc = subprocess.Popen([str(Path(sys.executable).parent / 'admire-plant'), '--ros-args',
                                 '-p', 'duration:=100.0', '-p', 'allow_unauthenticated:=true'],
                                cwd=root, stdout=subprocess.PIPE,
                                stderr=err, text=True, env=env)
    try:
        deadline = time.monotonic() + 60
        while 'linear plant, lockstep' not in err_path.read_text():
            assert proc.poll() is None and time.monotonic() < deadline, err_path.read_text()
            time.sleep(0.05)
        proc.send_signal(signal.SIGTERM)
        status = proc.wait(timeout=30)
    finally:
        proc.kill()
    text = err_path.read_text()
    assert status == 1, text
    assert 'stopped by a signal at 0.00 s of 100 s simulated: the flight is incomplete' in text


HOLDS_THE_GIL_IN_TEARDOWN = """
import re
import sys
from rclpy.node import Node
from admire_sim_ros.ros.graph.runner import run


class Holds(Node):
    def __init__(self):
        super().__init__('holds')
        self.exit_status = 4
        self.said = False
        self.create_timer(0.05, self.tick)

    def tick(self):
        if not self.said:
            self.said = True
            print('spinning', flush=True)

    def close(self):
        with open(sys.argv[1], 'w') as f:
            f.write('closed')

    def destroy_node(self):
        print('destroying', flush=True)
        re.match(r'(a+)+$', 'a' * 64 + 'b')    # hours in C with the GIL held, as rcl_node_fini


raise SystemExit(run(Holds, ['holds']))
"""


def test_a_teardown_stuck_with_the_gil_held_still_ends_with_the_nodes_exit_status(tmp_path):
    """destroy_node stays in C with the GIL held (rclpy's rcl_node_fini was seen to, for more
    than 10 s): no Python thread can run, yet the process ends TEARDOWN_GRACE s into its
    teardown with the node's own exit status (4, not a failure's), its node closed first and
    every thread's traceback in its stderr."""
    from admire_sim_ros.ros.graph.runner import TEARDOWN_GRACE
    script, closed = tmp_path / 'node.py', tmp_path / 'closed'
    script.write_text(HOLDS_THE_GIL_IN_TEARDOWN)
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / 'log'))
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    proc = subprocess.Popen([sys.executable, str(script), str(closed)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    try:
        assert proc.stdout.readline().strip() == 'spinning'
        proc.send_signal(signal.SIGTERM)
        assert proc.stdout.readline().strip() == 'destroying'
        t0 = time.monotonic()
        status = proc.wait(timeout=TEARDOWN_GRACE + 20)
        took = time.monotonic() - t0
    finally:
        proc.kill()
    err = proc.stderr.read()
    assert status == 4, err
    assert closed.read_text() == 'closed'
    assert 'in destroy_node' in err and 'Timeout' in err, err
    assert took < TEARDOWN_GRACE + 10


CLOSES = """
import sys
from rclpy.node import Node
from admire_sim_ros.ros.graph.runner import run


class Closes(Node):
    def __init__(self):
        super().__init__('closes')
        self.timer = self.create_timer(0.05, self.tick)

    def tick(self):
        print('spinning', flush=True)
        self.timer.cancel()

    def close(self):
        with open(sys.argv[1], 'w') as f:
            f.write('closed')


raise SystemExit(run(Closes, ['closes']))
"""


def test_a_hang_up_ends_a_node_as_sigterm_does(tmp_path):
    """SIGHUP (a terminal closed under launch.sh: the whole process group gets it) ends the
    spin loop like SIGTERM: the node is closed (a recorder writes its record) and the process
    exits with its status, not killed by the signal."""
    script, closed = tmp_path / 'node.py', tmp_path / 'closed'
    script.write_text(CLOSES)
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / 'log'))
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    proc = subprocess.Popen([sys.executable, str(script), str(closed)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    try:
        assert proc.stdout.readline().strip() == 'spinning'
        proc.send_signal(signal.SIGHUP)
        status = proc.wait(timeout=30)
    finally:
        proc.kill()
    assert status == 0, proc.stderr.read()
    assert closed.read_text() == 'closed'
