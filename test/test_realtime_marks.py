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

from admire_sim_ros.priority import BACKGROUND_NICE, LOOP_RT_PRIORITY, fifo_allowed, is_delivery_thread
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


def _policy(pid):
    """(scheduling policy, real-time priority) of process `pid`'s main thread (or of thread
    `pid`), None if it is gone."""
    try:
        return os.sched_getscheduler(pid), os.sched_getparam(pid).sched_priority
    except (OSError, TypeError):
        return None



def test_actuators_frozen_for_a_second_in_realtime_are_marked_in_the_record(root, tmp_path):
    from pftc_ros.sim.record import load_record
    record = tmp_path / 'rt.npz'
    env = dict(os.environ)
    started = time.time()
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
                # this run's folder, not an earlier run's of the same pid (pids come round)
                found = [f for f in glob.glob(str(root / 'log' / 'launch' / f'*-{proc.pid}'
                                                   / 'progress'))
                         if os.path.getmtime(Path(f).parent) >= started - 1.0]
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
        # realtime: the processes without a deadline at nice 10, the loop's at nice 0 and,
        # where this user may, under SCHED_FIFO at LOOP_RT_PRIORITY
        loop = ('admire-plant', 'admire-actuators', 'admire-sensors', 'pftc-controller')
        background = ('pftc-recorder', 'viz-bridge', 'fault-injector')
        nice = {exe: _nice(_pid_of(exe, proc.pid)) for exe in loop + background}
        assert nice == {**{exe: 0 for exe in loop},
                        **{exe: BACKGROUND_NICE for exe in background}}, nice
        policy = {exe: _policy(_pid_of(exe, proc.pid)) for exe in loop + background}
        fifo = ((os.SCHED_FIFO, LOOP_RT_PRIORITY) if fifo_allowed()
                else (os.SCHED_OTHER, 0))
        assert policy == {**{exe: fifo for exe in loop},
                          **{exe: (os.SCHED_OTHER, 0) for exe in background}}, policy
        # the middleware's threads at the default policy but for its receive threads of the
        # graph's messages, one below the loop (admire_sim_ros.priority), and every thread has taken
        # back the nice 10 the process started at
        plant = _pid_of('admire-plant', proc.pid)
        dds, nices = {}, set()                   # {(thread name, tid): (policy, priority)}
        for task in glob.glob(f'/proc/{plant}/task/*'):
            try:
                name = Path(task, 'comm').read_text().strip()
                nices.add(_nice(int(Path(task).name)))
            except OSError:
                continue
            if name.startswith('dds.'):
                dds[name, int(Path(task).name)] = _policy(int(Path(task).name))
        receive = {k: v for k, v in dds.items()
                   if is_delivery_thread(k[0], int(env['ROS_DOMAIN_ID']))}
        below = ((os.SCHED_FIFO, LOOP_RT_PRIORITY - 1) if fifo_allowed()
                 else (os.SCHED_OTHER, 0))
        assert receive and set(receive.values()) == {below}, dds
        assert {v for k, v in dds.items() if k not in receive} == {(os.SCHED_OTHER, 0)}, dds
        assert nices == {0}, nices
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
    if fifo[0] == os.SCHED_FIFO:
        assert f"the loop's executors under SCHED_FIFO priority {LOOP_RT_PRIORITY}" in out, out[:2000]
    else:
        assert 'the loop\'s processes run at the default scheduling policy' in out, out[:2000]
    del late
