#!/usr/bin/env python3
"""Analyse a recorded run: metrics table, summary JSON and the paper's figures, from the bag.

    analyze_bag.py BAG [--out DIR] [--windows 0-10,5-10,...] [--no-figures]

Prints per agent: fault onset (ground truth), detection time and delay, false alarms,
position and attitude error RMS and max per window, the formation shape error, and whether the
bag holds every sample of its run (else which topic lacks how many); writes
DIR/summary.json (the layout of run_formation.py --summary) and DIR/fig5..fig10 PNGs
(default DIR: BAG/analysis). Exit 0, or 2 with one line on stderr for a bad bag or flag.
"""

import argparse
import json
import os
import sys


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='analyze_bag.py', description=__doc__.split('\n\n')[0])
    parser.add_argument('bag', help='rosbag2 directory written by run_formation.py --record')
    parser.add_argument('--out', help='output directory (default: BAG/analysis)')
    parser.add_argument('--windows', help='error windows [s], LO-HI,...')
    parser.add_argument('--no-figures', action='store_true', help='metrics only')
    args = parser.parse_args(argv)

    from quav_core.errors import ConfigError
    from quav_sim import api
    from quav_sim.record.bag_completeness import format_completeness
    from quav_sim.run.report import format_summary
    try:
        result = api.analyze_bag(args.bag, windows=args.windows)
    except ConfigError as exc:
        sys.stderr.write(f'analyze_bag.py: error: {exc}\n')
        return 2
    summary, trace = result.summary, result.trace
    agents = result.agent_names
    counts, completeness = result.extra['message_counts'], result.extra['completeness']
    out = args.out or os.path.join(args.bag, 'analysis')
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, 'summary.json'), 'w', encoding='utf-8') as stream:
        json.dump(summary, stream, indent=2)
        stream.write('\n')
    print(format_summary(summary))
    print()
    print('formation shape error (RMS over graph edges of relative-position error)')
    for label, stats in summary['formation_shape_error'].items():
        if stats:
            print(f'  {label:>8} s: rms {stats["rms_m"] * 1e3:8.2f} mm, '
                  f'max {stats["max_m"] * 1e3:8.2f} mm')
    if summary.get('network'):
        print('network (per directed edge, at the last telemetry sample)')
        for edge, counts in summary['network']['edges'].items():
            print(f'  {edge:>16}: {counts.get("missed_samples", 0):7d} samples lost, '
                  f'{counts.get("stale_steps", 0):7d} steps without fresh data')
    print(f'telemetry period {summary["telemetry_period_s"]:.6g} s; messages per topic: '
          f'{sum(counts.values())} in {len(counts)} topics')
    print(format_completeness(completeness))
    if not args.no_figures:
        from quav_sim.record.figures import paper_figures
        onsets = [summary['agents'][a]['fault_onset_s'] for a in agents]
        detected = [summary['agents'][a]['detected_s'] for a in agents]
        for path in paper_figures(trace, agents, onsets, detected, result.extra['adjacency'],
                                  out):
            print(f'wrote {path}')
    print(f'wrote {os.path.join(out, "summary.json")}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
