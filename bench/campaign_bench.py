#!/usr/bin/env python3
"""Fault-campaign speed, in twenty-second runs per minute, on this machine.

Prints:
  (a) the direct batch simulator: the campaign's chunks run one after the other in this process
      (draw, simulate, score; no Dask, no Parquet), on the default campaign
      (config/campaigns/faults.yaml: linear ADMIRE, 10 % of the runs with a time-varying F on
      RK4, the rest on the exact discrete-time path);
  (b) the same runs as a campaign on the local Dask cluster (--workers processes, Parquet per
      chunk): target within 10 % of (a) per worker;
  (c) the exact path alone: the same campaign without time-varying F (every run on the exact
      path), direct and on the cluster: target >= 100,000 runs per minute;
  (d) the 6-DOF: the campaign on the nonlinear plant (RK4), --sixdof-samples samples.

    .venv/bin/python bench/campaign_bench.py [--samples 2000] [--workers 2] [--sixdof-samples 40]
"""
import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / 'admire_sim_ros'), str(ROOT / 'pftc_ros')]

from admire_sim_ros.linear_model import load_linear_model  # noqa: E402
from pftc_ros import campaign as cp  # noqa: E402


def direct(c):
    """The chunks in this process: (runs, seconds)."""
    ctx = cp.make_context(c, load_linear_model(c.model_path))
    t0 = time.perf_counter()
    runs = sum(len(cp.run_chunk(t, ctx)) for t in cp.plan(c))
    return runs, time.perf_counter() - t0


def on_cluster(c, workers):
    with tempfile.TemporaryDirectory() as tmp:
        stats = cp.execute(c, Path(tmp) / 'out', workers=workers, progress=False)
    return stats['ran'], stats['wall_s']


def line(label, runs, seconds, extra=''):
    print(f'{label}: {runs} runs in {seconds:.1f} s = {runs / seconds * 60:,.0f} runs/min{extra}',
          flush=True)
    return runs / seconds * 60


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--config', type=Path, default=ROOT / 'config' / 'campaigns' / 'faults.yaml')
    parser.add_argument('--samples', type=int, default=2000)
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--sixdof-samples', type=int, default=40)
    args = parser.parse_args()
    base = cp.load_campaign(args.config)
    c = cp._replace(base, samples=args.samples)
    n = len(c.controllers)
    print(f'campaign {args.config.name}: {args.samples} samples x {n} controllers, '
          f'{c.run["duration"]:g} s each, chunks of {c.chunk_size} samples')
    a = line('(a) direct batch simulator, one process', *direct(c))
    b = line(f'(b) campaign, local cluster of {args.workers}', *on_cluster(c, args.workers))
    print(f'    campaign / direct = {b / a:.2f} ({b / a / args.workers:.2f} per worker)')

    kind = cp.Spec('choice', ('none', 'constant'), (2, 1))
    exact = cp._replace(c, uncertainty=dict(c.uncertainty, kind=kind))
    line('(c) exact path only, direct, one process', *direct(exact))
    line(f'(c) exact path only, local cluster of {args.workers}',
         *on_cluster(exact, args.workers))

    six = cp._replace(c, samples=args.sixdof_samples, plant=cp.Spec('const', ('sixdof',)),
                      chunk_size=max(1, -(-args.sixdof_samples // args.workers)))
    runs, sec = on_cluster(six, args.workers)
    line(f'(d) 6-DOF (RK4), local cluster of {args.workers}', runs, sec)


if __name__ == '__main__':
    main()
