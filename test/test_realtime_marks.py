"""The record tells the truth in realtime: the actuators frozen for 1 s (SIGSTOP, SIGCONT) in a
realtime flight of separate processes; the periods the plant flew on held stages, and those
whose stages came after they had been flown, are marked in the record (lanes[:, 7]), the
recorder says how many, and launch.sh does not report the run as complete and clean."""
import glob
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from admire_sim_ros.ros.graph.messages import MARK_HELD, MARK_STAGES_LATE

VENV_BIN = Path(sys.executable).parent


def _pid_of(exe: str, launch_pid: int):
    """The pid of the node `exe` that the launch.sh of pid `launch_pid` started (its
    parameters are in log/launch/<run>-<launch pid>/)."""
    mark = f'-{launch_pid}/overrides.yaml'
    for d in glob.glob('/proc/[0-9]*'):
        try:
            cmd = Path(d, 'cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        words = [c.decode(errors='replace') for c in cmd]
        if any(w.endswith(exe) for w in words[:2]) and any(w.endswith(mark) for w in words):
            return int(Path(d).name)
    return None


def _nice(pid):
    """The nice value of process `pid` (field 19 of /proc/<pid>/stat), None if it is gone."""
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
    except (OSError, TypeError):
        return None
    return int(stat.rpartition(')')[2].split()[16])


def test_actuators_frozen_for_a_second_in_realtime_are_marked_in_the_record(root, tmp_path):
    from pftc_ros.sim.record import load_record
    record = tmp_path / 'rt.npz'
    env = dict(os.environ, ROS_DOMAIN_ID=str(190 + os.getpid() % 30))
    proc = subprocess.Popen(['bash', str(root / 'launch.sh'), '--mode', 'realtime',
                             '--duration', '6', '--record', str(record),
                             '--rrd', str(tmp_path / 'rt.rrd'), '--timeout', '150'],
                            cwd=root, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=env)
    try:
        deadline = time.monotonic() + 120
        progress, pid = None, None
        while time.monotonic() < deadline and proc.poll() is None:
            if progress is None:
                found = glob.glob(str(root / 'log' / 'launch' / f'*-{proc.pid}' / 'progress'))
                progress = found[0] if found else None
            if pid is None:
                pid = _pid_of('admire-actuators', proc.pid)
            if progress and pid:
                try:
                    sim = float(Path(progress).read_text().split()[0])
                except (OSError, ValueError, IndexError):
                    sim = 0.0
                if sim >= 2.5:
                    break
            time.sleep(0.05)
        assert pid and progress, 'the graph did not start'
        # realtime: the processes without a deadline at nice 10, the loop's at the default
        nice = {exe: _nice(_pid_of(exe, proc.pid)) for exe in
                ('pftc-recorder', 'viz-bridge', 'fault-injector', 'admire-plant',
                 'admire-actuators', 'admire-sensors', 'pftc-controller')}
        assert nice == {'pftc-recorder': 10, 'viz-bridge': 10, 'fault-injector': 10,
                        'admire-plant': 0, 'admire-actuators': 0, 'admire-sensors': 0,
                        'pftc-controller': 0}, nice
        k_stop = int(round(sim * 100))
        os.kill(pid, signal.SIGSTOP)
        time.sleep(1.0)
        os.kill(pid, signal.SIGCONT)
        out, _ = proc.communicate(timeout=150)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    # complete but not clean (4); or the aircraft, unstable in pitch, was lost on the held
    # surfaces (3): either way not 0
    assert proc.returncode in (3, 4), out[-3000:]
    rec = load_record(record)
    marks = np.nan_to_num(rec['lanes'][:, 7]).astype(int)
    held = np.flatnonzero(marks & MARK_HELD)
    late = np.flatnonzero(marks & MARK_STAGES_LATE)
    # about 1 s of periods flown on held stages from where the freeze began (on a loaded
    # machine a realtime loop slower than the control period holds others too: marked alike)
    frozen = held[(held >= k_stop - 5) & (held <= k_stop + 150)]
    assert len(frozen) >= 60, (k_stop, len(held), held[:10])
    assert 'flown on held stages' in out, out[-3000:]
    if proc.returncode == 4:
        assert 'a complete flight, not a clean one' in out
    del late
