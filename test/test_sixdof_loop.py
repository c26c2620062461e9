"""The 6-DOF with attitude as a quaternion, and the 6-DOF PFTC flying the paper's Scenario 1
(pftc_ros/sixdof_loop.py): bank held, alpha and beta in the band, a loop through the vertical."""
import math

import numpy as np
import pytest

from admire_sim_ros.linear_model import load_model
from admire_sim_ros.scenario import Step, load_scenario
from admire_sim_ros.sixdof import (EULER_STATE_NAMES, altitude, design_model,
                                   euler_angles, to_quaternion_state, wing_bank)
from pftc_ros.faults import load_fault_set
from pftc_ros.gains import load_gains
from pftc_ros.simulate import simulate
from pftc_ros.sixdof_loop import (acceptance, certify_loop, load_design_model, loop_structure,
                                  sideslip_requirement, sixdof_plant, sixdof_runs)


@pytest.fixture(scope='module')
def dmodel(config_dir):
    return load_design_model(config_dir)


def test_design_model_file_is_the_6dof_linearisation(sixdof, trim, dmodel):
    m = design_model(sixdof, trim)
    assert dmodel.state_names == ('alpha', 'beta', 'p', 'q', 'r', 'phi')
    assert dmodel.output_names == ('alpha', 'phi')
    np.testing.assert_allclose(dmodel.A, m.A, atol=1e-12)
    np.testing.assert_allclose(dmodel.B, m.B, atol=1e-12)
    np.testing.assert_array_equal(dmodel.C, m.C)


def test_design_model_file_refuses_bad_names(tmp_path, config_dir):
    text = (config_dir / 'admire' / 'admire_sixdof_design.json').read_text()
    bad = tmp_path / 'bad.json'
    bad.write_text(text.replace('"phi [rad]"', '"phi [deg]"', 1))
    with pytest.raises(ValueError, match='phi'):
        load_model(bad)


def test_quaternion_and_euler_equations_agree(sixdof, trim):
    rng = np.random.default_rng(1)
    X = np.repeat(trim.x[None], 20, axis=0)
    X[:, 1:6] += rng.normal(0, 0.05, (20, 5))
    X[:, 6:9] += rng.uniform(-1.2, 1.2, (20, 3))
    U = np.repeat(trim.u[None], 20, axis=0)
    de = sixdof.derivative_euler(X, U)
    Xq = to_quaternion_state(X)
    dq = sixdof.derivative(Xq, U)
    np.testing.assert_allclose(dq[:, :6], de[:, :6], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(dq[:, 10:], de[:, 9:], rtol=1e-10, atol=1e-9)
    h = 1e-6       # the quaternion's rate gives the Euler rates
    rates = (euler_angles(Xq + h * dq) - euler_angles(Xq)) / h
    np.testing.assert_allclose(rates, de[:, 6:9], atol=1e-5)
    np.testing.assert_allclose(euler_angles(Xq), X[:, 6:9], atol=1e-12)
    # the wing-line bank is phi in level flight, 0 wings-level inverted, and the pitch
    # does not matter with the wings level
    lv = to_quaternion_state(np.array([[148, 0.06, 0, 0, 0, 0, 0.3, 0.0, 0.1, 0, 0, -3000],
                                       [148, 0.06, 0, 0, 0, 0, 0.3, 1.4, 0.0, 0, 0, -3000],
                                       [148, 0.06, 0, 0, 0, 0, 0.3, 0.5, math.pi, 0, 0, -3000]]))
    np.testing.assert_allclose(wing_bank(lv), [0.1, 0.0, 0.0], atol=1e-12)
    assert EULER_STATE_NAMES.index('phi') == 8


def test_sideslip_with_the_elevons_out_is_out_of_reach(sixdof, trim):
    """Why the 6-DOF PFTC does not integrate beta: a steady 1 deg sideslip with level wings
    needs under 2 deg of surface with all six; with the canards alone nothing balances it,
    and adding the rudder it needs more than twice the 25 deg limit."""
    A, B = sixdof.linearise(trim)
    assert sideslip_requirement(A, B, np.ones(6)) < math.radians(2.0)
    assert sideslip_requirement(A, B, [1, 1, 0, 0, 0, 0]) == math.inf
    assert sideslip_requirement(A, B, [1, 1, 0, 0, 0, 0], rudder=True) > math.radians(50.0)
    # nor in a steady turn (bank, roll and yaw rate free): 1 deg of sideslip would need some
    # 160 deg of differential canard (and a yaw rate of ~10 rad/s)
    assert sideslip_requirement(A, B, [1, 1, 0, 0, 0, 0], turning=True) > math.radians(100.0)
    assert sideslip_requirement(A, B, [1, 1, 0, 0, 0, 0], rudder=True,
                                turning=True) > math.radians(50.0)
    assert sideslip_requirement(A, B, np.ones(6), turning=True) < math.radians(2.0)


def test_gains_carry_the_loop_certificate_and_it_holds(config_dir, sixdof, trim, dmodel):
    fault_set = load_fault_set(config_dir / 'fault_sets' / 'paper.yaml', dmodel)
    for name in ('sixdof_theorem1', 'sixdof_theorem2'):
        g = load_gains(config_dir / 'gains' / f'{name}.json', dmodel)
        lc = g.payload['loop_certificate']
        assert lc['passed'] and len(lc['vertices']) == len(fault_set)
        again = certify_loop(sixdof, trim, dmodel, g.K, fault_set, hull_samples=10)
        assert again['passed']
        for a, b in zip(lc['vertices'], again['vertices']):
            assert a['max_real_eigenvalue'] == pytest.approx(b['max_real_eigenvalue'], abs=1e-9)
            assert a['max_real_eigenvalue'] < -0.1
        normal, out = again['vertices']
        # the steady states the loop aims at: wings level and the speed held at both vertices;
        # the reference beta in the normal case only
        for v in (normal, out):
            s = v['steady_state_5_1_deg']
            assert abs(s['phi']) < 1e-9 and abs(s['V']) < 1e-9
            assert s['alpha'] == pytest.approx(math.radians(5.0), abs=1e-9)
        # (the set-point gain is the design model's: the speed loop moves it by up to 3 % here,
        # which the set-point trim takes out in flight)
        assert normal['steady_state_5_1_deg']['beta'] == pytest.approx(math.radians(1.0), rel=0.03)
        assert abs(out['steady_state_5_1_deg']['beta']) < math.radians(0.05)
        assert loop_structure(dmodel, g.K).R_x[1, 1] > 1.0


def test_scenario1_on_the_6dof_meets_the_criteria(config_dir, sixdof, trim, dmodel):
    """Scenario 1, Theorem 1 and Theorem 2 6-DOF PFTCs in one batch: alpha and beta in the
    5 % band within 3 s of the step, alpha within 3 s of the failure (it stays in), |phi| <= 10
    deg while |theta| < 80 deg, the wing-line bank within 10 deg throughout, no working surface
    saturated, in the data's domain. After the outage beta returns to about 0 (out of reach)."""
    s1 = load_scenario(config_dir / 'scenarios' / 'scenario1.yaml')
    runs = []
    for name in ('sixdof_theorem1', 'sixdof_theorem2'):
        runs += sixdof_runs(s1, load_gains(config_dir / 'gains' / f'{name}.json', dmodel), dmodel)
    for res in simulate(sixdof_plant(sixdof, trim), runs):
        a = acceptance(res)
        assert a['passed'], (res.name, a)
        assert abs(a['beta_after_failure_deg']) < 0.2
        # the pull of alpha + 5 deg curves the path up: climbing and slowing, near the vertical
        assert 60.0 < a['theta_range_deg'][1] < 95.0 and a['V_range_mps'][0] > 70.0
        assert a['altitude_change_m'] > 500.0


def test_a_loop_through_the_vertical_is_flown(config_dir, sixdof, trim, dmodel):
    """alpha + 10 deg held from 1 s (50 Hz control to keep the test short): the aircraft pulls
    through the vertical, over the top inverted, down through the vertical and back to level
    flight near its starting altitude about 31 s later, wings level all the way."""
    s = load_scenario(config_dir / 'scenarios' / 'scenario1.yaml').with_changes(
        duration=33.0, control_rate=50.0, integration_substeps=1, faults=(),
        references=(Step(0, 1.0, math.radians(10.0)),))
    g = load_gains(config_dir / 'gains' / 'sixdof_theorem1.json', dmodel)
    res = simulate(sixdof_plant(sixdof, trim), sixdof_runs(s, g, dmodel))[0]
    assert res.diverged is None
    x = res.x
    np.testing.assert_allclose(np.linalg.norm(x[:, 6:10], axis=1), 1.0, atol=1e-9)
    belly_down = x[:, 6]**2 - x[:, 7]**2 - x[:, 8]**2 + x[:, 9]**2      # cos theta cos phi
    theta = euler_angles(x)[:, 1]
    k_top = int(np.argmin(belly_down))
    assert belly_down[k_top] < -0.99                         # inverted over the top
    assert np.max(theta[:k_top]) > math.radians(89.0)        # up through the vertical
    assert np.min(theta[k_top:]) < math.radians(-80.0)       # and down through it
    assert belly_down[-1] > 0.98                             # upright and level again
    assert np.max(np.abs(wing_bank(x))) < math.radians(1.0)
    assert abs(altitude(x)[-1] - 3000.0) < 150.0


def test_pilot_scenario_ends_in_controlled_level_flight(config_dir, sixdof, trim, dmodel):
    """config/scenarios/pilot_sixdof.yaml (doublets, elevon outage at 30 s, hands off from
    44 s) with the Theorem 1 6-DOF PFTC, at 50 Hz control to keep the test short (the report
    flies it at 100 Hz, both PFTCs, with and without the outage): near-level flight at the end
    (|gamma| < 1 deg, theta within 1.5 deg of trim), altitude within 50 m of the start, speed
    within 2 m/s of trim throughout; theta 2 ... 9 deg, the bank within 8 deg, no working
    surface saturated."""
    from admire_sim_ros.sixdof import flight_path_angle
    s = load_scenario(config_dir / 'scenarios' / 'pilot_sixdof.yaml').with_changes(
        control_rate=50.0, integration_substeps=1)
    g = load_gains(config_dir / 'gains' / 'sixdof_theorem1.json', dmodel)
    res = simulate(sixdof_plant(sixdof, trim), sixdof_runs(s, g, dmodel))[0]
    assert res.diverged is None
    x = res.x
    theta = np.degrees(euler_angles(x)[:, 1])
    assert abs(math.degrees(flight_path_angle(x[-1:])[0])) < 1.0
    assert abs(theta[-1] - math.degrees(trim.x[7])) < 1.5
    assert abs(altitude(x)[-1] - 3000.0) < 50.0
    assert np.max(np.abs(x[:, 0] - trim.x[0])) < 2.0
    assert 2.0 < theta.min() and theta.max() < 9.0
    assert np.max(np.abs(np.degrees(wing_bank(x)))) < 8.0
    assert not (res.saturated & (res.effectiveness > 0)).any()
