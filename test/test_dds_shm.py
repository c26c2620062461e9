"""The shared memory of killed Fast DDS participants (admire_sim_ros.ros.graph.dds_shm): a
segment no live process holds is removed with its lock file, one a process holds (or too young,
or another user's) is left; and a real participant killed with SIGKILL leaves a segment that the
sweep finds stale while a live one's is not."""
import os
import signal
import subprocess
import sys
import time

import pytest

from admire_sim_ros.ros.graph.dds_shm import SHM_FOLDER, clean

HOLD = '''
import fcntl, os, sys, time
fds = [os.open(p, os.O_RDONLY) for p in sys.argv[2:]]
for fd in fds:
    fcntl.flock(fd, fcntl.LOCK_SH if sys.argv[1] == "sh" else fcntl.LOCK_EX)
print("held", flush=True)
time.sleep(60)
'''


def _files(folder, *names, size=100):
    for n in names:
        (folder / n).write_bytes(b'\0' * size)


def _hold(mode, *paths):
    p = subprocess.Popen([sys.executable, '-c', HOLD, mode, *map(str, paths)],
                         stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == 'held'
    return p


def test_a_segment_no_live_process_holds_goes_and_the_rest_stays(tmp_path):
    dead, live, shared = ('fastrtps_0123456789abcdef', 'fastrtps_fedcba9876543210',
                          'fastrtps_00112233445566aa')
    port = 'fastrtps_port7011'                 # ports are Fast DDS's to make new
    _files(tmp_path, dead, f'{dead}_el', live, f'{live}_el', shared, f'{shared}_el', port,
           f'{port}_el', f'sem.{port}_mutex', 'fastrtps_not_a_segment_el', 'other_el',
           'sem.mp-abc')
    holders = [_hold('ex', tmp_path / f'{live}_el'), _hold('sh', tmp_path / f'{shared}_el')]
    try:
        before = sorted(p.name for p in tmp_path.iterdir())
        young = clean(tmp_path)                                   # all younger than 10 s
        assert young.removed == [] and young.in_use == 3
        dry = clean(tmp_path, dry_run=True, min_age=0)
        assert sorted(p.name for p in tmp_path.iterdir()) == before
        sweep = clean(tmp_path, min_age=0)
        assert [p.name for p in sweep.removed] == [p.name for p in dry.removed] == \
            [dead, f'{dead}_el']                                  # the lock file last
        assert sweep.bytes == 200 and sweep.in_use == 2
        assert '2 stale Fast DDS shared-memory files' in sweep.summary()
        assert sorted(p.name for p in tmp_path.iterdir()) == \
            sorted(set(before) - {dead, f'{dead}_el'})
    finally:
        for h in holders:
            h.kill()
            h.wait()
    assert [p.name for p in clean(tmp_path, min_age=0).removed] == \
        [shared, f'{shared}_el', live, f'{live}_el']              # their holders gone


def test_a_lock_file_that_is_a_link_or_a_missing_folder_is_left(tmp_path):
    (tmp_path / 'target').write_text('x')
    (tmp_path / 'fastrtps_0123456789abcdef_el').symlink_to(tmp_path / 'target')
    assert clean(tmp_path, min_age=0).removed == []
    assert (tmp_path / 'target').exists()
    assert clean(tmp_path / 'none').removed == []


PARTICIPANT = '''
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("shm_probe")
pub = node.create_publisher(String, "shm_probe", 10)
sub = node.create_subscription(String, "shm_probe", lambda m: None, 10)
print("up", flush=True)
while True:
    pub.publish(String(data="x"))
    rclpy.spin_once(node, timeout_sec=0.05)
'''


def _segments_of(pid):
    """The Fast DDS segments process `pid` has mapped (its own among them)."""
    try:
        with open(f'/proc/{pid}/maps') as f:
            return {line.split()[-1].rsplit('/', 1)[1] for line in f
                    if '/dev/shm/fastrtps_' in line and 'port' not in line}
    except OSError:
        return set()


def test_a_participant_killed_leaves_its_segment_and_the_sweep_finds_it_alone():
    """Two participants on this machine, each with its own shared-memory segment; one SIGKILLed:
    its segment and lock file stay after it (Fast DDS cannot remove them), the sweep finds them
    stale, and the live participant's segment not."""
    if not SHM_FOLDER.is_dir():
        pytest.skip('no /dev/shm')
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    procs = [subprocess.Popen([sys.executable, '-c', PARTICIPANT], stdout=subprocess.PIPE,
                              text=True, env=env) for _ in range(2)]
    try:
        for p in procs:
            assert p.stdout.readline().strip() == 'up'
        # each maps its own segment and the other's once they have met (up to 30 s)
        t0, maps = time.monotonic(), [set(), set()]
        while time.monotonic() - t0 < 30:
            maps = [_segments_of(p.pid) for p in procs]
            if len(maps[0] & maps[1]) == 2:
                break
            time.sleep(0.1)
        segments = maps[0] & maps[1]
        assert len(segments) == 2, maps
        procs[0].send_signal(signal.SIGKILL)
        procs[0].wait()
        live = _segments_of(procs[1].pid)
        # a dry run on the machine's folder (a real sweep with no minimum age could take a
        # segment another test is creating): the killed one's segment and lock file stale, the
        # live one's not
        stale = {p.name for p in clean(dry_run=True, min_age=0).removed}
        gone = [n for n in segments if n in stale]
        assert len(gone) == 1 and f'{gone[0]}_el' in stale, (segments, stale)
        assert (segments - set(gone)) <= live and f'{(segments - set(gone)).pop()}_el' not in stale
        for name in (gone[0], f'{gone[0]}_el'):          # what the killed participant left
            (SHM_FOLDER / name).unlink(missing_ok=True)
    finally:
        for p in procs:
            p.kill()
            p.wait()
