#!/usr/bin/env python3
"""Three lanes against their own failures, through launch.sh --lanes 3 (separate processes).

Cases, each at a random time of Scenario 1 (uniform in [--earliest, --latest] s simulated):
  kill-controller   SIGKILL of lane 2's controller
  kill-sensors      SIGKILL of lane 2's sensors
  respawned         SIGKILL of lane 2's controller under --respawn 1: launch.sh starts it
                    again, and it rejoins the vote (the time from the kill to the rejoin)
  respawned-sensors the same with lane 2's sensors
  biased, stuck, scaled, erratic, silent
                    a lane fault on lane 2's command, all surfaces, for good (fault-inject
                    lane2:<kind>: 2 deg, -, factor 3, 0.1 rad, -)
  two-lost          SIGKILL of lanes 2's and 3's controllers (lane 1 flies alone)
  all-lost          SIGKILL of all three controllers (no command: the surfaces hold)
--noise SIGMA: each lane's sensors with noise of standard deviation SIGMA on every channel (rad,
rad/s; the largest voting.py's TOL stands with pftc_theorem1 is 3.5e-5), through a copy of
config/ros/graph.yaml given as launch.sh --params (each lane draws from its own seed).
--runs runs of each, in each --modes (lockstep, realtime). Per case and mode it prints the exit
statuses and how many runs had each, the time from the event to the vote-out (the recorder's
summary; lockstep waits the vote's deadline, 1 s wall, which costs no simulated time), the
aircraft at the end (median alpha and beta in deg of the runs that kept it, and how many lost
it) and the periods flown on held stages (realtime: the recorder's count; how many runs had
any, and the most in one run). Each run's line also has the periods the record marks and
lane 2's first failing check (the event as the vote saw it), so that a held period can be
placed beside the event.

    .venv/bin/python bench/lanes_bench.py [--runs 3] [--duration 14] [--modes lockstep,realtime]
                                          [--cases all] [--seed 0] [--noise 0]
"""
import argparse
import glob
import os
import random
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = ROOT / '.venv' / 'bin'
FAULTS = {'biased': '--value-deg 2', 'stuck': '', 'scaled': '--value 3', 'erratic': '--value 0.1',
          'silent': ''}
KILLS = {'kill-controller': [('pftc-controller', 2)], 'kill-sensors': [('admire-sensors', 2)],
         'respawned': [('pftc-controller', 2)], 'respawned-sensors': [('admire-sensors', 2)],
         'two-lost': [('pftc-controller', 2), ('pftc-controller', 3)],
         'all-lost': [('pftc-controller', i) for i in (1, 2, 3)]}
CASES = tuple(KILLS) + tuple(FAULTS)
OUT = re.compile(r'lane (\d) voted out at ([\d.]+) s')
REJOIN = re.compile(r'lane (\d) rejoined at ([\d.]+) s')
HELD = re.compile(r'periods flown on held stages: (\d+), with stages that came late: (\d+), '
                  r'with a lane late: (\d+)')


def lane_pid(exe, lane, launch_pid):
    """The pid of lane `lane`'s `exe` that the launch.sh of `launch_pid` started."""
    mark = f'-{launch_pid}/overrides.yaml'
    for d in glob.glob('/proc/[0-9]*'):
        try:
            words = [w.decode(errors='replace') for w in
                     Path(d, 'cmdline').read_bytes().split(b'\0')]
        except OSError:
            continue
        if any(w.endswith(exe) for w in words[:2]) and any(w.endswith(mark) for w in words) \
                and any(w.endswith(f'/lane{lane}.yaml') for w in words):
            return int(Path(d).name)
    return None


def run_progress(launch_pid, started):
    """The progress file of the run that the launch.sh of `launch_pid` started at wall time
    `started` (None until it is there). Its folder is log/launch/<time>-<pid>; pids come round
    again (pid_max 32768 here), so a folder of an earlier run with the same pid is passed over
    by its age."""
    for folder in glob.glob(str(ROOT / 'log' / 'launch' / f'*-{launch_pid}')):
        try:
            if os.path.getmtime(folder) >= started - 1.0 and Path(folder, 'progress').exists():
                return str(Path(folder, 'progress'))
        except OSError:
            continue
    return None


def sim_time(progress):
    try:
        return float(Path(progress).read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return 0.0


def noisy_params(sigma: float, folder: Path) -> Path:
    """config/ros/graph.yaml with noise_std sigma on every channel of the sensors."""
    import yaml
    graph = yaml.safe_load((ROOT / 'config' / 'ros' / 'graph.yaml').read_text())
    graph['/**/sensors']['ros__parameters']['noise_std'] = [float(sigma)] * 5
    path = folder / 'graph_noisy.yaml'
    path.write_text(yaml.safe_dump(graph))
    return path


def one_run(case, mode, at, duration, domain, params=None):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))     # launch.sh's env.sh does the rest
    with tempfile.TemporaryDirectory() as tmp:
        record = Path(tmp) / 'run' / 'run.npz'
        respawn = ['--respawn', '1'] if case.startswith('respawned') else []
        started = time.time()
        p = subprocess.Popen(['bash', str(ROOT / 'launch.sh'), '--lanes', '3', '--mode', mode,
                              '--duration', str(duration), '--out', str(record.parent),
                              '--timeout', '600', *respawn,
                              *(['--params', str(params)] if params else [])], cwd=ROOT,
                             env=env, text=True,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        try:
            deadline = time.monotonic() + 300
            progress = None
            while time.monotonic() < deadline and p.poll() is None:
                progress = progress or run_progress(p.pid, started)
                # a lane fault is asked for as soon as the run's folder is there (its --at is
                # in the future): fault-inject's start-up takes seconds of wall time, in which
                # a lockstep flight can pass the fault's time; a kill waits for its time
                if progress and (case in FAULTS or sim_time(progress) >= at):
                    break
                time.sleep(0.02)
            logdir = Path(progress).parent if progress else None
            if case in FAULTS and logdir is not None:
                args = f'all lane2:{case} {FAULTS[case]} --at {at}'.split()
                inject = subprocess.run([str(VENV_BIN / 'fault-inject'), *args], cwd=ROOT,
                                        timeout=60, capture_output=True, text=True,
                                        env=dict(env, PFTC_FAULT_KEY_FILE=str(logdir /
                                                                              'fault.key')))
                if inject.returncode != 0:      # no fault flown: the run says nothing of the vote
                    print(f'{mode} {case}: fault-inject exit {inject.returncode}: '
                          f'{((inject.stderr + inject.stdout).strip().splitlines() or [""])[-1][:200]}',
                          file=sys.stderr, flush=True)
            elif logdir is not None:
                for exe, lane in KILLS[case]:
                    pid = lane_pid(exe, lane, p.pid)
                    if pid:
                        os.kill(pid, signal.SIGKILL)
                    else:                       # the run then says nothing of that kill
                        print(f'{mode} {case}: no process {exe} of lane {lane} found to kill '
                              f'(flight over or not started)', file=sys.stderr, flush=True)
            out, _ = p.communicate(timeout=900)
        finally:
            if p.poll() is None:
                p.kill()
                p.communicate()
        outs = [(int(lane), float(t)) for lane, t in OUT.findall(out)]
        rejoins = [(int(lane), float(t)) for lane, t in REJOIN.findall(out)]
        marked = HELD.search(out)
        held = int(marked.group(1)) if marked else 0
        end, where = None, ''
        try:
            with np.load(record) as z:
                y = z['y']
                last = y[np.isfinite(y[:, 0])][-1]
                end = (np.degrees(last[0]), np.degrees(last[1]))
                where = _where(z['lanes'])
        except (OSError, KeyError, IndexError, ValueError):
            pass
    return p.returncode, outs, end, held, where, rejoins


def _where(lanes) -> str:
    """Where the marked periods are beside lane 2's first failing check (the event as the
    vote saw it): 'marked [..] (lane 2 first failing at period k)', for each run's line."""
    marks = np.flatnonzero(np.nan_to_num(lanes[:, 7]).astype(int))
    failing = np.flatnonzero(np.nan_to_num(lanes[:, 5]).astype(int))
    text = f'marked {marks[:8].tolist()}{" ..." if len(marks) > 8 else ""}'
    return text + (f' (lane 2 first failing at period {failing[0]})' if len(failing) else '')


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=3)
    parser.add_argument('--duration', type=float, default=14.0)
    parser.add_argument('--earliest', type=float, default=2.0)
    parser.add_argument('--latest', type=float, default=8.0)
    parser.add_argument('--modes', default='lockstep,realtime')
    parser.add_argument('--cases', default='all')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--noise', type=float, default=0.0)
    args = parser.parse_args()
    if not 0.0 <= args.noise <= 1.0:
        parser.error(f'--noise {args.noise}: a standard deviation in [0, 1] rad (rad/s)')
    params_dir = tempfile.TemporaryDirectory() if args.noise else None
    params = noisy_params(args.noise, Path(params_dir.name)) if params_dir else None
    cases = CASES if args.cases == 'all' else tuple(args.cases.split(','))
    unknown = set(cases) - set(CASES)
    if unknown:
        parser.error(f'--cases: unknown {sorted(unknown)}; accepted: {", ".join(CASES)}')
    rng = random.Random(args.seed)
    subprocess.run(['bash', str(ROOT / 'scripts' / 'bootstrap.sh')], check=True,
                   stdout=subprocess.DEVNULL)
    rows = []
    for mode in args.modes.split(','):
        for case in cases:
            results = []
            for i in range(args.runs):
                at = round(rng.uniform(args.earliest, args.latest), 2)
                # domains 205-229: not the suite's (scripts/test.sh: 100-199, one more per
                # worker), so that the bench and the tests can run side by side
                rc, outs, end, held, where, rejoins = one_run(case, mode, at, args.duration,
                                                              205 + i % 25, params)
                results.append((at, rc, outs, end, held, rejoins))
                alpha_beta = 'lost' if end is None else f'{end[0]:.2f}, {end[1]:.2f} deg'
                print(f'{mode} {case} run {i + 1}: event at {at} s, exit {rc}, voted out '
                      f'{outs or "none"}, rejoined {rejoins or "none"}, end {alpha_beta}, '
                      f'periods on held stages {held}: {where}', flush=True)
            rows.append((case, mode, results))
    print('\n| case | mode | exit statuses (count) | vote-out after the event, s (median; runs) '
          '| lane 2 rejoined after the event, s (median; runs) | alpha, beta at the end, deg (median; '
          'runs lost) | periods on held stages (runs with any; most in one) |')
    print('|---|---|---|---|---|---|---|')
    for case, mode, results in rows:
        print(f'| {case} | {mode} | {_counts(r[1] for r in results)} | '
              f'{_after([(r[0], r[2]) for r in results])} | '
              f'{_after([(r[0], [e for e in r[5] if e[0] == 2]) for r in results])} | '
              f'{_ends([r[3] for r in results], [r[1] for r in results])} | '
              f'{sum(r[4] > 0 for r in results)} of {len(results)}; '
              f'{max(r[4] for r in results)} |')
    return 0


def _after(runs) -> str:
    """'0.35 (10 of 10)': the median time from each run's event to its first (lane, time)
    event, and in how many runs there was one."""
    delays = [t - at for at, events in runs for _, t in events[:1]]
    if not delays:
        return f'none (0 of {len(runs)})'
    return f'{statistics.median(delays):.2f} ({len(delays)} of {len(runs)})'


def _counts(statuses) -> str:
    """'0 x19, 4 x1': each exit status and how many runs had it."""
    counts = {}
    for rc in statuses:
        counts[rc] = counts.get(rc, 0) + 1
    return ', '.join(f'{rc} x{n}' for rc, n in sorted(counts.items()))


def _ends(ends, statuses) -> str:
    """The median alpha and beta at the end of the runs that kept the aircraft (exit status
    other than 3), and how many lost it."""
    kept = [e for e, rc in zip(ends, statuses) if e is not None and rc != 3]
    lost = sum(rc == 3 for rc in statuses)
    if not kept:
        return f'- ({lost} lost)'
    return (f'{statistics.median(e[0] for e in kept):.2f}, '
            f'{statistics.median(e[1] for e in kept):.2f} ({lost} lost)')


if __name__ == '__main__':
    sys.exit(main())
