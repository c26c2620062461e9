#!/usr/bin/env python3
"""The fault injector under load: what a burst costs and what the book costs.

  book    the ROS-free book (fault_injector_ros.registry) holding 1,000 faults (spread over the
          six actuators, none ended): the time of one request through it (validation, pruning,
          the conflict check against the faults held on the actuators named), half of the
          requests conflicting and half fitting (those cleared again), median and p99.
  burst   a fault-injector process (its own domain, audit log to a temporary file) and a client
          in this process that sends --burst requests at once (call_async in a loop, no waiting
          in between; nine in ten valid, one in ten malformed; its queue 4,096 deep), then spins
          until every one is answered or 60 s pass: requests answered, requests/s answered,
          accepted / refused, audit lines written. --repeats bursts, the book cleared in between.

    .venv/bin/python bench/injector_bench.py [--burst 1000] [--repeats 3] [--held 1000]
"""
import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ros_env import ros_env

NAMES = ['rc', 'lc', 'roe', 'rie', 'lie', 'loe']


def bench_book(held: int, requests: int = 2000):
    from fault_injector_ros.registry import FaultRegistry
    reg = FaultRegistry(math.radians(25))
    for i in range(held):
        r = reg.inject([NAMES[i % 6]], 'outage', 0.0, False, 10.0 + i // 6, 0.5, now=0.0)
        assert r.ok, r.message
    times, outcomes = [], [0, 0]
    slots = held // 6
    for j in range(requests):
        start = 10.0 + (j % slots) + (0.2 if j % 2 else 0.6)   # odd: overlaps a held fault
        t0 = time.perf_counter()
        r = reg.inject([NAMES[j % 6]], 'stuck', 0.0, False, start, 0.3, now=0.0)
        times.append(time.perf_counter() - t0)
        outcomes[r.ok] += 1
        if r.ok:
            reg.clear(list(r.ids), now=0.0)
    times.sort()
    assert len(reg.faults) == held
    print(f'book, {held} faults held: one request {statistics.median(times) * 1e6:.1f} us median, '
          f'{times[int(0.99 * len(times))] * 1e6:.1f} us p99, {times[-1] * 1e6:.1f} us max over '
          f'{requests} requests ({outcomes[1]} fitting, {outcomes[0]} conflicting)')


def bench_burst(burst: int, repeats: int):
    env = ros_env('/tmp/pftc-injector-bench-log')
    os.environ.update(env)          # this process's node in the injector's domain, as it runs
    venv = Path(sys.executable).parent
    audit = Path(tempfile.mkdtemp()) / 'audit.log'
    proc = subprocess.Popen([str(venv / 'fault-injector'), '--ros-args', '-p', 'claim_wait:=0.0',
                             '-p', 'allow_unauthenticated:=true',
                             '-p', f'audit_file:={audit}'], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from pftc_interfaces.srv import ClearFaults, InjectFault
    rclpy.init()
    try:
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        node = rclpy.create_node('injector_bench')
        # a client that sends a burst needs a queue as deep as the burst for the answers
        # (with the default depth of 10, answers that arrive together overwrite each other)
        qos = QoSProfile(depth=4096, reliability=ReliabilityPolicy.RELIABLE)
        inject = node.create_client(InjectFault, 'inject_fault', qos_profile=qos)
        clear = node.create_client(ClearFaults, 'clear_faults')
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        if not (inject.wait_for_service(timeout_sec=30) and clear.wait_for_service(timeout_sec=30)):
            raise RuntimeError('no fault-injector service')
        for rep in range(repeats):
            lines_before = len(audit.read_text().splitlines()) if audit.exists() else 0
            requests = []
            for i in range(burst):
                if i % 10 == 9:
                    requests.append(InjectFault.Request(actuators=['x' * 100], type='outage',
                                                        start_time=1.0, duration=1.0))
                else:
                    requests.append(InjectFault.Request(
                        actuators=[NAMES[i % 6]], type='outage', duration=0.05,
                        start_time=1.0 + 0.1 * (i // 6)))
            t0 = time.perf_counter()
            futures = [inject.call_async(r) for r in requests]
            t_sent = time.perf_counter() - t0
            while not all(f.done() for f in futures) and time.perf_counter() - t0 < 60:
                ex.spin_once(timeout_sec=0.01)
            wall = time.perf_counter() - t0
            done = [f.result() for f in futures if f.done()]
            accepted = sum(r.success for r in done)
            time.sleep(0.2)                     # the audit file is flushed per line
            lines = len(audit.read_text().splitlines()) - lines_before
            print(f'burst {rep + 1}: {len(done)} of {burst} answered in {wall:.2f} s '
                  f'({len(done) / wall:.0f} requests/s answered; sent in {t_sent:.2f} s), '
                  f'{accepted} accepted, {len(done) - accepted} refused, {lines} audit lines')
            f = clear.call_async(ClearFaults.Request(all=True))
            while not f.done():
                ex.spin_once(timeout_sec=0.01)
        ex.remove_node(node)
        node.destroy_node()
        ex.shutdown()
    finally:
        rclpy.try_shutdown()
        proc.terminate()
        proc.wait(timeout=10)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--burst', type=int, default=1000)
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--held', type=int, default=1000)
    args = parser.parse_args()
    bench_book(args.held)
    bench_burst(args.burst, args.repeats)


if __name__ == '__main__':
    main()
