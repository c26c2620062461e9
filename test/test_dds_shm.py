"""The shared memory of killed Fast DDS participants (admire_sim_ros.ros.graph.dds_shm): what no
live process holds is removed, what one holds is left, whoever made it; and a real participant
killed with SIGKILL leaves a segment that the sweep removes while a live one's stays."""
import os
import signal
import subprocess
import sys
import time

from admire_sim_ros.ros.graph.dds_shm import SHM_FOLDER, clean, stale_files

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


def test_what_no_live_process_holds_goes_and_the_rest_stays(tmp_path):
    dead, live, port, live_port = ('fastrtps_0123456789abcdef', 'fastrtps_fedcba9876543210',
                                   'fastrtps_port7011', 'fastrtps_port7012')
    _files(tmp_path, dead, f'{dead}_el', live, f'{live}_el', port, f'{port}_el',
           f'sem.{port}_mutex', live_port, f'{live_port}_sl', f'sem.{live_port}_mutex',
           'fastrtps_port7013', 'sem.fastrtps_port7013_mutex',     # no lock file: not ours
           'fastrtps_not_a_segment_el', 'other_el', 'sem.mp-abc')
    holders = [_hold('ex', tmp_path / f'{live}_el'), _hold('sh', tmp_path / f'{live_port}_sl')]
    try:
        before = sorted(p.name for p in tmp_path.iterdir())
        assert stale_files(tmp_path)[0] == []                       # all younger than 10 s
        dry = clean(tmp_path, dry_run=True, min_age=0)
        assert sorted(p.name for p in tmp_path.iterdir()) == before
        sweep = clean(tmp_path, min_age=0)
        assert sorted(p.name for p in sweep.removed) == sorted(p.name for p in dry.removed) == \
            sorted([dead, f'{dead}_el', port, f'{port}_el', f'sem.{port}_mutex'])
        assert sweep.bytes == 500 and sweep.in_use == 2
        assert '5 stale Fast DDS shared-memory files' in sweep.summary()
        left = sorted(p.name for p in tmp_path.iterdir())
        assert left == sorted(set(before) - {p.name for p in sweep.removed})
    finally:
        for h in holders:
            h.kill()
            h.wait()
    assert clean(tmp_path, min_age=0).in_use == 0          # their holders gone: stale now


def test_a_missing_folder_is_nothing_to_clean(tmp_path):
    assert clean(tmp_path / 'none').removed == []


PARTICIPANT = '''
import sys, time, rclpy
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


def test_a_participant_killed_leaves_its_segment_and_the_sweep_removes_it_alone(tmp_path):
    """Two participants on this machine, each with its own shared-memory segment; one SIGKILLed:
    its segment and lock file stay after it (Fast DDS cannot remove them), the sweep finds them
    stale, and the live participant's segment not."""
    if not SHM_FOLDER.is_dir():
        import pytest
        pytest.skip('no /dev/shm')
    env = dict(os.environ, ROS_DOMAIN_ID=str(150 + os.getpid() % 50),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    before = set(os.listdir(SHM_FOLDER))
    procs = [subprocess.Popen([sys.executable, '-c', PARTICIPANT], stdout=subprocess.PIPE,
                              text=True, env=env) for _ in range(2)]
    try:
        for p in procs:
            assert p.stdout.readline().strip() == 'up'
        time.sleep(1.0)                    # their segments made (shared memory used) by now
        segments = {n for n in set(os.listdir(SHM_FOLDER)) - before
                    if n.startswith('fastrtps_') and n.endswith('_el') and 'port' not in n}
        assert len(segments) == 2, segments
        procs[0].send_signal(signal.SIGKILL)
        procs[0].wait()
        mine = set(os.listdir(SHM_FOLDER)) - before
        assert segments <= mine                  # the killed one's lock file is still there
        # a dry run on the machine's folder (a real sweep with no minimum age could take a
        # participant another test is creating): the killed one's segment is stale, the live
        # one's is not
        stale = {p.name for p in clean(dry_run=True, min_age=0).removed} & mine
        (gone,) = stale & segments
        assert gone[:-3] in stale and (segments - {gone}).isdisjoint(stale), stale
        for name in stale:                       # what the killed participant left
            (SHM_FOLDER / name).unlink(missing_ok=True)
        assert (segments - {gone}) <= set(os.listdir(SHM_FOLDER))
    finally:
        for p in procs:
            p.kill()
            p.wait()
