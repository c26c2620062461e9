"""pftc-campaign: fault campaigns scored against each design's certificate, on Dask.

    pftc-campaign CONFIG.yaml [--scheduler ADDRESS] [--workers N] [--resume] [--output-dir DIR]
    pftc-campaign CONFIG.yaml --replay CONTROLLER:SAMPLE      one run again, alone

Every controller of the campaign file (pftc_ros.campaign.spec) flies every sample drawn from it
(pftc_ros.campaign.sampling), each run scored while it flies (pftc_ros.campaign.scoring) and
judged against what its certificate covers (pftc_ros.campaign.coverage). The runs go in chunks
to a Dask cluster, a local one with --workers processes by default, or the scheduler at
--scheduler (pftc_ros.campaign.execute); --direct runs them in this process. Each finished chunk
is one Parquet file, so an interrupted campaign loses only the chunks in flight and --resume
runs only the missing ones. Output in OUTPUT_DIR/campaign_<name>/: chunks/, summary.md, figures
and replay/ scenario files of the worst cases (pftc_ros.campaign.report; --no-report skips
them). Exit status 0 done, 1 a chunk file, the cluster or the output folder failed, 2 a
campaign file or request that cannot be run, 130 interrupted.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from admire_sim_ros.files import is_write_failure, write_failure
from admire_sim_ros.scenario import ScenarioError
from pftc_ros.campaign.chunks import ChunkError
from pftc_ros.campaign.execute import execute, replay
from pftc_ros.campaign.report import replay_files, write_report
from pftc_ros.campaign.spec import CampaignError, load_campaign


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='pftc-campaign', description=__doc__.split('\n')[0])
    parser.add_argument('config', type=Path, help='campaign file (config/campaigns/faults.yaml)')
    parser.add_argument('--scheduler', help='address of a Dask scheduler (default: a local '
                                            'cluster on this machine)')
    parser.add_argument('--workers', type=int, default=None,
                        help='worker processes of the local cluster (default: one per core)')
    parser.add_argument('--resume', action='store_true',
                        help='run only the chunks not yet in the output folder')
    parser.add_argument('--output-dir', type=Path, default=Path('reports'),
                        help='results go to OUTPUT_DIR/campaign_<name>/ (default reports)')
    parser.add_argument('--direct', action='store_true',
                        help='run the chunks in this process, without Dask')
    parser.add_argument('--replay', metavar='CONTROLLER:SAMPLE',
                        help='run one sample of one controller again and print its row')
    parser.add_argument('--no-report', action='store_true', help='skip summary.md and figures')
    parser.add_argument('-q', '--quiet', action='store_true', help='no progress bar')
    return parser


def _replay(c, out_dir: Path, request: str) -> int:
    """--replay CONTROLLER:SAMPLE: the run flown again, its row printed and its files written."""
    ctl, _, idx = request.rpartition(':')
    if not ctl or not idx.isdigit():
        raise CampaignError(f'--replay: expected CONTROLLER:SAMPLE, got {request!r}')
    result, row, s, claim = replay(c, ctl, int(idx))
    files = replay_files(out_dir, c, s, claim, result, row)
    for k, v in row.items():
        if not k.startswith('_'):
            print(f'{k:>16}: {v}')
    print('wrote ' + ', '.join(str(f) for f in files))
    return 0


def _print_stats(stats: dict):
    """The chunks set aside by a resume, and the runs, chunks and time of this invocation."""
    for a in stats['set_aside']:
        print(f'pftc-campaign: {a.path.name}: {a.reason}; set aside as {a.moved_to} and its '
              f'chunk run again', file=sys.stderr)
    rate = stats['ran'] / stats['wall_s'] * 60 if stats['ran'] else 0.0
    print(f'pftc-campaign: {stats["runs"]} runs in {stats["tasks"]} chunks; ran {stats["ran"]} '
          f'in {stats["wall_s"]:.1f} s ({rate:,.0f} runs/min'
          + (f'; {stats["start_s"]:.1f} s of it bringing the cluster up' if stats['start_s']
             else '') + ')')


def os_failure(exc, what='the campaign') -> str:
    """What to say about an error that ended the command: for a write that failed (a full
    disk, a device error), the file, that the finished chunks stay, and how to go on."""
    if not is_write_failure(exc):
        return str(exc)
    return (f'{what} stopped: {write_failure(exc.filename or "a file of the output", exc)}; '
            f'every chunk finished before stays; once there is room, --resume runs only the '
            f'missing chunks and writes the summary')


def _report(c, out_dir: Path, stats: dict) -> int:
    """summary.md and the figures; the exit status."""
    try:
        summary = write_report(c, out_dir, stats)
    except (ChunkError, OSError) as exc:
        print(f'pftc-campaign: {os_failure(exc, "the summary")}', file=sys.stderr)
        return 1
    print(f'pftc-campaign: wrote {summary}')
    return 0


def main(argv=None) -> int:
    """Run pftc-campaign with the arguments `argv` (default: the command line).

    Returns
    -------
    int
        The exit status: 0 done, 1 a chunk file, the cluster or the output folder failed,
        2 a campaign file or request that cannot be run, 130 interrupted.
    """
    parser = _parser()
    args = parser.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        parser.error('--workers must be >= 1')
    if args.scheduler and args.workers:
        parser.error('--workers is for the local cluster; a scheduler brings its own workers')
    try:
        c = load_campaign(args.config)
        out_dir = args.output_dir / f'campaign_{c.name}'
        if args.replay:
            return _replay(c, out_dir, args.replay)
        stats = execute(c, out_dir, scheduler=args.scheduler, workers=args.workers,
                        resume=args.resume, progress=not args.quiet, direct=args.direct)
    except (CampaignError, ScenarioError) as exc:
        print(f'pftc-campaign: {exc}', file=sys.stderr)
        return 2
    except ChunkError as exc:
        print(f'pftc-campaign: {exc}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('pftc-campaign: interrupted; finished chunks are kept, continue with --resume',
              file=sys.stderr)
        return 130
    except OSError as exc:        # an unreachable scheduler, an output folder not writable
        print(f'pftc-campaign: {os_failure(exc)}', file=sys.stderr)
        return 1
    _print_stats(stats)
    return 0 if args.no_report else _report(c, out_dir, stats)


if __name__ == '__main__':
    sys.exit(main())
