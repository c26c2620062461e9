"""The nonlinear campaign: the 6-DOF PFTCs fly their loops on the 6-DOF under faults, turbulence,
gusts, sensor errors and manoeuvres; every run is scored by the 6-DOF criteria and marked with
what the linear certificate says of its fault case; the compiled path flies them, equal to numpy;
a worker killed mid-campaign costs nothing but time."""
import math
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from admire_sim_ros.aircraft.linear_model import load_linear_model
from admire_sim_ros.scenario import parse_scenario
from pftc_ros.campaign import chunks
from pftc_ros.campaign import execute as cp
from pftc_ros.campaign.coverage import Claim
from pftc_ros.campaign.sampling import actuator_sets, draw_sample, parse_draw
from pftc_ros.campaign.scoring import Scorer
from pftc_ros.campaign.spec import CampaignError, load_campaign
from pftc_ros.cli.campaign import main
from pftc_ros.sim.simulate import References, Sample

CRITERIA_COLUMNS = ('alpha_return_s', 'beta_return_s', 'beta_holdable', 'peak_beta_after_fault',
                    'peak_phi', 'saturated_working', 'crit_alpha', 'crit_beta', 'crit_phi',
                    'crit_no_saturation', 'crit_in_domain', 'criteria_met', 'criteria_failed')


def _config(tmp_path, config_dir, name='six', **changes) -> Path:
    data = yaml.safe_load((config_dir / 'campaigns' / 'sixdof.yaml').read_text())
    base = str(config_dir / 'campaigns')
    for k in ('model', 'aero_schedule', 'design_model'):
        data[k] = os.path.join(base, data[k])
    data['controllers'] = [os.path.join(base, c) for c in data['controllers']]
    data.update(name=name, samples=6, chunk_size=3)
    data['run']['duration'] = 4.0
    data['faults'].update(onset={'uniform': [1.0, 1.5]}, duration={'uniform': [0.3, 0.6]},
                          at_start=0.5)
    data['manoeuvre'].update(start={'uniform': [0.2, 0.5]}, width={'uniform': [0.5, 1.0]})
    data['manoeuvre']['pilot'] = os.path.join(base, '../scenarios/pilot_sixdof.yaml')
    data['turbulence']['gusts']['start'] = {'uniform': [0.5, 2.0]}
    data['score']['return_within'] = 2.0
    for k, v in changes.items():
        data[k] = v
    path = tmp_path / f'{name}.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope='module')
def small(tmp_path_factory, config_dir):
    """A small 6-DOF campaign end to end (6 samples x 5 controllers, 4 s), with its summary; the
    paper's elevon outage from t = 0 drawn with probability 1/2 so that covered fault cases fly."""
    tmp = tmp_path_factory.mktemp('six')
    cfg = _config(tmp, config_dir)
    data = yaml.safe_load(cfg.read_text())
    data['faults'].update(extra_weight=0.6, type={'choice': ['outage', 'loss_of_effectiveness'],
                                                  'weights': [3, 1]}, count=[1])
    cfg.write_text(yaml.safe_dump(data))
    assert main([str(cfg), '--direct', '-q', '--output-dir', str(tmp)]) == 0
    out = tmp / 'campaign_six'
    return cfg, out, chunks.read_results(out)


def test_small_campaign_rows_criteria_and_marks(small):
    cfg, out, df = small
    assert len(df) == 30 and not df.duplicated(['controller', 'sample']).any()
    assert set(df.plant) == {'sixdof'}
    # every 6-DOF run flew the compiled path, the 6-DOF PFTCs with their loops
    assert set(df.engine) == {'compiled'}
    assert set(df[df.design == '6-DOF PFTC'].controller) == {
        'sixdof_theorem1', 'sixdof_theorem2', 'sixdof_outages_theorem1'}
    for col in CRITERIA_COLUMNS + ('turbulence', 'gust', 'noise_scale', 'bias_scale',
                                   'delay_steps', 'linear_certificate', 'uncertified_axes',
                                   'disagreement'):
        assert col in df.columns, col
    assert set(df.linear_certificate) <= {'covered', 'not covered', 'no certificate'}
    assert df.uncertified_axes.str.startswith('6-DOF').all()
    # criteria_met is all five verdicts, and its failures are named
    verdicts = df[[c for c in CRITERIA_COLUMNS if c.startswith('crit_')]].all(axis=1)
    assert (df.criteria_met == verdicts).all()
    assert (df.criteria_failed[~df.criteria_met] != '').all()
    assert (df.crit_in_domain == df.in_domain).all()
    # the disagreement: a covered fault case failing the 6-DOF criteria
    assert (df.disagreement == ((df.linear_certificate == 'covered') & ~df.criteria_met)).all()
    assert df.disagreement.any(), 'the paper\'s 5-state PFTCs, covered, roll on the 6-DOF'
    assert 'pilot' in set(df.manoeuvre) or len(set(df.manoeuvre)) > 1
    # the summary's first table: where the linear certificate and the flight disagree
    text = (out / 'summary.md').read_text()
    first = next(i for i, line in enumerate(text.splitlines()) if line.startswith('|'))
    heading = [line for line in text.splitlines()[:first] if line.startswith('## ')]
    assert heading == ['## Where the linear certificate and the nonlinear flight disagree']
    header = text.splitlines()[first]
    assert 'why' in header and 'replay' in header
    dis = df[df.disagreement]
    r = dis.iloc[0]
    assert f'--replay {r.controller}:{r["sample"]}' in text
    assert '## The 6-DOF criteria per controller' in text
    assert (out / 'figures' / 'survival_matrix.png').exists()


def test_new_axes_are_drawn_recorded_and_flown(tmp_path, config_dir):
    cfg = _config(tmp_path, config_dir, samples=40)
    c = load_campaign(cfg)
    model = load_linear_model(c.model_path)
    sets = actuator_sets(model, c.faults['max_failed'])
    draws = [draw_sample(c, i, sets) for i in range(40)]
    assert {d.turbulence for d in draws} == {'none', 'light', 'moderate', 'severe'}
    assert any(d.gust != 'none' for d in draws) and any(d.delay_steps for d in draws)
    assert any(d.noise_scale for d in draws) and {d.manoeuvre for d in draws} == {
        'step', 'doublet', 'pilot'}
    for d in draws:
        scen = parse_scenario(d.scenario, 'draw')
        assert (scen.turbulence.intensity == d.turbulence) or d.turbulence == 'none'
        assert scen.sensors.delay_steps == d.delay_steps
        if d.manoeuvre == 'pilot':
            assert d.scenario['references'][0] == {'output': 'alpha', 'start': 3.0,
                                                   'value_deg': 2.0}
    # reproducible: sample i from [seed, i] alone
    again = draw_sample(c, 17, sets)
    assert again == draws[17]


def _set(data, dotted, value):
    *head, last = dotted.split('.')
    for k in head:
        data = data[k]
    data[last] = value


@pytest.mark.parametrize('where, value, field', [
    ('turbulence.intensity', 'strong', 'turbulence.intensity'),
    ('turbulence.gusts.axis', ['x'], 'turbulence.gusts.axis[0]'),
    ('turbulence.gusts.probability', 2, 'turbulence.gusts.probability'),
    ('turbulence.level', 'light', 'turbulence'),
    ('sensors.noise_std', [0.1, 0.1], 'sensors.noise_std'),
    ('sensors.bias', [0.1, 0.1, 0.1, 0.1, 'x'], 'sensors.bias[4]'),
    ('sensors.delay_steps', 1.5, 'sensors.delay_steps'),
    ('sensors.noise_scale', -1, 'sensors.noise_scale'),
    ('manoeuvre.kind', 'roll', 'manoeuvre.kind'),
    ('manoeuvre.pilot', 'missing.yaml', 'manoeuvre.pilot'),
])
def test_campaign_file_errors_name_the_field(tmp_path, config_dir, where, value, field):
    cfg = _config(tmp_path, config_dir)
    data = yaml.safe_load(cfg.read_text())
    _set(data, where, value)
    cfg.write_text(yaml.safe_dump(data))
    with pytest.raises(CampaignError) as e:
        load_campaign(cfg)
    assert f': {field}:' in str(e.value), str(e.value)


def test_a_sixdof_pftc_flies_the_sixdof_only(tmp_path, config_dir):
    cfg = _config(tmp_path, config_dir, plant=['linear', 'sixdof'])
    data = yaml.safe_load(cfg.read_text())
    del data['turbulence']
    cfg.write_text(yaml.safe_dump(data))
    with pytest.raises(CampaignError, match=r'controllers\[0\]: sixdof_theorem1 is a 6-DOF '
                                               r'PFTC .*: it flies plant sixdof only'):
        load_campaign(cfg)


def test_turbulence_needs_the_sixdof(tmp_path, config_dir):
    cfg = _config(tmp_path, config_dir, controllers=[
        os.path.join(str(config_dir / 'campaigns'), '../gains/pftc_theorem1.json')],
        plant=['linear', 'sixdof'])
    with pytest.raises(CampaignError, match='turbulence: .*6-DOF only'):
        load_campaign(cfg)


# --- the scorer on hand-made time histories ------------------------------------------------

def _quaternion(theta, phi):
    """[q0..q3] of pitch theta then roll phi (psi 0)."""
    ct, st, cp_, sp = math.cos(theta / 2), math.sin(theta / 2), math.cos(phi / 2), math.sin(phi / 2)
    return np.array([ct * cp_, ct * sp, st * cp_, -st * sp])


def test_criteria_from_hand_made_histories(config_dir):
    """Three runs of 4 s at 10 Hz, an elevon outage at 1 s, references alpha 2 deg, beta 1 deg:
    run 0 alpha out of its band from 1.0 to 2.5 s (back 1.5 s after the fault), beta never out,
    phi 5 deg: meets every criterion; run 1 alpha back only 3.5 s after the fault, phi 12 deg
    before the pitch reaches 80 deg, a working surface saturated; run 2 |phi| 30 deg only once
    theta is past 80 deg (not counted), beta out to the end, and lost at 3 s."""
    from admire_sim_ros.aircraft.sixdof import SixDofAdmire, SixDofAircraft
    aero = SixDofAdmire(config_dir / 'admire' / 'aero_schedule.json')
    lin = aero.linearise(SixDofAircraft(aero).trim)
    scen = parse_scenario({
        'name': 'hand', 'duration': 4.0, 'control_rate': 10.0, 'integration_substeps': 1,
        'references': [{'output': 'alpha', 'start': 0.0, 'value_deg': 2.0},
                       {'output': 'beta', 'start': 0.0, 'value_deg': 1.0}],
        'faults': [{'actuators': ['rc', 'lc'], 'type': 'loss_of_effectiveness', 'value': 0.5,
                    'start': 1.0}]}, 'hand')

    class R:
        pass
    runs = []
    for j in range(3):
        r = R()
        r.scenario, r.name = scen, f'hand{j}'
        runs.append(r)
    model = load_linear_model(config_dir / 'admire' / 'admire_linear.json')
    from pftc_ros.synthesis.augmented import AugmentedPlant, PerformanceWeights
    aug = AugmentedPlant(model, PerformanceWeights((1, 1), (1, 1), (1,) * 6))
    claim = Claim('hand', '', np.zeros((6, 7)), 'theorem1', 1.0, 'peak_to_peak',
                  'parameter-dependent', np.ones((1, 6)), False, aug.C_z, aug.D_z)
    scorer = Scorer([claim] * 3, 0.05, 5.0, lin)
    t = np.arange(41) * 0.1
    ref = np.radians([2.0, 1.0])
    refs = References(np.tile(ref, (1, 41, 1)), np.zeros(3, dtype=int))
    scorer.start(runs, t, refs, 14)
    rad = math.radians
    for k, tk in enumerate(t):
        x = np.zeros((3, 14))
        y = np.tile(np.r_[ref, 0, 0, 0], (3, 1))
        sat = np.zeros((3, 6), dtype=bool)
        eff = np.ones((3, 6)) if tk < 1.0 - 1e-9 else np.array([[0.5, 0.5, 1, 1, 1, 1]] * 3)
        alive = np.array([True, True, tk < 3.0 - 1e-9])
        if 1.0 <= tk < 2.5 - 1e-9:
            y[0, 0] = ref[0] * 1.2
        if 1.0 <= tk < 4.5 - 1e-9:
            y[1, 0] = ref[0] * 0.5
        if tk >= 1.0:
            y[2, 1] = ref[1] * 3
        x[0, 6:10] = _quaternion(0.0, rad(5))
        x[1, 6:10] = _quaternion(rad(20), rad(12) if tk > 2 else 0.0)
        x[2, 6:10] = _quaternion(rad(85) if tk >= 0.5 else 0.0, rad(30) if tk >= 0.5 else 0.0)
        if k == 20:
            sat[1, 2] = True
        scorer.sample(k, Sample(tk, x, y, np.tile(ref, (3, 1)), np.zeros((3, 2)),
                                np.zeros((3, 6)), sat, np.zeros((3, 6)), eff, alive))
    scorer.stopped(2, 3.0, 'hand-made')
    rows = scorer.rows()
    r0, r1, r2 = rows
    assert r0['alpha_return_s'] == pytest.approx(1.5) and r0['beta_return_s'] == 0.0
    assert r0['beta_holdable'] and r0['peak_phi'] == pytest.approx(rad(5))
    assert r0['criteria_met'] and r0['criteria_failed'] == ''
    assert math.isinf(r1['alpha_return_s']) and not r1['crit_alpha']
    assert r1['peak_phi'] == pytest.approx(rad(12)) and not r1['crit_phi']
    assert r1['saturated_working'] and not r1['crit_no_saturation']
    assert r1['criteria_failed'] == 'alpha not back; |phi| beyond limit; working surface saturated'
    assert r2['peak_phi'] == 0.0 and r2['crit_phi']          # past 80 deg of pitch: not counted
    assert not r2['crit_in_domain'] and not r2['crit_beta'] and math.isinf(r2['beta_return_s'])
    # a saturated surface that has failed (effectiveness 0) is no working surface
    assert not r0['saturated_working']


# --- compiled and numpy ----------------------------------------------------------------------

def _steps_only(cfg: Path, duration: float, controllers: tuple):
    """The campaign of `cfg` with steps and doublets only (no pilot inputs), `duration` s
    long, flying the controllers at those indices: loaded."""
    data = yaml.safe_load(cfg.read_text())
    data['run']['duration'] = duration
    data['manoeuvre']['kind'] = ['step', 'doublet']
    del data['manoeuvre']['pilot']
    data['controllers'] = [data['controllers'][i] for i in controllers]
    cfg.write_text(yaml.safe_dump(data))
    return load_campaign(cfg)


def assert_rows_close(rows_a, rows_b, rtol: float, atol: float, skip=()):
    """Two campaigns' rows the same: floats and lists of floats to rtol (lists also atol),
    NaN with NaN, everything else equal; the columns in `skip` not compared."""
    assert len(rows_a) == len(rows_b)
    for a, b in zip(rows_a, rows_b):
        for k, va in a.items():
            vb = b[k]
            if k in skip:
                continue
            if isinstance(va, float):
                assert (math.isnan(va) and math.isnan(vb)) or va == vb or \
                    abs(va - vb) <= rtol * (1 + abs(va)), (k, va, vb)
            elif isinstance(va, list):
                np.testing.assert_allclose(va, vb, rtol=rtol, atol=atol)
            else:
                assert va == vb, (k, va, vb)


def test_compiled_path_equals_numpy_on_a_few_runs(tmp_path, config_dir):
    """Rows of three samples (turbulence, gusts, sensor noise, bias and delay among them) on the
    compiled path and on numpy: the same, to rounding."""
    cfg = _config(tmp_path, config_dir, samples=40)
    c = _steps_only(cfg, 2.0, (0, 3))
    model = load_linear_model(c.model_path)
    ctx = cp.make_context(c, model)
    draws = [draw_sample(c, i, ctx.sets) for i in range(40)]
    pick = [d for d in draws if d.delay_steps and d.turbulence != 'none'][:1] + \
        [d for d in draws if d.noise_scale and d.gust != 'none'][:1] + \
        [d for d in draws if d.bias_scale][:1]
    assert len(pick) == 3
    scen = [parse_draw(c, d) for d in pick]
    fast = cp.run_samples(ctx, pick, scen)
    ctx.engine = 'numpy'
    slow = cp.run_samples(ctx, pick, scen)
    assert {r['engine'] for r in fast} == {'compiled'} and {r['engine'] for r in slow} == {'rk4'}
    assert_rows_close(fast, slow, 1e-7, 1e-9, skip=('engine',))


def test_a_large_sixdof_batch_flies_in_parts_with_the_same_rows(tmp_path, config_dir,
                                                                  monkeypatch):
    """A 6-DOF batch larger than SIXDOF_BATCH flies in parts of at most that many runs (its runs
    then stay in a core's caches); the rows equal the uncut batch's to rounding."""
    cfg = _config(tmp_path, config_dir, samples=4)
    c = _steps_only(cfg, 2.0, (0, 1))
    ctx = cp.make_context(c, load_linear_model(c.model_path))
    draws = [draw_sample(c, i, ctx.sets) for i in range(4)]
    scen = [parse_draw(c, d) for d in draws]
    whole = cp.run_samples(ctx, draws, scen)
    sizes = []
    flown = cp.run_batch

    def counting(plant, runs, *args, **kwargs):
        sizes.append(len(runs))
        return flown(plant, runs, *args, **kwargs)
    monkeypatch.setattr(cp, 'run_batch', counting)
    monkeypatch.setattr(cp, 'SIXDOF_BATCH', 3)
    cut = cp.run_samples(ctx, draws, scen)
    assert sum(sizes) == 8 and max(sizes) == 3 and len(sizes) >= 3, sizes
    assert [(r['controller'], r['sample']) for r in cut] == \
        [(r['controller'], r['sample']) for r in whole]
    assert_rows_close(whole, cut, 1e-9, 1e-12)


# --- a worker killed mid-campaign --------------------------------------------------------------

def test_a_killed_worker_costs_nothing_but_time(tmp_path, config_dir):
    """A local cluster of two workers; once the first chunk is on disk one worker process is
    killed (SIGKILL): its nanny starts another, the scheduler gives the lost chunk to a live
    worker, and the campaign ends with the rows of an uninterrupted run in this process."""
    from distributed import Client, LocalCluster
    cfg = _config(tmp_path, config_dir, samples=8, chunk_size=1)
    c = _steps_only(cfg, 3.0, (0, 1))
    ref = tmp_path / 'ref'
    cp.execute(c, ref, progress=False, direct=True)
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    client = Client(cluster)
    killed = []
    out = tmp_path / 'killed'

    def kill_one():
        deadline = time.time() + 120
        while time.time() < deadline and not list((out / 'chunks').glob('*.parquet')):
            time.sleep(0.05)
        pids = client.run(os.getpid)
        victim = sorted(pids)[0]
        os.kill(pids[victim], signal.SIGKILL)
        killed.append(victim)

    try:
        killer = threading.Thread(target=kill_one)
        killer.start()
        stats = cp.execute(c, out, scheduler=cluster.scheduler_address, progress=False)
        killer.join()
    finally:
        client.close()
        cluster.close()
    assert killed and stats['ran'] == 16
    pd.testing.assert_frame_equal(chunks.read_results(out), chunks.read_results(ref),
                                  check_exact=True)
