"""The floor section of a campaign report: the detector's floor calibrated on the fault-free
runs of the campaign, and its trade-off on the runs with faults
(config/campaigns/detector_floor.yaml).

A campaign asks for it with ``report: [floor]`` and sets ``calibration: {fraction: P, margin:
M}`` (default 0.95 and 1.1). Each run keeps per agent the largest excess ``|r| - chi`` over the
run and before its fault onset, and after the onset the records of the excess
(quav_sim.study.detector_calibration.ExcessRecords): the runs without a faulty agent give
m_r = max over t and agents of the excess, and the floor M x the P-quantile of the m_r (the
ceil(P N)-th smallest), rounded up to 4 digits; the runs with faults give, at floors of 0.3 to
3.4 times the calibrated one, the detection delay of every faulty agent (the first record
above the floor after its onset) and the false alarms before the onset. Written beside the
report: ``floor.json`` (the statistics, the trade-off) and ``floor_tradeoff.png``.
``scripts/calibrate_detector.py --write FILE`` puts the floor into a scenario file.
"""

import json
import math
import os
from types import SimpleNamespace

import numpy as np

from quav_sim.study import detector_calibration as dc
from quav_sim.study.result_rows import rows_by_run

JSON_NAME, PNG_NAME = 'floor.json', 'floor_tradeoff.png'
DEFAULT_FRACTION, DEFAULT_MARGIN = 0.95, 1.1
# The trade-off grid: the calibrated floor times 2^(k/4), k = -7..7 (0.30x to 3.36x, with
# 0.5x, 1x and 2x exactly).
GRID_FACTORS = tuple(2.0 ** (k / 4) for k in range(-7, 8))


def _runs(cols: dict) -> list[dict]:
    """Per run of the results table: seed, agents, and per agent the excess columns."""
    out = []
    for run, rows in rows_by_run(cols):
        i = int(rows[0])
        value = lambda c, r: -math.inf if cols[c][r] is None else float(cols[c][r])
        out.append({
            'run': run, 'seed': int(cols['seed'][i]), 'controller': str(cols['controller'][i]),
            'scenario': str(cols['scenario'][i]), 'duration_s': float(cols['duration_s'][i]),
            'agents': [str(cols['agent'][r]) for r in rows],
            'faulty': [bool(cols['faulty'][r]) for r in rows],
            'onsets_s': [cols['fault_onset_s'][r] for r in rows],
            'max': np.array([value('excess_max', r) for r in rows]),
            'pre_onset_max': np.array([value('excess_pre_onset_max', r) for r in rows]),
            'records': [json.loads(cols['excess_records'][r]) for r in rows],
            'diverged': None if not cols['diverged'][i] else {
                'agent': cols['diverged_agent'][i], 't_s': cols['diverged_t_s'][i],
                'what': cols['diverged_what'][i]},
        })
    return out


def calibration(cols: dict, fraction: float, margin: float) -> dict:
    """The floor and the trade-off of a campaign's results (ValueError when it has no
    fault-free run, or one of them diverged)."""
    runs = _runs(cols)
    free = [r for r in runs if not any(r['faulty'])]
    faulty = [r for r in runs if any(r['faulty'])]
    if not free:
        raise ValueError('the floor section needs fault-free runs (faults: [] and '
                         'rotor_faults: [] at some grid point)')
    for r in free:
        if r['diverged'] is not None:
            d = r['diverged']
            raise ValueError(f'the fault-free run {r["run"]} (seed {r["seed"]}) diverged at '
                             f'{d["t_s"]:.3f} s ({d["agent"]}: {d["what"]}): the controller '
                             'does not fly this scenario')
    maxima = np.array([r['max'] for r in free])                 # (runs, n)
    per_run = maxima.max(axis=1)
    cal = dc.calibrated_floor(per_run, fraction, margin)
    grid = [cal.floor * f for f in GRID_FACTORS]
    trackers = []
    for r in faulty:
        onsets = np.array([math.inf if o is None else float(o) for o in r['onsets_s']])
        crossing = np.array([[dc.first_crossing_s(rec, f) for f in grid]
                             for rec in r['records']])
        trackers.append(SimpleNamespace(onsets_s=onsets, pre_onset_max=r['pre_onset_max'],
                                        crossing_s=crossing))
    tradeoff = dc.tradeoff(grid, maxima, trackers)
    names = free[0]['agents']
    worst = int(np.argmax(per_run))
    alarms = maxima > cal.floor
    first = faulty[0] if faulty else None
    tradeoff.update(
        factors=list(GRID_FACTORS), fault_seeds=[r['seed'] for r in faulty],
        faulty_agents=({a: o for a, o, f in zip(first['agents'], first['onsets_s'],
                                                first['faulty']) if f} if first else {}),
        fault_run_divergences=[{'seed': r['seed'], **r['diverged']} for r in faulty
                               if r['diverged'] is not None],
        pairs_per_fault_run=len(names))
    return {
        'scenario': free[0]['scenario'], 'controller': free[0]['controller'],
        'runs': len(free), 'seeds': [r['seed'] for r in free],
        'duration_s': free[0]['duration_s'], 'fraction': cal.fraction, 'margin': cal.margin,
        'quantile_method': 'inverted_cdf: the ceil(fraction * runs)-th smallest m_r',
        'quantile': cal.quantile, 'quantile_rank': cal.rank, 'floor': cal.floor,
        'm_r': {'min': float(per_run.min()), 'median': float(np.median(per_run)),
                'quantile': cal.quantile, 'max': float(per_run.max()),
                'max_seed': free[worst]['seed'],
                'max_agent': names[int(np.argmax(maxima[worst]))]},
        'false_alarm_runs': int(alarms.any(axis=1).sum()),
        'false_alarm_pairs': int(alarms.sum()), 'pairs': int(alarms.size),
        'per_run': [{'seed': r['seed'], 'm_r': float(per_run[k]),
                     'agent': names[int(np.argmax(maxima[k]))],
                     'per_agent': {n: float(maxima[k, a]) for a, n in enumerate(names)}}
                    for k, r in enumerate(free)],
        'tradeoff': tradeoff,
    }


def _seed_range(seeds) -> str:
    if not seeds:
        return '-'
    return f'{seeds[0]}' if len(seeds) == 1 else f'{seeds[0]}-{seeds[-1]}'


def _ms(x: float | None) -> str:
    """A delay in ms; None (floor.json's infinity: a missed detection) or inf is 'never'."""
    if x is None or math.isinf(x):
        return 'never'
    return '-' if math.isnan(x) else f'{1e3 * x:.0f}'


def text(s: dict) -> str:
    """The calibration and its trade-off as fixed-width text."""
    m, t = s['m_r'], s['tradeoff']
    out = [
        f'{s["runs"]} fault-free runs of {s["duration_s"]:g} s ({s["scenario"]}, '
        f'{s["controller"]}), seeds {_seed_range(s["seeds"])}',
        f'm_r = max over t and agents of (|r| - chi(t)): min {m["min"]:.4g}, median '
        f'{m["median"]:.4g}, {s["fraction"]:g}-quantile {m["quantile"]:.4g} (rank '
        f'{s["quantile_rank"]} of {s["runs"]}), max {m["max"]:.4g} ({m["max_agent"]}, seed '
        f'{m["max_seed"]})',
        f'floor: {s["floor"]:.4g} = {s["margin"]:g} x the {s["fraction"]:g}-quantile, rounded '
        f'up to 4 digits; false alarms at it on these runs: {s["false_alarm_runs"]} of '
        f'{s["runs"]} runs, {s["false_alarm_pairs"]} of {s["pairs"]} run-agent pairs',
    ]
    n_fault = len(t['fault_seeds'])
    faulty = ', '.join(f'{a} at {o:g} s' for a, o in t['faulty_agents'].items())
    out.append(f'trade-off: {n_fault} runs with faults, seeds {_seed_range(t["fault_seeds"])}; '
               f'faulty agents: {faulty or "none"}')
    crashes = t['fault_run_divergences']
    if crashes:
        times = [d['t_s'] for d in crashes]
        who = sorted({d['agent'] for d in crashes})
        what = sorted({d['what'] for d in crashes})
        out.append(f'  {len(crashes)} of {n_fault} runs with faults diverged after the fault '
                   f'({", ".join(who)} at {min(times):.3f}-{max(times):.3f} s: '
                   f'{"; ".join(what)}); their steps up to then are used')
    out.append(f'  {"x floor":>7} {"floor":>9} {"false alarms":>14} {"pre-onset":>10} '
               f'{"delay median [min, max] ms":>28} {"missed":>7}')
    fault_pairs = n_fault * t['pairs_per_fault_run']
    for g, floor in enumerate(t['floors']):
        n_delay = len(t['delays_s'][g])
        delay = (f'{_ms(t["median_s"][g])} [{_ms(t["min_s"][g])}, {_ms(t["max_s"][g])}]'
                 if n_delay else '-')
        out.append(f'  {t["factors"][g]:>7.3f} {floor:>9.4g} '
                   f'{t["false_alarm_pairs"][g]:>7}/{s["pairs"]:<6} '
                   f'{t["faulty_false_alarm_pairs"][g]:>4}/{fault_pairs:<5} {delay:>28} '
                   f'{t["missed"][g]:>3}/{n_delay}')
    return '\n'.join(line.rstrip() for line in out)


def draw_figure(s: dict, path: str) -> None:
    """False alarms and detection delay against the floor (log), the calibrated floor marked."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FormatStrFormatter, LogLocator, MaxNLocator, NullFormatter
    t = s['tradeoff']
    floors = np.array(t['floors'])
    fig, (ax_a, ax_b) = plt.subplots(2, 1, sharex=True, figsize=(7.5, 7.0),
                                     gridspec_kw={'height_ratios': [1, 1.2]})
    n_fault = len(t['fault_seeds'])
    ax_a.plot(floors, t['false_alarm_pairs'], 'o-', color='tab:red',
              label=f'fault-free runs ({s["runs"]} runs x {s["pairs"] // s["runs"]} agents '
              f'= {s["pairs"]} pairs)')
    if n_fault:
        ax_a.plot(floors, t['faulty_false_alarm_pairs'], 's--', color='tab:orange',
                  label=f'runs with faults: before the onset or on a healthy agent '
                  f'({n_fault * t["pairs_per_fault_run"]} pairs)')
    ax_a.set_ylabel('(run, agent) pairs\nwith a false alarm')
    ax_a.set_ylim(bottom=-0.5)
    ax_a.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax_a.axvline(s['floor'], color='k', lw=1.2, ls=':',
                 label=f'calibrated floor {s["floor"]:.4g}')
    ax_a.legend(fontsize=8, loc='upper right')
    ax_a.set_title(f'{s["scenario"]}, {s["controller"]}: floor of the detector '
                   f'(|r| > chi(t) + floor)\ncalibrated on {s["runs"]} fault-free runs of '
                   f'{s["duration_s"]:g} s: {s["margin"]:g} x the {s["fraction"]:g}-quantile '
                   f'of max(|r| - chi) = {s["floor"]:.4g}', fontsize=9)
    if n_fault and any(t['delays_s']):
        med, lo, hi = (np.array(t[k], dtype=float) for k in ('median_s', 'min_s', 'max_s'))
        finite_hi = np.where(np.isfinite(hi), hi, np.nan)
        ax_b.fill_between(floors, 1e3 * lo, 1e3 * finite_hi, color='tab:blue', alpha=0.25,
                          label='min-max over runs and faulty agents')
        ax_b.plot(floors, 1e3 * np.where(np.isfinite(med), med, np.nan), 'o-',
                  color='tab:blue', label='median')
        top = np.nanmax(1e3 * finite_hi) if np.isfinite(finite_hi).any() else 1.0
        missed = np.array(t['missed'])
        if missed.any():
            sel = missed > 0
            on_top = ax_b.get_xaxis_transform()       # x: floor, y: fraction of the axes
            ax_b.plot(floors[sel], np.full(sel.sum(), 0.9), 'x', color='tab:red', ms=9,
                      mew=2, transform=on_top,
                      label='missed: no crossing before the run ended (pairs)')
            for f, k in zip(floors[sel], missed[sel]):
                ax_b.annotate(f'{k}/{len(t["delays_s"][0])}', (f, 0.9), xycoords=on_top,
                              textcoords='offset points', xytext=(0, 7), ha='center',
                              fontsize=7, color='tab:red')
        faulty = ', '.join(f'{a} at {o:g} s' for a, o in t['faulty_agents'].items())
        ax_b.set_ylabel('detection delay [ms]\n(first |r| - chi > floor after the onset)')
        ax_b.set_title(f'{n_fault} runs with faults (seeds {_seed_range(t["fault_seeds"])}; '
                       f'faulty: {faulty})', fontsize=9)
        ax_b.legend(fontsize=8, loc='upper left')
        ax_b.set_ylim(bottom=0, top=top * 1.35)
    else:
        ax_b.text(0.5, 0.5, 'no run with a fault', ha='center', va='center',
                  transform=ax_b.transAxes)
    ax_b.axvline(s['floor'], color='k', lw=1.2, ls=':')
    for ax in (ax_a, ax_b):
        ax.grid(True, which='both', alpha=0.3)
    ax_b.set_xscale('log')
    ax_b.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 3.0, 5.0)))
    ax_b.xaxis.set_major_formatter(FormatStrFormatter('%g'))
    ax_b.xaxis.set_minor_formatter(NullFormatter())
    ax_b.set_xlabel('floor [mixed m/s, rad/s] (log)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _json_safe(value):
    """``value`` with every non-finite float as None (strict JSON has no Infinity)."""
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def write_floor_section(out_dir: str, cols: dict, settings: dict | None) -> list[str]:
    """Write floor.json and the figure into ``out_dir``; the report's markdown lines."""
    settings = settings or {}
    try:
        stats = calibration(cols, settings.get('fraction', DEFAULT_FRACTION),
                            settings.get('margin', DEFAULT_MARGIN))
    except ValueError as exc:          # no floor from these runs: said, not raised
        with open(os.path.join(out_dir, JSON_NAME), 'w', encoding='utf-8') as stream:
            json.dump({'error': str(exc)}, stream, indent=1)
            stream.write('\n')
        return ['## The detector floor', '', f'No floor: {exc}.', '']
    with open(os.path.join(out_dir, JSON_NAME), 'w', encoding='utf-8') as stream:
        json.dump(_json_safe(stats), stream, indent=1, allow_nan=False)
        stream.write('\n')
    draw_figure(stats, os.path.join(out_dir, PNG_NAME))
    return ['## The detector floor', '', f'The floor: **{stats["floor"]:.4g}** (`{JSON_NAME}`; '
            '`scripts/calibrate_detector.py --write FILE` puts it into a scenario file).', '',
            '```', text(stats), '```', '', f'![floor trade-off]({PNG_NAME})', '']
