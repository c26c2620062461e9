"""The execution of a fault campaign: its runs in chunks, each a task on Dask, each finished
chunk one Parquet file.

The runs are cut into chunks of `chunk_size` samples (`plan`: fixed by the campaign file, not by
the workers), each a task on a Dask cluster (a local one with `workers` processes by default,
or the one at `scheduler`) that draws its samples (pftc_ros.campaign.sampling), flies every
controller on them as one vectorised batch per plant and integration path (pftc_ros.sim.simulate:
the exact discrete-time path on the linear plant with constant F, RK4 on the 6-DOF (a compiled
call per period, pftc_ros.sim.sixdof_kernels; engine) and for time-varying F), scores them while
they fly (pftc_ros.campaign.scoring), judges them against the certificates
(pftc_ros.campaign.coverage) and returns its rows; the client writes each finished chunk as one
Parquet file (atomically, pftc_ros.campaign.chunks), so an interrupted campaign loses only the
chunks in flight and a resume runs only the missing ones. `replay` flies one run again, alone,
with its full time history. The command line is pftc_ros.cli.campaign.
"""
from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from admire_sim_ros.aircraft.linear_model import LinearAircraft, Uncertainty, load_linear_model, load_model
from admire_sim_ros.files import output_problem
from pftc_ros.campaign.chunks import audit, write_chunk
from pftc_ros.campaign.coverage import Claim, coverage, linear_certificate, load_claims, uncertified_axes
from pftc_ros.campaign.sampling import Draw, actuator_sets, draw_sample, parse_draw
from pftc_ros.campaign.scoring import Scorer
from pftc_ros.campaign.spec import Campaign, CampaignError
from pftc_ros.sim.simulate import Recorder, Run, run_batch

# --- chunks and tasks -----------------------------------------------------------------------

@dataclass(frozen=True)
class Task:
    """One chunk: samples [first, last) for every controller (each sample drawn once; every
    controller's runs in one batch per plant and integration path)."""

    id: str
    first: int
    last: int

    @property
    def samples(self) -> int:
        """How many samples the chunk holds."""
        return self.last - self.first


def plan(c: Campaign) -> list:
    """The chunks (a pure function of the file: not of the workers)."""
    return [Task(f'samples_{i:08d}', i, min(i + c.chunk_size, c.samples))
            for i in range(0, c.samples, c.chunk_size)]


@dataclass
class Context:
    """What a task needs besides its chunk (sent to the workers once)."""

    campaign: Campaign
    claims: list
    plants: dict                 # 'linear' / 'sixdof' / 'sixdof_pftc' -> plant object
    sets: list                   # the admissible actuator sets faults are drawn on
    #: the 6-DOF's RK4 (pftc_ros.sim.simulate.ENGINES): 'auto' the compiled kernels
    #: (pftc_ros.sim.sixdof_kernels), 'numpy' the numpy model step by step
    engine: str = 'auto'
    #: the 6-DOF's (A_12, B_12) at trim (sideslip_holdable), where the 6-DOF flies
    linearisation: tuple | None = None


def make_context(c: Campaign, model, need_sixdof: bool | None = None,
                 engine: str = 'auto') -> Context:
    """The Context of a campaign: its claims, its plants (the 6-DOF's where it is drawn, or
    need_sixdof) and the actuator sets of the linear model `model`; engine: Context.engine."""
    design = load_model(c.design_model_path) if c.design_model_path else None
    claims = load_claims(c, model, design)
    U = None
    if 'matrices' in c.uncertainty:
        m = c.uncertainty['matrices']
        U = Uncertainty(np.array(m['D']), np.array(m['E1']), np.array(m['E2']))
    plants = {'linear': LinearAircraft(model, U)}
    if need_sixdof is None:
        need_sixdof = 'sixdof' in c.plant.values
    lin = None
    if need_sixdof:
        from admire_sim_ros.aircraft.sixdof import SixDofAdmire, SixDofAircraft
        from pftc_ros.synthesis.sixdof_loop import sixdof_plant
        aero = SixDofAdmire(c.aero_path)
        plants['sixdof'] = SixDofAircraft(aero, uncertainty=U)
        if any(cl.sixdof for cl in claims):
            plants['sixdof_pftc'] = sixdof_plant(aero, plants['sixdof'].trim, U)
        lin = aero.linearise(plants['sixdof'].trim)
    return Context(c, claims, plants, actuator_sets(model, c.faults['max_failed']), engine,
                   lin)



def run_samples(ctx: Context, draws, scenarios, controllers=None) -> list:
    """Simulate and score the given samples for every controller (or those listed by index):
    rows, one dict per run, in controller then sample order."""
    from threadpoolctl import threadpool_limits
    c = ctx.campaign
    chosen = [ci for ci in range(len(ctx.claims)) if controllers is None or ci in controllers]
    # one batch per plant and path (the linear plant with a time-varying F flies RK4, with a
    # constant one the exact path), every controller's runs in it, each controller's together
    # (the control law then takes one matrix product per controller)
    # a 6-DOF PFTC flies its own batch (its loop structure, no anti-windup, the plant measuring
    # its design model's states); the batches of a chunk draw each sample's gusts once
    batches = {}
    for d, scen in zip(draws, scenarios):
        tv = d.uncertainty == 'time_varying'
        for ci in chosen:
            six = ctx.claims[ci].sixdof
            key = ('sixdof_pftc' if six else d.plant, tv, ci if six else -1)
            batches.setdefault(key, []).append((ci, d, scen))
    by_run, hull = {}, {}
    holdable, gusts = {}, {}
    for (plant, _, _), members in _parts(batches):
        claims = [ctx.claims[ci] for ci, _, _ in members]
        runs = [_run(cl, d, scen) for cl, (_, d, scen) in zip(claims, members)]
        scorer = Scorer(claims, c.band, c.return_within, ctx.linearisation, holdable)
        with threadpool_limits(limits=1, user_api='blas'):
            method = run_batch(ctx.plants[plant], runs, scorer, method='auto',
                               engine=ctx.engine, gust_cache=gusts)
        engine = _engine_used(ctx, plant, runs, method)
        for cl, (ci, d, scen), score in zip(claims, members, scorer.rows()):
            by_run[ci, d.index] = _row(cl, d, scen, score, method, hull, engine,
                                       'sixdof' in c.plant.values)
    return [by_run[ci, d.index] for ci in chosen for d in draws]


#: the most runs a 6-DOF batch flies at once. A run's state and its per-period inputs (gusts,
#: sensor errors) in the compiled kernel take a few kB; in batches of 500 they stay in a
#: core's caches, in batches of 5,000 two workers side by side contend for the shared cache
#: and memory and each runs at about half its speed (bench/campaign_bench.py line (d): 11,400
#: runs/min after the cluster's start-up with chunks of 5,000 runs, 21,900 with 500).
SIXDOF_BATCH = 500


def _parts(batches: dict):
    """(key, members) of each batch to fly, its members in controller order; a 6-DOF batch
    cut into parts of at most SIXDOF_BATCH runs. Each run flies on its own in a batch, so a
    cut changes a row by rounding only (the compiled kernels' vectorised sums depend on where
    a run sits in its batch: 1e-11 relative at most on sixdof.yaml's figures)."""
    for key, members in batches.items():
        members.sort(key=lambda m: (m[0], m[2].realisations[0].name if m[2].realisations else ''))
        size = SIXDOF_BATCH if key[0] != 'linear' else len(members)
        for i in range(0, len(members), size):
            yield key, members[i:i + size]


def _run(claim: Claim, d: Draw, scen) -> Run:
    """The Run of one controller on one sample: a 6-DOF PFTC with its loop structure and
    without anti-windup (as sixdof_loop.sixdof_runs builds it)."""
    real = scen.realisations[0] if scen.realisations else None
    if claim.sixdof:
        from pftc_ros.synthesis.sixdof_loop import ANTI_WINDUP
        return Run(f'{claim.name}:{d.index}', scen.with_changes(anti_windup=ANTI_WINDUP),
                   claim.K, real, structure=claim.structure)
    return Run(f'{claim.name}:{d.index}', scen, claim.K, real)


def _engine_used(ctx: Context, plant: str, runs, method: str) -> str:
    """How a batch flew: 'exact' (the linear ZOH path), 'rk4' (numpy), 'compiled' (the
    6-DOF's kernels, pftc_ros.sim.sixdof_kernels: run_batch takes it where it applies)."""
    if method == 'exact':
        return 'exact'
    if ctx.engine != 'numpy':
        from pftc_ros.sim import sixdof_kernels
        if sixdof_kernels.applies(ctx.plants[plant], runs) is None:
            return 'compiled'
    return 'rk4'


#: the 6-DOF criteria's columns of a run not flown on the 6-DOF (in a campaign that flies both)
_NO_CRITERIA = {'alpha_return_s': math.nan, 'beta_return_s': math.nan, 'beta_holdable': False,
                'peak_beta_after_fault': math.nan, 'peak_phi': math.nan,
                'saturated_working': False, 'crit_alpha': False, 'crit_beta': False,
                'crit_phi': False, 'crit_no_saturation': False, 'crit_in_domain': False,
                'criteria_met': False, 'criteria_failed': 'not flown on the 6-DOF'}


def _row(claim, d: Draw, scen, score, method, hull, engine='', criteria=False) -> dict:
    covered, reason = coverage(claim, d.plant, scen.faults, d.uncertainty, score['saturated'],
                               hull)
    lin_cert, lin_reason = linear_certificate(claim, scen.faults, d.uncertainty, hull)
    axes = uncertified_axes(d)
    ratio = score['peak_z'] / (claim.gamma * score['ref_peak']) if score['ref_peak'] > 0 \
        else math.nan
    row = {'controller': claim.name, 'sample': d.index, 'plant': d.plant, 'method': method,
           'engine': engine, 'design': '6-DOF PFTC' if claim.sixdof else '5-state',
           'fault_class': d.fault_class, 'n_faults': len(d.scenario['faults']),
           'faults': describe_faults(d.scenario['faults']),
           'first_onset': min((f['start'] for f in d.scenario['faults']), default=math.nan),
           'uncertainty': d.uncertainty, 'F': d.F_label, 'manoeuvre': d.manoeuvre,
           'turbulence': d.turbulence, 'turbulence_seed': d.turbulence_seed, 'gust': d.gust,
           'gust_amplitude': d.gust_amplitude, 'noise_scale': d.noise_scale,
           'bias_scale': d.bias_scale, 'delay_steps': d.delay_steps}
    if criteria:
        row.update(_NO_CRITERIA)
    row.update(score)
    met = row.get('criteria_met', score['survived'])
    row.update({'gamma': claim.gamma, 'peak_ratio': ratio, 'covered': covered,
                'coverage': reason,
                'defect': bool(covered and (not score['in_domain'] or ratio > 1.0)),
                'linear_certificate': lin_cert, 'linear_reason': lin_reason,
                'uncertified_axes': axes,
                # where the linear certificate and the nonlinear flight disagree: a fault
                # case it covers, failing the 6-DOF criteria on the 6-DOF
                'disagreement': bool(d.plant == 'sixdof' and lin_cert == 'covered' and
                                     not met)})
    return row


def run_chunk(task: Task, ctx: Context) -> list:
    """One chunk: draw its samples, simulate and score them for every controller (what a
    worker does); the rows."""
    c = ctx.campaign
    draws = [draw_sample(c, i, ctx.sets) for i in range(task.first, task.last)]
    return run_samples(ctx, draws, [parse_draw(c, d) for d in draws])


def describe_faults(faults) -> str:
    """A drawn sample's fault specs as the rows print them, e.g. 'RC+LOE outage at 10.45 s;
    RC stuck at 7.55 s for 1.62 s' ('none' without faults)."""
    parts = []
    for f in faults:
        acts = f['actuators'] if isinstance(f['actuators'], str) else '+'.join(f['actuators'])
        v = f' {f["value"]:.2f}' if 'value' in f else \
            (f' {f["value_deg"]:.1f} deg' if 'value_deg' in f else '')
        d = f' for {f["duration"]:.2f} s' if 'duration' in f else ''
        parts.append(f'{acts} {f["type"]}{v} at {f["start"]:.2f} s{d}')
    return '; '.join(parts) if parts else 'none'


# --- results on disk ------------------------------------------------------------------------

def chunk_table(task: Task, ctx: Context):
    """run_chunk's rows as an Arrow table: what a worker sends back (columns pickle an order
    of magnitude smaller and faster than a list of dicts, and the conversion runs on the
    worker, not on the process that writes every chunk)."""
    import pyarrow as pa
    return pa.Table.from_pylist(run_chunk(task, ctx))


# --- execution ------------------------------------------------------------------------------

class AllocatorSettings:
    """A Dask worker plugin giving every worker, local or remote, the glibc allocator settings
    of ALLOCATOR (mallopt at the worker's start; Dask's own MALLOC_TRIM_THRESHOLD_ switches off
    glibc's adaptive mmap threshold, see _client)."""

    name = 'pftc-allocator'

    def setup(self, worker=None):
        """The allocator settings, in the worker's process (Dask's WorkerPlugin.setup)."""
        import ctypes
        try:
            libc = ctypes.CDLL('libc.so.6')
        except OSError:                     # not glibc: nothing to set
            return
        for option, value in ALLOCATOR.values():
            libc.mallopt(option, value)


#: glibc mallopt options (M_TRIM_THRESHOLD -1, M_MMAP_THRESHOLD -3) and the values the workers
#: run with, by their environment-variable names.
ALLOCATOR = {'MALLOC_TRIM_THRESHOLD_': (-1, 1 << 30), 'MALLOC_MMAP_THRESHOLD_': (-3, 1 << 26)}


def _register_allocator(client):
    from distributed.diagnostics.plugin import WorkerPlugin
    plugin = type('PftcAllocator', (AllocatorSettings, WorkerPlugin), {})()
    client.register_plugin(plugin)


def _client(scheduler, workers):
    import logging

    from distributed import Client, LocalCluster
    if scheduler:
        client = Client(scheduler)
        _register_allocator(client)
        return client, None
    # glibc's allocator in the workers: Dask sets MALLOC_TRIM_THRESHOLD_ to 64 KiB, which also
    # switches off glibc's adaptive mmap threshold, so every array above 128 KiB - a batch's
    # per-period arrays - was mapped and unmapped again each time, page faults and all: chunks
    # took 1.3-1.4x as long as in one process (bench/campaign_bench.py, (b): 60,000 against
    # 80,000-84,000 runs per minute with the thresholds below). The workers live for one
    # campaign; keeping up to 1 GiB of freed memory for reuse costs nothing here.
    import dask
    environ = dict(dask.config.get('distributed.nanny.pre-spawn-environ'),
                   **{k: v for k, (_, v) in ALLOCATOR.items()})
    with dask.config.set({'distributed.nanny.pre-spawn-environ': environ}):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR)
    client = Client(cluster)
    # every worker registered before the context is broadcast to them (the scheduler sends a
    # chunk where its context already is, so a worker that registered later would be passed
    # over)
    client.wait_for_workers(workers, timeout=120)
    _register_allocator(client)
    return client, cluster


def _clear_previous(out_dir: Path, chunk_dir: Path):
    """A fresh run's start: the previous run's chunks, temporary files and summary go, once the
    cluster has answered (a failed start leaves the previous results as they were)."""
    for p in list(chunk_dir.glob('*.parquet')) + list(chunk_dir.glob('*.tmp')):
        p.unlink()
    (out_dir / 'summary.md').unlink(missing_ok=True)


def _check_resumable(c: Campaign, out_dir: Path):
    manifest = out_dir / 'manifest.json'
    if manifest.exists():
        old = json.loads(manifest.read_text()).get('fingerprint')
        if old != c.fingerprint:
            raise CampaignError(f'{out_dir}: holds the results of another campaign (its file, '
                                f'model or gains files changed); run without --resume to '
                                f'start afresh')


def execute(c: Campaign, out_dir: Path, *, scheduler=None, workers=None, resume=False,
            progress=True, direct=False, engine: str = 'auto') -> dict:
    """Run the campaign's missing chunks; returns {'runs', 'ran', 'wall_s', 'start_s',
    'tasks', 'set_aside'} (start_s: of wall_s, the seconds spent bringing the cluster up;
    set_aside: the chunk files a resume moved out of the way, chunks.SetAside).
    direct=True runs the chunks in this process (no Dask): the batch simulator alone.
    engine: the 6-DOF's (Context.engine)."""
    problem = output_problem(out_dir, folder=True)
    if problem:                           # before any run: a folder that cannot be written
        raise CampaignError(f'--output-dir: {problem}')
    model = load_linear_model(c.model_path)
    tasks = plan(c)
    ctx = make_context(c, model, engine=engine)
    per_sample = len(ctx.claims)
    chunk_dir = out_dir / 'chunks'
    chunk_dir.mkdir(parents=True, exist_ok=True)
    done, aside = set(), []
    if resume:
        _check_resumable(c, out_dir)
        done, aside = audit(chunk_dir, c.fingerprint, {t.id: (t.first, t.last) for t in tasks},
                            per_sample)
    total = c.samples * per_sample
    todo = [t for t in tasks if t.id not in done]
    t0 = time.perf_counter()
    client = cluster = None
    if todo and not direct:
        client, cluster = _client(scheduler, workers or os.cpu_count() or 1)
    try:
        if not resume:
            _clear_previous(out_dir, chunk_dir)
        else:                 # the half-written chunks of the stopped run (replaced_whole's)
            for p in chunk_dir.glob('*.tmp'):
                p.unlink(missing_ok=True)
        (out_dir / 'manifest.json').write_text(json.dumps(
            {'campaign': str(c.path), 'fingerprint': c.fingerprint, 'tasks': len(tasks),
             'runs': total}, indent=1) + '\n')
        ran, start_s = _run_tasks(c, ctx, todo, chunk_dir, client, total, per_sample, progress, t0)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    return {'runs': total, 'ran': ran, 'wall_s': time.perf_counter() - t0, 'start_s': start_s,
            'tasks': len(tasks), 'set_aside': aside}


def _run_tasks(c, ctx, todo, chunk_dir, client, total, per_sample, progress, t0):
    """The chunks of `todo`, in this process (client None) or on the cluster, each written as
    it finishes; returns (rows written, seconds before the first task was submitted)."""
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=total, initial=total - sum(t.samples for t in todo) * per_sample,
                   unit='run', desc=f'campaign {c.name}', smoothing=0.05, dynamic_ncols=True)
    ran, start_s = 0, 0.0

    def finished(t, table):
        nonlocal ran
        write_chunk(chunk_dir / f'{t.id}.parquet', table, c.fingerprint, t.id, t.first, t.last)
        ran += table.num_rows
        if bar is not None:
            bar.update(table.num_rows)

    try:
        if client is None:
            for t in todo:
                finished(t, chunk_table(t, ctx))
        else:
            from distributed import as_completed
            ctx_f = client.scatter(ctx, broadcast=True)
            start_s = time.perf_counter() - t0
            futures = {client.submit(chunk_table, t, ctx_f, key=f'{t.id}-{c.fingerprint[7:19]}',
                                     pure=False): t for t in todo}
            for fut in as_completed(futures):
                finished(futures[fut], fut.result())
    finally:
        if bar is not None:
            bar.close()
    return ran, start_s


def replay(c: Campaign, controller: str, sample: int, ctx: Context | None = None):
    """One run of the campaign again, alone, with its full time history:
    (Result, row, draw, claim)."""
    ctx = ctx or make_context(c, load_linear_model(c.model_path))
    names = [cl.name for cl in ctx.claims]
    if controller not in names:
        raise CampaignError(f'--replay: no controller {controller!r} in {c.path}; accepted: '
                            f'{", ".join(names)}')
    if not 0 <= sample < c.samples:
        raise CampaignError(f'--replay: sample must be in [0, {c.samples - 1}], got {sample}')
    d = draw_sample(c, sample, ctx.sets)
    scen = parse_draw(c, d)
    ci = names.index(controller)
    row = run_samples(ctx, [d], [scen], controllers=(ci,))[0]
    claim = ctx.claims[ci]
    rec = Recorder()
    run_batch(ctx.plants['sixdof_pftc' if claim.sixdof else d.plant], [_run(claim, d, scen)],
              rec, method='auto', engine=ctx.engine)
    return rec.results[0], row, d, claim
