#!/usr/bin/env python3
"""What the viz bridge's rerun logging (viz_bridge_ros.flight_log) costs per control period.

Logs --periods periods of a flight as the bridge does for each period's messages (state,
reference, commands, positions with the 3-D view at 20 Hz, fault state) into an .rrd file,
closes it, and prints microseconds per period, best of --repeats.

    .venv/bin/python bench/flight_log_bench.py [--periods 2000] [--repeats 3]
"""
import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--periods', type=int, default=2000)
    parser.add_argument('--repeats', type=int, default=3)
    args = parser.parse_args()
    from viz_bridge_ros.flight_log import FlightLog
    best = math.inf
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            log = FlightLog(Path(tmp) / f'bench{r}.rrd')
            t0 = time.perf_counter()
            for k in range(args.periods):
                t = k * 0.01
                y = np.array([math.radians(5.0) * min(t, 1.0), 0.0, 0.0, 0.0, 0.0])
                u = np.radians([5.0, -5.0, 2.0, 2.0, 2.0, 2.0]) * math.sin(t)
                failed = np.array([False, False, t >= 10.0, t >= 10.0, t >= 10.0, t >= 10.0])
                log.outputs(t, y, None, alpha_abs=0.065)
                log.reference(t, (math.radians(5.0), 0.0))
                log.commands(t, u)
                log.positions(t, u, failed)
                log.faults(t, np.where(failed, 0.0, 1.0), [False] * 6, [False] * 6, 5.0)
            log.close()
            best = min(best, (time.perf_counter() - t0) / args.periods * 1e6)
    print(f'flight log: {best:.0f} us per control period (best of {args.repeats} x '
          f'{args.periods} periods, closing the recording included)')


if __name__ == '__main__':
    main()
