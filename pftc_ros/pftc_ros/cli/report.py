"""pftc-report: the paper's scenarios on its controllers, Tables 2 and 3 and Figs. 4-9 again.

    pftc-report [--output-dir reports] [--config-dir config] [--linear-only] [--skip-sixdof-pftc]

Runs Scenario 1 with the Theorem 1 PFTC, the LQ/H-infinity PFTC and the nominal controller,
and Scenario 2 with those and the Theorem 2 PFTC (every uncertainty realisation of the scenario
file; the table shows the worst per metric), on the linear ADMIRE; then the same on the
nonlinear 6-DOF (Figs. 8-9; --linear-only skips it) and the 6-DOF PFTC's section
(pftc_ros.reports.sixdof; --skip-sixdof-pftc skips it). Writes report.md (tables with the paper's figures
beside ours, the rows won/tied/lost against the paper's proposed PFTC) and PNG figures, and
prints where. Degrees and seconds in the tables and plots only.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from admire_sim_ros.files import is_write_failure, output_problem, write_failure
from admire_sim_ros.scenario import ScenarioError
from pftc_ros.reports.paper import run_scenarios, write_report
from pftc_ros.reports.sixdof import section as sixdof_section
from pftc_ros.sim.tables import SCENARIOS
from pftc_ros.synthesis.gains import GainsFileError


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='pftc-report', description=__doc__.splitlines()[0])
    parser.add_argument('--output-dir', type=Path, default=Path('reports'),
                        help='where report.md and the figures go (default: reports/)')
    parser.add_argument('--config-dir', type=Path, default=Path('config'),
                        help='the configuration folder (model, gains, scenarios)')
    parser.add_argument('--linear-only', action='store_true',
                        help='skip the nonlinear 6-DOF runs')
    parser.add_argument('--skip-sixdof-pftc', action='store_true',
                        help='skip the 6-DOF PFTC section (its runs take a few minutes)')
    return parser


def main(argv=None) -> int:
    """Run pftc-report with the arguments `argv` (default: the command line).

    Returns
    -------
    int
        The exit status: 0 written; 1 a write failed (a full disk, a device error: the
        message names the file); 2 a gains file, scenario or output folder could not be used
        (the folder checked before the runs).
    """
    args = _parser().parse_args(argv)
    t0 = time.perf_counter()
    problem = output_problem(args.output_dir, folder=True)
    if problem:                          # before the runs: a folder that cannot be written
        print(f'pftc-report: --output-dir: {problem}', file=sys.stderr)
        return 2
    try:
        runs = run_scenarios(args.config_dir)
        nonlinear = None if args.linear_only else run_scenarios(args.config_dir, 'sixdof')
        args.output_dir.mkdir(parents=True, exist_ok=True)
        sixdof_lines = None if args.linear_only or args.skip_sixdof_pftc else \
            sixdof_section(args.config_dir, args.output_dir)
        path = write_report(args.output_dir, runs, time.perf_counter() - t0, nonlinear,
                            sixdof_lines)
    except OSError as exc:
        if not is_write_failure(exc):
            print(f'pftc-report: {exc}', file=sys.stderr)
            return 2
        where = write_failure(exc.filename or args.output_dir, exc)
        print(f'pftc-report: the report is incomplete: {where}; the figures written before '
              f'stay in {args.output_dir}; once there is room, run pftc-report again',
              file=sys.stderr)
        return 1
    except (GainsFileError, ScenarioError) as exc:
        print(f'pftc-report: {exc}', file=sys.stderr)
        return 2
    n_fig = len(SCENARIOS) * 2 * (1 if nonlinear is None else 2)
    print(f'pftc-report: wrote {path} and {n_fig} figures in {args.output_dir} '
          f'({time.perf_counter() - t0:.1f} s)')
    print(path.read_text().split('## ')[1].split('![')[0])
    return 0


if __name__ == '__main__':
    sys.exit(main())
