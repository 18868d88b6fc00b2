#!/usr/bin/env python3
"""Redraw a campaign's report from its results table.

    campaign_report.py DIR

DIR is the output directory of run_campaign.py (its plan.json and results.parquet). Writes
DIR/report.md, DIR/statistics.json and the PNG figures (quav_sim.study.campaign_report documents
the statistics). Exit codes: 0 written, 2 not a finished campaign directory.
"""

import argparse
import os
import sys

EXIT_OK, EXIT_BAD_INPUT = 0, 2


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='campaign_report.py',
                                     description=__doc__.split('\n\n')[0])
    parser.add_argument('dir', help='output directory of run_campaign.py')
    args = parser.parse_args(argv)
    from quav_sim.study.campaign_runner import PLAN_NAME, RESULTS_NAME
    for name in (PLAN_NAME, RESULTS_NAME):
        if not os.path.isfile(os.path.join(args.dir, name)):
            sys.stderr.write(f'campaign_report.py: error: DIR: got {args.dir!r}, expected the '
                             f'directory of a finished campaign ({name} is missing; '
                             'run_campaign.py --resume finishes one)\n')
            return EXIT_BAD_INPUT
    from quav_sim.study.campaign_report import write_report
    print(write_report(args.dir))
    return EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
