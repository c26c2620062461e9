"""A full disk or a failing device under the run's files: no traceback, what was written before
stays readable, the message names the file, what was kept and how to make the rest, exit 1.

The failures are injected (os.write, numpy's savez made to fail with ENOSPC as a full disk
makes them) or real (/dev/full, whose every write fails with ENOSPC); a launch on a 1.2 MB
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
    # no half record and no temporary file: the stream, and the bag written beside it
    assert sorted(p.name for p in tmp_path.iterdir()) == ['run.samples', 'run_bag']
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


# --- the offline commands: the output folder checked first, a write failure said -----------

def _tiny_campaign(tmp_path, config_dir):
    """A campaign of 6 samples in 2 chunks, 2 s runs (the default campaign's draws)."""
    import yaml
    data = yaml.safe_load((config_dir / 'campaigns' / 'faults.yaml').read_text())
    base = config_dir / 'campaigns'
    data['model'] = str(base / data['model'])
    data['aero_schedule'] = str(base / data['aero_schedule'])
    data['controllers'] = [str(base / c) for c in data['controllers']][:1]
    data.update(name='tiny', samples=6, chunk_size=3)
    data['run']['duration'] = 2.0
    data['faults']['onset'] = {'uniform': [0.5, 1.0]}
    data['faults']['duration'] = {'uniform': [0.2, 0.5]}
    data['manoeuvre']['start'] = {'uniform': [0.2, 0.5]}
    data['manoeuvre']['width'] = {'uniform': [0.3, 1.0]}
    data['score']['return_within'] = 0.5
    path = tmp_path / 'tiny.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_campaign_into_a_folder_it_cannot_write_is_refused_before_any_run(tmp_path,
                                                                           config_dir,
                                                                           capsys):
    from pftc_ros.cli import campaign
    cfg = _tiny_campaign(tmp_path, config_dir)
    assert campaign.main([str(cfg), '--direct', '-q', '--output-dir', '/dev/full/out']) == 2
    err = capsys.readouterr().err
    assert '--output-dir: /dev/full/out/campaign_tiny: /dev/full is a character device' in err


def test_a_campaign_on_a_full_disk_keeps_its_chunks_and_says_resume(tmp_path, config_dir,
                                                                    monkeypatch, capsys):
    """The second chunk's file cannot be written (ENOSPC): exit 1, the first chunk kept whole,
    no temporary file, the message names the file and --resume; a resume then completes."""
    import pyarrow.parquet as pq

    from pftc_ros.campaign import chunks
    from pftc_ros.cli import campaign
    cfg = _tiny_campaign(tmp_path, config_dir)
    real, calls = pq.write_table, []

    def fills_up(table, where, *a, **k):
        calls.append(where)
        if len(calls) == 2:
            Path(where).write_bytes(b'PAR1 half')          # what fitted
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(table, where, *a, **k)
    monkeypatch.setattr(pq, 'write_table', fills_up)
    out = tmp_path / 'out'
    assert campaign.main([str(cfg), '--direct', '-q', '--no-report', '--output-dir',
                         str(out)]) == 1
    err = capsys.readouterr().err
    chunk_dir = out / 'campaign_tiny' / 'chunks'
    assert 'No space left on device (ENOSPC)' in err and '--resume' in err, err
    assert str(chunk_dir / 'samples_00000003.parquet') in err and 'Traceback' not in err, err
    assert sorted(p.name for p in chunk_dir.iterdir()) == ['samples_00000000.parquet']
    monkeypatch.undo()
    assert campaign.main([str(cfg), '--direct', '-q', '--no-report', '--resume',
                         '--output-dir', str(out)]) == 0
    assert len(chunks.read_results(out / 'campaign_tiny')) == 6


def test_the_report_refuses_an_unwritable_folder_before_its_runs(tmp_path, monkeypatch,
                                                                 capsys):
    from pftc_ros.cli import report
    ran = []
    monkeypatch.setattr(report, 'run_scenarios', lambda *a, **k: ran.append(a))
    assert report.main(['--output-dir', '/dev/null/reports', '--linear-only']) == 2
    assert '--output-dir: /dev/null/reports: /dev/null is a character device' in \
        capsys.readouterr().err
    assert ran == []


def test_the_report_on_a_full_disk_exits_1_naming_the_file(tmp_path, monkeypatch, capsys):
    """A figure's write fails with ENOSPC: exit 1, no traceback, the file and what stays
    named."""
    import matplotlib.figure

    from pftc_ros.cli import report
    monkeypatch.chdir(ROOT)

    def full(self, fname, *a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(fname))
    monkeypatch.setattr(matplotlib.figure.Figure, 'savefig', full)
    out = tmp_path / 'reports'
    assert report.main(['--output-dir', str(out), '--linear-only', '--skip-sixdof-pftc']) == 1
    err = capsys.readouterr().err
    assert 'the report is incomplete' in err and 'No space left on device (ENOSPC)' in err
    assert str(out) in err and 'run pftc-report again' in err, err


def test_the_envelope_refuses_an_unwritable_folder_and_says_a_write_failure(tmp_path,
                                                                            monkeypatch,
                                                                            capsys):
    """--output-dir under a device: exit 2 before any evaluation; a .csv that cannot be
    written (ENOSPC) on a 2 x 2 flight grid: exit 1 naming the file, envelope.md not written,
    no traceback."""
    import builtins
    import json

    from pftc_ros.cli import envelope
    from pftc_ros.reports import envelope as report_envelope
    monkeypatch.chdir(ROOT)
    gains = 'config/gains/nominal_p2p.json'
    assert envelope.main([gains, '--output-dir', '/dev/full/env', '-q']) == 2
    assert '--output-dir: /dev/full/env: /dev/full is a character device' in \
        capsys.readouterr().err
    grid = json.loads((ROOT / 'config/admire/admire_linear_grid.json').read_text())
    keep = [(0.4, 1000.0), (0.4, 3000.0), (0.45, 1000.0), (0.45, 3000.0)]
    grid['points'] = [p for p in grid['points'] if (p['mach'], p['altitude_m']) in keep]
    grid['grid'] = dict(grid['grid'], mach=[0.4, 0.45], altitude_m=[1000.0, 3000.0], n_points=4)
    small = tmp_path / 'grid.json'
    small.write_text(json.dumps(grid))

    def full_for_csv(file, mode='r', *a, **k):
        if str(file).endswith('.csv') and 'w' in mode:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(file))
        return builtins.open(file, mode, *a, **k)
    monkeypatch.setattr(report_envelope, 'open', full_for_csv, raising=False)
    out = tmp_path / 'env'
    assert envelope.main([gains, '--grid', str(small), '--output-dir', str(out), '--jobs', '1',
                          '-q']) == 1
    err = capsys.readouterr().err
    assert f'{out / "nominal_p2p.csv"}: No space left on device (ENOSPC)' in err, err
    assert 'envelope.md is not written' in err and not (out / 'envelope.md').exists()


def test_the_fault_audit_on_a_full_disk_goes_on_in_the_nodes_log():
    """The audit log's file refuses a line (/dev/full: ENOSPC): the line and every later one
    go to the node's log instead, said once; no request goes unaudited, nothing is raised."""
    from fault_injector_ros.registry import AuditLog, Outcome
    said = []
    audit = AuditLog('/dev/full', sink=said.append)
    for i in range(3):
        audit.record(0.1 * i, 'inject', {'actuators': ['rc']}, Outcome(True, 'ok', (i + 1,), ''))
    audit.close()
    assert 'audit file not written from here on (/dev/full: No space left on device)' in said[0]
    assert len(said) == 4 and all('"op": "inject"' in line for line in said[1:])


def test_output_problem_names_what_is_wrong_and_leaves_nothing(tmp_path):
    """The one check of an output path every writer uses (admire_sim_ros.files): a device, a
    path under a device or a regular file, /proc, a folder where a file is wanted (and the
    reverse) are refused naming the path; a new path in a writable folder passes, and the
    probe file the check creates is gone."""
    from admire_sim_ros.files import OUTPUT_RULE, output_problem
    plain = tmp_path / 'plain'
    plain.write_text('x')
    refused = {'/dev/full/x.npz': '/dev/full is a character device, not a folder',
               '/dev/null': '/dev/null is a character device',
               str(plain / 'x.npz'): f'{plain} is a regular file, not a folder',
               '/proc/self/x.npz': '/proc/self does not take new files',
               str(tmp_path): f'{tmp_path} is a folder'}
    for path, said in refused.items():
        problem = output_problem(path)
        assert problem and said in problem and OUTPUT_RULE in problem, (path, problem)
    assert 'is a regular file' in output_problem(plain, folder=True)
    assert output_problem(tmp_path / 'new' / 'deeper' / 'run.npz') is None
    assert output_problem(tmp_path / 'new', folder=True) is None
    assert output_problem(plain) is None                   # an existing file may be replaced
    assert sorted(p.name for p in tmp_path.iterdir()) == ['plain']


def test_a_file_replaced_whole_is_the_old_one_or_the_new_one_never_half(tmp_path):
    """admire_sim_ros.files.replaced_whole, which every file the project replaces goes through
    (the record, gains files, chunks, a bag's metadata.yaml and its completed files, the plant's
    progress, the injector's book): a write that fails (a full disk, Ctrl-C) leaves the old file
    as it was and no temporary file, the error naming the file; two writers at once do not share
    a temporary file; the new file has open()'s mode."""
    from admire_sim_ros.files import replaced_whole
    path = tmp_path / 'book.json'
    path.write_text('old')
    for failure in (OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)), KeyboardInterrupt()):
        with pytest.raises(type(failure)) as exc:
            with replaced_whole(path) as tmp:
                tmp.write_text('half')
                raise failure
        assert path.read_text() == 'old'
        assert sorted(p.name for p in tmp_path.iterdir()) == ['book.json']
    assert exc.type is KeyboardInterrupt
    with pytest.raises(OSError) as exc:
        with replaced_whole(path) as tmp:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert exc.value.filename == str(path)
    with replaced_whole(path) as first, replaced_whole(path) as second:
        assert first != second and first.parent == second.parent == tmp_path
        first.write_text('first')
        second.write_text('second')
    assert path.read_text() == 'first'          # the outer block ends last
    umask = os.umask(0o027)
    try:
        with replaced_whole(tmp_path / 'new.json') as tmp:
            tmp.write_text('new')
    finally:
        os.umask(umask)
    assert (tmp_path / 'new.json').stat().st_mode & 0o777 == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ['book.json', 'new.json']
    for where in (tmp_path / 'missing' / 'x.json', tmp_path / 'book.json'):
        with pytest.raises(OSError) as exc:      # no folder; a rename onto a folder refused
            if where.name == 'book.json':
                (tmp_path / 'dir').mkdir()
                where = tmp_path / 'dir'
            with replaced_whole(where) as tmp:
                tmp.write_text('x')
        assert exc.value.filename == str(where) and exc.value.filename2 is None, exc.value
    assert sorted(p.name for p in tmp_path.iterdir()) == ['book.json', 'dir', 'new.json']
