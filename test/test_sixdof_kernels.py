"""The compiled 6-DOF path (pftc_ros/sixdof_kernels.py) against the numpy model it twins.

Equality is |compiled - numpy| <= 1e-9 + 1e-9 |numpy| element by element (absolute for the
angles, rates and deflections, relative for positions in m and speeds): the kernels reorder
sums and fuse multiply-adds, so they differ from numpy by rounding, not by model."""
import dataclasses
import math

import numpy as np
import pytest

from admire_sim_ros.actuators import ActuatorParams, validate_fault
from admire_sim_ros.aircraft.linear_model import load_linear_model
from admire_sim_ros.aircraft.sixdof import SixDofAircraft, to_quaternion_state
from admire_sim_ros.scenario import load_scenario
from pftc_ros.campaign import execute as cp
from pftc_ros.campaign.sampling import draw_sample, parse_draw
from pftc_ros.campaign.spec import Spec, load_campaign
from pftc_ros.sim import sixdof_kernels as sk
from pftc_ros.sim.simulate import Run, simulate
from pftc_ros.synthesis.gains import load_gains
from pftc_ros.synthesis.sixdof_loop import load_design_model, sixdof_plant, sixdof_runs

TOL = 1e-9


def close(a, b):
    np.testing.assert_allclose(b, a, rtol=TOL, atol=TOL)


def _states(trim, n, seed):
    """Random quaternion states across the data's domain, inputs across the surfaces' range."""
    rng = np.random.default_rng(seed)
    X = np.repeat(trim.x[None], n, axis=0)
    X[:, 0] = rng.uniform(80.0, 250.0, n)
    X[:, 1] = np.radians(rng.uniform(-4.0, 20.0, n))
    X[:, 2] = np.radians(rng.uniform(-20.0, 20.0, n))
    X[:, 3:6] = rng.uniform(-5.0, 5.0, (n, 3))
    X[:, 6:9] = rng.uniform(-3.0, 3.0, (n, 3))
    X[:, 9:11] = rng.uniform(-5000.0, 5000.0, (n, 2))
    X[:, 11] = -rng.uniform(0.0, 11000.0, n)
    Xq = to_quaternion_state(X)
    Xq[:, 6:10] *= rng.uniform(0.98, 1.02, (n, 1))          # off the unit sphere a little
    U = np.repeat(trim.u[None], n, axis=0)
    U[:, :7] = np.radians(rng.uniform(-25.0, 25.0, (n, 7)))
    U[:, 7] = rng.uniform(0.0, 1.0, n)
    return Xq, U, rng


def test_derivative_equals_the_numpy_model(sixdof, trim):
    X, U, _ = _states(trim, 2000, 1)
    assert not sixdof.outside_domain(X).any()
    out = np.empty_like(X)
    sk.derivative(X, U, np.zeros((len(X), 6)), *sk.pack_model(sixdof), out)
    close(sixdof.derivative(X, U), out)


def test_plant_derivative_and_measurement_equal_the_numpy_plant(sixdof, trim, config_dir):
    """SixDofAircraft with the autothrottle, the uncertainty and the 6-DOF PFTC's
    measurements (the held bank among them), at random states and F."""
    s2 = load_scenario(config_dir / 'scenarios' / 'scenario2.yaml')
    plant = sixdof_plant(sixdof, trim, s2.uncertainty)
    X, U, rng = _states(trim, 1000, 2)
    X = np.concatenate([X, rng.uniform(-20.0, 20.0, (len(X), 1))], axis=1)   # xi_V
    u_eff = U[:, :6] - trim.u[:6]
    F = rng.uniform(-1.0, 1.0, (len(X), 2, 2))
    model, packed = sk.pack_model(sixdof), sk.pack_plant(plant)
    out = np.empty_like(X)
    sk.plant_derivative(X, u_eff, F, np.zeros((len(X), 6)), model, packed, out)
    close(plant.derivative(X, u_eff, F), out)
    y = np.empty((len(X), len(plant.measured)))
    sk.measure(X, packed, y)
    close(plant.measure(X), y)
    # the domain: the same states flagged, in and out of it
    X[::7, 1] = np.radians(20.0) + 1e-6
    X[1::7, 2] = -np.radians(20.0) - 1e-6
    X[2::7, 4] = 5.0 + 1e-9
    X[3::7, 12] = 1.0
    X[4::7, 0] = np.nan
    flags = np.zeros(len(X), dtype=bool)
    sk.outside_domain(X, model[0], flags)
    np.testing.assert_array_equal(flags, plant.outside_domain(X))
    assert 0.5 < flags.mean() < 0.8


def test_gust_input(sixdof, trim):
    """A zero gust is the flight without gusts exactly; a small one moves the derivative
    continuously (the air-relative velocity and rates feed the aerodynamics only)."""
    X, U, rng = _states(trim, 200, 3)
    model = sk.pack_model(sixdof)
    still, gusty, tiny = np.empty_like(X), np.empty_like(X), np.empty_like(X)
    sk.derivative(X, U, np.zeros((len(X), 6)), *model, still)
    gust = rng.uniform(-1.0, 1.0, (len(X), 6)) * [5.0, 5.0, 5.0, 0.1, 0.1, 0.1]
    sk.derivative(X, U, gust * 1e-9, *model, tiny)
    sk.derivative(X, U, gust, *model, gusty)
    np.testing.assert_allclose(tiny, still, rtol=1e-6, atol=1e-6)
    # the kinematics (quaternion and position rates) do not see the air
    np.testing.assert_array_equal(gusty[:, 6:], still[:, 6:])
    assert np.all(np.abs(gusty[:, :6] - still[:, :6]).max(axis=0) > 1e-6)


def _compare(a_results, b_results):
    for a, b in zip(a_results, b_results):
        assert a.diverged == b.diverged, a.name
        for f in ('x', 'y', 'u_cmd', 'delta', 'u_eff', 'effectiveness'):
            close(getattr(a, f), getattr(b, f))
        np.testing.assert_array_equal(a.saturated, b.saturated)


def test_closed_loop_6dof_pftc_equals_numpy(sixdof, trim, config_dir):
    """Scenario 2 (Scenario 1 with the paper's uncertainty) for 20 s with the Theorem 2 6-DOF
    PFTC: its elevon outage under a constant and a time-varying F, a stuck canard followed by
    an intermittent hardover under F = -I, a loss of effectiveness without F; and a short run
    with rate-limited actuators."""
    dm = load_design_model(config_dir)
    g = load_gains(config_dir / 'gains' / 'sixdof_theorem2.json', dm)
    s2 = load_scenario(config_dir / 'scenarios' / 'scenario2.yaml')
    reals = s2.realisations
    assert reals[4].time_varying
    runs = sixdof_runs(s2.with_changes(realisations=(reals[0], reals[4])), g, dm)
    stuck = s2.with_changes(realisations=(reals[1],), faults=(
        validate_fault('rc', 'stuck', 5.0) + validate_fault('loe', 'hardover', 8.0, 3.0, 0.09)))
    loe = s2.with_changes(realisations=(), faults=validate_fault(['rie', 'lie'],
                                                                 'loss_of_effectiveness', 3.0,
                                                                 value=0.3))
    runs += sixdof_runs(stuck, g, dm) + sixdof_runs(loe, g, dm)
    limited = stuck.with_changes(duration=3.0, actuators=ActuatorParams(rate_limit=1.0),
                                 faults=validate_fault('loe', 'hardover', 1.0, value=0.2))
    runs += sixdof_runs(limited, g, dm)
    plant = sixdof_plant(sixdof, trim, s2.uncertainty)
    numpy_results = simulate(plant, runs)
    compiled = simulate(plant, runs, engine='compiled')
    _compare(numpy_results, compiled)


def test_campaign_rows_equal_numpy_and_runs_leave_the_domain_at_the_same_period():
    """Two samples of the default campaign on the 6-DOF, every controller: a sequence of
    stuck elevons and a canard outage under a constant F, and an elevon hardover; five runs
    leave the data's domain. Every row field equal (floats to TOL), the losses at the same
    time and for the same reason."""
    from pathlib import Path
    c = load_campaign(Path(__file__).resolve().parents[1] / 'config' / 'campaigns' /
                      'faults.yaml')
    six = dataclasses.replace(c, samples=11, plant=Spec('const', ('sixdof',)))
    model = load_linear_model(six.model_path)
    rows = {}
    for engine in ('numpy', 'auto'):
        ctx = cp.make_context(six, model, engine=engine)
        draws = [draw_sample(six, i, ctx.sets) for i in (8, 10)]
        rows[engine] = cp.run_samples(ctx, draws, [parse_draw(six, d) for d in draws])
    lost = 0
    for a, b in zip(rows['numpy'], rows['auto']):
        assert a.keys() == b.keys()
        assert (a['engine'], b['engine']) == ('rk4', 'compiled')      # the path each flew
        lost += not a['in_domain']
        for k, va in a.items():
            vb = b[k]
            if k == 'engine':
                continue
            if isinstance(va, float):
                assert (math.isnan(va) and math.isnan(vb)) or va == vb or \
                    abs(va - vb) <= TOL * (1 + abs(va)), k
            elif isinstance(va, list):
                close(np.array(va, dtype=float), np.array(vb, dtype=float))
            else:
                assert va == vb, (k, va, vb)
    assert lost == 5


def test_engine_choice(sixdof, trim, config_dir, admire):
    from admire_sim_ros.aircraft.linear_model import LinearAircraft
    from admire_sim_ros.sensors import SensorParams
    s1 = load_scenario(config_dir / 'scenarios' / 'scenario1.yaml').with_changes(duration=0.05)
    K = load_gains(config_dir / 'gains' / 'pftc_theorem1.json', admire).K
    with pytest.raises(ValueError, match='not the 6-DOF'):
        simulate(LinearAircraft(admire), [Run('lin', s1, K)], engine='compiled')
    noisy = s1.with_changes(sensors=SensorParams(noise_std=(1e-3,) * 5))
    plant = SixDofAircraft(sixdof, trim)
    # sensor errors fly compiled too: the noise stream of numpy's Sensors
    _compare(simulate(plant, [Run('noisy', noisy, K)]),
             simulate(plant, [Run('noisy', noisy, K)], engine='compiled'))
    _compare(simulate(plant, [Run('s1', s1, K)]), simulate(plant, [Run('s1', s1, K)], engine='auto'))
    with pytest.raises(ValueError, match='engine'):
        simulate(plant, [Run('s1', s1, K)], engine='fast')
