#!/usr/bin/env python3
"""Real-time factor and per-cycle latency of the lockstep node graph on Scenario 1.

Linear plant, 100 Hz control, Theorem 1 PFTC, --duration s simulated, --repeats rounds of one run
of each layout, taking turns:
  processes  launch.sh: seven processes (plant, actuators, sensors, controller, fault injector,
             recorder, viz bridge)
  composed   launch.sh --compose: plant, actuators, sensors and controller in one process
             (pftc-container, the paper's Unit 1), viz bridge and recorder in another (Unit 2),
             the fault injector
  composed3  launch.sh --compose --lanes 3: plant and actuators in one process, each of three
             lanes (sensors and controller) in one of its own, voted by the actuators
  loop       pftc-container with the four lockstep nodes alone (and the fault injector, which
             owns the scenario's faults): nothing records, nothing watches (the cost of the loop),
             every flight message tagged (flight_tags)
  untagged   the same loop with allow_unauthenticated: nothing tagged, nothing checked (the
             cost of the tags is loop - untagged)
From the plant node's own measurement: simulated s per wall s from the first control period to
the last (start-up and discovery excluded), the cycle latency (wall time from the plant
publishing a state to the actuators' stages for that period coming back through sensors,
controller and actuators), median and p99, and the CPU time of the plant's process per period
(its threads', from the first period to the last: in processes the plant alone; in composed
and the loop layouts the plant, actuators, sensors and controller together (and the injector);
in composed3 the plant and the actuators), a figure other jobs on the machine change far less
than the wall time. The last line compares loop and untagged (the tags' cost).

    .venv/bin/python bench/graph_bench.py [--repeats 3] [--duration 20] [--layout all]
"""
import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from ros_env import ros_env

ROOT = Path(__file__).resolve().parents[1]
PATTERN = re.compile(r'run: ([\d.]+) s simulated in ([\d.]+) s wall \(real-time factor ([\d.]+)\); '
                     r'cycle latency median ([\d.]+) ms, p99 ([\d.]+) ms over \d+ periods; '
                     r"this process's CPU ([\d.]+) ms per period")
LAYOUTS = ('processes', 'composed', 'composed3', 'loop', 'untagged')
LOOP_ONLY = """/**:
  ros__parameters:
{auth}
/**/plant:
  ros__parameters:
    wait_for_subscribers: 1
    duration: {duration}
/**/controller:
  ros__parameters:
    wait_for_subscribers: 1
"""


def run_launch(layout, duration):
    with tempfile.TemporaryDirectory() as tmp:          # a run writes only new files
        args = ['bash', str(ROOT / 'launch.sh'), '--duration', str(duration),
                '--out', str(Path(tmp) / 'run')]
        extra = {'composed': ['--compose'], 'composed3': ['--compose', '--lanes', '3']}
        out = subprocess.run(args + extra.get(layout, []), cwd=ROOT,
                             capture_output=True, text=True, timeout=900)
    logdir = re.search(r'logs: (\S+)', out.stdout)
    if out.returncode != 0 or not logdir:
        raise RuntimeError(f'launch.sh failed ({out.returncode}): {out.stderr[-500:]}')
    return (Path(logdir.group(1)) / ('unit1.log' if layout.startswith('composed') else
                                     'plant.log')).read_text()


def run_loop(duration, tagged=True):
    venv = ROOT / '.venv'
    env = ros_env('/tmp/pftc-graph-bench-log')
    from admire_sim_ros.fault_auth import write_key
    with tempfile.NamedTemporaryFile('w', suffix='.yaml') as f, \
            tempfile.TemporaryDirectory() as keys:
        key_file = str(Path(keys) / 'fault.key')        # the run's key, as launch.sh makes it
        write_key(key_file)
        auth = (f'    key_file: "{key_file}"' if tagged else
                '    allow_unauthenticated: true')
        f.write(LOOP_ONLY.format(duration=float(duration), auth=auth))
        f.flush()
        out = subprocess.run([str(venv / 'bin' / 'pftc-container'), 'plant', 'actuators', 'sensors',
                              'controller', 'fault_injector', '--ros-args', '--params-file',
                              'config/ros/graph.yaml',
                              '--params-file', f.name], cwd=ROOT, capture_output=True, text=True,
                             timeout=900, env=env)
    if out.returncode != 0:
        raise RuntimeError(f'pftc-container failed ({out.returncode}): {out.stderr[-500:]}')
    return out.stdout + out.stderr


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--duration', type=float, default=20.0)
    parser.add_argument('--layout', default='all',
                        help=f'all, or some of {", ".join(LAYOUTS)}, comma-separated')
    args = parser.parse_args()
    subprocess.run(['bash', str(ROOT / 'scripts' / 'bootstrap.sh')], check=True,
                   stdout=subprocess.DEVNULL)
    layouts = LAYOUTS if args.layout == 'all' else tuple(args.layout.split(','))
    if set(layouts) - set(LAYOUTS):
        parser.error(f'--layout: {args.layout!r}; accepted: all, or of {", ".join(LAYOUTS)}')
    results = {}
    # the layouts take turns, so that a slow minute of this (shared, noisy) machine falls on
    # all of them alike
    for i in range(args.repeats):
        for layout in layouts:
            try:
                log = (run_loop(args.duration, tagged=layout == 'loop')
                       if layout in ('loop', 'untagged') else run_launch(layout, args.duration))
            except RuntimeError as exc:
                print(f'{layout} run {i + 1}: {exc}')
                sys.exit(1)
            m = PATTERN.search(log)
            if not m:
                print(f'{layout} run {i + 1}: no timing line in the plant log')
                sys.exit(1)
            sim, wall, rtf, med, p99, cpu = (float(g) for g in m.groups())
            results.setdefault(layout, []).append((rtf, med, p99, cpu))
            print(f'{layout} run {i + 1}: {sim:.0f} s simulated in {wall:.2f} s wall = '
                  f'{rtf:.1f}x real time; cycle latency median {med:.3f} ms, p99 {p99:.3f} ms; '
                  f'CPU {cpu:.3f} ms per period (load average {os.getloadavg()[0]:.1f})',
                  flush=True)
    print('\n| layout | real-time factor, median (min-max) | cycle median (ms) | cycle p99 (ms) '
          '| CPU of the plant\'s process per period (ms), median (min-max) |')
    print('|---|---|---|---|---|')
    for layout, rows in results.items():
        rtf, med, p99, cpu = zip(*rows)
        print(f'| {layout} | {statistics.median(rtf):.1f}x ({min(rtf):.1f}-{max(rtf):.1f}) | '
              f'{statistics.median(med):.3f} | {statistics.median(p99):.3f} | '
              f'{statistics.median(cpu):.3f} ({min(cpu):.3f}-{max(cpu):.3f}) |')
    if 'loop' in results and 'untagged' in results:
        tagged, untagged = (statistics.median(r[3] for r in results[k])
                            for k in ('loop', 'untagged'))
        rtf_t, rtf_u = (statistics.median(r[0] for r in results[k]) for k in ('loop', 'untagged'))
        print(f'\nthe tags\' cost, loop against untagged: CPU per period {tagged:.3f} / '
              f'{untagged:.3f} ms (+{(tagged / untagged - 1) * 100:.0f} %); real-time factor '
              f'{rtf_t:.1f}x / {rtf_u:.1f}x ({(rtf_t / rtf_u - 1) * 100:+.0f} %)')


if __name__ == '__main__':
    main()
