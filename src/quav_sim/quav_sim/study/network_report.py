"""The network section of a campaign report: how the consensus coupling, the neighbour delay,
loss and a link cut shape the formation (config/campaigns/network_study.yaml).

A campaign asks for it with ``report: [network]``. Its runs are read per grid point from the
results table: the fleet size (agents per run), the coupling ``controller.formation.omega2``
(= omega4), the delay ``timing.neighbour_delay_steps`` [control steps], the loss probability
of ``network.loss`` (independent; 0 for ``model: none``), the policy ``network.missing_data``
and the cut (``network.cuts`` not empty; its window). Per run: completed or diverged (time,
agent, reason), the formation shape RMS over the graph's edges after ``shape_after_s``
(quav_sim.run.metrics), the largest position error over the campaign's first and last scoring
windows, the samples lost and the steps without fresh data over all edges.

Written beside the report: ``network_study.csv`` (one row per run), ``network_study.json``
(the grid and, per (N, policy, loss, cut), the tables below) and ``network_study.png`` (heat
maps of the shape error over coupling x delay). The tables: the delay margin at each coupling
(the largest grid delay up to which no run diverges) and the coupling from which the shape
error differs from the reference coupling's (the base scenario's, or the nearest on the grid)
by more than 10 % at each delay.
"""

import csv
import json
import math
import os
import textwrap

import numpy as np

from quav_sim.study.result_rows import rows_by_run

CSV_NAME, PNG_NAME, JSON_NAME = 'network_study.csv', 'network_study.png', 'network_study.json'
MATTERS_REL = 0.10         # "the consensus matters": shape error off the reference's by > 10 %
COUPLING_KEY = 'controller.formation.omega2'
DELAY_KEY = 'timing.neighbour_delay_steps'
LOSS_KEY, POLICY_KEY, CUTS_KEY = 'network.loss', 'network.missing_data', 'network.cuts'
CSV_FIELDS = ('run', 'agents', 'coupling', 'delay_steps', 'loss', 'policy', 'cut',
              'cut_start_s', 'cut_end_s', 'duration_s', 'seed', 'status', 'simulated_s',
              'diverged_t_s', 'diverged_agent', 'diverged_what', 'shape_after_s',
              'shape_rms_m', 'shape_max_m', 'pos_max_m', 'pos_max_after_m', 'missed_samples',
              'stale_steps', 'replay')


def _param(cols: dict, key: str, i: int, default=None):
    column = cols.get('param.' + key)
    if column is None:
        return default
    value = column[i]
    if isinstance(value, str) and value[:1] in '[{':
        return json.loads(value)
    return value


def _loss_probability(loss) -> float:
    if not loss or loss.get('model', 'none') == 'none':
        return 0.0
    if loss.get('model') != 'independent':
        raise ValueError(f'the network section reads independent loss only, got {loss!r}')
    return float(loss.get('probability', 0.0))


def _max(values) -> float | None:
    values = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    return max(values) if values else None


def run_rows(cols: dict, windows: list[str], base_coupling: float | None = None) -> list[dict]:
    """One row per run of the results table ``cols`` (columns of quav_sim.study.
    campaign_report.read_table), in run order."""
    first_window, last_window = windows[0], windows[-1]
    out = []
    for run, rows in rows_by_run(cols):
        i = int(rows[0])
        cuts = _param(cols, CUTS_KEY, i, []) or []
        coupling = _param(cols, COUPLING_KEY, i, base_coupling)
        delay = _param(cols, DELAY_KEY, i, 0)
        diverged = bool(cols['diverged'][i])
        completed_after = cols.get(f'pos_max_m.{last_window}')
        out.append({
            'run': run, 'agents': int(rows.size),
            'coupling': None if coupling is None else float(coupling),
            'delay_steps': int(delay), 'loss': _loss_probability(_param(cols, LOSS_KEY, i)),
            'policy': str(_param(cols, POLICY_KEY, i, 'zero')), 'cut': bool(cuts),
            'cut_start_s': float(cuts[0]['start_s']) if cuts else None,
            'cut_end_s': float(cuts[0]['end_s']) if cuts else None,
            'duration_s': float(cols['duration_s'][i]), 'seed': int(cols['seed'][i]),
            'status': 'diverged' if diverged else 'completed',
            'simulated_s': float(cols['simulated_s'][i]),
            'diverged_t_s': cols['diverged_t_s'][i], 'diverged_agent': cols['diverged_agent'][i],
            'diverged_what': cols['diverged_what'][i],
            'shape_after_s': cols['shape_after_s'][i] if 'shape_after_s' in cols else None,
            'shape_rms_m': cols['shape_rms_m'][i], 'shape_max_m': cols['shape_max_m'][i],
            'pos_max_m': _max(cols[f'pos_max_m.{first_window}'][rows]),
            'pos_max_after_m': None if completed_after is None
            else _max(completed_after[rows]),
            'missed_samples': int(sum(int(v or 0) for v in cols['missed_samples'][rows])),
            'stale_steps': int(sum(int(v or 0) for v in cols['stale_steps'][rows])),
            'wall_share_s': float(cols['wall_share_s'][i]),
            'replay': cols['replay'][i] if 'replay' in cols else None,
        })
    return out


def study_of(rows: list[dict]) -> dict:
    """The grid the runs span and their settings."""
    cut_rows = [r for r in rows if r['cut']]
    return {'grid': {'agents': sorted({r['agents'] for r in rows}),
                     'couplings': sorted({r['coupling'] for r in rows}),
                     'delays': sorted({r['delay_steps'] for r in rows}),
                     'losses': sorted({r['loss'] for r in rows}),
                     'policies': list(dict.fromkeys(r['policy'] for r in rows)),
                     'cuts': sorted({r['cut'] for r in rows})},
            'duration_s': max(r['duration_s'] for r in rows),
            'cut_window_s': ((cut_rows[0]['cut_start_s'], cut_rows[0]['cut_end_s'])
                             if cut_rows else None)}


def _fmt(value: float) -> str:
    return f'{value:g}'


def group_key(row: dict) -> tuple:
    return (row['agents'], row['policy'], row['loss'], bool(row['cut']))


def analyse(rows: list[dict], study: dict, reference_coupling: float) -> list[dict]:
    """Per (N, policy, loss, cut): the delay margin at each coupling and the coupling from
    which the shape error differs from the reference coupling's by more than 10 %."""
    g = study['grid']
    couplings, delays = g['couplings'], g['delays']
    ref = min(couplings, key=lambda c: abs(c - reference_coupling))
    by_cell = {(group_key(r), r['coupling'], r['delay_steps']): r for r in rows}
    groups = []
    for n in g['agents']:
        for policy in g['policies']:
            for loss in g['losses']:
                for cut in g['cuts']:
                    gk = (n, policy, loss, cut)
                    margins, flying = {}, {}
                    for c in couplings:
                        margin, text = None, None
                        for d in delays:
                            r = by_cell.get((gk, c, d))
                            if r is None:
                                text = '?' if margin is None else f'{margin}?'
                                break
                            if r['status'] == 'diverged':
                                text = '-' if margin is None else str(margin)
                                break
                            margin = d
                        ok = [d for d in delays if by_cell.get((gk, c, d), {}).get('status')
                              == 'completed']
                        if text is not None and any(margin is None or d > margin for d in ok):
                            text += '*'        # a longer delay flies again
                        margins[_fmt(c)] = text if text is not None else f'>={margin}'
                        flying[_fmt(c)] = ok
                    matters = {}
                    for d in delays:
                        base = by_cell.get((gk, ref, d))
                        s0 = None if base is None or base['status'] != 'completed' \
                            else base['shape_rms_m']
                        found = None
                        if s0 is None:
                            matters[str(d)] = ('div' if base is not None
                                               and base['status'] == 'diverged' else '?')
                            continue
                        for c in couplings:
                            if c <= ref:
                                continue
                            r = by_cell.get((gk, c, d))
                            if r is None:
                                found = '?'
                                break
                            s = r['shape_rms_m'] if r['status'] == 'completed' else None
                            if s is None or abs(s / s0 - 1.0) > MATTERS_REL:
                                found = c
                                break
                        matters[str(d)] = found
                    groups.append({'agents': n, 'policy': policy, 'loss': loss, 'cut': cut,
                                   'delay_margin_steps': margins,
                                   'completed_at_delays': flying,
                                   'consensus_matters_from': matters,
                                   'reference_coupling': ref})
    return groups


def table_text(groups: list[dict], study: dict, shape_after_s: float) -> str:
    """The compact table (fixed width, for a terminal or a code block)."""
    g = study['grid']
    couplings, delays = [_fmt(c) for c in g['couplings']], [str(d) for d in g['delays']]
    window = study['cut_window_s']
    ref = _fmt(groups[0]['reference_coupling']) if groups else '?'
    head = ['N', 'policy', 'loss', 'cut'] + [f'w={c}' for c in couplings] + \
        [f'd={d}' for d in delays]
    body = []
    for grp in groups:
        cells = [str(grp['agents']), grp['policy'], _fmt(grp['loss']),
                 f'{window[0]:g}-{window[1]:g}s' if grp['cut'] else 'no']
        cells += [grp['delay_margin_steps'][c] for c in couplings]
        for d in delays:
            v = grp['consensus_matters_from'][d]
            cells.append(v if isinstance(v, str) else '-' if v is None else _fmt(v))
        body.append(cells)
    widths = [max(len(r[i]) for r in [head] + body) for i in range(len(head))]
    bounds = (4, 4 + len(couplings))

    def line(cells):
        parts = []
        for i, c in enumerate(cells):
            if i:
                parts.append(' | ' if i in bounds else ' ')
            parts.append(c.rjust(widths[i]) if i != 1 else c.ljust(widths[i]))
        return ''.join(parts)

    first = line(head)
    left = len(line(head[:4])) + 3
    mid = len(line(head[:4 + len(couplings)])) + 3
    title = ' ' * left + 'delay margin [steps] at coupling w'
    title = (title.ljust(mid) if len(title) < mid - 1 else title + '  ') + \
        f'consensus matters (shape off w={ref} by >10 %) from w =, at delay'
    out = [title, first, '-' * len(first)] + [line(b) for b in body]
    out += textwrap.wrap(
        f"margin: the largest grid delay up to which no run diverges ('>=D': no grid delay "
        f"diverges; '-': diverges already at d = {delays[0]}; '*': a longer grid delay flies "
        f"to the end again). Right: the smallest coupling whose shape RMS (after "
        f"{shape_after_s:g} s) differs from w = {ref}'s at the same delay by more than 10 % (a "
        f"diverged run counts as differing; '-': none does; 'div': w = {ref} itself "
        f"diverges).", 100)
    return '\n'.join(out) + '\n'


def write_csv(path: str, rows: list[dict]) -> None:
    with open(path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.DictWriter(stream, fieldnames=CSV_FIELDS, extrasaction='ignore')
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ('' if row.get(k) is None else row.get(k)) for k in CSV_FIELDS})


def write_png(path: str, rows: list[dict], study: dict, reference_coupling: float,
              shape_after_s: float) -> None:
    """Heat maps of the shape error [mm] over coupling (y) x delay (x): a row of panels per
    (N, cut), a column per (policy, loss); diverged cells hatched with 'div' and the time."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm
    from matplotlib.ticker import FuncFormatter, LogLocator
    g = study['grid']
    couplings, delays = g['couplings'], g['delays']
    window = study['cut_window_s']
    panel_rows = [(n, cut) for n in g['agents'] for cut in g['cuts']]
    panel_cols = [(p, loss) for p in g['policies'] for loss in g['losses']]
    by_cell = {(group_key(r), r['coupling'], r['delay_steps']): r for r in rows}
    values = [r['shape_rms_m'] * 1e3 for r in rows
              if r['status'] == 'completed' and r['shape_rms_m'] is not None
              and r['shape_rms_m'] > 0]
    vmin = min(values) if values else 1e-3
    vmax = max(values) if values else 1.0
    if vmax <= vmin * 1.01:
        vmin, vmax = vmin / 2, vmax * 2
    norm = LogNorm(vmin=vmin, vmax=vmax)
    cmap = plt.get_cmap('viridis').copy()
    nr, nc = len(panel_rows), len(panel_cols)
    cell_w, cell_h = 0.62 * len(delays) + 1.0, 0.42 * len(couplings) + 1.2
    fig, axes = plt.subplots(nr, nc, figsize=(cell_w * nc + 1.6, cell_h * nr + 1.3),
                             squeeze=False)
    image = None
    for ri, (n, cut) in enumerate(panel_rows):
        for ci, (policy, loss) in enumerate(panel_cols):
            ax = axes[ri][ci]
            gk = (n, policy, loss, cut)
            data = np.full((len(couplings), len(delays)), np.nan)
            for yi, c in enumerate(couplings):
                for xi, d in enumerate(delays):
                    r = by_cell.get((gk, c, d))
                    if r is not None and r['status'] == 'completed' and r['shape_rms_m']:
                        data[yi, xi] = r['shape_rms_m'] * 1e3
            image = ax.imshow(data, origin='lower', cmap=cmap, norm=norm, aspect='auto')
            ax.set_facecolor('white')
            for yi, c in enumerate(couplings):
                for xi, d in enumerate(delays):
                    r = by_cell.get((gk, c, d))
                    if r is None:
                        continue
                    if r['status'] == 'completed' and r['shape_rms_m']:
                        v = r['shape_rms_m'] * 1e3
                        frac = (math.log(v) - math.log(vmin)) / (math.log(vmax) - math.log(vmin))
                        ax.text(xi, yi, f'{v:.3g}', ha='center', va='center', fontsize=8,
                                color='black' if frac > 0.55 else 'white')
                        continue
                    ax.add_patch(plt.Rectangle((xi - 0.5, yi - 0.5), 1, 1, facecolor='0.85',
                                               edgecolor='0.35', hatch='xx', lw=0.0))
                    t = r.get('diverged_t_s')
                    ax.text(xi, yi, 'div' if t is None else f'div\n{t:.1f}s', ha='center',
                            va='center', fontsize=6.5, color='darkred', fontweight='bold',
                            bbox=dict(boxstyle='round,pad=0.1', fc='white', ec='none',
                                      alpha=0.8))
            ax.set_xticks(range(len(delays)), [str(d) for d in delays], fontsize=8)
            ax.set_yticks(range(len(couplings)), [_fmt(c) for c in couplings], fontsize=8)
            for label, c in zip(ax.get_yticklabels(), couplings):
                if abs(c - reference_coupling) < 1e-12:
                    label.set_fontweight('bold')
            ax.set_xlim(-0.5, len(delays) - 0.5)
            ax.set_ylim(-0.5, len(couplings) - 0.5)
            cut_text = f'cut {window[0]:g}-{window[1]:g} s' if cut else 'no cut'
            ax.set_title(f'N={n}, {policy}, loss {loss:g}, {cut_text}', fontsize=10)
            if ri == nr - 1:
                ax.set_xlabel('delay d [control steps]', fontsize=8)
            if ci == 0:
                ax.set_ylabel('coupling w2 = w4', fontsize=8)
    fig.suptitle(f'Formation shape error RMS after {shape_after_s:g} s [mm], '
                 f'{study["duration_s"]:g} s runs, loss independent per link\n'
                 f'hatched: diverged (at the time given); bold tick: the reference coupling; '
                 f'cut: the link down both ways', fontsize=10)
    right = 1.0 - 1.5 / fig.get_figwidth()
    import warnings
    with warnings.catch_warnings():       # a grid of one or two cells is too small to fit
        warnings.filterwarnings('ignore', message='Tight layout not applied')
        fig.tight_layout(rect=(0, 0, right, 1.0 - 0.75 / fig.get_figheight()))
    cax = fig.add_axes((right + 0.15 / fig.get_figwidth(), 0.12, 0.18 / fig.get_figwidth(), 0.76))
    bar = fig.colorbar(image, cax=cax)
    bar.ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 1.5, 2.0, 3.0, 5.0, 7.0)))
    bar.ax.yaxis.set_minor_locator(LogLocator(subs='all'))
    bar.ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f'{v:g}'))
    bar.ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: ''))
    bar.set_label('shape error RMS [mm] (log scale)')
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_network_section(out_dir: str, cols: dict, windows: list[str],
                          base_coupling: float | None) -> list[str]:
    """Write the CSV, JSON and PNG into ``out_dir``; the report's markdown lines."""
    rows = run_rows(cols, windows, base_coupling)
    study = study_of(rows)
    reference = base_coupling if base_coupling is not None else min(study['grid']['couplings'])
    after = next((r['shape_after_s'] for r in rows if r['shape_after_s'] is not None), None)
    groups = analyse(rows, study, reference)
    write_csv(os.path.join(out_dir, CSV_NAME), rows)
    write_png(os.path.join(out_dir, PNG_NAME), rows, study, reference, after or 0.0)
    status = {s: sum(r['status'] == s for r in rows) for s in ('completed', 'diverged')}
    with open(os.path.join(out_dir, JSON_NAME), 'w', encoding='utf-8') as stream:
        json.dump({'settings': {**study, 'reference_coupling': reference,
                                'shape_after_s': after, 'matters_relative': MATTERS_REL},
                   'runs': len(rows), 'status': status, 'groups': groups}, stream, indent=1)
        stream.write('\n')
    return ['## The network: delay margins and where the consensus matters', '',
            f'{len(rows)} runs: {status["completed"]} completed, {status["diverged"]} '
            f'diverged. Per run: `{CSV_NAME}`; per group: `{JSON_NAME}`.', '',
            '```', table_text(groups, study, after or 0.0).rstrip('\n'), '```', '',
            f'![shape error over coupling and delay]({PNG_NAME})', '']
