"""pftc-design: the offline design step. Reads design configs, synthesises, certifies, writes gains.

    pftc-design config/design/theorem1.yaml [more.yaml ...] [-o OUT.json | --output-dir DIR] [-q]
    python -m pftc_ros.cli.design ...

The design config's fields are those of pftc_ros.synthesis.design (its module docstring), which
does the work; this module parses the command line and reports.

Exit status: 0 all designs written; 1 a design failed, or its gains file could not be written
(a full disk: no file written for it); 2 a config was refused (pftc_ros.synthesis.design's
LIMITS included), or its output cannot be written (under a device or a file, a read-only
mount) or is an existing file that is not a gains file (replaced only with --overwrite),
checked before the design starts.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from admire_sim_ros.files import write_failure
from pftc_ros.synthesis.design import ConfigError, load_config, run_design, summary
from pftc_ros.synthesis.gains import output_refusal
from pftc_ros.synthesis.lmi import DesignError


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='pftc-design',
        description='Synthesise and certify PFTC gains (Theorem 1/2) and the baselines, and '
                    'write gains files for the controller node.')
    parser.add_argument('configs', nargs='+', type=Path, help='design config YAML file(s)')
    parser.add_argument('-o', '--output', type=Path,
                        help='gains file to write (only with a single config; default: the '
                             "config's output field)")
    parser.add_argument('--output-dir', type=Path,
                        help="write each gains file into this folder (under the config's output "
                             'file name) instead of where the config says')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace an existing output that is not a gains file (refused '
                             'otherwise; a gains file there is replaced)')
    parser.add_argument('-q', '--quiet', action='store_true', help='print one line per design')
    return parser


def _design_one(cfg_path: Path, args) -> int:
    """Design one config and print its summary; the exit status it asks for (0, 1 or 2)."""
    try:
        cfg = load_config(cfg_path)
        output = args.output
        if args.output_dir and 'output' in cfg:
            output = args.output_dir / Path(cfg['output']).name
        refusal = output_refusal(output or cfg.get('output', ''), args.overwrite)
        if refusal:
            raise ConfigError(f'{cfg_path}: output: {refusal}')
        log = None if args.quiet else (lambda line: print('  ' + line, flush=True))
        payload, path = run_design(cfg, output, log)
    except ConfigError as exc:
        print(f'pftc-design: config refused: {exc}', file=sys.stderr)
        return 2
    except DesignError as exc:
        print(f'pftc-design: design failed, no gains file written: {exc}', file=sys.stderr)
        return 1
    except OSError as exc:               # a full disk, a failing device: nothing half-written
        where = write_failure(exc.filename or cfg_path, exc)
        print(f'pftc-design: {cfg_path}: the gains file was not written: {where} (no file '
              f'left half-written); free room or give another --output, and run the design '
              f'again', file=sys.stderr)
        return 1
    text = summary(payload, path)
    print(text.splitlines()[0] if args.quiet else text)
    return 0


def main(argv=None) -> int:
    """Run pftc-design with the arguments `argv` (default: the command line).

    Returns
    -------
    int
        The exit status: 0, or the worst of the configs' (1 a design failed, 2 a config was
        refused); every config is tried.
    """
    parser = _parser()
    args = parser.parse_args(argv)
    if args.output and len(args.configs) > 1:
        parser.error('--output needs exactly one config')
    if args.output and args.output_dir:
        parser.error('give --output or --output-dir, not both')
    return max([_design_one(cfg_path, args) for cfg_path in args.configs], default=0)


if __name__ == '__main__':
    sys.exit(main())
