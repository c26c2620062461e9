#!/usr/bin/env python3
"""Real-time factor and per-cycle latency of the lockstep node graph (separate processes).

Runs launch.sh on Scenario 1 (linear plant, 100 Hz control, Theorem 1 PFTC) --repeats times
and prints, from the plant node's own measurement: simulated s per wall s from the first
control period to the last (start-up and discovery excluded), and the cycle latency (wall time
from the plant publishing a state to the actuators' stages for that period coming back through
sensors, controller and actuators), median and p99. Target (issue): >= 20x real time.

    .venv/bin/python bench/graph_bench.py [--repeats 3] [--duration 20]
"""
import argparse
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PATTERN = re.compile(r'run: ([\d.]+) s simulated in ([\d.]+) s wall \(real-time factor ([\d.]+)\); '
                     r'cycle latency median ([\d.]+) ms, p99 ([\d.]+) ms')


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--duration', type=float, default=20.0)
    args = parser.parse_args()
    for i in range(args.repeats):
        out = subprocess.run(['bash', str(ROOT / 'launch.sh'), '--duration', str(args.duration),
                              '--record', '/tmp/pftc-graph-bench.npz'],
                             cwd=ROOT, capture_output=True, text=True, timeout=900)
        logdir = re.search(r'logs: (\S+)', out.stdout)
        if out.returncode != 0 or not logdir:
            print(f'run {i + 1}: launch.sh failed ({out.returncode}): {out.stderr[-500:]}')
            sys.exit(1)
        m = PATTERN.search((Path(logdir.group(1)) / 'plant.log').read_text())
        if not m:
            print(f'run {i + 1}: no timing line in the plant log')
            sys.exit(1)
        sim, wall, rtf, med, p99 = (float(g) for g in m.groups())
        print(f'run {i + 1}: {sim:.0f} s simulated in {wall:.2f} s wall = {rtf:.1f}x real time; '
              f'cycle latency median {med:.3f} ms, p99 {p99:.3f} ms')


if __name__ == '__main__':
    main()
