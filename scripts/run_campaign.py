#!/usr/bin/env python3
"""Run a Monte Carlo campaign: many runs of a scenario, batched, on local cores or on Dask.

    run_campaign.py CAMPAIGN [--out DIR] [--resume] [--workers N | --dask ADDRESS]
                    [--batch-runs N] [--samples N] [--windows LO-HI,...] [--no-progress]
                    [--no-report]

CAMPAIGN is a campaign file (config/campaigns/*.yaml; quav_sim.study.campaign documents the format).
Runs that share their fleet-wide settings step together as one fleet in batches of up to
--batch-runs runs (quav_sim.study.batch); each run of a batch equals the same run alone, whose
command is in the table's `replay` column. Batches run on a process pool of --workers local
processes (default: one per core), or with --dask on an existing Dask cluster (a scheduler
address such as tcp://10.0.0.5:8786). Every finished batch is kept in DIR/parts at once:
after a kill (even SIGKILL), --resume runs only the batches not yet done. At the end,
DIR/results.parquet holds one row per run and agent, and DIR/report.md its statistics and
figures (scripts/campaign_report.py DIR redraws them).

Exit codes: 0 done, 1 some batches failed (named; --resume runs them again), 2 bad input (one
line on stderr, nothing run), 130 interrupted (the finished batches are kept).
"""

import argparse
import os
import sys

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130
PROG = 'run_campaign.py'
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from run_formation import OneLineParser, positive_int  # noqa: E402 - the scripts' own CLI parts


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog=PROG, description=__doc__.split('\n\n')[0])
    parser.add_argument('campaign', help='campaign file (config/campaigns/*.yaml)')
    parser.add_argument('--out', metavar='DIR',
                        help='output directory (default: out/campaigns/<name>)')
    parser.add_argument('--resume', action='store_true',
                        help='continue the campaign in DIR with the batches not yet done')
    parser.add_argument('--workers', type=positive_int, metavar='N',
                        help='local worker processes (default: one per core)')
    parser.add_argument('--dask', metavar='ADDRESS',
                        help='run the batches on the Dask cluster of this scheduler')
    parser.add_argument('--batch-runs', type=positive_int, default=None, metavar='N',
                        help='runs stepped together as one fleet (default: 64)')
    parser.add_argument('--samples', type=positive_int, metavar='N',
                        help='only the first N samples of the campaign (a quick try)')
    parser.add_argument('--trace-runs', metavar='ID,...',
                        help="keep these runs' traces in DIR/traces (default: the campaign's "
                        'trace_runs)')
    parser.add_argument('--windows', metavar='LO-HI,...',
                        help="scoring windows [s] instead of the campaign file's, each inside "
                             'every run (e.g. 0-5,5-20)')
    parser.add_argument('--no-progress', action='store_true', help='no progress output')
    parser.add_argument('--no-report', action='store_true', help='no report.md and figures')
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from quav_core.errors import ConfigError
    from quav_sim import api
    from quav_sim.study.campaign_runner import log
    trace_runs = None
    try:
        if args.trace_runs is not None:
            try:
                trace_runs = [int(v) for v in args.trace_runs.split(',') if v.strip()]
            except ValueError:
                raise ConfigError('--trace-runs', args.trace_runs, 'run ids: ID,ID,...') \
                    from None
        windows = None
        if args.windows is not None:
            from quav_sim.run.metrics import parse_windows
            try:
                windows = parse_windows(args.windows)
            except ValueError as exc:
                raise ConfigError('--windows', args.windows, f'LO-HI,... [s] ({exc})') \
                    from None
        if args.dask and args.workers:
            raise ConfigError('--workers', args.workers, 'nothing with --dask (they exclude '
                              'each other)')
        result = api.run_campaign(args.campaign, out=args.out, resume=args.resume,
                                  workers=args.workers, dask=args.dask,
                                  batch_runs=args.batch_runs, samples=args.samples,
                                  trace_runs=trace_runs, report=not args.no_report,
                                  progress=not args.no_progress, log=log, prog=PROG,
                                  windows=windows)
    except ConfigError as exc:
        sys.stderr.write(f'{PROG}: error: {exc}\n')
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    return EXIT_FAILED if result.failed else EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
