"""The agent-loss section of a campaign report: the others' formation after an agent is lost,
against the same run without the loss (config/campaigns/agent_loss.yaml).

A campaign asks for it with ``report: [agent_loss]``. Runs are paired by scenario, controller
and sample (the same draws): a run in which an agent flew on three rotors (its row's
``three_rotors_s``), and so left the formation, with the run of the same draws without a fault.
Per pair the ratio of their formation shape errors (``shape_rms_m``: over the edges whose agents
are both in the formation, from the campaign's ``shape_after_s`` on); per scenario and
controller the pairs, the ratio's median and largest value, how many pairs are within
SHAPE_RATIO_BOUND (the issue's target: within twice the fault-free run's) and the fault-free
shape error's median. agent_loss.json holds the numbers.
"""

import json
import os

import numpy as np

from quav_sim.study.campaign_report import _floats
from quav_sim.study.result_rows import rows_by_run

JSON_NAME = 'agent_loss.json'
# After a loss the others' shape error within this many times the fault-free run's.
SHAPE_RATIO_BOUND = 2.0


def loss_pairs(cols: dict) -> list[dict]:
    """One dict per scenario and controller of the results table ``cols``: its pairs (lost,
    fault-free) of the same sample and their shape error ratios."""
    runs: dict[tuple, dict] = {}
    for run, rows in rows_by_run(cols):
        i = int(rows[0])
        key = (str(cols['scenario'][i]) if 'scenario' in cols else '',
               str(cols['controller'][i]), int(cols['sample'][i]))
        lost = bool(np.isfinite(_floats(cols['three_rotors_s'][rows])).any())
        faulty = bool(np.any(cols['faulty'][rows]))
        shape = _floats(cols['shape_rms_m'][rows[:1]])[0]
        completed = bool(cols['completed'][i])
        entry = runs.setdefault(key, {})
        if lost and completed:
            entry['lost'] = shape
        elif not faulty and completed:
            entry['free'] = shape
    groups: dict[tuple, dict] = {}
    for (scenario, controller, sample), entry in runs.items():
        if 'lost' not in entry or 'free' not in entry:
            continue
        g = groups.setdefault((scenario, controller), {'ratios': [], 'free': []})
        g['ratios'].append(entry['lost'] / entry['free'])
        g['free'].append(entry['free'])
    out = []
    for (scenario, controller), g in groups.items():
        ratios = np.asarray(g['ratios'])
        out.append({'scenario': scenario, 'controller': controller, 'pairs': int(ratios.size),
                    'ratio_p50': float(np.median(ratios)), 'ratio_max': float(ratios.max()),
                    'within_bound': int(np.count_nonzero(ratios <= SHAPE_RATIO_BOUND)),
                    'free_shape_rms_p50_m': float(np.median(g['free']))})
    return out


def markdown(groups: list[dict]) -> str:
    lines = ['| scenario | controller | pairs | shape ratio p50 / max | within '
             f'{SHAPE_RATIO_BOUND:g}x | fault-free shape RMS p50 [mm] |',
             '|---|---|---:|---|---:|---:|']
    for g in groups:
        lines.append(f'| {g["scenario"]} | {g["controller"]} | {g["pairs"]} | '
                     f'{g["ratio_p50"]:.2f} / {g["ratio_max"]:.2f} | '
                     f'{g["within_bound"]} of {g["pairs"]} | '
                     f'{1e3 * g["free_shape_rms_p50_m"]:.1f} |')
    return '\n'.join(lines) + '\n'


def write_loss_section(out_dir: str, cols: dict) -> list[str]:
    """Write agent_loss.json into ``out_dir``; the report's markdown lines."""
    groups = loss_pairs(cols)
    with open(os.path.join(out_dir, JSON_NAME), 'w', encoding='utf-8') as stream:
        json.dump(groups, stream, indent=1)
        stream.write('\n')
    return ['## The formation after an agent is lost', '',
            'Each run in which an agent was lost (it flew on three rotors and left the '
            'formation) against the run of the same draws without a fault: the ratio of their '
            'formation shape errors (over the edges between agents in the formation).', '',
            markdown(groups).rstrip('\n'), '']
