#!/usr/bin/env python3
"""Memory of every process of the node graph over a long run: the resident set size (VmRSS,
/proc/<pid>/status) of each process launch.sh starts, at --first s (60) and at the end of a
--duration s run of simulated time (default 600 s, Scenario 1, Theorem 1 PFTC), and its
growth between the two. With --lanes N (launch.sh --lanes: N sensing-and-control lanes, each
lane's sensors and controller processes of their own in the processes layout, one container
per lane composed) every lane's processes are listed by their namespace. Targets: growth < 5 %
for every process; the seven processes of one lane together <= 600 MB.

    .venv/bin/python bench/memory_bench.py [--duration 600] [--layout processes|composed]
                                           [--lanes 1|2|3]
"""
import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXECUTABLES = ('viz-bridge', 'pftc-recorder', 'fault-injector', 'pftc-controller',
               'admire-sensors', 'admire-actuators', 'admire-plant', 'pftc-container')


def rss_mb(pid):
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def processes(logdir):
    """{name: pid} of the processes of this run (their command lines name its log folder)."""
    out = {}
    for proc in Path('/proc').iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmd = (proc / 'cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        words = [c.decode(errors='replace') for c in cmd]
        if not any(str(logdir) in w for w in words):
            continue
        exe = next((Path(w).name for w in words if Path(w).name in EXECUTABLES), None)
        if exe is None:
            continue
        if exe == 'pftc-container':
            hosted = words[words.index(next(w for w in words if w.endswith('pftc-container')))
                           + 1:]
            exe = 'container ' + ' '.join(w for w in hosted if not w.startswith('-'))[:40]
            exe = exe.split(' config/')[0]
        ns = next((w.split(':=', 1)[1] for w in words if w.startswith('__ns:=')), '')
        if ns.rstrip('/'):
            exe += f' ({ns})'                   # a lane's process: lane<i> in its namespace
        out[exe] = int(proc.name)
    return out


def at(logdir, seconds, limit):
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit:
        try:
            sim, _, state = (logdir / 'progress').read_text().split()
            if float(sim) >= seconds or state in ('finished', 'lost'):
                return float(sim)
        except (OSError, ValueError):
            pass
        time.sleep(0.05)
    raise SystemExit(f'the graph did not reach {seconds} s in {limit} s wall')


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=600.0)
    parser.add_argument('--first', type=float, default=60.0)
    parser.add_argument('--layout', choices=('processes', 'composed'), default='processes')
    parser.add_argument('--lanes', type=int, choices=(1, 2, 3), default=1)
    a = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        p = subprocess.Popen(['bash', str(ROOT / 'launch.sh'), '--duration', str(a.duration),
                              '--out', str(Path(tmp) / 'run'), '--lanes', str(a.lanes)]
                             + (['--compose'] if a.layout == 'composed' else []),
                             cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, start_new_session=True)
        logdir = Path(p.stdout.readline().split('logs in ')[1].strip())
        try:
            t1 = at(logdir, a.first, 600)
            first = {n: rss_mb(pid) for n, pid in processes(logdir).items()}
            t2 = at(logdir, a.duration - 1.0, 7200)
            last = {n: rss_mb(pid) for n, pid in processes(logdir).items()}
        except BaseException:
            os.killpg(p.pid, signal.SIGINT)
            raise
        out, err = p.communicate(timeout=600)
    print(f'{a.layout}, {a.lanes} lane(s), {a.duration:g} s simulated; launch.sh exit status '
          f'{p.returncode}; load average at the end {os.getloadavg()[0]:.1f}')
    print(f'\n| process | RSS at {t1:.0f} s (MB) | RSS at {t2:.0f} s (MB) | growth |')
    print('|---|---|---|---|')
    ok = True
    for name in first:
        r1, r2 = first[name], last.get(name)
        growth = None if r1 is None or r2 is None else (r2 - r1) / r1 * 100
        ok &= growth is not None and growth < 5.0
        print(f'| {name} | {r1:.1f} | {r2:.1f} | {growth:+.1f} % |' if growth is not None
              else f'| {name} | {r1} | {r2} | - |')
    total1 = sum(v for v in first.values() if v)
    total2 = sum(v for v in last.values() if v)
    print(f'| all {len(first)} | {total1:.1f} | {total2:.1f} | '
          f'{(total2 - total1) / total1 * 100:+.1f} % |')
    within = total2 <= 600 or a.lanes > 1          # the 600 MB target is one lane's graph
    print(f'\ngrowth < 5 % for every process: {"yes" if ok else "NO"}; total at the end '
          f'{total2:.0f} MB' + (f' (target <= 600 MB: {"yes" if total2 <= 600 else "NO"})'
                                if a.lanes == 1 else ' (no target for more lanes)'))
    sys.exit(0 if ok and within and p.returncode == 0 else 1)


if __name__ == '__main__':
    main()
