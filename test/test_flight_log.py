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
        # the 6-DOF's full state: climbing north at 100 m/s, pitch t/10 rad
        log.outputs(t, np.array([math.radians(t), 0.0, 0.0, 0.0, 0.0]), (0.0, t / 10, 0.0),
                    alpha_abs=0.06, position=(100.0 * t, 0.0, -3000.0 - 10.0 * t),
                    airspeed=100.0 + t)
        log.reference(t, (0.0, 0.0))
        log.commands(t, delta)
        log.positions(t, delta, failed)
        log.faults(t, eff, [False] * 6, [False] * 6, 0.0)
    log.close()
    from viz_bridge_ros.flight_log import open_recording
    df = open_recording(path).reader(index='sim_time').to_pandas()
    return path, df


def test_every_scalar_sample_is_recorded_at_its_time(flight):
    from viz_bridge_ros.flight_log import read_recording, read_scalars
    series = read_scalars(flight[0])
    t, alpha = series['outputs/alpha']
    assert len(t) == 300 and np.allclose(t, np.arange(300) * 0.01, atol=1e-9)
    np.testing.assert_allclose(alpha, t, atol=1e-9)              # degrees of the radians logged
    t, eff = series['effectiveness/ROE']
    assert eff[149] == 1.0 and eff[150] == 0.0
    assert list(series['events/markers'][0]) == [1.5]
    assert read_recording(flight[0])[1]                          # closed by its writer


def test_surfaces_move_at_20_hz_with_their_deflection_and_turn_red_when_failed(flight):
    _, df = flight
    t = df['sim_time'].dt.total_seconds().to_numpy()
    q = df['/aircraft/surfaces/ROE:Transform3D:quaternion']
    mask = q.notna().to_numpy()
    assert mask.sum() == 60                                      # 3 s at 20 Hz
    for ti, qi in zip(t[mask], q[mask]):
        angle = 2 * math.atan2(qi[0][1], qi[0][3])               # about body y
        assert abs(angle - math.radians(10.0 * math.sin(ti))) < 1e-6
    colors = df['/aircraft/surfaces/ROE:Mesh3D:albedo_factor']
    cmask = colors.notna().to_numpy()
    changes = [(ti, int(c[0])) for ti, c in zip(t[cmask], colors[cmask])]
    red = (230 << 24) | (40 << 16) | (40 << 8) | 255            # rerun packs RGBA in a u32
    assert changes[0][0] == 0.0 and changes[0][1] != red
    assert changes[-1] == (1.5, red)


def test_aircraft_is_a_mesh_that_flies_its_path(flight):
    """The airframe a triangle mesh; the aircraft's transform at its position (north, up from
    the start) and attitude; the path behind it; V, theta and altitude series."""
    from viz_bridge_ros.flight_log import SCALE, aircraft_mesh, read_scalars
    path, df = flight
    verts, tris = aircraft_mesh()
    assert len(tris) > 30 and max(max(t) for t in tris) == len(verts) - 1
    span = max(v[1] for v in verts) - min(v[1] for v in verts)
    length = max(v[0] for v in verts) - min(v[0] for v in verts)
    assert 8.0 < span < 9.0 and 14.0 < length < 15.5           # ADMIRE's size, drawn SCALE x
    assert df['/aircraft/airframe:Mesh3D:triangle_indices'].notna().any()
    t = df['sim_time'].dt.total_seconds().to_numpy()
    tr = df['/aircraft:Transform3D:translation']
    m = tr.notna().to_numpy()
    last_t, last = t[m][-1], tr[m].iloc[-1][0]
    np.testing.assert_allclose(last, [100.0 * last_t, 0.0, 10.0 * last_t], atol=1e-6)
    q = df['/aircraft:Transform3D:quaternion'][m].iloc[-1][0]
    assert 2 * math.atan2(-q[1], q[3]) == pytest.approx(last_t / 10, abs=1e-6)   # pitch up
    strips = df['/path/0:LineStrips3D:strips']
    assert strips.notna().sum() >= 5 and SCALE > 1
    series = read_scalars(path)
    np.testing.assert_allclose(series['flight/V'][1], 100.0 + series['flight/V'][0], atol=1e-9)
    np.testing.assert_allclose(series['flight/altitude'][1],
                               3000.0 + 10.0 * series['flight/altitude'][0], atol=1e-9)


def test_the_followed_frame_is_the_aircrafts_position_without_its_attitude(flight):
    """`follow`, the frame of the view that follows the aircraft: at each 3-D sample the
    aircraft's translation, and no rotation (the camera does not roll or pitch with it)."""
    _, df = flight
    at = df['/aircraft:Transform3D:translation']
    follow = df['/follow:Transform3D:translation']
    m = at.notna().to_numpy()
    assert m.sum() == 60 and (follow.notna().to_numpy() == m).all()
    for a, f in zip(at[m], follow[m]):
        assert list(a[0]) == list(f[0])
    for q in df['/follow:Transform3D:quaternion'][m]:
        assert list(q[0]) == [0.0, 0.0, 0.0, 1.0]


def test_the_bank_panel_passes_the_vertical_without_euler_phis_jump(tmp_path):
    """A pull-up through the vertical: Euler phi jumps from 3 to 183 deg where theta passes
    90 deg (yaw-pitch-roll angles flip there), the bank the PFTC holds
    (sixdof.loop_bank_from_euler, what flight/bank shows) moves by less than a degree a
    sample."""
    from admire_sim_ros.aircraft.sixdof import loop_bank_from_euler
    from viz_bridge_ros.flight_log import FlightLog, read_scalars
    path = tmp_path / 'loop.rrd'
    log = FlightLog(path)
    for k in range(200):
        t = k * 0.01
        climb = math.radians(60.0 + 0.3 * k)              # the nose through 90 deg at k = 100
        theta, phi = (climb, math.radians(3.0)) if climb <= math.pi / 2 else \
            (math.pi - climb, math.radians(183.0))
        log.outputs(t, np.zeros(5), (phi, theta, 0.0), alpha_abs=0.1,
                    position=(0.0, 0.0, -3000.0), airspeed=100.0)
    log.close()
    series = read_scalars(path)
    phi, bank = series['flight/phi'][1], series['flight/bank'][1]
    assert np.max(np.abs(np.diff(phi))) == pytest.approx(180.0, abs=1e-6)
    assert np.max(np.abs(np.diff(bank))) < 1.0
    theta = np.radians(series['flight/theta'][1])
    np.testing.assert_allclose(bank, np.degrees(loop_bank_from_euler(theta, np.radians(phi))),
                               atol=1e-9)


def test_a_long_flight_keeps_its_whole_path_in_bounded_blocks(tmp_path, monkeypatch):
    """What the log holds stays bounded however long the flight (the path behind the aircraft
    in blocks of PATH_BLOCK s, here 1 s: 20 points; the send buffers), and the blocks together
    are the whole path: each starts where the one before ends."""
    import viz_bridge_ros.flight_log as fl
    monkeypatch.setattr(fl, 'PATH_BLOCK', 1.0)
    path = tmp_path / 'long.rrd'
    log = fl.FlightLog(path)
    longest = most_buffered = 0
    for k in range(1000):                                        # 10 s at 100 Hz
        t = k * 0.01
        log.outputs(t, np.zeros(5), (0.0, 0.0, 0.0), position=(100.0 * t, 0.0, -3000.0),
                    airspeed=100.0)
        log.positions(t, np.zeros(6))
        longest = max(longest, len(log.trail))
        most_buffered = max(most_buffered, log.buffered)
    log.close()
    assert longest <= 1.0 * fl.RATE_3D + 1
    assert most_buffered <= fl.BATCH * len(log.buffers) + 40
    df = fl.open_recording(path).reader(index='sim_time').to_pandas()
    blocks = [np.array([list(p) for p in df[f'/path/{b}:LineStrips3D:strips'].dropna().iloc[-1][0]])
              for b in range(log.path_block + 1)]
    assert len(blocks) >= 9
    for before, after in zip(blocks, blocks[1:]):
        assert list(before[-1]) == list(after[0])
    whole = np.concatenate([blocks[0]] + [b[1:] for b in blocks[1:]])
    north = whole[:, 0]
    assert np.allclose(np.diff(north), 100.0 / fl.RATE_3D)       # every 20 Hz point, once
    assert north[0] == 0.0 and north[-1] == pytest.approx(100.0 * 9.95)


def test_a_log_with_nowhere_to_send_keeps_nothing():
    """No file, viewer or server: the stream is off (rerun would buffer every sample in memory
    for a sink that never comes), and logging and closing still work."""
    from viz_bridge_ros.flight_log import FlightLog
    log = FlightLog(None)
    assert not log.rec.is_enabled()
    log.outputs(0.0, np.zeros(5), None, alpha_abs=0.05)
    log.positions(0.0, np.zeros(6))
    log.close()


def test_serving_a_viewer_still_records_the_file(tmp_path):
    """serve (a gRPC server for viewers) and a file at once: each has its sink (rerun's
    serve_grpc() after save() replaced the file's: the .rrd then held 1.2 kB and no sample)."""
    import socket

    from viz_bridge_ros.flight_log import FlightLog, read_recording
    with socket.socket() as s:                      # a free port, not rerun's default
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    path = tmp_path / 'served.rrd'
    log = FlightLog(path, serve=True, port=port)
    for k in range(200):
        log.outputs(k * 0.01, np.array([0.001 * k, 0, 0, 0, 0]), None, alpha_abs=0.05)
    log.close()
    series, closed = read_recording(path)
    t, alpha = series['outputs/alpha']
    assert closed and len(t) == 200
    np.testing.assert_allclose(alpha, np.degrees(0.001 * np.arange(200)))


_LOG_200 = """
import sys
import numpy as np
from viz_bridge_ros.flight_log import FlightLog, keep_pandas_out
if sys.argv[2] == 'out':
    keep_pandas_out()
# the first batch rerun builds in a process is not lost (it was the blueprint's first view)
from rerun.blueprint.archetypes import ViewContents
first = [len(b.as_arrow_array()) for b in ViewContents(['a/**', 'b']).as_component_batches()]
assert first == [2], first
log = FlightLog(sys.argv[1])
for k in range(200):
    t = k * 0.01
    log.outputs(t, np.array([0.001 * k, 0, 0, 0, 0]), (0.0, 0.1, 0.0), alpha_abs=0.05,
                position=(100.0 * t, 0.0, -3000.0), airspeed=150.0)
    log.reference(t, (0.0, 0.0))
    log.commands(t, np.zeros(6))
    log.positions(t, np.zeros(6), np.zeros(6, bool))
    log.faults(t, np.ones(6), [False] * 6, [False] * 6, 0.0)
log.close()
print('pandas loaded' if sys.modules.get('pandas') is not None else 'no pandas')
"""


@pytest.mark.parametrize('pandas', ['out', 'allowed'])
def test_the_bridge_process_records_without_pandas(tmp_path, pandas):
    """The viz bridge's entry point keeps pandas out of its process (pyarrow would import it,
    ~40 MB, to ask whether rerun's inputs are pandas objects): the recording is the same."""
    import subprocess
    import sys

    from viz_bridge_ros.flight_log import read_recording
    path = tmp_path / f'{pandas}.rrd'
    out = subprocess.run([sys.executable, '-c', _LOG_200, str(path), pandas],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert 'Warning' not in out.stderr, out.stderr      # rerun warns of a batch it dropped
    assert out.stdout.strip() == ('no pandas' if pandas == 'out' else 'pandas loaded')
    series, closed = read_recording(path)
    t, alpha = series['outputs/alpha']
    assert closed and len(t) == 200
    np.testing.assert_allclose(alpha, np.degrees(0.001 * np.arange(200)))
    assert len(series['surfaces/ROE/position'][0]) == 200 and len(series['flight/V'][0]) == 200
