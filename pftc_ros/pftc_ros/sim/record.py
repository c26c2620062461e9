"""The recorder's file formats (ROS-free): a sample stream written as the samples come, and the
.npz record made from it.

A stream (`<record>.samples`) is a 64-byte header (magic, format version, control period) and
then one fixed-size row per received message, appended with one write() each: kind, control
period index k, and up to nine float64 values. Nothing is kept back in the process, so a
recorder that is killed (SIGKILL included) leaves on disk every row it had written, and
load_stream() reads them; a row cut short by the death is dropped. A recorder restarted on the
same stream appends to it (same header) instead of starting over.

The record (`.npz`: t, y, attitude, y_ref, u_cmd, delta, effectiveness, one row per control
period, NaN where a topic delivered nothing) is built from a stream by to_record(); the
recorder writes it at its close (to a temporary file, then renamed, so a reader never sees half
a file), `pftc-recorder --recover STREAM` after a death.
"""
from __future__ import annotations

import errno
import os
import struct
import zipfile
from pathlib import Path

import numpy as np

from admire_sim_ros.files import replaced_whole
from pftc_ros.sim.metrics import run_metrics, status_line
from pftc_ros.sim.tables import ROWS, format_pair, table_values

MAGIC = b'PFTCSMP1'
HEADER = struct.Struct('<8sId44x')           # magic, version, period; 64 bytes
VERSION = 1
#: kind -> (record array, width); the state row carries y and the attitude together
KINDS = {1: ('state', 9), 2: ('y_ref', 2), 3: ('u_cmd', 6), 4: ('delta', 6),
         5: ('effectiveness', 6), 6: ('lanes', 8)}
KIND_OF = {name: kind for kind, (name, _) in KINDS.items()}
ROW = np.dtype([('kind', '<u1'), ('pad', 'V7'), ('k', '<i8'), ('v', '<f8', (9,))])
WIDTHS = {'y': 5, 'attitude': 4, 'y_ref': 2, 'u_cmd': 6, 'delta': 6, 'effectiveness': 6,
          'lanes': 8}        # lanes voting, lane_in x3, lane_check x3, marks (the telemetry's)
assert HEADER.size == 64 and ROW.itemsize == 88


class RecordError(ValueError):
    """A stream or record that cannot be read, naming the file."""


class StreamWriter:
    """Appends rows to a stream file; every row reaches the operating system at once (an
    unbuffered write), so it outlives the process."""

    def __init__(self, path, period: float):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        header = HEADER.pack(MAGIC, VERSION, float(period))
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        size = os.fstat(fd).st_size
        if size == 0:
            os.write(fd, header)
        else:                             # a restarted recorder: the same run goes on
            with open(self.path, 'rb') as f:
                if f.read(HEADER.size) != header:
                    os.close(fd)
                    raise RecordError(f'{self.path}: a stream of another format or control '
                                      f'period is there already; give another record_file')
            rest = (size - HEADER.size) % ROW.itemsize
            if rest:                      # a row the last writer was killed in the middle of
                os.ftruncate(fd, size - rest)
        self.fd = fd
        self._row = np.zeros(1, dtype=ROW)
        self.rows = 0

    def write(self, name: str, k: int, values):
        """Append one row: array `name` (of KIND_OF) of control period k, its values."""
        row = self._row
        row['kind'] = KIND_OF[name]
        row['k'] = k
        v = row['v'][0]
        v[:] = np.nan
        v[:len(values)] = values
        data = row.tobytes()
        try:
            if os.write(self.fd, data) != len(data):        # a short write: the disk is full
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        except OSError:
            self._drop_partial_row()
            raise
        self.rows += 1

    def _drop_partial_row(self):
        """Cut the stream back to its last whole row (a write that failed half-way leaves part
        of one; shrinking a file needs no room on the disk)."""
        try:
            size = os.fstat(self.fd).st_size
            rest = (size - HEADER.size) % ROW.itemsize if size > HEADER.size else 0
            if rest:
                os.ftruncate(self.fd, size - rest)
        except OSError:
            pass                          # load_stream ignores a partial last row anyway

    def close(self):
        """Close the file (the rows are on disk already)."""
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


def load_stream(path) -> tuple[float, np.ndarray]:
    """(period, rows) of a stream file; a trailing partial row is ignored."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RecordError(f'{path}: {exc.strerror}') from None
    if len(data) < HEADER.size:
        raise RecordError(f'{path}: {len(data)} bytes, shorter than the stream header')
    magic, version, period = HEADER.unpack_from(data)
    if magic != MAGIC or version != VERSION:
        raise RecordError(f'{path}: not a sample stream of version {VERSION}')
    n = (len(data) - HEADER.size) // ROW.itemsize
    rows = np.frombuffer(data, dtype=ROW, count=n, offset=HEADER.size)
    return period, rows


def to_record(period: float, rows: np.ndarray) -> dict:
    """The record (arrays per control period) of the rows of a stream: periods 0 ... the last
    state received; a later row for the same period replaces an earlier one. Empty arrays when
    no state was received."""
    state = rows[rows['kind'] == KIND_OF['state']]
    n = int(state['k'].max()) + 1 if len(state) else 0
    out = {'t': np.arange(n) * period}
    for name, width in WIDTHS.items():
        out[name] = np.full((n, width), np.nan)
    for kind, (name, width) in KINDS.items():
        sel = rows[rows['kind'] == kind]
        sel = sel[(sel['k'] >= 0) & (sel['k'] < n)]
        values = sel['v'][:, :width]
        if name == 'state':
            out['y'][sel['k']] = values[:, :5]
            out['attitude'][sel['k']] = values[:, 5:9]
        else:
            out[name][sel['k']] = values
    return out


def missing(rec) -> dict:
    """Periods each topic did not deliver over the periods the state covers: {array name:
    count}, only where some are missing. The actuators' and the controller's messages of the
    last period follow the plant's last state and may never come: that period is not counted
    for them."""
    gaps = {}
    n = len(rec['t'])
    for name in ('y', 'y_ref', 'u_cmd', 'delta', 'effectiveness'):
        upto = n if name == 'y' else n - 1
        count = int(np.isnan(rec[name][:upto]).all(axis=1).sum()) if upto > 0 else 0
        if count:
            gaps[name] = count
    return gaps


def gap_ranges(rec, name='y') -> list[tuple[float, float]]:
    """(first, last) times of each run of missing periods of one array."""
    miss = np.isnan(rec[name]).all(axis=1)
    if name != 'y' and len(miss):
        miss[-1] = False
    out, start = [], None
    for k, m in enumerate(miss):
        if m and start is None:
            start = k
        elif not m and start is not None:
            out.append((rec['t'][start], rec['t'][k - 1]))
            start = None
    if start is not None:
        out.append((rec['t'][start], rec['t'][len(miss) - 1]))
    return out


def save_record(path, rec: dict):
    """Write the record to `path` (.npz) atomically: a temporary file in the same folder,
    then renamed over."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with replaced_whole(path) as tmp, open(tmp, 'wb') as f:
        np.savez(f, **rec)


def load_record(path) -> dict:
    """A record: an .npz (as the recorder writes it at its close), or a sample stream (what a
    running or killed recorder has written so far)."""
    path = Path(path)
    try:
        with open(path, 'rb') as f:
            head = f.read(len(MAGIC))
    except OSError as exc:
        raise RecordError(f'{path}: {exc.strerror}') from None
    if head == MAGIC:
        return to_record(*load_stream(path))
    if head == b'' and path.suffix == '.npz' and stream_path(path).is_file():
        # an empty record (claimed by launch.sh, never written: its recorder died, or the disk
        # was full when it closed): the samples are in the stream beside it
        return to_record(*load_stream(stream_path(path)))
    try:
        with np.load(path) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise RecordError(f'{path}: not a record ({exc})') from None


def stream_held(stream_file) -> str:
    """What a sample stream holds, in words ('1397 samples, 0.00 ... 13.96 s'), for a message
    after a write failed; '' when it cannot be read."""
    try:
        rec = to_record(*load_stream(stream_file))
    except RecordError:
        return ''
    n = len(rec['t'])
    return f'{n} samples, 0.00 ... {rec["t"][-1]:.2f} s' if n else 'no sample'


def recover_hint(stream_file, record_file) -> str:
    """How to make the record of a stream once a write failed: the command, and what the
    stream holds."""
    held = stream_held(stream_file)
    return (f'the sample stream {stream_file} keeps ' + (f'{held}' if held else 'what was '
            'written') + f'; once there is room, `pftc-recorder --recover {stream_file} '
            f'{record_file}` writes the record (or give a RECORD on a disk with room)')


def stream_path(record_file) -> Path:
    """The sample stream that goes with a record file: run.npz -> run.samples."""
    return Path(record_file).with_suffix('.samples')


def finish(stream_file, record_file, scenario=None, label='ROS graph', extra=None,
           linearisation=None) -> int:
    """Write the record of a stream (the whole stream: a record with no state is written
    empty, so that every run leaves a readable record), say what it holds and what is missing,
    and print the metrics table. Returns 0 when the record is complete, 1 when periods are
    missing."""
    rec = to_record(*load_stream(stream_file))
    save_record(record_file, {**rec, **(extra or {})})    # extra: the recorder's summaries
    n = len(rec['t'])
    if n == 0:
        print(f'pftc-recorder: nothing was recorded; an empty record written to {record_file}',
              flush=True)
        return 0
    print(f'pftc-recorder: {n} samples ({rec["t"][-1]:.2f} s) written to {record_file}',
          flush=True)
    gaps = missing(rec)
    if gaps:
        ranges = gap_ranges(rec, next(iter(gaps)))
        where = ', '.join(f'{a:.2f}-{b:.2f} s' for a, b in ranges[:4]) + (
            f' and {len(ranges) - 4} more' if len(ranges) > 4 else '')
        # every array comes with the telemetry: the most-missed one counts the messages lost
        print(f'pftc-recorder: WARNING: periods missing (NaN in the record): telemetry '
              f'{max(gaps.values())} ({where}; ' + ', '.join(f'{k} {v}' for k, v in gaps.items())
              + ')', flush=True)
    t_fail = None if scenario is None else scenario.failure_time
    if scenario is not None and t_fail is not None and rec['t'][-1] <= t_fail:
        print(f'pftc-recorder: no metrics: the run ended at {rec["t"][-1]:.2f} s, before the '
              f'scenario\'s failure at {t_fail:.2f} s (the table compares before and after '
              f'it)', flush=True)
    elif scenario is not None and n > 1:
        try:
            print(metrics_table(rec, scenario, label, linearisation), flush=True)
        except (ValueError, IndexError) as exc:
            print(f'pftc-recorder: no metrics: {exc}', flush=True)
    return 1 if gaps else 0


def metrics_table(rec, s, label, linearisation=None) -> str:
    """The Table 2/3 rows of a record flown on scenario `s` (markdown; `label` names the run).

    The last period's commands and positions, which follow the last state, repeat the one
    before where they never came (in place, in `rec`). With `linearisation`, the 6-DOF's
    (A_12, B_12) at trim, the last line is the 6-DOF criteria after the failure
    (sixdof_criteria_line).
    """
    # the simulator (scipy and the batch machinery) loads only for a run that ends with a
    # table: a recorder without a scenario never needs it
    from pftc_ros.sim.simulate import Result, Run
    n = len(rec['t'])
    # the last period's command and position follow the last state: repeat them
    for name in ('u_cmd', 'delta', 'effectiveness', 'y_ref'):
        a = rec[name]
        for k in range(1, n):
            if np.isnan(a[k]).all():
                a[k] = a[k - 1]
    y_ref = s.reference(rec['t'])
    res = Result(run=Run(label, s, np.zeros((6, 7))), t=rec['t'], x=rec['y'], y=rec['y'],
                 y_ref=y_ref, u_cmd=rec['u_cmd'], delta=rec['delta'], u_eff=rec['delta'],
                 effectiveness=rec['effectiveness'],
                 saturated=np.abs(rec['u_cmd']) > s.actuators.limit, diverged=None)
    m = run_metrics(res)
    v = table_values(m)
    lines = [f'| metric ({label}, {s.name}) | normal / failure |', '|---|---|']
    for row, row_label in ROWS:
        lines.append(f'| {row_label} | {format_pair(row, v[row], m.status)} |')
    if linearisation is None:
        lines.append(f'{status_line(m)}; saturated: '
                     f'{"yes" if m.saturated_normal or m.saturated_failure else "no"}')
    else:
        lines.append(sixdof_criteria_line(res, rec, s, linearisation))
    return '\n'.join(lines)


def sixdof_criteria_line(res, rec, s, linearisation) -> str:
    """The 6-DOF criteria after the failure (synthesis.sixdof_loop.criteria) of a recorded
    6-DOF flight: the attitude's roll and pitch are Euler phi and theta; `linearisation` is the
    6-DOF's (A_12, B_12) at trim, which says whether the surfaces left can hold the sideslip."""
    from pftc_ros.synthesis.sixdof_loop import criteria, criteria_line, sideslip_holdable
    A_12, B_12 = linearisation
    ref = s.reference(rec['t'][-1:])[0]
    holdable = sideslip_holdable(A_12, B_12, rec['effectiveness'][-1], float(ref[1]),
                                 s.actuators.limit)
    ok = np.all(np.isfinite(rec['attitude'][:, :2]), axis=1)
    working = res.saturated & (np.asarray(res.effectiveness) > 0)
    items = criteria(rec['t'], rec['y'], ref, rec['attitude'][ok, 1], rec['attitude'][ok, 0],
                     s.step_time, s.failure_time, s.period, holdable, bool(working.any()))
    verdict = 'all criteria met' if all(c.holds for c in items) else 'criteria not met: ' + ', '.join(
        c.name for c in items if not c.holds)
    return f'{criteria_line(items)}; {verdict}'
