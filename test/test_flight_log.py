"""The rerun recording of a flight (viz_bridge_ros.flight_log, ROS-free), read back with rerun's
own reader: every scalar sample on the sim_time timeline, the 3-D surfaces at 20 Hz with the
deflection they were given, and a failed surface turning red when its fault starts."""
import math

import numpy as np
import pytest


@pytest.fixture(scope='module')
def flight(tmp_path_factory):
    from viz_bridge_ros.flight_log import FlightLog
    path = tmp_path_factory.mktemp('rrd') / 'flight.rrd'
    log = FlightLog(path)
    n = 300                                  # 3 s at 100 Hz; ROE fails at 1.5 s
    for k in range(n):
        t = k * 0.01
        delta = np.radians([5.0, -5.0, 10.0 * math.sin(t), 2.0, 3.0, 4.0])
        failed = np.array([False, False, k >= 150, False, False, False])
        eff = np.where(failed, 0.0, 1.0)
        log.outputs(t, np.array([math.radians(t), 0.0, 0.0, 0.0, 0.0]), None, alpha_abs=0.06)
        log.reference(t, (0.0, 0.0))
        log.commands(t, delta)
        log.positions(t, delta, failed)
        log.faults(t, eff, [False] * 6, [False] * 6, 0.0)
    log.close()
    import rerun.chunk as rc
    df = rc.RrdReader(str(path)).store().stream().collect().reader(index='sim_time').to_pandas()
    return path, df


def test_every_scalar_sample_is_recorded_at_its_time(flight):
    from viz_bridge_ros.flight_log import read_scalars
    series = read_scalars(flight[0])
    t, alpha = series['outputs/alpha']
    assert len(t) == 300 and np.allclose(t, np.arange(300) * 0.01, atol=1e-9)
    np.testing.assert_allclose(alpha, t, atol=1e-9)              # degrees of the radians logged
    t, eff = series['effectiveness/ROE']
    assert eff[149] == 1.0 and eff[150] == 0.0
    assert list(series['events/markers'][0]) == [1.5]


def test_surfaces_move_at_20_hz_with_their_deflection_and_turn_red_when_failed(flight):
    _, df = flight
    t = df['sim_time'].dt.total_seconds().to_numpy()
    q = df['/aircraft/surfaces/ROE:Transform3D:quaternion']
    mask = q.notna().to_numpy()
    assert mask.sum() == 60                                      # 3 s at 20 Hz
    for ti, qi in zip(t[mask], q[mask]):
        angle = 2 * math.atan2(qi[0][1], qi[0][3])               # about body y
        assert abs(angle - math.radians(10.0 * math.sin(ti))) < 1e-6
    colors = df['/aircraft/surfaces/ROE:Boxes3D:colors']
    cmask = colors.notna().to_numpy()
    changes = [(ti, int(c[0])) for ti, c in zip(t[cmask], colors[cmask])]
    red = (230 << 24) | (40 << 16) | (40 << 8) | 255            # rerun packs RGBA in a u32
    assert changes[0][0] == 0.0 and changes[0][1] != red
    assert changes[-1] == (1.5, red)
