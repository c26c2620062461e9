"""A full disk or a failing device under the run's files: no traceback, what was written before
stays readable, the message names the file, what was kept and how to make the rest, exit 1.

The failures are injected (os.write, numpy's savez made to fail with ENOSPC as a full disk
makes them) or real (/dev/full, whose every write fails with ENOSPC); a launch on a 600 kB
tmpfs runs where this user may mount one (root)."""
import errno
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from pftc_ros.sim import record as record_module
from pftc_ros.sim.record import ROW, StreamWriter, load_record, save_record

ROOT = Path(__file__).resolve().parents[1]


def _full_disk(*_args, **_kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def _write_half_then_fail(monkeypatch, after_rows):
    """os.write of the stream: the first `after_rows` rows whole, then half of one (a disk
    that fills up in the middle of a write: the system writes what fits), then ENOSPC."""
    real = os.write
    rows = []

    def write(fd, data):
        if len(rows) < after_rows:
            rows.append(1)
            return real(fd, data)
        if len(rows) == after_rows:
            rows.append(1)
            return real(fd, data[:len(data) // 2])
        _full_disk()
    monkeypatch.setattr(record_module.os, 'write', write)


def test_a_stream_write_that_fails_half_way_raises_and_leaves_whole_rows(tmp_path, monkeypatch):
    path = tmp_path / 'run.samples'
    w = StreamWriter(path, 0.01)
    _write_half_then_fail(monkeypatch, after_rows=50)
    for k in range(50):
        w.write('state', k, [k * 1e-3] + [0.0] * 8)
    with pytest.raises(OSError) as exc:
        w.write('state', 50, [0.0] * 9)             # half of it written: a short write
    assert exc.value.errno == errno.ENOSPC
    size = path.stat().st_size
    assert (size - 64) % ROW.itemsize == 0 and (size - 64) // ROW.itemsize == 50
    rec = load_record(path)
    assert len(rec['t']) == 50 and rec['y'][49, 0] == pytest.approx(0.049)


def test_a_record_that_cannot_be_written_leaves_no_temporary_file(tmp_path, monkeypatch):
    record = tmp_path / 'run.npz'
    record.write_bytes(b'')                         # claimed by launch.sh, empty
    monkeypatch.setattr(record_module.np, 'savez', _full_disk)
    with pytest.raises(OSError):
        save_record(record, {'t': np.zeros(3)})
    assert sorted(p.name for p in tmp_path.iterdir()) == ['run.npz']
    assert record.stat().st_size == 0


def test_an_empty_record_beside_its_stream_is_read_from_the_stream(tmp_path):
    """run.npz left empty (the recorder could not write it: a full disk) reads as what its
    sample stream holds."""
    w = StreamWriter(tmp_path / 'run.samples', 0.01)
    for k in range(7):
        w.write('state', k, [0.1 * k] + [0.0] * 8)
    w.close()
    (tmp_path / 'run.npz').write_bytes(b'')
    rec = load_record(tmp_path / 'run.npz')
    assert len(rec['t']) == 7 and rec['y'][6, 0] == pytest.approx(0.6)


def _frame(k, period=0.01):
    """A telemetry Frame of period k (the linear plant's), as messages.frame_of makes it."""
    from admire_sim_ros.ros.graph.messages import Frame
    return Frame(t=k * period, state_t=k * period, frame=True, y=np.full(5, 1e-3 * k),
                 alpha=0.1, full_state=False, attitude=(0.0, 0.0, 0.0),
                 position_ned=(0.0, 0.0, 0.0), airspeed=0.0, reference=np.zeros(2),
                 command=np.zeros(6), position=np.zeros(6), effectiveness=np.ones(6),
                 stuck=np.zeros(6, bool), hardover=np.zeros(6, bool))


def test_a_recorder_on_a_full_disk_stops_with_exit_1_and_says_how_to_recover(ctx, tmp_path,
                                                                             monkeypatch,
                                                                             capsys):
    """The stream fills the disk at period 120: the recorder keeps the 120 whole periods,
    stops (done, exit status 1), and at its close, the record not writable either, says which
    file, what the stream keeps and the command that makes the record; no temporary file."""
    from rclpy.parameter import Parameter

    from pftc_ros.ros.recorder_node import RecorderNode
    record = tmp_path / 'run.npz'
    node = RecorderNode(context=ctx, parameter_overrides=[
        Parameter('record_file', value=str(record)), Parameter('scenario_file', value=''),
        Parameter('allow_unauthenticated', value=True)])
    # each period is 6 rows (state, lanes, y_ref, u_cmd, delta, effectiveness)
    _write_half_then_fail(monkeypatch, after_rows=6 * 120)
    for k in range(200):
        node.on_telemetry(_frame(k))
    assert node.done and node.exit_status == 1
    monkeypatch.setattr(record_module.np, 'savez', _full_disk)
    node.close()
    out = capsys.readouterr().out
    node.destroy_node()
    assert 'the record was not written' in out and str(record) in out, out
    assert f'pftc-recorder --recover {tmp_path / "run.samples"} {record}' in out, out
    assert '120 samples, 0.00 ... 1.19 s' in out, out
    assert node.exit_status == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ['run.samples']
    rec = load_record(tmp_path / 'run.samples')
    assert len(rec['t']) == 120 and not np.isnan(rec['u_cmd']).any()


def test_recover_onto_a_full_disk_exits_1_naming_the_file(tmp_path):
    """pftc-recorder --recover STREAM /dev/full/...: refused by the file system; exit 1 with
    the file named and the stream's content, no traceback."""
    w = StreamWriter(tmp_path / 'run.samples', 0.01)
    for k in range(5):
        w.write('state', k, [0.0] * 9)
    w.close()
    from pftc_ros.ros.recorder_node import recover
    assert recover([str(tmp_path / 'run.samples'), '/dev/full/run.npz']) == 1


def test_the_end_of_launch_check_on_a_full_disk_keeps_the_stream_and_says_so(tmp_path,
                                                                            monkeypatch):
    """run_outputs (launch.sh's last step) with the record unwritten and no room to write it:
    no traceback; the problem names the file, what the stream keeps and how to recover; the
    record is taken from the stream for the comparison with the .rrd; no temporary file."""
    from pftc_ros.cli.run_outputs import check_record
    w = StreamWriter(tmp_path / 'run.samples', 0.01)
    for k in range(30):
        w.write('state', k, [0.0] * 9)
    w.close()
    (tmp_path / 'run.npz').write_bytes(b'')
    monkeypatch.setattr(record_module.np, 'savez', _full_disk)
    rec, problems = check_record(tmp_path / 'run.npz')
    assert len(rec['t']) == 30
    text = ' '.join(problems)
    assert 'No space left on device (ENOSPC)' in text and 'pftc-recorder --recover' in text
    assert '30 samples' in text
    assert sorted(p.name for p in tmp_path.iterdir()) == ['run.npz', 'run.samples']


def _small_rrd(path, samples=50):
    from viz_bridge_ros.flight_log import FlightLog
    log = FlightLog(path)
    for k in range(samples):
        log.outputs(k * 0.01, np.full(5, 0.01), alpha_abs=0.01)
    log.flush_buffers()
    log.rec.flush()
    return log


def test_an_rrd_cut_short_is_repaired_in_place_without_room_on_the_disk(tmp_path, monkeypatch):
    """repair_recording drops a last frame cut short by truncating the file, which needs no
    room: on a full disk (writing a new file refused) it still repairs, no file left beside
    it."""
    from viz_bridge_ros.flight_log import read_scalars, repair_recording
    rrd = tmp_path / 'run.rrd'
    _small_rrd(rrd).rec.disconnect()
    with open(rrd, 'ab') as f:
        f.write(b'\x01' * 16 + b'\x02' * 7)          # a frame header and a cut payload
    monkeypatch.setattr(Path, 'write_bytes', _full_disk)     # a new file: refused
    done = repair_recording(rrd)
    assert 'dropped' in done
    assert sorted(p.name for p in tmp_path.iterdir()) == ['run.rrd']
    monkeypatch.undo()
    assert len(read_scalars(rrd)['outputs/alpha'][0]) == 50


def test_a_bridge_whose_recording_cannot_be_started_is_refused_naming_it(ctx):
    """/dev/full as the recording: its first bytes are refused (ENOSPC); the bridge does not
    start: a ParameterError naming record_file and why (exit status 2), no traceback."""
    from rclpy.parameter import Parameter

    from admire_sim_ros.ros.graph.params import ParameterError
    from viz_bridge_ros.ros.bridge_node import BridgeNode
    with pytest.raises(ParameterError, match="record_file: '/dev/full' cannot be written .*No "
                                             "space left on device"):
        BridgeNode(context=ctx, parameter_overrides=[
            Parameter('record_file', value='/dev/full'),
            Parameter('allow_unauthenticated', value=True)])


def test_a_bridge_whose_recording_stops_being_written_reports_it_and_exits_1(ctx, tmp_path,
                                                                            capsys, monkeypatch):
    """rerun's file writer stops at a write the disk refuses, and logging goes on into nothing
    (seen on a full tmpfs: its flush then raises 'File-writer thread shut down prematurely'):
    the bridge asks every SINK_CHECK s, stops (done, exit 1) saying which file, and its close
    says the recording is incomplete; what was written stays readable."""
    import time

    from rclpy.parameter import Parameter

    from viz_bridge_ros.flight_log import read_scalars
    from viz_bridge_ros.ros.bridge_node import SINK_CHECK, BridgeNode
    rrd = tmp_path / 'run.rrd'
    node = BridgeNode(context=ctx, parameter_overrides=[
        Parameter('record_file', value=str(rrd)), Parameter('allow_unauthenticated', value=True)])
    for k in range(300):
        node.on_telemetry(_frame(k))
    node.log.flush_buffers()
    node.log.rec.flush()

    def stopped(**_kw):
        raise RuntimeError('File-writer thread shut down prematurely')
    monkeypatch.setattr(node.log.rec, 'flush', stopped)
    deadline = time.monotonic() + SINK_CHECK + 30
    k = 300
    while not node.done and time.monotonic() < deadline:
        node.on_telemetry(_frame(k))
        k += 1
        time.sleep(0.002)
    assert node.done and node.exit_status == 1
    node.close()
    out = capsys.readouterr().out
    node.destroy_node()
    assert f'the rerun recording {rrd} is incomplete' in out and 'shut down' in out, out
    assert node.exit_status == 1
    assert len(read_scalars(rrd)['outputs/alpha'][0]) >= 300


def _can_mount_tmpfs() -> bool:
    if os.geteuid() != 0 or shutil.which('mount') is None:
        return False
    probe = Path('/tmp') / f'pftc-mount-probe-{os.getpid()}'
    probe.mkdir(exist_ok=True)
    ok = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=64k', 'tmpfs', str(probe)],
                        capture_output=True).returncode == 0
    if ok:
        subprocess.run(['umount', str(probe)], capture_output=True)
    probe.rmdir()
    return ok
