"""The statistics of a campaign's results table, and its report (report.md with PNG figures).

Per group of runs (a grid point of the campaign; one group without a grid):

- detection delay of the faulty agents detected at or after their onset: percentiles and a
  histogram;
- false alarms (rising threshold crossings before the onset, or at all on a healthy agent) per
  agent-hour of fault-free flight, with an exact Poisson 95 % interval;
- missed detections (an onset reached, no alarm at or after it) per faulty agent, and
  divergences per run, each with a Clopper-Pearson 95 % interval;
- percentiles of each window's RMS position error over the agents of the completed runs;
- a ROC curve (missed against false alarms, one point per floor) when the grid sweeps
  ``detector.floor``, and the groups side by side when it compares controllers.
"""

import json
import math
import os

import numpy as np

from quav_sim.study.campaign_runner import PLAN_NAME, RESULTS_NAME

REPORT_NAME = 'report.md'
# Groups up to which report.md shows the per-group table and figures (statistics.json always
# has every group): a study of hundreds of grid points has its own section instead.
MAX_GROUPS_SHOWN = 24
STATS_NAME = 'statistics.json'
PERCENTILES = (50, 90, 95, 99)
FLOOR_KEY = 'param.detector.floor'
CONTROLLER_KEY = 'param.controller.type'


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float] | None:
    """Exact binomial interval of k successes in n trials (None for n = 0)."""
    from scipy.stats import beta
    if n == 0:
        return None
    a = (1.0 - level) / 2.0
    lo = 0.0 if k == 0 else float(beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1.0 - a, k + 1, n - k))
    return lo, hi


def poisson_rate(k: int, exposure: float, level: float = 0.95
                 ) -> tuple[float | None, tuple[float, float] | None]:
    """Rate k / exposure and its exact (chi-square) interval (None without exposure)."""
    from scipy.stats import chi2
    if exposure <= 0.0:
        return None, None
    a = (1.0 - level) / 2.0
    lo = 0.0 if k == 0 else float(chi2.ppf(a, 2 * k) / 2.0)
    hi = float(chi2.ppf(1.0 - a, 2 * k + 2) / 2.0)
    return k / exposure, (lo / exposure, hi / exposure)


def read_table(out_dir: str) -> dict[str, np.ndarray]:
    """The results table as columns (object arrays where values may be None)."""
    import pyarrow.parquet as pq
    table = pq.read_table(os.path.join(out_dir, RESULTS_NAME))
    return {name: np.array(table.column(name).to_pylist(), dtype=object)
            for name in table.column_names}


def _short(value) -> str:
    return f'{value:.4g}' if isinstance(value, float) else str(value)


def _floats(values) -> np.ndarray:
    return np.array([np.nan if v is None else float(v) for v in values])


def group_labels(cols: dict, grid_keys: list[str]) -> tuple[np.ndarray, list[str]]:
    """Each row's group (grid point) index and the groups' labels, in grid order."""
    points = cols['grid_point'].astype(int)
    labels = []
    for g in sorted(set(points.tolist())):
        first = int(np.flatnonzero(points == g)[0])
        parts = [f'{k.rsplit(".", 1)[-1]}={_short(cols["param." + k][first])}'
                 for k in grid_keys if 'param.' + k in cols]
        labels.append(', '.join(parts) or 'all runs')
    order = sorted(set(points.tolist()))
    index = np.array([order.index(p) for p in points.tolist()])
    return index, labels


def group_statistics(cols: dict, rows: np.ndarray, windows: list[str]) -> dict:
    """The statistics of the rows ``rows`` (a boolean mask of the table)."""
    run_ids = cols['run'][rows].astype(int)
    runs = sorted(set(run_ids.tolist()))
    diverged_runs = sorted(set(run_ids[cols['diverged'][rows].astype(bool)].tolist()))
    faulty = cols['faulty'][rows].astype(bool)
    missed = cols['missed_detection'][rows].astype(bool)
    delay = _floats(cols['detection_delay_s'][rows])
    delays = delay[np.isfinite(delay)]
    false_alarms = int(np.sum(cols['false_alarms'][rows].astype(int)))
    hours = float(np.sum(_floats(cols['fault_free_s'][rows]))) / 3600.0
    rate, rate_ci = poisson_rate(false_alarms, hours)
    completed = cols['completed'][rows].astype(bool)
    errors = {}
    for w in windows:
        values = _floats(cols[f'pos_rms_m.{w}'][rows])[completed]
        values = values[np.isfinite(values)]
        errors[w] = ({f'p{p}': float(np.percentile(values, p)) for p in PERCENTILES}
                     | {'max': float(values.max()), 'agents': int(values.size)}
                     if values.size else None)
    n_faulty = int(faulty.sum())
    return {
        'runs': len(runs),
        'agent_runs': int(rows.sum()),
        'diverged_runs': len(diverged_runs),
        'divergence_rate': len(diverged_runs) / len(runs) if runs else None,
        'divergence_ci95': clopper_pearson(len(diverged_runs), len(runs)),
        'faulty_agents': n_faulty,
        'detected': int(delays.size),
        'missed': int(missed.sum()),
        'missed_rate': int(missed.sum()) / n_faulty if n_faulty else None,
        'missed_ci95': clopper_pearson(int(missed.sum()), n_faulty),
        'detection_delay_s': ({f'p{p}': float(np.percentile(delays, p)) for p in PERCENTILES}
                              | {'min': float(delays.min()), 'max': float(delays.max()),
                                 'mean': float(delays.mean())} if delays.size else None),
        'false_alarms': false_alarms,
        'fault_free_agent_hours': hours,
        'false_alarms_per_agent_hour': rate,
        'false_alarms_per_agent_hour_ci95': rate_ci,
        'pos_rms_m': errors,
        'diagnosis': diagnosis_statistics(cols, rows & cols['faulty'].astype(bool)),
        'three_rotors': three_rotor_statistics(cols, rows, rows & cols['completed'].astype(bool)),
        'wall_share_s': float(np.sum(_floats(cols['wall_share_s'][rows])
                                     / np.maximum(1, _agents_per_run(cols, rows)))),
    }


# An agent on three rotors holds when it stays this close to its hold point [m] from 2 s after
# its fault onset to the end (horizontal, vertical).
HOLD_BOUND_M = (0.5, 0.3)


def three_rotor_statistics(cols: dict, rows: np.ndarray, completed: np.ndarray
                           ) -> dict | None:
    """Of the agents of ``rows`` that flew on three rotors: how many, how many held within
    HOLD_BOUND_M to the end of a run that completed (with its Clopper-Pearson interval), and
    the percentiles of their largest distances (None without the columns or such agents)."""
    if 'three_rotors_s' not in cols:
        return None
    switched = rows & np.isfinite(_floats(cols['three_rotors_s']))
    n = int(switched.sum())
    if n == 0:
        return None
    horizontal = _floats(cols['hold_horizontal_max_m'])
    vertical = _floats(cols['hold_vertical_max_m'])
    held = (switched & completed & (horizontal <= HOLD_BOUND_M[0])
            & (vertical <= HOLD_BOUND_M[1]))

    def pct(values):
        values = values[np.isfinite(values)]
        return ({f'p{p}': float(np.percentile(values, p)) for p in PERCENTILES}
                | {'max': float(values.max())} if values.size else None)
    return {'agents': n, 'held': int(held.sum()), 'held_rate': int(held.sum()) / n,
            'held_ci95': clopper_pearson(int(held.sum()), n),
            'horizontal_max_m': pct(horizontal[switched & completed]),
            'vertical_max_m': pct(vertical[switched & completed])}


def diagnosis_statistics(cols: dict, faulty: np.ndarray) -> dict | None:
    """Of the faulty agents ``faulty`` (a mask) of a campaign with detector.diagnosis: how many
    were isolated exactly right (with its Clopper-Pearson interval), the time to isolate after
    the onset and the largest effectiveness error, percentiles (None without the columns)."""
    if 'isolation_correct' not in cols:
        return None
    # Only the runs that diagnosed (a mixed campaign's other runs have no value here).
    faulty = faulty & np.isfinite(_floats(cols['isolation_correct']))
    if not faulty.any():
        return None
    correct = np.array([v is True or v == 1 or v == 'True'
                        for v in cols['isolation_correct'][faulty]])
    n = int(faulty.sum())
    delay = _floats(cols['isolation_delay_s'][faulty])
    delay = delay[np.isfinite(delay)]
    error = _floats(cols['effectiveness_error'][faulty])
    error = error[np.isfinite(error)]
    error_1s = (_floats(cols['effectiveness_error_1s'][faulty])
                if 'effectiveness_error_1s' in cols else np.array([]))
    error_1s = error_1s[np.isfinite(error_1s)]

    def pct(values):
        return ({f'p{p}': float(np.percentile(values, p)) for p in PERCENTILES}
                | {'max': float(values.max())} if values.size else None)
    return {'faulty_agents': n, 'isolated_right': int(correct.sum()),
            'isolation_accuracy': int(correct.sum()) / n,
            'isolation_accuracy_ci95': clopper_pearson(int(correct.sum()), n),
            'isolation_delay_s': pct(delay), 'effectiveness_error': pct(error),
            'effectiveness_error_1s': pct(error_1s)}


def _agents_per_run(cols, rows):
    run_ids = cols['run'][rows].astype(int)
    _, inverse, counts = np.unique(run_ids, return_inverse=True, return_counts=True)
    return counts[inverse]


def statistics(out_dir: str) -> dict:
    """Every group's statistics, the campaign's plan and the table's size."""
    with open(os.path.join(out_dir, PLAN_NAME), encoding='utf-8') as stream:
        plan = json.load(stream)
    cols = read_table(out_dir)
    windows = [c[len('pos_rms_m.'):] for c in cols if c.startswith('pos_rms_m.')]
    grid_keys = plan.get('grid_keys', [])
    index, labels = group_labels(cols, grid_keys)
    groups = []
    for g, label in enumerate(labels):
        stats = group_statistics(cols, index == g, windows)
        first = int(np.flatnonzero(index == g)[0])
        stats['label'] = label
        stats['grid'] = {k: cols['param.' + k][first] for k in grid_keys if 'param.' + k in cols}
        groups.append(stats)
    return {'campaign': plan.get('name'), 'description': plan.get('description', ''),
            'runs': int(len(set(cols['run'].astype(int).tolist()))),
            'rows': int(len(cols['run'])), 'grid_keys': grid_keys,
            'sample_keys': plan.get('sample_keys', []), 'windows': windows,
            'groups': groups}


# -- figures ----------------------------------------------------------------------------------

def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _tight(fig) -> None:
    """tight_layout, quietly where many long group labels cannot fit (the figure is kept)."""
    import warnings
    with warnings.catch_warnings():
        warnings.filterwarnings('ignore', message='Tight layout not applied')
        fig.tight_layout()


def _finish(plt, fig, ax, path: str, grid: dict | None = None) -> None:
    """Grid, legend, layout; save the figure as a PNG and close it."""
    ax.grid(alpha=0.3, **(grid or {}))
    ax.legend(fontsize=7)
    _tight(fig)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_delays(cols, index, labels, path: str) -> bool:
    plt = _pyplot()
    delay = _floats(cols['detection_delay_s'])
    if not np.isfinite(delay).any():
        return False
    fig, ax = plt.subplots(figsize=(7, 4))
    finite = delay[np.isfinite(delay)] * 1e3
    bins = np.linspace(0.0, max(finite.max(), 1e-3), 40)
    for g, label in enumerate(labels):
        d = delay[(index == g) & np.isfinite(delay)] * 1e3
        if d.size:
            ax.hist(d, bins=bins, histtype='step', linewidth=1.5, label=f'{label} (n={d.size})')
    ax.set_xlabel('detection delay [ms]')
    ax.set_ylabel('faulty agents')
    ax.set_title('Detection delay')
    _finish(plt, fig, ax, path)
    return True


def plot_rates(groups: list[dict], path: str) -> None:
    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(12, 4))
    x = np.arange(len(groups))
    for ax, key, ci, title, scale in (
            (axes[0], 'missed_rate', 'missed_ci95', 'missed detections [% of faulty agents]',
             100.0),
            (axes[1], 'divergence_rate', 'divergence_ci95', 'divergence [% of runs]', 100.0),
            (axes[2], 'false_alarms_per_agent_hour', 'false_alarms_per_agent_hour_ci95',
             'false alarms per agent-hour', 1.0)):
        values = np.array([np.nan if g[key] is None else g[key] * scale for g in groups])
        lo = np.array([np.nan if g[ci] is None else g[ci][0] * scale for g in groups])
        hi = np.array([np.nan if g[ci] is None else g[ci][1] * scale for g in groups])
        ax.bar(x, np.nan_to_num(values), color='tab:blue', alpha=0.7)
        ax.errorbar(x, np.nan_to_num(values), yerr=[np.nan_to_num(values - lo),
                                                    np.nan_to_num(hi - values)],
                    fmt='none', ecolor='k', capsize=4)
        ax.set_xticks(x, [g['label'] for g in groups], rotation=30, ha='right', fontsize=7)
        ax.set_title(title + ' (95 % CI)', fontsize=9)
        ax.grid(axis='y', alpha=0.3)
    _tight(fig)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_errors(cols, index, labels, windows, path: str) -> bool:
    plt = _pyplot()
    completed = cols['completed'].astype(bool)
    fig, ax = plt.subplots(figsize=(max(7, 1.2 * len(windows) * max(1, len(labels)) / 2), 4))
    width = 0.8 / max(1, len(labels))
    drawn = False
    for g, label in enumerate(labels):
        data, pos = [], []
        for w, window in enumerate(windows):
            v = _floats(cols[f'pos_rms_m.{window}'])[(index == g) & completed]
            v = v[np.isfinite(v)]
            if v.size:
                data.append(v)
                pos.append(w + (g - (len(labels) - 1) / 2) * width)
        if data:
            drawn = True
            parts = ax.boxplot(data, positions=pos, widths=width * 0.9, whis=(1, 99),
                               showfliers=False, patch_artist=True)
            colour = f'C{g % 10}'
            for box in parts['boxes']:
                box.set_facecolor(colour)
                box.set_alpha(0.6)
            ax.plot([], [], color=colour, linewidth=6, alpha=0.6, label=label)
    if not drawn:
        plt.close(fig)
        return False
    ax.set_xticks(range(len(windows)), [f'{w} s' for w in windows])
    ax.set_yscale('log')
    ax.set_ylabel('RMS position error per agent [m]')
    ax.set_title('Tracking error per window (box: quartiles, whiskers: 1st-99th percentile; '
                 'completed runs)', fontsize=9)
    _finish(plt, fig, ax, path, {'which': 'both'})
    return True


def plot_roc(groups: list[dict], path: str) -> bool:
    """Missed detections against false alarms per agent-hour, one point per floor (one curve
    per combination of the other grid keys)."""
    plt = _pyplot()
    floor_key = FLOOR_KEY[len('param.'):]
    curves: dict[str, list] = {}
    for g in groups:
        if floor_key not in g['grid'] or g['missed_rate'] is None:
            continue
        rest = ', '.join(f'{k}={v}' for k, v in g['grid'].items() if k != floor_key)
        curves.setdefault(rest or 'all', []).append(
            (float(g['grid'][floor_key]), g['false_alarms_per_agent_hour'] or 0.0,
             g['missed_rate']))
    if not curves:
        return False
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for label, points in curves.items():
        points.sort()
        fa = np.array([p[1] for p in points])
        missed = np.array([p[2] for p in points]) * 100.0
        ax.plot(fa, missed, 'o-', label=label)
        for floor, x, y in zip([p[0] for p in points], fa, missed):
            ax.annotate(f'{floor:.3g}', (x, y), fontsize=6, textcoords='offset points',
                        xytext=(3, 3))
    ax.set_xscale('symlog', linthresh=1.0)
    ax.set_xlabel('false alarms per agent-hour of fault-free flight')
    ax.set_ylabel('missed detections [% of faulty agents]')
    ax.set_title('ROC of the detector over its floor (labels: floor)')
    _finish(plt, fig, ax, path)
    return True


# -- the report -------------------------------------------------------------------------------

def _fmt(value, digits: int = 3, scale: float = 1.0) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return '-'
    return f'{value * scale:.{digits}g}'


def _ci(ci, scale: float = 1.0) -> str:
    return '-' if ci is None else f'[{ci[0] * scale:.3g}, {ci[1] * scale:.3g}]'


def summary_table(stats: dict) -> str:
    """The headline statistics, one column per group (markdown)."""
    groups = stats['groups']
    head = '| | ' + ' | '.join(g['label'] for g in groups) + ' |'
    sep = '|---|' + '---:|' * len(groups)
    lines = [head, sep]

    def row(name, cell):
        lines.append(f'| {name} | ' + ' | '.join(cell(g) for g in groups) + ' |')

    row('runs (agent-runs)', lambda g: f'{g["runs"]} ({g["agent_runs"]})')
    row('diverged runs, % [95 % CI]', lambda g: f'{g["diverged_runs"]}, '
        f'{_fmt(g["divergence_rate"], scale=100)} {_ci(g["divergence_ci95"], 100)}')
    row('faulty agents: detected / missed', lambda g: f'{g["detected"]} / {g["missed"]}')
    row('missed detection, % [95 % CI]', lambda g: f'{_fmt(g["missed_rate"], scale=100)} '
        f'{_ci(g["missed_ci95"], 100)}')
    for p in ('p50', 'p90', 'p99', 'max'):
        row(f'detection delay {p} [ms]', lambda g, p=p: _fmt(
            None if g['detection_delay_s'] is None else g['detection_delay_s'][p], 4, 1e3))
    row('false alarms (fault-free agent-hours)', lambda g: f'{g["false_alarms"]} '
        f'({g["fault_free_agent_hours"]:.3g})')
    row('false alarms per agent-hour [95 % CI]', lambda g: f'{_fmt(g["false_alarms_per_agent_hour"])} '
        f'{_ci(g["false_alarms_per_agent_hour_ci95"])}')
    if any(g.get('diagnosis') for g in groups):
        row('isolated right, % [95 % CI]', lambda g: '-' if not g.get('diagnosis') else
            f'{_fmt(g["diagnosis"]["isolation_accuracy"], scale=100)} '
            f'{_ci(g["diagnosis"]["isolation_accuracy_ci95"], 100)}')
        metrics = (('time to isolate {} [ms]', 'isolation_delay_s', 4, 1e3),
                   ('effectiveness error {}', 'effectiveness_error', 3, 1.0),
                   ('effectiveness error 1 s after the onset {}', 'effectiveness_error_1s', 3,
                    1.0))
        for label, key, digits, scale in metrics:
            for p in ('p50', 'p99'):
                row(label.format(p), lambda g, p=p, key=key, digits=digits, scale=scale: '-'
                    if not g.get('diagnosis') or g['diagnosis'][key] is None
                    else _fmt(g['diagnosis'][key][p], digits, scale))
    if any(g.get('three_rotors') for g in groups):
        row('on three rotors: held within 0.5 m / 0.3 m, % [95 % CI]', lambda g: '-'
            if not g.get('three_rotors') else
            f'{g["three_rotors"]["held"]} of {g["three_rotors"]["agents"]}, '
            f'{_fmt(g["three_rotors"]["held_rate"], scale=100)} '
            f'{_ci(g["three_rotors"]["held_ci95"], 100)}')
        for key, label in (('horizontal_max_m', 'horizontal'), ('vertical_max_m', 'vertical')):
            row(f'on three rotors: largest {label} distance from the hold point, p50 / p99 [m]',
                lambda g, key=key: '-' if not g.get('three_rotors')
                or g['three_rotors'][key] is None else
                f'{g["three_rotors"][key]["p50"]:.3g} / {g["three_rotors"][key]["p99"]:.3g}')
    for w in stats['windows']:
        row(f'RMS position error {w} s, p50 / p99 [m]', lambda g, w=w: '-' if
            g['pos_rms_m'][w] is None else
            f'{g["pos_rms_m"][w]["p50"]:.3g} / {g["pos_rms_m"][w]["p99"]:.3g}')
    return '\n'.join(lines)


def write_report(out_dir: str, title: str | None = None) -> str:
    """Write statistics.json, the figures and report.md into ``out_dir``; returns the
    report's path."""
    stats = statistics(out_dir)
    cols = read_table(out_dir)
    with open(os.path.join(out_dir, PLAN_NAME), encoding='utf-8') as stream:
        plan = json.load(stream)
    index, labels = group_labels(cols, stats['grid_keys'])
    figures = []
    shown = len(stats['groups']) <= MAX_GROUPS_SHOWN
    if shown:
        if plot_delays(cols, index, labels, os.path.join(out_dir, 'detection_delay.png')):
            figures.append(('Detection delay', 'detection_delay.png'))
        plot_rates(stats['groups'], os.path.join(out_dir, 'rates.png'))
        figures.append(('Missed detections, divergences and false alarms', 'rates.png'))
        if plot_errors(cols, index, labels, stats['windows'],
                       os.path.join(out_dir, 'errors.png')):
            figures.append(('Tracking error per window', 'errors.png'))
    if FLOOR_KEY[len('param.'):] in stats['grid_keys'] and plot_roc(
            stats['groups'], os.path.join(out_dir, 'roc.png')):
        figures.append(('ROC over the detector floor', 'roc.png'))
    sections = []
    if 'network' in plan.get('report', []):
        from quav_sim.study.network_report import write_network_section
        sections += write_network_section(out_dir, cols, stats['windows'],
                                          plan.get('base_coupling'))
    if 'conditions' in plan.get('report', []):
        from quav_sim.study.conditions_report import write_conditions_section
        sections += write_conditions_section(out_dir, cols, stats['windows'])
    if 'floor' in plan.get('report', []):
        from quav_sim.study.floor_report import write_floor_section
        sections += write_floor_section(out_dir, cols, plan.get('calibration'))
    if 'survival' in plan.get('report', []):
        from quav_sim.study.survival_report import write_survival_section
        sections += write_survival_section(out_dir, cols, stats['grid_keys'])
    if 'agent_loss' in plan.get('report', []):
        from quav_sim.study.loss_report import write_loss_section
        sections += write_loss_section(out_dir, cols)
    with open(os.path.join(out_dir, STATS_NAME), 'w', encoding='utf-8') as stream:
        json.dump(stats, stream, indent=2)
        stream.write('\n')
    compare = CONTROLLER_KEY[len('param.'):] in stats['grid_keys']
    lines = [f'# Campaign {stats["campaign"]}: {title or stats["description"] or ""}'.rstrip(': '),
             '',
             f'{stats["runs"]} runs, {stats["rows"]} agent-runs; sampled: '
             f'{", ".join(stats["sample_keys"]) or "nothing"}; grid: '
             f'{", ".join(stats["grid_keys"]) or "none"}.',
             '',
             ('The controllers side by side (the same sampled faults under each):'
              if compare else 'Statistics per group of runs:'),
             '',
             summary_table(stats) if shown else
             f'{len(stats["groups"])} groups: each one\'s statistics are in `{STATS_NAME}`.',
             '',
             'Definitions: a detection is the first alarm at or after the fault onset; a missed '
             'detection is a faulty agent (onset reached) without one; false alarms are rising '
             'threshold crossings before the onset (or at all on a healthy agent), per hour of '
             'fault-free flight; a diverged run stopped at the guard (its steps before count). '
             'Intervals: Clopper-Pearson (rates), exact Poisson (false alarms per hour).',
             '']
    lines += sections
    for caption, name in figures:
        lines += [f'## {caption}', '', f'![{caption}]({name})', '']
    lines += ['Each row of `results.parquet` names its run\'s `replay` command: the same run '
              'alone (`run_formation.py --in-process`).', '']
    path = os.path.join(out_dir, REPORT_NAME)
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write('\n'.join(lines))
    return path
