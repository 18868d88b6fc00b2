#!/usr/bin/env python3
"""Fly a formation scenario and score it: the command line of quav-ftc.

    run_formation.py --in-process [--config config/paper.yaml] [--controller nussbaum]
                     [--duration 60] [--set dotted.key=value ...]
                     [--summary out/summary.json] [--trace out/trace.npz] [--windows 0-10,5-10]

Exit codes: 0 success, 2 bad input (one line on stderr), 3 diverged run (summary and trace
are still written up to the step that diverged).
"""

import argparse
import os
import sys

EXIT_OK, EXIT_BAD_INPUT, EXIT_DIVERGED = 0, 2, 3
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_CONFIG = os.path.join(ROOT, 'config', 'paper.yaml')


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line and exits 2."""

    def error(self, message: str) -> None:
        sys.stderr.write(f'{self.prog}: error: {message} (see --help)\n')
        sys.exit(EXIT_BAD_INPUT)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog='run_formation.py', description=__doc__.split('\n\n')[0])
    parser.add_argument('--in-process', action='store_true',
                        help='run the whole loop in this process, without ROS')
    parser.add_argument('--config', default=DEFAULT_CONFIG,
                        help='scenario YAML (default: config/paper.yaml)')
    parser.add_argument('--controller', help='nussbaum | pid | afo (default: from the config)')
    parser.add_argument('--duration', metavar='S', help='simulated time [s] (default: config)')
    parser.add_argument('--set', dest='overrides', action='append', default=[],
                        metavar='KEY=VALUE', help='override a config value (repeatable), e.g. '
                        'timing.neighbour_delay_steps=1 or agents.quav2.reference.yaw_rad=0')
    parser.add_argument('--summary', metavar='PATH', help='write the summary JSON here')
    parser.add_argument('--trace', metavar='PATH', help='write the trace NPZ here')
    parser.add_argument('--windows', metavar='LO-HI,...',
                        help='error windows [s] of the summary (default: '
                        '0-10,5-10,10-30,30-40,40-60,50-60)')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar')
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    # Imported here so that --help and usage errors answer at once.
    from quav_msgs_py.config import load_scenario
    from quav_msgs_py.errors import ConfigError
    from quav_sim.metrics import DEFAULT_WINDOWS_S, parse_windows

    overrides = list(args.overrides)
    if args.controller is not None:
        overrides.append(f'controller.type={args.controller}')
    if args.duration is not None:
        overrides.append(f'timing.duration_s={args.duration}')
    try:
        windows = parse_windows(args.windows) if args.windows else DEFAULT_WINDOWS_S
    except ValueError as exc:
        return fail(f'--windows: {exc}')
    try:
        scenario = load_scenario(args.config, overrides)
        from quav_sim.engine import InProcessEngine
        engine = InProcessEngine(scenario)
    except ConfigError as exc:
        return fail(str(exc))
    if not args.in_process:
        return fail('the distributed system is not available yet: pass --in-process')
    return run_in_process(engine, args, windows)


def fail(message: str) -> int:
    sys.stderr.write(f'run_formation.py: error: {message}\n')
    return EXIT_BAD_INPUT


def run_in_process(engine, args, windows) -> int:
    from quav_sim.report import format_summary
    from quav_sim.run_output import summary_dict, write_summary, write_trace

    scenario = engine.scenario
    bar = None
    progress = None
    if not args.no_progress:
        from tqdm import tqdm
        bar = tqdm(total=round(scenario.timing.duration_s, 6), unit='sim s', file=sys.stderr,
                   bar_format='{l_bar}{bar}| {n:.1f}/{total:.1f} sim s '
                   '[{elapsed}<{remaining}, {rate_fmt}]', dynamic_ncols=True)

        def progress(t_s: float) -> None:
            bar.update(t_s - bar.n)
    try:
        result = engine.run(progress=progress)
    finally:
        if bar is not None:
            bar.close()
    summary = summary_dict(result, windows)
    if args.summary:
        write_summary(args.summary, summary)
    if args.trace:
        write_trace(args.trace, result.trace)
    print(format_summary(summary))
    if result.diverged is not None:
        sys.stderr.write(f'run_formation.py: diverged: {result.diverged}\n')
        return EXIT_DIVERGED
    return EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
