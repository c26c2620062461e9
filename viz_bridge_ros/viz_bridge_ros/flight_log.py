"""Streaming a flight to rerun (ROS-free): the paper's Unit 2, in a viewer instead of FlightGear.

Timeline `sim_time` (s). Entities (degrees in the views, labelled; radians on the topics):

    outputs/alpha, outputs/alpha_ref, outputs/beta, outputs/beta_ref      deg, from trim
    surfaces/<RC..LOE>/command, surfaces/<...>/position, surfaces/limits   deg, with +-limit
    effectiveness/<RC..LOE>                                                 0 ... 1
    events/faults                                                           text log + markers
    flight/V, flight/phi, flight/theta, flight/altitude                     m/s, deg, m (the 6-DOF)
    flight/bank                                                             deg: the bank the
                                                                            6-DOF PFTC holds
                                                                            (sixdof.loop_bank)
    aircraft                                                                3-D: a delta-wing
                                                                            canard mesh at its
                                                                            attitude and position,
                                                                            canards and elevons as
                                                                            plates that deflect,
                                                                            red when failed
    path/<k>                                                                the flight path behind,
                                                                            PATH_BLOCK s of it each
    follow                                                                  the aircraft's position
                                                                            alone: the frame of the
                                                                            view that follows it
    recording/closed                                                        one point: the writer
                                                                            closed the recording

Everything that changes every sample is buffered and sent in columns (send_columns: one call
per entity for about 1,000 samples, or what came in 0.25 s of wall time, so a live viewer lags
at most that much): the scalars, and the 3-D view at 20 Hz of simulated time as transforms of
meshes drawn once (a surface's colour is logged when its fault state changes; the path grows
in blocks of PATH_BLOCK s of simulated time, the newest re-logged every PATH_PERIOD s, so that
a long flight's whole path stays in view at a cost per re-log that does not grow). Logging
archetypes one sample at a time cost about 0.7 ms per control period; in columns it is under a
tenth of that (bench/flight_log_bench.py). A blueprint lays the views out so that all of it
is visible when the viewer opens. The recording goes to an .rrd file (default), to a spawned
viewer, or to a gRPC server for a viewer to connect to; close() flushes it and marks it closed
(recording/closed), so it is complete on a normal end, Ctrl-C or SIGTERM. The file is written
without rerun's footer: the footer's manifest holds about 1 kB of memory per chunk written until
the end, which grew the bridge by 50 MB in a 600 s run (bench/memory_bench.py); without it the
memory stays flat and rerun's readers read the file as a stream. A writer that dies (SIGKILL)
leaves a file without the closed mark, perhaps with its last frame cut short: open_recording()
reads it all the same (as read_scalars and read_recording do), repair_recording() makes it
whole for any rerun tool.
"""
from __future__ import annotations

import errno
import math
import os
import struct
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from admire_sim_ros.aircraft.sixdof import loop_bank_from_euler

SURFACES = ('RC', 'LC', 'ROE', 'RIE', 'LIE', 'LOE')
# Geometry (m, body axes x forward, y right, z down; drawn with z up, y left): a delta-wing
# canard aircraft of ADMIRE's size (15 m long, 8.4 m span; illustrative, not a CAD model),
# drawn SCALE times its size so that it shows beside a flight path kilometres long. Surface
# hinges (x, y) and plate sizes (chord, half span).
SCALE = 8.0
_HINGES = {'RC': (3.3, 1.7), 'LC': (3.3, -1.7), 'ROE': (-5.3, 3.3), 'RIE': (-5.6, 1.6),
           'LIE': (-5.6, -1.6), 'LOE': (-5.3, -3.3)}
_PLATE = {'C': (1.4, 0.8), 'E': (0.9, 0.8)}      # canards all-moving (hinge mid-chord); elevons
#: where the view that follows the aircraft looks from (m from the aircraft, north, west, up):
#: behind it, to its left and above, so that the aircraft (drawn SCALE times) is about a quarter
#: of the view and its path trails away behind it
FOLLOW_EYE = [-155.0, 100.0, 60.0]
PATH_PERIOD = 0.5       # s of simulated time between re-logs of the path
PATH_BLOCK = 60.0       # s of simulated time of path per entity (path/0, path/1, ...)
CLOSED = 'recording/closed'     # a point logged by close(): the writer closed the recording


def _drawn(points):
    """Body-axis points (m) as drawn: y left, z up, SCALE times."""
    p = np.asarray(points, dtype=float)
    return (p * [1.0, -1.0, -1.0] * SCALE).tolist()


def aircraft_mesh():
    """(vertices, triangles) of the airframe without its control surfaces, body axes (m)."""
    v, tri = [], []

    def add(points, faces):
        base = len(v)
        v.extend(points)
        tri.extend([[base + a, base + b, base + c] for a, b, c in faces])

    # fuselage: diamond sections (x, half width, half height), a nose point, a flat tail
    sections = [(5.0, 0.55, 0.6), (2.0, 0.8, 0.75), (-3.0, 0.8, 0.75), (-6.8, 0.6, 0.55)]
    ring = []
    for x, w, h in sections:
        ring.append(len(v))
        add([(x, 0, -h), (x, w, 0), (x, 0, h), (x, -w, 0)], [])
    nose = len(v)
    add([(7.6, 0, 0)], [])
    for i in range(4):
        tri.append([nose, ring[0] + i, ring[0] + (i + 1) % 4])
    for a, b in zip(ring[:-1], ring[1:]):
        for i in range(4):
            j = (i + 1) % 4
            tri += [[a + i, b + i, b + j], [a + i, b + j, a + j]]
    tri += [[ring[-1], ring[-1] + 1, ring[-1] + 2], [ring[-1], ring[-1] + 2, ring[-1] + 3]]
    # the delta wing (leading edge from the root at x 1.0 to the tip, trailing edge ahead of
    # the elevons), the canards' fixed roots and the fin
    for side in (1, -1):
        add([(1.0, 0.7 * side, 0), (-5.4, 4.2 * side, 0), (-5.3, 0.7 * side, 0)], [(0, 1, 2)])
    add([(-1.5, 0, -0.7), (-6.8, 0, -0.6), (-6.2, 0, -3.6), (-5.0, 0, -3.6)],
        [(0, 1, 2), (0, 2, 3)])
    return v, tri


def _plate(kind):
    """A control surface as a plate in its hinge frame (x back from the hinge, y span)."""
    chord, half = _PLATE[kind]
    x0 = chord / 2 if kind == 'C' else 0.0        # canards turn about mid-chord
    return [(x0, -half, 0), (x0 - chord, -half, 0), (x0 - chord, half, 0), (x0, half, 0)], \
        [[0, 1, 2], [0, 2, 3]]
_HEALTHY, _FAILED, _CANARD = (90, 160, 230), (230, 40, 40), (120, 200, 120)
RATE_3D = 20.0          # Hz of simulated time: the 3-D view needs no more
BATCH = 1000            # samples per buffer (on average) that trigger a send
BATCH_WALL = 0.25       # s of wall time a sample may wait in a buffer at most


def keep_pandas_out():
    """For a process that only logs to rerun (the viz bridge, Unit 2): stop pandas from being
    imported. pyarrow's pa.array(), which rerun calls on every component it builds, imports
    pandas when it is installed only to ask whether its input is a pandas object; the bridge
    gives rerun numpy arrays and lists, and pandas costs such a process ~40 MB resident (the
    bridge's peak RSS, a 3 s recording: 152 -> 111 MB). An import finder refuses `pandas`
    (ModuleNotFoundError, as if it were not installed), which pyarrow takes as "no pandas".
    (Not sys.modules['pandas'] = None: pyarrow's compiled import took that None for the
    module, and the first batch rerun built failed - the blueprint's alpha/beta view came out
    empty.) Does nothing if pandas is already loaded; called from the processes' entry
    points, never on import, so a user's own process is left alone."""
    if 'pandas' in sys.modules or any(isinstance(f, _NoPandas) for f in sys.meta_path):
        return
    sys.meta_path.insert(0, _NoPandas())


class _NoPandas:
    """A meta path finder that refuses pandas and its submodules."""

    def find_spec(self, name, path=None, target=None):
        if name == 'pandas' or name.startswith('pandas.'):
            raise ModuleNotFoundError(f'No module named {name!r} (kept out of this process: '
                                      f'viz_bridge_ros.flight_log.keep_pandas_out)', name=name)
        return None


def quaternion_from_euler(roll, pitch, yaw):
    """xyzw quaternion of the yaw-pitch-roll rotation (body to NED), as rerun wants it."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy]


class FlightLog:
    """One flight streamed to rerun (the module docstring lists the entities).

    Record to `path` (.rrd), and/or stream to a spawned viewer (`spawn`), and/or serve gRPC on
    `port` for viewers to connect to (`serve`): all of them at once (one sink each: rerun's
    save(), spawn() and serve_grpc() would each replace the others). `limit` is the surfaces'
    position limit (rad), drawn beside them.
    """

    def __init__(self, path=None, *, spawn=False, serve=False, application_id='pftc',
                 limit=math.radians(25.0), port=9876):
        import rerun as rr  # about 100 MB with pyarrow: only a process that records
        self.rr = rr
        # with nowhere to send it (no file, viewer or server) rerun would keep it all in memory
        self.rec = rr.RecordingStream(application_id, default_enabled=bool(path or spawn or serve))
        self.path = Path(path) if path else None
        sinks = []
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            # no footer: its manifest would grow ~1 kB per chunk until close (module docstring)
            sinks.append(rr.FileSink(str(self.path), write_footer=False))
        if spawn:
            self.rec.spawn(connect=False)          # a viewer listening on rerun's default port
            sinks.append(rr.GrpcSink())
        if serve:
            sinks.append(rr.GrpcServerSink(port=port))
        if sinks:
            self.rec.set_sinks(*sinks)
        self.limit_deg = math.degrees(limit)
        self.last_faults = None
        # entity path -> (kind: 'scalar' or 'transform', [times], [values]): sent in columns
        self.buffers = {}
        self.buffered = 0                # samples waiting in self.buffers
        self.first_buffered = None       # wall time the oldest of them came
        self.last_3d = -math.inf         # the 3-D view is drawn at RATE_3D
        self.trail = []                  # drawn positions of the aircraft (m), this path block
        self.path_block = 0              # path/<path_block> is the block growing
        self.origin = None               # the first position (north, east, altitude)
        self.last_path = -math.inf
        self.t_end = 0.0                 # sim time of the last state (s)
        self.colors = {}                 # surface -> colour last logged
        if self.rec.is_enabled():
            self._send_blueprint()
        self._static()
        self.closed = False

    def _send_blueprint(self):
        """The layout: alpha and beta, the 3-D view that follows the aircraft, the whole path
        and the fault log; each surface with its effectiveness below it (0 ... 1,
        fixed), and V, altitude, theta and the bank the PFTC holds (flight/bank: Euler phi
        jumps by 180 deg where theta passes the vertical; this bank does not). Colours are
        named in the titles and the legends are off (in these small panels a legend covered a
        third of the traces and was cut off)."""
        import rerun.blueprint as rrb  # as rerun in __init__: only where a recording goes
        off = rrb.PlotLegend(visible=False)
        # each surface: its position and command (deg), its effectiveness (0 ... 1) below it
        surfaces = [rrb.Vertical(
            rrb.TimeSeriesView(origin=f'surfaces/{s}', name=f'{s} (deg): position blue, '
                               'command grey', plot_legend=off,
                               contents=[f'surfaces/{s}/**', 'surfaces/limits/**']),
            rrb.TimeSeriesView(origin=f'effectiveness/{s}', name=f'{s} effectiveness',
                               plot_legend=off,
                               axis_y=rrb.ScalarAxis(range=(-0.1, 1.1), zoom_lock=True)),
            row_shares=[2.5, 1]) for s in SURFACES]
        flight = [rrb.TimeSeriesView(origin=f'flight/{n}', name=title, plot_legend=off)
                  for n, title in (('V', 'V (m/s)'), ('altitude', 'altitude (m)'),
                                   ('theta', 'theta (deg)'),
                                   ('bank', 'bank the PFTC holds (deg), not Euler phi'))]
        bp = rrb.Blueprint(
            rrb.Horizontal(
                rrb.Vertical(
                    rrb.TimeSeriesView(origin='/', name='alpha blue, beta orange, their '
                                       'references grey (deg); fault events red points',
                                       contents=['outputs/**', 'events/markers'],
                                       plot_legend=off),
                    rrb.Spatial3DView(origin='follow', name='following the aircraft (drawn '
                                      f'{SCALE:g}x), its path behind it',
                                      contents=['/aircraft/**', '/path/**'],
                                      eye_controls=rrb.EyeControls3D(
                                          kind=rrb.Eye3DKind.Orbital, position=FOLLOW_EYE,
                                          look_target=[0.0, 0.0, 0.0], eye_up=[0.0, 0.0, 1.0])),
                    # the overview wider than tall: rerun fits the scene to the view's height
                    rrb.Horizontal(
                        rrb.Spatial3DView(origin='/', name='the whole path',
                                          contents=['aircraft/**', 'path/**']),
                        rrb.TextLogView(origin='events', name='faults'),
                        column_shares=[1, 2]),
                    row_shares=[2, 3, 1.4]),
                rrb.Vertical(
                    rrb.Grid(*surfaces, grid_columns=2),
                    rrb.Grid(*flight, grid_columns=2),
                    row_shares=[4.0, 1.6]),
                column_shares=[1, 1]),
            # a recording opened afterwards shows the flight at its end, a live one follows it
            rrb.TimePanel(state='collapsed', timeline='sim_time', play_state='following'),
            collapse_panels=True)
        self.rec.send_blueprint(bp)

    def _static(self):
        rr = self.rr
        for name, color in (('outputs/alpha', [31, 119, 180]), ('outputs/beta', [255, 127, 14])):
            self.rec.log(name, rr.SeriesLines(colors=[color], names=[name.split('/')[1] + ' (deg)'],
                                              widths=[2.0]), static=True)
            self.rec.log(name + '_ref', rr.SeriesLines(colors=[[90, 90, 90]],
                                                       names=[name.split('/')[1] + ' reference'],
                                                       widths=[1.0]), static=True)
        for s in SURFACES:
            self.rec.log(f'surfaces/{s}/command', rr.SeriesLines(names=[f'{s} command'],
                                                                 colors=[[150, 150, 150]]),
                         static=True)
            self.rec.log(f'surfaces/{s}/position', rr.SeriesLines(names=[f'{s} position'],
                                                                  colors=[[31, 119, 180]],
                                                                  widths=[2.0]), static=True)
            self.rec.log(f'effectiveness/{s}', rr.SeriesLines(names=[s]), static=True)
        self.rec.log('surfaces/limits/upper', rr.SeriesLines(colors=[[200, 0, 0]],
                                                             names=['+limit']), static=True)
        self.rec.log('surfaces/limits/lower', rr.SeriesLines(colors=[[200, 0, 0]],
                                                             names=['-limit']), static=True)
        self.rec.log('events/markers', rr.SeriesPoints(colors=[[230, 40, 40]], names=['fault'],
                                                       marker_sizes=[6.0]), static=True)
        for name, unit in (('V', 'm/s'), ('altitude', 'm'), ('theta', 'deg'), ('phi', 'deg'),
                           ('bank', 'deg')):
            self.rec.log(f'flight/{name}', rr.SeriesLines(names=[f'{name} ({unit})'],
                                                          widths=[2.0]), static=True)
        verts, tris = aircraft_mesh()
        self.rec.log('aircraft/airframe', rr.Mesh3D(vertex_positions=_drawn(verts),
                                                     triangle_indices=tris,
                                                     albedo_factor=[200, 200, 210]), static=True)
        for s in SURFACES:     # each surface a plate in its own frame, moved by a transform
            pv, pt = _plate(s[-1])
            self.rec.log(f'aircraft/surfaces/{s}', rr.Mesh3D(vertex_positions=_drawn(pv),
                                                              triangle_indices=pt), static=True)

    def _time(self, t):
        self.rr.set_time('sim_time', duration=float(t), recording=self.rec)

    def _buffer(self, path, kind, t, value):
        """Queue one sample for `path`: kind 'scalar' (a float) or 'transform' (translation,
        quaternion)."""
        entry = self.buffers.get(path)
        if entry is None:
            entry = self.buffers[path] = (kind, [], [])
        entry[1].append(float(t))
        entry[2].append(value)
        self.buffered += 1
        if self.first_buffered is None:
            self.first_buffered = time.monotonic()

    def _scalar(self, path, t, value):
        self._buffer(path, 'scalar', t, float(value))

    def _maybe_send(self):
        """Send the buffers when they hold BATCH samples each on average, or the oldest sample has
        waited BATCH_WALL s."""
        if self.first_buffered is None:
            return
        if (self.buffered >= BATCH * len(self.buffers)
                or time.monotonic() - self.first_buffered >= BATCH_WALL):
            self.flush_buffers()

    def _send(self, path):
        kind, times, values = self.buffers[path]
        if not times:
            return
        rr = self.rr
        ns = np.round(np.asarray(times) * 1e9).astype(np.int64)      # whole ns, as set_time
        index = [rr.TimeColumn('sim_time', duration=ns.astype('timedelta64[ns]'))]
        if kind == 'scalar':
            columns = rr.Scalars.columns(scalars=values)
        else:                                # (translation, quaternion) pairs
            columns = rr.Transform3D.columns(translation=[v[0] for v in values],
                                             quaternion=[v[1] for v in values])
        self.rec.send_columns(path, indexes=index, columns=columns)
        self.buffers[path] = (kind, [], [])

    def flush_buffers(self):
        """Send every buffered sample now."""
        for path in list(self.buffers):
            self._send(path)
        self.buffered, self.first_buffered = 0, None

    def outputs(self, t, y, attitude=None, alpha_abs=None, position=None, airspeed=None):
        """y = [alpha, beta, p, q, r] from trim (rad); attitude (roll, pitch, yaw) rad, or None
        (the 5-state model: the body is drawn pitched by the absolute alpha, wings level);
        position (north, east, down) m and airspeed m/s from the 6-DOF, or None."""
        self.t_end = t
        self._scalar('outputs/alpha', t, math.degrees(y[0]))
        self._scalar('outputs/beta', t, math.degrees(y[1]))
        self._scalar('surfaces/limits/upper', t, self.limit_deg)
        self._scalar('surfaces/limits/lower', t, -self.limit_deg)
        if airspeed is not None:
            self._scalar('flight/V', t, airspeed)
        if attitude is not None:
            self._scalar('flight/phi', t, math.degrees(attitude[0]))
            self._scalar('flight/theta', t, math.degrees(attitude[1]))
            self._scalar('flight/bank', t, math.degrees(float(
                loop_bank_from_euler(attitude[1], attitude[0]))))
        at = [0.0, 0.0, 0.0]
        if position is not None:
            n, e, d = (float(v) for v in position)
            self._scalar('flight/altitude', t, -d)
            if self.origin is None:
                self.origin = (n, e, d)
            # NED shown in a z-up frame: north, west, up from the start
            at = [n - self.origin[0], -(e - self.origin[1]), -(d - self.origin[2])]
        if t - self.last_3d >= 1.0 / RATE_3D - 1e-9:
            roll, pitch, yaw = attitude if attitude is not None else (0.0, alpha_abs or y[0], 0.0)
            # NED body attitude shown in a z-up frame: flip y and z
            q = quaternion_from_euler(roll, pitch, yaw)
            self._buffer('aircraft', 'transform', t, (at, [q[0], -q[1], -q[2], q[3]]))
            self._buffer('follow', 'transform', t, (at, [0.0, 0.0, 0.0, 1.0]))
            if position is not None:
                self._path(t, at)
        self._maybe_send()

    def _path(self, t, at):
        """The flight path up to `at` (drawn, m): the block growing re-logged every PATH_PERIOD
        s; a block PATH_BLOCK s long is left as it is (still shown) and the next one starts
        where it ends."""
        self.trail.append(at)
        if t - self.last_path < PATH_PERIOD - 1e-9:
            return
        self._log_path(t)
        if len(self.trail) > PATH_BLOCK * RATE_3D:
            self.trail = [self.trail[-1]]
            self.path_block += 1

    def _log_path(self, t):
        if len(self.trail) < 2:
            return
        self.last_path = t
        self._time(t)
        self.rec.log(f'path/{self.path_block}', self.rr.LineStrips3D(
            [self.trail], colors=[[240, 180, 40]], radii=[1.5]))

    def reference(self, t, ref):
        """The references [alpha, beta] (rad) at sim time t (s)."""
        self._scalar('outputs/alpha_ref', t, math.degrees(ref[0]))
        self._scalar('outputs/beta_ref', t, math.degrees(ref[1]))

    def commands(self, t, u):
        """The six surface commands (rad) at sim time t (s)."""
        for s, v in zip(SURFACES, u):
            self._scalar(f'surfaces/{s}/command', t, math.degrees(v))

    def positions(self, t, delta, failed=None):
        """The six surface positions (rad) at sim time t (s), and the 3-D view's surfaces
        (red where `failed`) at its rate."""
        rr = self.rr
        failed = np.zeros(6, dtype=bool) if failed is None else np.asarray(failed, dtype=bool)
        for s, v in zip(SURFACES, delta):
            self._scalar(f'surfaces/{s}/position', t, math.degrees(v))
        if t - self.last_3d < 1.0 / RATE_3D - 1e-9:
            return
        self.last_3d = t
        for i, (s, v) in enumerate(zip(SURFACES, delta)):
            x, y = _HINGES[s]
            color = _FAILED if failed[i] else (_CANARD if s.endswith('C') else _HEALTHY)
            if self.colors.get(s) != color:
                self._time(t)
                self.rec.log(f'aircraft/surfaces/{s}', rr.Mesh3D.from_fields(albedo_factor=color))
                self.colors[s] = color
            # trailing edge down is positive: a rotation about body y (drawn -y, z up) at the
            # hinge, the plate drawn behind it (canards about mid-chord)
            v = float(v)
            self._buffer(f'aircraft/surfaces/{s}', 'transform', t,
                         ([x * SCALE, -y * SCALE, 0.0],
                          [0.0, math.sin(v / 2), 0.0, math.cos(v / 2)]))

    def lanes(self, t, lanes, lane_in, lane_check, marks):
        """The lanes' status of a period (launch.sh --lanes): per lane 1 in the vote, 0 out,
        and its check code (0 ok, 1 missing, 2 non-finite, 3 out of tolerance); the period's
        marks (1 a lane late, 2 held stages, 4 late stages)."""
        for j in range(lanes):
            self._scalar(f'lanes/lane{j + 1}/in_vote', t, float(lane_in[j]))
            self._scalar(f'lanes/lane{j + 1}/check', t, float(lane_check[j]))
        self._scalar('lanes/marks', t, float(marks))

    def faults(self, t, effectiveness, stuck, hardover, y_alpha_deg=None):
        """Effectiveness series; a text line and a marker when the fault state changes."""
        rr = self.rr
        for s, v in zip(SURFACES, effectiveness):
            self._scalar(f'effectiveness/{s}', t, float(v))
        state = (tuple(np.round(effectiveness, 6)), tuple(stuck), tuple(hardover))
        if state != self.last_faults:
            if self.last_faults is not None:
                self._time(t)
                words = [f'{s} ' + ('outage' if e == 0 else f'effectiveness {e:g}' if e < 1 else
                                    'stuck' if st else 'hardover' if ho else 'healthy')
                         for s, e, st, ho in zip(SURFACES, effectiveness, stuck, hardover)]
                self.rec.log('events/faults', rr.TextLog(f't = {t:.2f} s: ' + ', '.join(words),
                                                         level='WARN'))
                self.rec.log('events/markers', rr.Scalars(0.0 if y_alpha_deg is None
                                                          else y_alpha_deg))
            self.last_faults = state

    def sink_failure(self, timeout=0.1) -> str:
        """'' while the recording's sinks take what is logged, else what rerun said: its file
        writer stops for good at a write that fails (a full disk, a device error), and logging
        goes on into nothing, so a writer asks now and then (a flush that waits at most
        `timeout` s; one that only took longer is no failure)."""
        try:
            self.rec.flush(timeout_sec=timeout)
        except RuntimeError as exc:
            text = str(exc)
            return '' if 'timed out' in text.lower() else text      # slow, not stopped
        return ''

    def close(self) -> str:
        """Flush, log the path to the end and the closed mark, and close the sinks (once).
        Returns '' when the recording was written whole, else what failed (sink_failure: the
        file then holds what was written until then, without the closed mark)."""
        if self.closed:
            return ''
        self.closed = True
        self.flush_buffers()
        if self.last_path < self.t_end:
            self._log_path(self.t_end)           # the path up to the end
        self._time(self.t_end)
        self.rec.log(CLOSED, self.rr.Scalars(1.0))
        failure = self.sink_failure(timeout=10.0)
        self.rec.disconnect()
        return failure


RRD_HEADER = 12          # "RRF2", version, options; then frames: kind u64, length u64, payload


def complete_frames(data: bytes) -> int:
    """Bytes of an .rrd's content that are whole frames: a recorder killed while writing leaves
    its last frame cut short, and rerun's reader refuses the whole file for it."""
    if len(data) < RRD_HEADER or data[:4] != b'RRF2':
        return 0
    off = RRD_HEADER
    while off + 16 <= len(data):
        _, length = struct.unpack_from('<QQ', data, off)
        if off + 16 + length > len(data):
            break
        off += 16 + length
    return off


def open_recording(path):
    """The chunk store of an .rrd (rerun's own reader, rerun.chunk; needs the
    rerun-sdk[catalog] extra the bootstrap installs), whatever state its writer left it in:
    complete (with its footer), without the footer (a writer that was killed: read as a
    stream), or with its last frame cut short (read up to it). Raises ValueError naming the
    file when there is no recording in it at all."""
    import rerun.chunk as rc  # rerun (and pyarrow) load only in the processes that record
    path = Path(path)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')          # "no footer: a legacy format" is expected here
        try:
            return rc.RrdReader(str(path)).store().stream().collect()
        except (RuntimeError, ValueError, OSError):
            pass
        try:
            return rc.RrdReader(str(path)).stream().collect()
        except (RuntimeError, ValueError, OSError):
            pass
        data = path.read_bytes() if path.is_file() else b''
        n = complete_frames(data)
        if n <= RRD_HEADER:
            raise ValueError(f'{path}: no rerun recording in it ({len(data)} bytes)')
        with tempfile.NamedTemporaryFile(suffix='.rrd') as f:
            f.write(data[:n])
            f.flush()
            return rc.RrdReader(f.name).stream().collect()


def repair_recording(path) -> str:
    """Make an .rrd left by a dead writer readable by any rerun tool, in place: its last frame
    cut short is dropped (the file truncated, which needs no room on a full disk); a file with
    no recording at all becomes an empty recording (the layout and no samples). Returns what
    was done ('' when it was whole). OSError when the file cannot be changed (an empty
    recording cannot be written to a full disk)."""
    path = Path(path)
    data = path.read_bytes() if path.is_file() else b''
    n = complete_frames(data)
    if n <= RRD_HEADER:
        failure = FlightLog(path).close()
        if failure:
            raise OSError(errno.EIO, f'an empty recording could not be written ({failure})')
        return f'no recording in it ({len(data)} bytes): an empty one written'
    if n < len(data):
        os.truncate(path, n)
        return f'the last {len(data) - n} bytes (a frame cut short) dropped'
    return ''


def read_scalars(path) -> dict:
    """Every scalar series of a recording: {entity path: (sim times s, values)} (rerun's own
    reader, through open_recording: also a recording whose writer was killed)."""
    return read_recording(path)[0]


def read_recording(path) -> tuple[dict, bool]:
    """(read_scalars(path), whether its writer closed it), reading the file once."""
    store = open_recording(path)
    try:
        df = store.reader(index='sim_time').to_pandas()
    except ValueError:                    # no sample at all: no sim_time timeline
        return {}, False
    t = df['sim_time'].dt.total_seconds().to_numpy()
    out = {}
    for col in df.columns:
        if col.endswith(':Scalars:scalars'):
            mask = df[col].notna().to_numpy()
            values = np.array([float(v[0]) for v in df[col][mask]])
            out[col.split(':')[0].lstrip('/')] = (t[mask], values)
    closed = out.pop(CLOSED, None) is not None
    return out, closed
