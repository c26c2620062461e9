#!/usr/bin/env python3
"""The recorder's bag, alone: what one telemetry message costs it (pftc_ros.sim.bag.BagWriter:
one MCAP record, one unbuffered write), and the bag's size per simulated second.

A Telemetry message as the plant sends it (pftc_interfaces, rclpy's serialisation), written
--messages times at 100 Hz of simulated time into a bag in a temporary folder; the median of
--repeats rounds; then the file's size and metadata.yaml's.

    .venv/bin/python bench/bag_bench.py [--messages 20000] [--repeats 5]
"""
import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from ros_env import ros_env


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--messages', type=int, default=20000)
    parser.add_argument('--repeats', type=int, default=5)
    args = parser.parse_args()
    # the message definitions are found through the ament index (the venv's prefix)
    os.environ.update(ros_env('/tmp/pftc-bag-bench-log'))
    from rclpy.serialization import serialize_message

    from pftc_interfaces.msg import Telemetry
    from pftc_ros.ros.flight_bag import TELEMETRY, read_msg, type_hash
    from pftc_ros.sim.bag import BagWriter, bag_files, message_definition
    raw = serialize_message(Telemetry())
    definition = message_definition(TELEMETRY, read_msg)
    per_message, size = [], 0
    for _ in range(args.repeats):
        with tempfile.TemporaryDirectory() as tmp:
            w = BagWriter(Path(tmp) / 'run_bag')
            channel = w.add_topic('/telemetry', TELEMETRY, definition, '', type_hash(TELEMETRY))
            t0 = time.perf_counter()
            for k in range(args.messages):
                w.write(channel, k * 10_000_000, raw)
            per_message.append((time.perf_counter() - t0) / args.messages)
            w.close()
            size = bag_files(w.folder)[0].stat().st_size
    us = [1e6 * p for p in per_message]
    seconds = args.messages / 100.0
    print(f'telemetry message: {len(raw)} bytes; one write to the bag {statistics.median(us):.1f} '
          f'us median ({min(us):.1f}-{max(us):.1f}), {args.repeats} rounds of {args.messages}')
    print(f'bag file: {size / 1e6:.2f} MB for {seconds:.0f} s of flight at 100 Hz '
          f'({size / seconds / 1e3:.1f} kB per simulated second)')


if __name__ == '__main__':
    main()
