"""Fault campaigns: the exact discrete-time path against RK4, the campaign file's validation,
what a certificate covers, reproducible draws, and a campaign killed midway and resumed to the
same rows as one run without interruption."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from admire_sim_ros.actuators import validate_fault
from admire_sim_ros.aircraft.linear_model import LinearAircraft
from admire_sim_ros.scenario import load_scenario, parse_scenario
from pftc_ros.campaign import chunks
from pftc_ros.campaign import execute as cp
from pftc_ros.campaign.coverage import LYAPUNOV, Claim, coverage, in_hull, lp_in_hull
from pftc_ros.campaign.sampling import actuator_sets, draw_sample, parse_draw
from pftc_ros.campaign.scoring import Scorer
from pftc_ros.campaign.spec import CampaignError, load_campaign
from pftc_ros.cli.campaign import main
from pftc_ros.sim.simulate import Run, simulate
from pftc_ros.synthesis.gains import load_gains

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope='module')
def theorem1(admire, config_dir):
    return load_gains(config_dir / 'gains' / 'pftc_theorem1.json', admire)


def test_exact_path_agrees_with_rk4(admire, config_dir, theorem1):
    """Constant F, stuck, hardover, an intermittent loss of effectiveness, and a run that
    leaves the domain: RK4 converges to the exact path as h^4 and both stop at the same time."""
    s2 = load_scenario(config_dir / 'scenarios' / 'scenario2.yaml').with_changes(duration=8.0)
    faults = (validate_fault('rie', 'stuck', 3.0) +
              validate_fault('lc', 'hardover', 6.0, value=0.1) +
              validate_fault('elevons', 'loss_of_effectiveness', 0.0, duration=2.0, value=0.4))
    runs = [Run('F=I', s2, theorem1.K, s2.realisations[0]),
            Run('mixed', s2.with_changes(faults=faults), theorem1.K, s2.realisations[2]),
            Run('no F', s2, theorem1.K)]
    plant = LinearAircraft(admire, s2.uncertainty)
    errors = {}
    for sub in (2, 8):
        rr = [Run(r.name, r.scenario.with_changes(integration_substeps=sub), r.K, r.realisation)
              for r in runs]
        rk4, exact = simulate(plant, rr, method='rk4'), simulate(plant, rr, method='exact')
        for a, b in zip(rk4, exact):
            assert a.diverged == b.diverged
            ok = np.isfinite(a.x[:, 0])
            assert np.array_equal(ok, np.isfinite(b.x[:, 0]))
            errors[sub, a.name] = max(np.max(np.abs(a.x[ok] - b.x[ok])),
                                      np.max(np.abs(a.delta[ok] - b.delta[ok])))
            np.testing.assert_array_equal(a.saturated, b.saturated)
    assert rk4[1].diverged is not None and rk4[0].diverged is None
    for name in ('F=I', 'mixed', 'no F'):
        assert errors[2, name] < 1e-6, errors
        assert errors[8, name] < errors[2, name] / 50, errors      # 4^4 = 256 in theory


def test_exact_path_refuses_what_it_cannot_do(admire, config_dir, theorem1):
    s2 = load_scenario(config_dir / 'scenarios' / 'scenario2.yaml').with_changes(duration=3.0)
    tv = [r for r in s2.realisations if r.time_varying][0]
    plant = LinearAircraft(admire, s2.uncertainty)
    with pytest.raises(ValueError, match='time-varying F'):
        simulate(plant, [Run('tv', s2, theorem1.K, tv)], method='exact')
    limited = s2.actuators.__class__(rate_limit=1.0)
    with pytest.raises(ValueError, match='rate-limited'):
        simulate(plant, [Run('rl', s2.with_changes(actuators=limited), theorem1.K)],
                 method='exact')
    res = simulate(plant, [Run('tv', s2, theorem1.K, tv)], method='auto')   # falls back to RK4
    assert res[0].diverged is None


def _write(tmp_path, text, name='c.yaml'):
    p = tmp_path / name
    p.write_text(text)
    return p


def _tiny(config_dir, **changes) -> dict:
    data = yaml.safe_load((config_dir / 'campaigns' / 'faults.yaml').read_text())
    base = str(config_dir / 'campaigns')
    data['model'] = os.path.join(base, data['model'])
    data['aero_schedule'] = os.path.join(base, data['aero_schedule'])
    data['controllers'] = [os.path.join(base, c) for c in data['controllers']]
    data.update(name='tiny', samples=12, chunk_size=3)
    data['run']['duration'] = 3.0
    data['faults']['onset'] = {'uniform': [0.5, 2.0]}
    data['faults']['duration'] = {'uniform': [0.2, 1.0]}
    data['manoeuvre']['start'] = {'uniform': [0.2, 0.5]}
    data['manoeuvre']['width'] = {'uniform': [0.3, 1.0]}
    data['score']['return_within'] = 1.0
    data.update(changes)
    return data


@pytest.mark.parametrize('change, field', [
    ({'samples': 0}, 'samples'),
    ({'bogus': 1}, 'unknown field'),
    ({'plant': 'glider'}, 'plant'),
    ({'controllers': ['nowhere.json']}, 'controllers[0]'),
    ({'faults': {'type': ['outage', 'melted']}}, 'faults.type[1]'),
    ({'faults': {'hardover_deg': {'uniform': [-40, 10]}}}, 'faults.hardover_deg'),
    ({'faults': {'onset': {'uniform': [5, 1]}}}, 'faults.onset.uniform'),
    ({'faults': {'extra_sets': ['tail']}}, 'faults.extra_sets[0]'),
    ({'faults': {'effectiveness': [1.5]}}, 'faults.effectiveness[0]'),
    ({'uncertainty': {'kind': 'constant', 'D': None}}, 'uncertainty'),
    ({'faults': {'count': [1, 9]}}, 'faults.count[1]'),
    ({'manoeuvre': {'kind': {'choice': ['step'], 'weights': [0]}}}, 'manoeuvre.kind.weights'),
    ({'run': {'duration': 4.0, 'actuators': {'limit_deg': 200}}}, 'actuators'),
    ({'name': '../x'}, 'name'),
])
def test_campaign_file_errors_name_the_field(tmp_path, config_dir, change, field):
    data = _tiny(config_dir)
    for k, v in change.items():
        if isinstance(v, dict) and isinstance(data.get(k), dict):
            data[k].update(v)
        else:
            data[k] = v
    with pytest.raises(CampaignError, match=field.replace('[', r'\[').replace(']', r'\]')):
        load_campaign(_write(tmp_path, yaml.safe_dump(data)))


def _claim(method, vertices, kind='peak_to_peak', robust=False):
    return Claim(name=method, path='', K=np.zeros((6, 7)), method=method, gamma=1.0,
                 gamma_kind=kind, lyapunov=LYAPUNOV[method], vertices=np.array(vertices),
                 robust=robust, C_z=np.eye(7), D_z=np.zeros((7, 6)))


def test_coverage_rules():
    paper = [[1] * 6, [1, 1, 0, 0, 0, 0]]
    t1, p2p = _claim('theorem1', paper), _claim('p2p', paper)
    t2 = _claim('theorem2', paper, robust=True)
    at_start = validate_fault('elevons', 'outage', 0.0)
    later = validate_fault('elevons', 'loss_of_effectiveness', 5.0, value=0.3)
    one = validate_fault('rie', 'outage', 0.0)
    assert coverage(t1, 'linear', at_start, 'none', False)[0]
    assert coverage(t1, 'linear', (), 'none', False)[0]
    covered, why = coverage(t1, 'linear', later, 'none', False)
    assert not covered and 'switches' in why
    covered, why = coverage(p2p, 'linear', later, 'none', False)
    assert covered and 'common Lyapunov' in why
    assert 'hull' in coverage(p2p, 'linear', one, 'none', False)[1]
    assert not coverage(t1, 'linear', one, 'none', False)[0]
    assert 'no uncertainty' in coverage(t1, 'linear', at_start, 'constant', False)[1]
    assert coverage(t2, 'linear', at_start, 'time_varying', False)[0]
    assert 'stuck' in coverage(p2p, 'linear', validate_fault('roe', 'stuck', 0.0), 'none',
                               False)[1]
    assert '6-DOF' in coverage(t1, 'sixdof', at_start, 'none', False)[1]
    assert 'saturated' in coverage(t1, 'linear', at_start, 'none', True)[1]
    assert 'hinf' in coverage(_claim('lq_hinf', paper, 'hinf'), 'linear', (), 'none',
                              False)[1]
    # an intermittent elevon fault leaves the hull never but switches twice
    brief = validate_fault('elevons', 'outage', 0.0, duration=1.0)
    assert not coverage(t1, 'linear', brief, 'none', False)[0]
    assert coverage(p2p, 'linear', brief, 'none', False)[0]
    assert in_hull(np.array(paper), np.array([1, 1, 0.5, 0.5, 0.5, 0.5]))
    assert not in_hull(np.array(paper), np.array([1, 1, 0.5, 0.5, 0.5, 0.4]))


def test_in_hull_shortcuts_agree_with_the_lp():
    """The vertex, bounding-box and segment shortcuts decide as the LP does: points on, 1e-9
    from, 1e-3 from and far off the hull of 1, 2 and 4 vertices (within about 1e-7 of it the
    two may differ: in_hull's docstring)."""
    rng = np.random.default_rng(3)
    decided = {True: 0, False: 0}
    for n_v in (1, 2, 4):
        for _ in range(60):
            V = rng.choice([0.0, 0.5, 1.0], size=(n_v, 6))
            w = rng.dirichlet(np.ones(n_v))
            l = w @ V
            for point in (l, l + rng.normal(scale=1e-3, size=6), l + 1e-9,
                          np.clip(l + rng.normal(scale=0.2, size=6), 0, 1)):
                got = in_hull(V, point)
                assert got == lp_in_hull(V, point), (V, point)
                decided[got] += 1
    assert min(decided.values()) > 20           # both answers exercised


class _Tee:
    """Observer forwarding every call to a Scorer and keeping what it saw (xi included)."""

    def __init__(self, scorer):
        self.scorer, self.seen = scorer, []

    def start(self, *args):
        self.scorer.start(*args)

    def sample(self, k, s):
        self.scorer.sample(k, s)
        self.seen.append({f: np.array(getattr(s, f)) for f in
                          ('y', 'y_ref', 'xi', 'delta', 'effectiveness', 'saturated', 'alive')})

    def stopped(self, *args):
        self.scorer.stopped(*args)


def test_scorer_equals_the_scores_recomputed_from_the_recorded_runs(tmp_path, config_dir,
                                                                   admire):
    """The compiled scorer (pftc_ros.sim.kernels) against its definitions evaluated in plain numpy
    on the same batch's recorded samples: every controller of the default campaign in one
    batch, runs lost, saturated and with two fault windows among them."""
    from pftc_ros.sim.simulate import run_batch
    c = load_campaign(_write(tmp_path, yaml.safe_dump(_tiny(config_dir, samples=30))))
    ctx = cp.make_context(c, admire)
    draws = [draw_sample(c, i, ctx.sets) for i in range(c.samples)]
    draws = [d for d in draws if d.uncertainty != 'time_varying']
    scens = [parse_draw(c, d) for d in draws]
    claims, runs = [], []
    for cl in ctx.claims:
        for d, sc in zip(draws, scens):
            claims.append(cl)
            runs.append(Run(f'{cl.name}:{d.index}', sc, cl.K,
                            sc.realisations[0] if sc.realisations else None))
    tee = _Tee(Scorer(claims, c.band, c.return_within))
    assert run_batch(ctx.plants['linear'], runs, tee, method='auto') == 'exact'
    rows = tee.scorer.rows()
    seen = {f: np.stack([s[f] for s in tee.seen], axis=1) for f in tee.seen[0]}   # (N, k, .)
    T = runs[0].scenario.period
    t = np.arange(seen['y'].shape[1]) * T
    assert sum(not r['in_domain'] for r in rows) and sum(r['saturated'] for r in rows)
    assert any(len(r['return_times']) == 2 for r in rows)
    for j, (cl, run, row) in enumerate(zip(claims, runs, rows)):
        alive = seen['alive'][j]
        z = (np.hstack([seen['xi'][j], seen['y'][j][:, :5]]) @ cl.C_z.T +
             (seen['effectiveness'][j] * seen['delta'][j]) @ cl.D_z.T)
        assert row['peak_z'] == pytest.approx(np.max(np.linalg.norm(z[alive], axis=1)),
                                              rel=1e-12, abs=1e-15)
        for i, name in enumerate(('RC', 'LC', 'ROE', 'RIE', 'LIE', 'LOE')):
            assert row[f'peak_{name}'] == np.max(np.abs(seen['delta'][j][alive, i]))
        assert row['saturated_time'] == pytest.approx(
            np.sum(seen['saturated'][j].any(axis=1) & alive) * T)
        onsets = sorted({int(np.ceil(f.start / T - 1e-9)) for f in run.scenario.faults})
        err = np.abs(seen['y_ref'][j] - seen['y'][j][:, :2])
        band = c.band * np.max(np.abs(seen['y_ref'][j]))
        after = alive & (np.arange(len(t)) >= (onsets[0] if onsets else len(t)))
        for i, name in enumerate(('alpha', 'beta')):
            assert row[f'peak_dev_{name}'] == (np.max(err[after, i]) if after.any() else 0.0)
        for w, k0 in enumerate(onsets):
            k1 = onsets[w + 1] if w + 1 < len(onsets) else len(t)
            out = np.flatnonzero((err[k0:k1].max(axis=1) > band) & alive[k0:k1])
            want = (0.0 if not out.size else
                    np.nan if k0 + out[-1] >= k1 - 1 else t[k0 + out[-1] + 1] - t[k0])
            if not row['in_domain']:
                want = np.nan
            np.testing.assert_equal(row['return_times'][w], want)


def test_draws_reproducible_and_replayable(tmp_path, config_dir, admire):
    c = load_campaign(_write(tmp_path, yaml.safe_dump(_tiny(config_dir))))
    sets = actuator_sets(admire, 2)
    a = [draw_sample(c, i, sets) for i in range(12)]
    assert draw_sample(c, 11, sets) == a[11]                     # alone: the same
    for d in a:
        # what the replay file holds is what was flown
        text = yaml.safe_dump(d.scenario)
        a_, b_ = parse_scenario(yaml.safe_load(text), 'x'), parse_scenario(d.scenario, 'x')
        assert (a_.faults, a_.references, a_.realisations[:0]) == (b_.faults, b_.references, ())
        assert [r.name for r in a_.realisations] == [r.name for r in b_.realisations]
    assert len({d.fault_class for d in a}) > 2


def _env():
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(ROOT / 'admire_sim_ros'), str(ROOT / 'pftc_ros'),
                                         env.get('PYTHONPATH', '')])
    return env


def _cli(*args, **kw):
    return subprocess.run([sys.executable, '-m', 'pftc_ros.cli.campaign', *map(str, args)],
                          env=_env(), capture_output=True, text=True, timeout=240, **kw)


@pytest.fixture(scope='module')
def tiny(tmp_path_factory, config_dir):
    """A tiny campaign with time-varying F (RK4 chunks: slow enough to be killed midway)."""
    tmp = tmp_path_factory.mktemp('campaign')
    data = _tiny(config_dir)
    data['uncertainty']['kind'] = {'choice': ['none', 'constant', 'time_varying'],
                                   'weights': [1, 1, 2]}
    cfg = _write(tmp, yaml.safe_dump(data))
    ref = tmp / 'ref'
    assert main([str(cfg), '--direct', '--no-report', '-q', '--output-dir', str(ref)]) == 0
    return cfg, tmp, chunks.read_results(ref / 'campaign_tiny')


def test_campaign_killed_midway_resumes_to_the_same_rows(tiny, capsys):
    cfg, tmp, reference = tiny
    out = tmp / 'killed'
    chunk_dir = out / 'campaign_tiny' / 'chunks'
    proc = subprocess.Popen([sys.executable, '-m', 'pftc_ros.cli.campaign', str(cfg), '--workers',
                             '2', '--no-report', '-q', '--output-dir', str(out)], env=_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None and \
                not list(chunk_dir.glob('*.parquet')):
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)          # the client, its cluster and workers
        proc.wait()
    partial = list(chunk_dir.glob('*.parquet'))
    assert 0 < len(partial) < 4, f'{len(partial)} of 4 chunks when killed'
    half = chunk_dir / f'.{partial[0].name}.0badf00d.tmp'       # a writer killed mid-chunk
    half.write_bytes(b'PAR1')
    resumed = _cli(cfg, '--resume', '--workers', '2', '--no-report', '-q', '--output-dir', out)
    assert resumed.returncode == 0, resumed.stderr
    assert list(chunk_dir.glob('*.tmp')) == []
    assert f'ran {(4 - len(partial)) * 15} ' in resumed.stdout, resumed.stdout
    rows = chunks.read_results(out / 'campaign_tiny')
    assert len(rows) == len(reference) == 60
    pd.testing.assert_frame_equal(rows, reference, check_exact=True)
    # a resume with nothing missing runs nothing; a changed campaign is refused
    assert main([str(cfg), '--resume', '--no-report', '-q', '--output-dir', str(out)]) == 0
    assert ' ran 0 ' in capsys.readouterr().out
    changed = cfg.with_name('changed.yaml')
    changed.write_text(cfg.read_text().replace('seed: 1', 'seed: 2'))
    assert main([str(changed), '--resume', '--no-report', '-q', '--output-dir',
                 str(out)]) == 2
    assert 'another campaign' in capsys.readouterr().err


def test_campaign_rows_and_report(tiny, tmp_path):
    cfg, tmp, rows = tiny
    assert set(rows.method) == {'exact', 'rk4'}
    assert set(rows.controller) == {'pftc_theorem1', 'pftc_theorem2', 'nominal_p2p',
                                    'p2p_all_vertices', 'lq_hinf_pftc'}
    # covered runs: within gamma or reported as defects; the ratio is what the row says
    cov = rows[rows.covered]
    assert len(cov) and (cov.defect == ((cov.peak_ratio > 1) | ~cov.in_domain)).all()
    np.testing.assert_allclose(rows.peak_ratio, rows.peak_z / (rows.gamma * rows.ref_peak))
    assert not rows[rows.controller == 'lq_hinf_pftc'].covered.any()
    lost = rows[~rows.in_domain]
    assert (~lost.survived).all() and (lost.lost_reason != '').all()
    # a replay alone gives the campaign's row
    pick = rows[~rows.saturated & rows.in_domain].sort_values('peak_ratio').iloc[-1]
    c = load_campaign(cfg)
    result, row, draw, claim = cp.replay(c, pick.controller, int(pick['sample']))
    for k in ('peak_z', 'peak_dev_alpha', 'survived', 'in_domain', 'covered'):
        assert row[k] == pytest.approx(pick[k], rel=1e-9, abs=1e-12), k
    z_peak = np.max(np.linalg.norm(
        np.concatenate([_int_e(result), result.y], axis=1) @ claim.C_z.T +
        (result.effectiveness * result.delta) @ claim.D_z.T, axis=1)[np.isfinite(result.y[:, 0])])
    assert z_peak == pytest.approx(pick.peak_z, rel=0.02)
    # the report
    from pftc_ros.campaign.report import write_report
    out = tmp / 'ref' / 'campaign_tiny'
    summary = write_report(c, out, {'runs': 60, 'ran': 0, 'wall_s': 1.0, 'tasks': 4})
    text = summary.read_text()
    for part in ('## Survival per controller and fault class', '## Against the certificate',
                 '## Worst cases', '--replay', './launch.sh --scenario', 'survival_matrix.png'):
        assert part in text
    assert (out / 'figures' / 'worst_cases.png').is_file()
    replays = list((out / 'replay').glob('sample_*.yaml'))
    assert replays and load_scenario(replays[0]).faults is not None


def _int_e(result):
    """The integrated tracking error as the controller integrates it (rectangle rule)."""
    T = result.t[1] - result.t[0]
    e = result.y_ref - result.y[:, :2]
    return np.vstack([np.zeros((1, 2)), np.cumsum(e[:-1], axis=0) * T])


def test_cli_errors(tmp_path, config_dir, capsys):
    bad = _write(tmp_path, yaml.safe_dump(_tiny(config_dir, samples=-1)))
    assert main([str(bad)]) == 2 and 'samples' in capsys.readouterr().err
    good = _write(tmp_path, yaml.safe_dump(_tiny(config_dir)), 'good.yaml')
    assert main([str(good), '--replay', 'nobody:1']) == 2
    assert 'no controller' in capsys.readouterr().err
    assert main([str(good), '--replay', 'pftc_theorem1:99']) == 2
    assert 'sample must be' in capsys.readouterr().err
    assert main([str(good), '--replay', 'pftc_theorem1']) == 2
    assert 'CONTROLLER:SAMPLE' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([str(good), '--workers', '0'])


def test_local_workers_keep_the_allocator_adaptive():
    """pftc-campaign's local workers start with glibc's trim and mmap thresholds raised (Dask's
    own 64 KiB trim threshold made every per-period array a fresh mapping: chunks 1.3-1.4x
    slower than in one process), and with Dask's one-thread BLAS settings kept."""
    client, cluster = cp._client(None, 1)
    try:
        env = client.run(lambda: {k: os.environ.get(k) for k in (
            'MALLOC_TRIM_THRESHOLD_', 'MALLOC_MMAP_THRESHOLD_', 'OPENBLAS_NUM_THREADS')})
    finally:
        client.close()
        cluster.close()
    (worker_env,) = env.values()
    assert worker_env == {'MALLOC_TRIM_THRESHOLD_': str(1 << 30),
                          'MALLOC_MMAP_THRESHOLD_': str(1 << 26), 'OPENBLAS_NUM_THREADS': '1'}
