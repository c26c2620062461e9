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
      path): the simulator without scoring (one controller, one batch), the campaign direct and
      on the cluster: target >= 100,000 runs per minute;
  (d) the 6-DOF: the campaign on the nonlinear plant (RK4) on the cluster, --sixdof-samples
      samples through the compiled kernels (pftc_ros.sim.sixdof_kernels: target >= 20,000 runs per
      minute), and beside it --sixdof-numpy-samples samples through the numpy model; then the
      compiled path directly in one process on --sixdof-direct-samples samples, with its CPU
      time (runs per CPU-minute: what one core gives, whatever else the machine runs).

    .venv/bin/python bench/campaign_bench.py [--samples 2000] [--workers 2] [--sixdof-samples 2000]
                                             [--sixdof-numpy-samples 40] [--sixdof-direct-samples 200]
                                             [--sixdof-only]
"""
import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / 'admire_sim_ros'), str(ROOT / 'pftc_ros')]

from admire_sim_ros.aircraft.linear_model import load_linear_model  # noqa: E402
from pftc_ros.campaign import execute as cp  # noqa: E402
from pftc_ros.campaign.sampling import draw_sample, parse_draw  # noqa: E402
from pftc_ros.campaign.spec import Spec, load_campaign  # noqa: E402


def direct(c):
    """The chunks in this process: (runs, wall seconds, CPU seconds)."""
    ctx = cp.make_context(c, load_linear_model(c.model_path))
    t0, c0 = time.perf_counter(), time.process_time()
    runs = sum(len(cp.run_chunk(t, ctx)) for t in cp.plan(c))
    return runs, time.perf_counter() - t0, time.process_time() - c0


class Null:
    """An observer that keeps nothing: the simulator alone."""

    def start(self, *args):
        pass

    def sample(self, k, s):
        pass

    def stopped(self, *args):
        pass


def simulator_alone(c):
    """The exact path without scoring: every sample of one controller as one batch."""
    from threadpoolctl import threadpool_limits

    from pftc_ros.sim.simulate import Run, run_batch
    ctx = cp.make_context(c, load_linear_model(c.model_path))
    claim = ctx.claims[0]
    draws = [draw_sample(c, i, ctx.sets) for i in range(c.samples)]
    runs = []
    for d in draws:
        scen = parse_draw(c, d)
        runs.append(Run(str(d.index), scen, claim.K,
                        scen.realisations[0] if scen.realisations else None))
    runs.sort(key=lambda r: r.realisation.name if r.realisation else '')
    t0, c0 = time.perf_counter(), time.process_time()
    with threadpool_limits(limits=1, user_api='blas'):
        method = run_batch(ctx.plants['linear'], runs, Null(), method='exact')
    assert method == 'exact'
    return len(runs), time.perf_counter() - t0, time.process_time() - c0


def on_cluster(c, workers, engine='auto'):
    """(runs, wall s including the cluster's start-up, and that start-up in s)."""
    with tempfile.TemporaryDirectory() as tmp:
        stats = cp.execute(c, Path(tmp) / 'out', workers=workers, progress=False, engine=engine)
    return stats['ran'], stats['wall_s'], stats['start_s']


def cluster_line(label, runs, seconds, start):
    rate = line(label, runs, seconds)
    print(f'    of which {start:.1f} s bringing the cluster up; after it: '
          f'{runs / (seconds - start) * 60:,.0f} runs/min', flush=True)
    return rate


def line(label, runs, seconds, cpu=None):
    extra = '' if cpu is None else f' (CPU {cpu:.1f} s: {runs / cpu * 60:,.0f} runs per CPU-minute)'
    print(f'{label}: {runs} runs in {seconds:.1f} s = {runs / seconds * 60:,.0f} runs/min{extra}',
          flush=True)
    return runs / seconds * 60


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--config', type=Path,
                        default=ROOT / 'config' / 'campaigns' / 'faults.yaml')
    parser.add_argument('--samples', type=int, default=2000)
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--sixdof-samples', type=int, default=2000)
    parser.add_argument('--sixdof-numpy-samples', type=int, default=40)
    parser.add_argument('--sixdof-direct-samples', type=int, default=200)
    parser.add_argument('--sixdof-only', action='store_true', help='line (d) alone')
    args = parser.parse_args()
    base = load_campaign(args.config)
    c = dataclasses.replace(base, samples=args.samples)
    n = len(c.controllers)
    print(f'campaign {args.config.name}: {args.samples} samples x {n} controllers, '
          f'{c.run["duration"]:g} s each, chunks of {c.chunk_size} samples')
    if not args.sixdof_only:
        a = line('(a) direct batch simulator, one process', *direct(c))
        b = cluster_line(f'(b) campaign, local cluster of {args.workers}',
                         *on_cluster(c, args.workers))
        print(f'    campaign / direct = {b / a:.2f} ({b / a / args.workers:.2f} per worker)')

        kind = Spec('choice', ('none', 'constant'), (2, 1))
        exact = dataclasses.replace(c, uncertainty=dict(c.uncertainty, kind=kind))
        line('(c) exact path only, simulator alone (no scoring), one batch, one process',
             *simulator_alone(exact))
        line('(c) exact path only, direct, one process', *direct(exact))
        cluster_line(f'(c) exact path only, local cluster of {args.workers}',
                     *on_cluster(exact, args.workers))

    def sixdof(samples):
        return dataclasses.replace(c, samples=samples, plant=Spec('const', ('sixdof',)),
                                   chunk_size=max(1, -(-samples // args.workers)))
    if args.sixdof_samples:
        cluster_line(f'(d) 6-DOF (RK4), compiled kernels, local cluster of {args.workers}',
                     *on_cluster(sixdof(args.sixdof_samples), args.workers))
    if args.sixdof_numpy_samples:
        cluster_line(f'(d) 6-DOF (RK4), numpy, local cluster of {args.workers}',
                     *on_cluster(sixdof(args.sixdof_numpy_samples), args.workers, 'numpy'))
    if args.sixdof_direct_samples:
        line('(d) 6-DOF (RK4), compiled kernels, direct, one process',
             *direct(dataclasses.replace(sixdof(args.sixdof_direct_samples),
                                         chunk_size=args.sixdof_direct_samples)))


if __name__ == '__main__':
    main()
