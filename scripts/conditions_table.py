#!/usr/bin/env python3
"""What each controller does in a scenario: a Markdown table from in-process runs.

    conditions_table.py [--config FILE ...] [--controllers nussbaum,pid,afo] [--duration S]
                        [--set key=value ...] [--out TABLE.md] [--json OUT]

For every scenario and controller, one in-process run (the scenario's seed): whether it
completed or diverged (when, which agent, why), the detection delay of each agent with a
scheduled fault, the false alarms (an alarm before an agent's fault, or on a healthy agent),
the position error RMS before the first fault (5 s to the first onset) and the largest
position error of the run. The README's table of real-world conditions comes from
``conditions_table.py --config config/realistic.yaml --config config/rotor_failure.yaml``.
"""

import argparse
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_CONFIGS = [os.path.join('config', 'realistic.yaml'),
                   os.path.join('config', 'rotor_failure.yaml')]


def _ms(value: float | None) -> str:
    return '-' if value is None else f'{value * 1e3:.0f}'


def row(config: str, controller: str, duration_s: float | None, overrides: list[str]) -> dict:
    """One run's findings (a dict of plain values)."""
    import numpy as np
    from quav_core.config import load_scenario
    from quav_sim.run.engine import fault_onsets_s, InProcessEngine
    from quav_sim.run.metrics import position_error_m
    scenario = load_scenario(config, overrides)
    onsets = fault_onsets_s(scenario)
    first = min((t for t in onsets if t is not None), default=None)
    result = InProcessEngine(scenario, controller).run(duration_s=duration_s)
    trace = result.trace
    t = trace['t_s']
    err = position_error_m(trace)
    before = (t >= 5.0) & (t < (first if first is not None else np.inf))
    agents = result.agents
    simulated_s = result.steps_done * scenario.timing.control_period_s
    delays = {name: agents[name]['detection_delay_s'] for name, onset in
              zip(scenario.agent_names, onsets) if onset is not None and onset < simulated_s}
    missed = [name for name, onset in zip(scenario.agent_names, onsets)
              if onset is not None and onset < simulated_s and agents[name]['detected_s'] is None]
    exc = result.diverged
    return {
        'scenario': scenario.name, 'controller': controller,
        'simulated_s': simulated_s,
        'diverged': None if exc is None else {'agent': exc.agent, 't_s': exc.t_s,
                                              'what': exc.what},
        'detection_delay_s': delays, 'missed': missed,
        'false_alarms': int(sum(agents[name]['false_alarms'] for name in agents)),
        'pos_rms_before_fault_m': float(np.sqrt(np.mean(err[before] ** 2)))
        if before.any() else None,
        'pos_max_m': float(np.max(err)) if err.size else None,
    }


def markdown(rows: list[dict]) -> str:
    lines = ['| scenario | controller | outcome | detection delay [ms] | false alarms | '
             'pos RMS 5 s to first fault [mm] | pos max [mm] |',
             '|---|---|---|---|---:|---:|---:|']
    for r in rows:
        d = r['diverged']
        outcome = ('flies to the end' if d is None else
                   f'diverges at {d["t_s"]:.3f} s ({d["agent"]}: {d["what"]})')
        delays = ', '.join(f'{a} {_ms(v)}' for a, v in r['detection_delay_s'].items()) or \
            'no fault reached'
        if r['missed']:
            delays += ' (missed: ' + ', '.join(r['missed']) + ')'
        rms = '-' if r['pos_rms_before_fault_m'] is None else \
            f'{r["pos_rms_before_fault_m"] * 1e3:.1f}'
        mx = '-' if r['pos_max_m'] is None else f'{r["pos_max_m"] * 1e3:.0f}'
        lines.append(f'| {r["scenario"]} | {r["controller"]} | {outcome} | {delays} | '
                     f'{r["false_alarms"]} | {rms} | {mx} |')
    return '\n'.join(lines) + '\n'


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='conditions_table.py',
                                     description=__doc__.split('\n\n')[0])
    parser.add_argument('--config', action='append', help='scenario file (repeatable; default '
                        'config/realistic.yaml and config/rotor_failure.yaml)')
    parser.add_argument('--controllers', default='nussbaum,pid,afo')
    parser.add_argument('--duration', type=float, help='seconds (default: the scenario\'s)')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE')
    parser.add_argument('--out', help='write the Markdown table here too')
    parser.add_argument('--json', help='write the rows as JSON')
    args = parser.parse_args(argv)
    from quav_core.errors import ConfigError
    configs = args.config or [os.path.join(ROOT, c) for c in DEFAULT_CONFIGS]
    controllers = [c for c in args.controllers.split(',') if c]
    bad = [c for c in controllers if c not in ('nussbaum', 'pid', 'afo')]
    if bad or not controllers:
        sys.stderr.write(f'conditions_table.py: error: --controllers: {",".join(bad)} is not '
                         'one of nussbaum, pid, afo\n')
        return 2
    if args.duration is not None and args.duration <= 0:
        sys.stderr.write('conditions_table.py: error: --duration: a positive number of s\n')
        return 2
    rows = []
    try:
        for config in configs:
            for controller in controllers:
                sys.stderr.write(f'conditions_table.py: {config}, {controller}\n')
                rows.append(row(config, controller, args.duration, args.set))
    except ConfigError as exc:
        sys.stderr.write(f'conditions_table.py: error: {exc}\n')
        return 2
    text = markdown(rows)
    sys.stdout.write(text)
    if args.out:
        with open(args.out, 'w', encoding='utf-8') as stream:
            stream.write(text)
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump(rows, stream, indent=1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
