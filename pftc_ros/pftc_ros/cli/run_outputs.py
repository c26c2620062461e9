"""The end of a launch: make sure both recordings of a run are there and readable, whatever
happened to the nodes that wrote them, and say whether they are complete.

    python -m pftc_ros.cli.run_outputs --record RUN.npz --rrd RUN.rrd [--bag RUN_bag]
                                       [--scenario FILE]

- the record: if the recorder did not write it (killed, or never started), it is made from
  the recorder's sample stream (every sample it received up to its death), or written empty
  when there is no stream;
- the rerun recording: if the viz bridge did not close it (killed), it is repaired in place
  (a last frame cut short dropped; an empty recording when there is nothing in it);
- the bag (--bag, the recorder's rosbag2 bag): a file the recorder did not close is completed
  (its whole messages kept, summary and footer added) and metadata.yaml rewritten from it; an
  empty bag is written when there is none;
- complete means: all were closed by their writers, no period is missing from the record, the
  rerun recording holds as many samples of alpha as the record (+-2: the listeners may stop a
  period apart) and the bag as many telemetry messages as the record has periods.

Exit status 0 complete, 1 incomplete (each reason printed), 2 a usage error.

    python -m pftc_ros.cli.run_outputs --check --record RUN.npz --rrd RUN.rrd [--out DIR]

before a launch: exit 2, each reason printed, when an output could not be created and written
(under a device or a file, on a read-only mount, a device itself); nothing is written.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from admire_sim_ros.files import is_write_failure, output_problem, write_failure
from admire_sim_ros.scenario import load_scenario
from pftc_ros.sim.bag import BagError, BagWriter, bag_files, file_summary, finish_bag
from pftc_ros.sim.record import (
    ROW,
    RecordError,
    finish,
    load_record,
    load_stream,
    missing,
    recover_hint,
    save_record,
    stream_path,
    to_record,
)
from viz_bridge_ros.flight_log import read_recording, read_scalars, repair_recording


def check_record(record, scenario_file='') -> tuple[dict | None, list[str]]:
    """(the record, problems) after making sure the record file is there and readable."""
    record, problems = Path(record), []
    try:
        if record.stat().st_size > 0:
            rec = load_record(record)
            gaps = missing(rec)
            if gaps:
                problems.append(f'{record}: periods missing: {gaps}')
            return rec, problems
    except (OSError, RecordError):
        pass
    stream = stream_path(record)
    if stream.is_file() and stream.stat().st_size > 0:
        unwritten = f'{record}: not written by the recorder (did it die, or was the disk full?)'
        try:
            scenario = load_scenario(scenario_file) if scenario_file else None
            finish(stream, record, scenario)
            rec = load_record(record)
            return rec, problems + [f'{unwritten}; made from its sample stream {stream}']
        except OSError as exc:           # a full disk: the stream stays the record
            problems.append(f'{unwritten}, and cannot be made now: {write_failure(record, exc)}'
                            f'; {recover_hint(stream, record)}')
            return to_record(*load_stream(stream)), problems
        except (RecordError, ValueError) as exc:
            problems.append(f'{stream}: {exc}')
    else:
        problems.append(f'{record}: no record and no sample stream (the recorder never '
                        f'started?); an empty record written')
    rec = to_record(0.01, np.zeros(0, dtype=ROW))
    try:
        save_record(record, rec)
    except OSError as exc:
        problems.append(f'the empty record was not written: {write_failure(record, exc)}')
    return rec, problems


def check_rrd(rrd, n_record) -> list[str]:
    """The problems of the rerun recording (repaired in place when its writer did not close
    it), and whether it holds as many alpha samples as the record (n_record, +-2)."""
    rrd, problems = Path(rrd), []
    try:
        series, closed = read_recording(rrd)     # also one whose writer was killed
    except (ValueError, RuntimeError, OSError):
        series, closed = None, False             # no recording in it at all
    if not closed:
        try:
            done = repair_recording(rrd)
        except OSError as exc:           # a full disk: an empty recording cannot be written
            done = f'not repaired: {write_failure(rrd, exc)}'
        problems.append(f'{rrd}: not closed by the viz bridge (did it die, or was the disk '
                        f'full?)' + (f'; {done}' if done else '; readable as it is'))
    if series is None:
        try:
            series = read_scalars(rrd)
        except (ValueError, RuntimeError, OSError) as exc:
            return problems + [f'{rrd}: unreadable: {exc}']
    n = len(series.get('outputs/alpha', ((),))[0])
    if n_record is not None and abs(n - n_record) > 2:
        problems.append(f'{rrd}: {n} samples of alpha, the record {n_record}')
    return problems


def output_problems(record, rrd, out=None) -> list[str]:
    """Before a launch starts: why the first of its outputs (the folder `out`, the record,
    its sample stream, the rerun recording) that could not be created and written could not
    (admire_sim_ros.files.output_problem: under a device or a file, on a read-only mount,
    ...); [] when all can."""
    items = [('--out', out, True)] if out else []
    items += [('--record', record, False), ('the sample stream', stream_path(record), False),
              ('--rrd', rrd, False)]
    for what, path, folder in items:
        problem = output_problem(path, folder=folder)
        if problem:
            return [f'{what}: {problem}']
    return []


def check_bag(bag, n_record, record=None) -> list[str]:
    """The problems of the bag (completed in place when the recorder did not close it), and
    whether it holds a telemetry message for each of the record's n_record periods. `record`:
    the run's record, for the command that completes the bag later when it cannot be now."""
    bag = Path(bag)
    if not bag_files(bag):
        BagWriter(bag).close()
        return [f'{bag}: no bag (the recorder never started?); an empty one written']
    try:
        done = finish_bag(bag)
    except BagError as exc:
        return [f'{bag}: {exc}']
    except OSError as exc:     # the file being completed stays as the recorder left it
        later = (f'`pftc-recorder --recover {stream_path(record)} {record}` completes it'
                 if record else '`pftc-recorder --recover STREAM RECORD` completes it')
        return [f'not completed: {write_failure(bag, exc)}; the file being completed stays as '
                f'the recorder left it' + (f'; once there is room, {later}'
                                           if is_write_failure(exc) else '')]
    problems = [f'{bag}: not closed by the recorder (did it die?); {done}'] if done else []
    n = 0
    for path in bag_files(bag):
        summary = file_summary(path)
        n += sum(c for topic, (msgtype, c, _, _) in summary['topics'].items()
                 if msgtype.endswith('/Telemetry'))
    # a recorder killed between its record's write and its bag's leaves the bag one short
    if n_record is not None and abs(n - n_record) > 1:
        problems.append(f'{bag}: {n} telemetry messages, the record {n_record} periods')
    return problems


def main(argv=None) -> int:
    """Check (and complete) both recordings of a run; the exit status (module docstring).
    --check: before the launch, whether its outputs can be written (exit 2 if not)."""
    parser = argparse.ArgumentParser(prog='python -m pftc_ros.cli.run_outputs',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('--record', required=True)
    parser.add_argument('--rrd', required=True)
    parser.add_argument('--bag', default='')
    parser.add_argument('--scenario', default='')
    parser.add_argument('--check', action='store_true', help='before a launch: can each '
                        'output be written? (nothing is written)')
    parser.add_argument('--out', default='', help='with --check: the run\'s folder')
    a = parser.parse_args(argv)
    if a.check:
        problems = output_problems(a.record, a.rrd, a.out or None)
        for p in problems:
            print(f'launch.sh: refused, nothing started: {p}', file=sys.stderr)
        return 2 if problems else 0
    rec, problems = check_record(a.record, a.scenario)
    problems += check_rrd(a.rrd, None if rec is None else len(rec['t']))
    if a.bag:
        problems += check_bag(a.bag, None if rec is None else len(rec['t']), a.record)
    for p in problems:
        print(f'launch.sh: recording incomplete: {p}', file=sys.stderr)
    return 1 if problems else 0


if __name__ == '__main__':
    sys.exit(main())
