#!/usr/bin/env python3
"""Figure 11 and its table: one agent's position error under each controller, from bags.

    compare_controllers.py BAG BAG ... [--agent quav1] [--out fig11.png] [--windows 5-10,10-30,50-60]

Each bag is a run recorded with run_formation.py --record (the controller is read from the
bag). Prints position error RMS and max per window for each bag and draws Fig. 11.
"""

import argparse
import os
import sys


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='compare_controllers.py',
                                     description=__doc__.split('\n\n')[0])
    parser.add_argument('bags', nargs='+')
    parser.add_argument('--agent', default='quav1')
    parser.add_argument('--out', default='fig11_comparison.png')
    parser.add_argument('--windows', default='5-10,10-30,50-60')
    args = parser.parse_args(argv)

    from quav_core.errors import ConfigError
    from quav_sim import api
    from quav_sim.record.figures import fig11_comparison
    from quav_sim.run.metrics import position_error_m

    curves, rows, onset = [], [], None
    for bag in args.bags:
        try:
            result = api.analyze_bag(bag, windows=args.windows)
            if args.agent not in result.agent_names:
                raise ConfigError('--agent', args.agent, f'an agent of the bag {bag} '
                                  f'({", ".join(result.agent_names)})')
        except ConfigError as exc:
            sys.stderr.write(f'compare_controllers.py: error: {exc}\n')
            return 2
        summary, trace = result.summary, result.trace
        i = result.agent_names.index(args.agent)
        label = f'{summary["controller"]} ({os.path.basename(os.path.normpath(bag))})'
        curves.append((label, trace['t_s'], position_error_m(trace)[:, i]))
        if onset is None:
            onset = summary['agents'][args.agent]['fault_onset_s']
        rows.append((label, summary['agents'][args.agent]['windows']))
    print(f'{args.agent} position error [mm]')
    print(f'{"controller":<36}{"window s":>10}{"RMS":>12}{"max":>12}')
    for label, per_window in rows:
        for w, stats in per_window.items():
            rms = '-' if stats['pos_rms_m'] is None else f'{stats["pos_rms_m"] * 1e3:.2f}'
            mx = '-' if stats['pos_max_m'] is None else f'{stats["pos_max_m"] * 1e3:.2f}'
            print(f'{label:<36}{w:>10}{rms:>12}{mx:>12}')
    fig11_comparison(curves, onset, args.agent, args.out)
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
