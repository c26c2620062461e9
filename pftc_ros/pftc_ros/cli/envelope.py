"""pftc-envelope: every design checked at every flight condition and every fault case.

    pftc-envelope GAINS.json [GAINS.json ...] [--fault-set FILE] [--grid FILE]
                  [--output-dir reports/envelope] [--jobs N] [-q]

For each gains file (a single gain, or a gain schedule) and each pair (grid point, fault case)
of the flight grid (config/admire/admire_linear_grid.json, 28 points) and the fault set
(default: normal + every admissible single and double outage, 22 cases): the closed-loop
eigenvalues and the measured peak-to-peak gain from the reference to z_a (the certificate's
own measure; no uncertainty, F = 0). Writes, per design, <name>.csv (every pair) and
<name>.png (the envelope map: a cell per grid point, coloured by the number of fault cases that
stay stable and by the worst gain), and envelope.md with every design's table and map.

Exit status: 0 written; 1 a write failed (a full disk, a device error: the message names
the file and what stays); 2 an input or the output folder was refused (the message names the
file and why; the folder is checked before any evaluation).
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from admire_sim_ros.aircraft.flight_envelope import load_flight_grid
from admire_sim_ros.aircraft.linear_model import ModelError
from admire_sim_ros.files import is_write_failure, output_problem, write_failure
from admire_sim_ros.scenario import ScenarioError, load_scenario
from pftc_ros.reports.envelope import (
    comparison,
    design_point_metrics,
    design_section,
    evaluate_design,
    introduction,
)
from pftc_ros.synthesis.faults import FaultSetError, enumerate_outages, load_fault_set
from pftc_ros.synthesis.gains import GainsFileError, load_any_gains

DEFAULT_GRID = Path('config/admire/admire_linear_grid.json')


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='pftc-envelope',
        description='Evaluate gains files at every flight condition of the grid and every fault '
                    'case: eigenvalues, measured peak-to-peak gain, envelope maps.')
    parser.add_argument('gains', nargs='+', type=Path, help='gains file(s) (single or schedule)')
    parser.add_argument('--fault-set', type=Path,
                        help='fault-set YAML (default: normal + all admissible single and double '
                             'outages)')
    parser.add_argument('--grid', type=Path, default=DEFAULT_GRID,
                        help=f'flight grid file (default {DEFAULT_GRID})')
    parser.add_argument('--output-dir', type=Path, default=Path('reports/envelope'))
    parser.add_argument('--jobs', type=int, default=min(2, os.cpu_count() or 1),
                        help='processes to spread the grid points over (default 2)')
    parser.add_argument('--scenario', type=Path, default=Path('config/scenarios/scenario1.yaml'),
                        help='scenario of the Table 2 comparison at each design point '
                             '(default: the paper\'s Scenario 1)')
    parser.add_argument('-q', '--quiet', action='store_true', help='one line per design')
    return parser


def _inputs(args) -> tuple:
    """(scenario, grid, designs, fault set of each design) of the command line; the loaders'
    errors pass through."""
    scenario = load_scenario(args.scenario)
    grid = load_flight_grid(args.grid)
    loaded = [load_any_gains(path, grid) for path in args.gains]
    fault_sets = []
    for g in loaded:
        if args.fault_set is not None:
            fault_sets.append(load_fault_set(args.fault_set, g.design_model))
        else:
            fault_sets.append(enumerate_outages(g.design_model, 2))
    return scenario, grid, loaded, fault_sets


def main(argv=None) -> int:
    """Run pftc-envelope with the arguments `argv` (default: the command line).

    Returns
    -------
    int
        The exit status: 0 written, 1 a write failed, 2 an input was refused.
    """
    parser = _parser()
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f'--jobs must be >= 1, got {args.jobs}')
    try:
        scenario, grid, loaded, fault_sets = _inputs(args)
    except (ModelError, GainsFileError, FaultSetError, ScenarioError, OSError) as exc:
        print(f'pftc-envelope: refused: {exc}', file=sys.stderr)
        return 2
    names = [g.name for g in loaded]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        print(f'pftc-envelope: refused: two gains files share the name {dupes}; their outputs '
              f'would overwrite each other', file=sys.stderr)
        return 2
    problem = output_problem(args.output_dir, folder=True)
    if problem:                          # before any evaluation
        print(f'pftc-envelope: refused: --output-dir: {problem}', file=sys.stderr)
        return 2
    try:
        _evaluate(args, scenario, grid, loaded, fault_sets)
    except OSError as exc:
        if not is_write_failure(exc):
            raise
        where = write_failure(exc.filename or args.output_dir, exc)
        print(f'pftc-envelope: stopped: {where}; the designs\' .csv and .png written before '
              f'stay in {args.output_dir}, envelope.md is not written; once there is room, '
              f'run it again', file=sys.stderr)
        return 1
    return 0


def _evaluate(args, scenario, grid, loaded, fault_sets):
    """Every design at every pair, its files and envelope.md written to args.output_dir."""
    out = args.output_dir
    out.mkdir(parents=True, exist_ok=True)
    md = introduction(args.grid.name, grid)
    compared = []
    for g, fault_set in zip(loaded, fault_sets):
        line, table, rows = evaluate_design(g, grid, fault_set, out, args.jobs)
        print(line)
        if not args.quiet:
            print('\n'.join(table))
        md += design_section(g, line, table)
        compared.append((g, rows, design_point_metrics(g, grid, scenario)))
    md += comparison(compared, grid, scenario)
    (out / 'envelope.md').write_text('\n'.join(md) + '\n')
    print(f'pftc-envelope: wrote {out / "envelope.md"}')


if __name__ == '__main__':
    sys.exit(main())
