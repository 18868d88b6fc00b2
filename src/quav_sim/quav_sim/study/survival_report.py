"""The survival section of a campaign report: how often each controller keeps a faulty vehicle
flying (config/campaigns/rotor_faults.yaml).

A campaign asks for it with ``report: [survival]``. Per scenario and grid point (controller,
fault profile, ...), over the runs whose fault onset was reached or that diverged before it: a run **survives** when it flies to the end and every
faulty agent has recovered, its position error below quav_sim.run.metrics.RECOVERY_BOUND_M
(0.2 m) from RECOVERY_AFTER_S (3 s) after its fault on; the survival rate with its
Clopper-Pearson 95 % interval, the detection delay p50 and p99, the false alarms per
fault-free agent-hour (with its 95 % interval) and the post-fault position error RMS (from the
onset on) p50 and p99 over the faulty agents. survival.json holds the numbers, survival.png
draws the rates with their intervals.
"""

import json
import os

import numpy as np

from quav_sim.run.metrics import RECOVERY_AFTER_S, RECOVERY_BOUND_M
from quav_sim.study.campaign_report import _floats, clopper_pearson, poisson_rate
from quav_sim.study.result_rows import rows_by_run

JSON_NAME = 'survival.json'
FIGURE_NAME = 'survival.png'


def survival_groups(cols: dict, grid_keys: list[str] = ()) -> list[dict]:
    """One dict per scenario and grid point (controller, fault profile, ...) of the results
    table ``cols``, in first-seen order. A run counts when an agent's fault onset was reached,
    or when it diverged before (then it did not survive)."""
    keys = [k for k in grid_keys if f'param.{k}' in cols and k != 'controller.type']
    groups: dict[tuple, dict] = {}
    for run, rows in rows_by_run(cols):
        i = int(rows[0])
        scenario = str(cols['scenario'][i]) if 'scenario' in cols else ''
        label = ', '.join([scenario] + [f'{k.rsplit(".", 1)[-1]}={cols[f"param.{k}"][i]}'
                                        for k in keys])
        key = (label, str(cols['controller'][i]))
        g = groups.setdefault(key, {'runs': 0, 'survived': 0, 'delays': [], 'post_rms': [],
                                    'false_alarms': 0, 'hours': 0.0})
        faulty = [r for r in rows if cols['faulty'][r]]
        g['false_alarms'] += int(sum(int(cols['false_alarms'][r]) for r in rows))
        g['hours'] += float(np.sum(_floats(cols['fault_free_s'][rows]))) / 3600.0
        completed = bool(cols['completed'][i])
        if not faulty and completed:
            continue
        g['runs'] += 1
        if completed and all(bool(cols['recovered'][r]) for r in faulty):
            g['survived'] += 1
        for r in faulty:
            delay = cols['detection_delay_s'][r]
            if delay is not None and np.isfinite(float(delay)):
                g['delays'].append(float(delay))
            rms = cols['post_fault_rms_m'][r]
            if completed and rms is not None and np.isfinite(float(rms)):
                g['post_rms'].append(float(rms))
    out = []
    for (label, controller), g in groups.items():
        rate, rate_ci = poisson_rate(g['false_alarms'], g['hours'])
        delays, post = np.asarray(g['delays']), np.asarray(g['post_rms'])
        out.append({
            'group': label, 'controller': controller, 'faulty_runs': g['runs'],
            'survived_runs': g['survived'],
            'survival_rate': g['survived'] / g['runs'] if g['runs'] else None,
            'survival_ci95': clopper_pearson(g['survived'], g['runs']),
            'detection_delay_p50_s': float(np.percentile(delays, 50)) if delays.size else None,
            'detection_delay_p99_s': float(np.percentile(delays, 99)) if delays.size else None,
            'false_alarms': g['false_alarms'], 'fault_free_agent_hours': g['hours'],
            'false_alarms_per_agent_hour': rate, 'false_alarms_per_agent_hour_ci95': rate_ci,
            'post_fault_rms_p50_m': float(np.percentile(post, 50)) if post.size else None,
            'post_fault_rms_p99_m': float(np.percentile(post, 99)) if post.size else None,
        })
    return out


def _pct(v) -> str:
    return '-' if v is None else f'{100 * v:.1f}'


def _ms(v) -> str:
    return '-' if v is None else f'{1e3 * v:.0f}'


def _mm(v) -> str:
    return '-' if v is None else f'{1e3 * v:.0f}'


def markdown(groups: list[dict]) -> str:
    lines = ['| runs | controller | survived / faulty runs | survival % [95 % CI] | '
             'detection p50 / p99 [ms] | false alarms (agent-hours) | per agent-hour [95 % CI] '
             '| post-fault RMS p50 / p99 [mm] |',
             '|---|---|---:|---|---|---|---|---|']
    for g in groups:
        ci = g['survival_ci95']
        fa_ci = g['false_alarms_per_agent_hour_ci95']
        lines.append(
            f'| {g["group"]} | {g["controller"]} | {g["survived_runs"]} / {g["faulty_runs"]} '
            f'| {_pct(g["survival_rate"])} '
            + ('' if ci is None else f'[{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]')
            + f' | {_ms(g["detection_delay_p50_s"])} / {_ms(g["detection_delay_p99_s"])} '
            f'| {g["false_alarms"]} ({g["fault_free_agent_hours"]:.3g}) '
            f'| {g["false_alarms_per_agent_hour"]:.3g} '
            + ('' if fa_ci is None else f'[{fa_ci[0]:.3g}, {fa_ci[1]:.3g}]')
            + f' | {_mm(g["post_fault_rms_p50_m"])} / {_mm(g["post_fault_rms_p99_m"])} |')
    return '\n'.join(lines) + '\n'


def plot(groups: list[dict], path: str) -> bool:
    """Survival rates with their intervals, one bar per group."""
    shown = [g for g in groups if g['survival_rate'] is not None]
    if not shown:
        return False
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(max(4.0, 1.2 * len(shown) + 1.5), 3.2))
    x = np.arange(len(shown))
    rate = np.array([100 * g['survival_rate'] for g in shown])
    lo = np.array([100 * g['survival_ci95'][0] for g in shown])
    hi = np.array([100 * g['survival_ci95'][1] for g in shown])
    ax.bar(x, rate, color='tab:blue')
    ax.errorbar(x, rate, yerr=[rate - lo, hi - rate], fmt='none', ecolor='k', capsize=4)
    ax.set_xticks(x, [g['controller'] + '\n' + g['group'].replace(', ', '\n') for g in shown],
                  fontsize=7)
    ax.set_ylabel('survived runs [%]')
    ax.set_ylim(0, 105)
    ax.set_title(f'survival: no divergence, error < {RECOVERY_BOUND_M:g} m from '
                 f'{RECOVERY_AFTER_S:g} s after the fault (95 % CI)', fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


def write_survival_section(out_dir: str, cols: dict, grid_keys: list[str] = ()) -> list[str]:
    """Write survival.json (and survival.png) into ``out_dir``; the report's markdown lines."""
    groups = survival_groups(cols, grid_keys)
    with open(os.path.join(out_dir, JSON_NAME), 'w', encoding='utf-8') as stream:
        json.dump(groups, stream, indent=1)
        stream.write('\n')
    lines = ['## Survival of the rotor faults', '',
             f'A run survives when it flies to the end and every faulty agent is within '
             f'{RECOVERY_BOUND_M:g} m of its reference from {RECOVERY_AFTER_S:g} s after its '
             'fault on.', '', markdown(groups).rstrip('\n'), '']
    if plot(groups, os.path.join(out_dir, FIGURE_NAME)):
        lines += [f'![Survival]({FIGURE_NAME})', '']
    return lines
