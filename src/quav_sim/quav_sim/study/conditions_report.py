"""The conditions section of a campaign report: what each controller does in each scenario
(config/campaigns/conditions.yaml, the table of docs/scenarios.md).

A campaign asks for it with ``report: [conditions]``. One line per run, from the results
table: the scenario (its name) and controller, whether it flew to the end or diverged (when,
which agent, why), the detection delay of each agent whose fault onset the run reached (and
the agents missed), the false alarms over the fleet, the position error RMS over the fleet in
the campaign's first scoring window and the largest position error in its last.
"""

import json
import math
import os

import numpy as np

from quav_sim.study.result_rows import rows_by_run

JSON_NAME = 'conditions.json'


def _ms(value) -> str:
    return '-' if value is None else f'{value * 1e3:.0f}'


def run_lines(cols: dict, windows: list[str]) -> list[dict]:
    """One dict per run of the results table ``cols``, in run order."""
    first, last = windows[0], windows[-1]
    out = []
    for run, rows in rows_by_run(cols):
        i = int(rows[0])
        agents = [str(cols['agent'][r]) for r in rows]
        delays = {a: cols['detection_delay_s'][r] for a, r in zip(agents, rows)
                  if cols['faulty'][r]}
        missed = [a for a, r in zip(agents, rows) if cols['missed_detection'][r]]
        rms = [cols[f'pos_rms_m.{first}'][r] for r in rows]
        peak = [cols[f'pos_max_m.{last}'][r] for r in rows]
        out.append({
            'run': run, 'scenario': str(cols['scenario'][i]) if 'scenario' in cols else '',
            'controller': str(cols['controller'][i]),
            'simulated_s': float(cols['simulated_s'][i]),
            'diverged': None if not cols['diverged'][i] else {
                'agent': cols['diverged_agent'][i], 't_s': cols['diverged_t_s'][i],
                'what': cols['diverged_what'][i]},
            'detection_delay_s': delays, 'missed': missed,
            'false_alarms': int(sum(int(cols['false_alarms'][r]) for r in rows)),
            # The fleet's RMS: every agent has the same number of steps in a window.
            f'pos_rms_m.{first}': (None if any(v is None for v in rms) else
                                   float(math.sqrt(np.mean(np.square(np.asarray(rms,
                                                                                 float)))))),
            f'pos_max_m.{last}': (None if all(v is None for v in peak) else
                                  float(max(v for v in peak if v is not None))),
        })
    return out


def markdown(lines: list[dict], windows: list[str]) -> str:
    first, last = windows[0], windows[-1]
    out = ['| scenario | controller | outcome | detection delay [ms] | false alarms | '
           f'pos RMS {first} s [mm] | pos max {last} s [mm] |',
           '|---|---|---|---|---:|---:|---:|']
    for r in lines:
        d = r['diverged']
        outcome = ('flies to the end' if d is None else
                   f'diverges at {d["t_s"]:.3f} s ({d["agent"]}: {d["what"]})')
        delays = ', '.join(f'{a} {_ms(v)}' for a, v in r['detection_delay_s'].items()) or \
            'no fault reached'
        if r['missed']:
            delays += ' (missed: ' + ', '.join(r['missed']) + ')'
        rms = r[f'pos_rms_m.{first}']
        peak = r[f'pos_max_m.{last}']
        out.append(f'| {r["scenario"]} | {r["controller"]} | {outcome} | {delays} | '
                   f'{r["false_alarms"]} | {"-" if rms is None else f"{rms * 1e3:.1f}"} | '
                   f'{"-" if peak is None else f"{peak * 1e3:.0f}"} |')
    return '\n'.join(out) + '\n'


def write_conditions_section(out_dir: str, cols: dict, windows: list[str]) -> list[str]:
    """Write conditions.json into ``out_dir``; the report's markdown lines."""
    lines = run_lines(cols, windows)
    with open(os.path.join(out_dir, JSON_NAME), 'w', encoding='utf-8') as stream:
        json.dump(lines, stream, indent=1)
        stream.write('\n')
    return ['## Each controller under each condition', '', markdown(lines, windows).rstrip('\n'),
            '']
