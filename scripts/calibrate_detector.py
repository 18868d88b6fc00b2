#!/usr/bin/env python3
"""Calibrate the fault detector's floor: run a floor campaign and write the floor it gives.

    calibrate_detector.py [CAMPAIGN] [--out DIR] [--resume] [--workers N] [--write FILE]
                          [--no-progress]

CAMPAIGN (default config/campaigns/detector_floor.yaml) is a campaign file with
``report: [floor]``: its fault-free runs give m_r = max over t and agents of |r| - chi(t) each
and the floor, margin x their fraction-quantile (``calibration:``), rounded up to 4 digits; its
runs with faults give the trade-off over floors (quav_sim.study.floor_report). The campaign
runs as run_campaign.py runs it (batched, kept in DIR, default out/campaigns/<name>;
--resume continues it); this prints the calibration, and --write puts the floor on the
``floor:`` line of FILE's top-level ``detector:`` block, every other byte kept, with a comment
saying how it was calibrated.

Exit codes: 0 done; 1 no floor (a fault-free run diverged, a batch failed) or the written
file would not load; 2 bad input (one line on stderr, nothing run); 130 interrupted.
"""

import argparse
import datetime
import json
import os
import sys

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130
PROG = 'calibrate_detector.py'
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_CAMPAIGN = os.path.join(ROOT, 'config', 'campaigns', 'detector_floor.yaml')
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from run_formation import OneLineParser, positive_int  # noqa: E402 - the scripts' own CLI parts


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog=PROG, description=__doc__.split('\n\n')[0])
    parser.add_argument('campaign', nargs='?', default=DEFAULT_CAMPAIGN,
                        help='floor campaign file (default config/campaigns/detector_floor.yaml)')
    parser.add_argument('--out', metavar='DIR', help='output directory (default: '
                        'out/campaigns/<name>)')
    parser.add_argument('--resume', action='store_true', help='continue the campaign in DIR')
    parser.add_argument('--workers', type=positive_int, metavar='N',
                        help='local worker processes (default: one per core)')
    parser.add_argument('--write', metavar='FILE', help="put the floor into this scenario "
                        "file's detector.floor line")
    parser.add_argument('--no-progress', action='store_true', help='no progress output')
    return parser


def fail(message: str, code: int) -> int:
    sys.stderr.write(f'{PROG}: error: {message}\n')
    return code


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from quav_core.errors import ConfigError
    from quav_sim import api
    from quav_sim.study import detector_calibration as dc
    from quav_sim.study import floor_report
    from quav_sim.study.campaign import load_campaign
    from quav_sim.study.campaign_runner import log
    try:
        campaign = load_campaign(args.campaign)
    except ConfigError as exc:
        return fail(str(exc), EXIT_BAD_INPUT)
    if 'floor' not in campaign.report:
        return fail(f'{args.campaign}: campaign.report: expected a list with floor (a floor '
                    'campaign), got ' + repr(list(campaign.report)), EXIT_BAD_INPUT)
    if args.write is not None:
        try:
            with open(args.write, encoding='utf-8', newline='') as stream:
                dc.edit_floor_line(stream.read(), '1', 'probe')
        except (OSError, UnicodeDecodeError) as exc:
            return fail(f'--write: cannot read {args.write}: {getattr(exc, "strerror", exc)}',
                        EXIT_BAD_INPUT)
        except dc.FloorLineError as exc:
            return fail(f'--write: {args.write}: {exc}', EXIT_BAD_INPUT)
        if not os.access(args.write, os.W_OK):
            return fail(f'--write: {args.write} is not writable', EXIT_BAD_INPUT)
    try:
        result = api.run_campaign(args.campaign, out=args.out, resume=args.resume,
                                  workers=args.workers, progress=not args.no_progress,
                                  log=log, prog=PROG)
    except ConfigError as exc:
        return fail(str(exc), EXIT_BAD_INPUT)
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    if result.failed:
        return fail(f'{len(result.failed)} batch(es) failed: no floor (--resume runs them '
                    'again)', EXIT_FAILED)
    with open(os.path.join(result.out_dir, floor_report.JSON_NAME), encoding='utf-8') as stream:
        stats = json.load(stream)
    if 'error' in stats:
        return fail(f'no floor: {stats["error"]}', EXIT_FAILED)
    print(floor_report.text(stats))
    if args.write is not None:
        today = datetime.datetime.now(datetime.timezone.utc).date().isoformat()
        seeds = stats['seeds']
        note = (f'on {today}: {stats["margin"]:g} x the {stats["fraction"]:g}-quantile of '
                f'max(|r| - chi) over {stats["runs"]} fault-free runs of '
                f'{stats["duration_s"]:g} s, seeds {seeds[0]}-{seeds[-1]}, controller '
                f'{stats["controller"]} ({os.path.relpath(campaign.path, ROOT)})')
        try:
            dc.write_floor(args.write, stats['floor'], note)
        except ValueError as exc:
            return fail(f'--write: {exc}', EXIT_FAILED)
        print(f'wrote floor: {dc.format_floor(stats["floor"])} into {args.write}')
    return EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
