#!/usr/bin/env python3
"""Calibrate the fault detector's floor on seeded fault-free runs of a scenario.

    calibrate_detector.py --config FILE [--set dotted.key=value ...]
                          [--controller nussbaum|pid|afo] [--runs N] [--seed S]
                          [--duration SECONDS] [--fraction P] [--margin M] [--settle SECONDS]
                          [--write FILE] [--json OUT] [--figure PNG] [--fault-runs M]
                          [--no-progress]

The detector declares a fault when |r(t)| > chi(t) + floor. It runs N in-process runs of the
scenario with its faults removed (``faults`` and ``rotor_faults`` empty), run r with
``seed = S + r`` (the seed of the sensor noise and the turbulence; it replaces the file's),
and keeps of each only m_r, the largest residual above chi(t) over the run and the agents
(the detector does not act on the loop, so any floor above m_r gives run r no false alarm).
The floor is M times the P-quantile of the m_r (the ceil(P N)-th smallest, numpy's
'inverted_cdf': at least a fraction P of the runs have m_r at most the quantile), rounded up
to 4 significant digits. --write puts it on the ``floor:`` line of the file's top-level
``detector:`` block, every other byte kept, with a comment saying how it was calibrated.

--figure draws the trade-off over floors from 0.3 to 3.4 times the calibrated one: false
alarms, and the detection delay of the faulty agents in M more runs WITH the scenario's
faults (seeds S + N .. S + N + M - 1). One run's residual gives the alarm time of every floor
(the first step where |r| - chi is above it), so nothing is run again per floor.

Exit codes: 0 success; 1 a run diverged (the line names the seed, time and reason), or the
written file does not load; 2 bad input (one line on stderr naming the field, nothing run).
"""

import argparse
import datetime
import json
import math
import os
import sys

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
PROG = 'calibrate_detector.py'
CONTROLLERS = ('nussbaum', 'pid', 'afo')
# The trade-off grid: the calibrated floor times 2^(k/4), k = -7..7 (0.30x to 3.36x, with
# 0.5x, 1x and 2x exactly).
GRID_FACTORS = tuple(2.0 ** (k / 4) for k in range(-7, 8))


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line and exits 2."""

    def error(self, message: str) -> None:
        sys.stderr.write(f'{self.prog}: error: {message} (see --help)\n')
        sys.exit(EXIT_BAD_INPUT)


def _number(text: str, what: str, ok, expected: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected {expected}, got {text!r}') from None
    if not math.isfinite(value) or not ok(value):
        raise argparse.ArgumentTypeError(f'expected {expected}, got {text!r}')
    return value


def _integer(text: str, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f'expected an integer >= {minimum}, got {text!r}') from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f'expected an integer >= {minimum}, got {value}')
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog=PROG, description=__doc__.split('\n\n')[0])
    parser.add_argument('--config', required=True, help='scenario YAML')
    parser.add_argument('--set', dest='overrides', action='append', default=[],
                        metavar='KEY=VALUE', help='override a config value (repeatable)')
    parser.add_argument('--controller', choices=CONTROLLERS,
                        help='controller (default: controller.type of the config)')
    parser.add_argument('--runs', type=lambda s: _integer(s, 1), default=20, metavar='N',
                        help='fault-free calibration runs (default 20)')
    parser.add_argument('--seed', type=lambda s: _integer(s, 0), default=1000, metavar='S',
                        help='seed of the first run; run r uses S + r (default 1000)')
    parser.add_argument('--duration', metavar='SECONDS', default=20.0,
                        type=lambda s: _number(s, '--duration', lambda v: v > 0,
                                               'a positive number of seconds'),
                        help='simulated time of every run [s] (default 20)')
    parser.add_argument('--fraction', metavar='P', default=0.95,
                        type=lambda s: _number(s, '--fraction', lambda v: 0 < v <= 1,
                                               'a fraction in (0, 1]'),
                        help='fraction of fault-free runs that must have no false alarm '
                        '(default 0.95)')
    parser.add_argument('--margin', metavar='M', default=1.1,
                        type=lambda s: _number(s, '--margin', lambda v: v > 0,
                                               'a positive factor'),
                        help='the floor is the quantile times M (default 1.1)')
    parser.add_argument('--settle', metavar='SECONDS', default=None,
                        type=lambda s: _number(s, '--settle', lambda v: v >= 0,
                                               'a number of seconds >= 0'),
                        help='also report the largest excess from this time on (information '
                        'only: the floor uses the whole run, as the detector does; default '
                        '1, or half of --duration when that is shorter)')
    parser.add_argument('--write', metavar='FILE',
                        help='write the floor on the detector.floor line of this scenario file')
    parser.add_argument('--json', metavar='OUT', help='write the statistics as JSON here '
                        '(a missed detection\'s delay is null)')
    parser.add_argument('--figure', metavar='PNG', help='draw the trade-off figure here')
    parser.add_argument('--fault-runs', type=lambda s: _integer(s, 1), default=5, metavar='M',
                        help='with --figure: runs with the scenario\'s faults (default 5)')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar')
    return parser


def fail(message: str, code: int = EXIT_BAD_INPUT) -> int:
    sys.stderr.write(f'{PROG}: error: {message}\n')
    return code


def probe_output(flag: str, path: str) -> str | None:
    """None if ``path`` can be written (parent directories are made), else the reason."""
    from quav_sim.run.output_paths import OutputPathError, probe_file
    try:
        probe_file(flag, path)
    except OutputPathError as exc:
        return str(exc)
    return None


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    # Imported here so that --help and usage errors answer at once.
    from quav_core.config import load_scenario
    from quav_core.errors import ConfigError
    from quav_sim.study import detector_calibration as dc

    if args.settle is None:
        args.settle = min(1.0, args.duration / 2)
    elif args.settle >= args.duration:
        return fail(f'--settle: got {args.settle:g}, expected less than --duration '
                    f'({args.duration:g} s)')
    if args.seed + args.runs + args.fault_runs > 2 ** 63:
        return fail(f'--seed: got {args.seed}, expected a smaller first seed')
    overrides = list(args.overrides)
    if args.controller is not None:
        overrides.append(f'controller.type={args.controller}')
    overrides.append(f'timing.duration_s={args.duration!r}')
    write_text = None
    if args.write is not None:
        try:
            with open(args.write, encoding='utf-8', newline='') as stream:
                write_text = stream.read()
            dc.edit_floor_line(write_text, '1', 'probe')
        except (OSError, UnicodeDecodeError) as exc:
            return fail(f'--write: cannot read {args.write}: {getattr(exc, "strerror", exc)}')
        except dc.FloorLineError as exc:
            return fail(f'--write: {args.write}: {exc}')
        if not os.access(args.write, os.W_OK):
            return fail(f'--write: {args.write} is not writable')
    for flag, path in (('--json', args.json), ('--figure', args.figure)):
        if path is not None and (problem := probe_output(flag, path)):
            return fail(problem)
    try:
        scenario = load_scenario(args.config, overrides)
        free = load_scenario(args.config, overrides + ['faults=[]', 'rotor_faults=[]'])
        from quav_sim.run.engine import InProcessEngine
        InProcessEngine(free)         # builds the detector: checks P (ConfigError)
    except ConfigError as exc:
        return fail(str(exc))
    arm_s = scenario.detector.arm_after_s
    if args.duration <= arm_s + scenario.timing.control_period_s:
        return fail(f'--duration: got {args.duration:g}, expected longer than '
                    f'detector.arm_after_s ({arm_s:g} s): the detector is not armed before')
    return calibrate(args, scenario, free, write_text)


def progress_bar(total: int, enabled: bool):
    """A tqdm bar over the runs on stderr, or None."""
    if not enabled:
        return None
    import tqdm
    tqdm.tqdm.monitor_interval = 0
    return tqdm.tqdm(total=total, file=sys.stderr, unit='run', desc='runs', dynamic_ncols=True)


class Diverged(Exception):
    """A run diverged where it must not: the message is the one line to print."""


def one_run(scenario, seed: int, args, onsets=None, grid=()):
    """Run ``scenario`` with ``seed`` for --duration; (tracker, RunResult)."""
    import dataclasses
    from quav_sim.study.detector_calibration import ExcessTracker
    from quav_sim.run.engine import InProcessEngine

    sc = dataclasses.replace(scenario, seed=seed)
    engine = InProcessEngine(sc)
    tracker = ExcessTracker(sc.n_agents, sc.detector.floor, onsets, grid, args.settle)
    result = engine.run(args.duration, keep_trace=False, trace_sinks=[tracker])
    return tracker, result


def divergence_line(kind: str, seed: int, exc, controller: str) -> str:
    others = ', '.join(c for c in CONTROLLERS if c != controller)
    return (f'{kind} run with seed {seed} diverged at t = {exc.t_s:.3f} s: {exc.agent}: '
            f'{exc.what}; the {controller} controller does not fly this scenario, try '
            f'another --controller ({others})')


def calibrate(args, scenario, free, write_text: str | None) -> int:
    import numpy as np
    from quav_sim.study import detector_calibration as dc
    from quav_sim.run.engine import fault_onsets_s

    names = free.agent_names
    controller = free.controller.type
    period = free.timing.control_period_s
    end_s = int(round(args.duration / period)) * period
    seeds = [args.seed + r for r in range(args.runs)]
    onsets = [o if o is not None and o < end_s - dc.TIME_TOLERANCE_S else None
              for o in fault_onsets_s(scenario)]
    with_faults = args.figure is not None and any(o is not None for o in onsets)
    fault_seeds = ([args.seed + args.runs + r for r in range(args.fault_runs)]
                   if with_faults else [])
    bar = progress_bar(len(seeds) + len(fault_seeds), not args.no_progress)
    trackers, faulty, fault_divergences = [], [], []
    try:
        for seed in seeds:
            if bar is not None:
                bar.set_postfix_str(f'seed {seed}')
            tracker, result = one_run(free, seed, args)
            if result.diverged is not None:
                raise Diverged(divergence_line('fault-free', seed, result.diverged,
                                               controller))
            trackers.append(tracker)
            if bar is not None:
                bar.update(1)
        maxima = np.array([t.max for t in trackers])                  # (runs, n)
        per_run = maxima.max(axis=1)
        try:
            cal = dc.calibrated_floor(per_run, args.fraction, args.margin)
        except ValueError as exc:
            return fail(str(exc), EXIT_FAILED)
        grid = [cal.floor * f for f in GRID_FACTORS]
        for seed in fault_seeds:
            if bar is not None:
                bar.set_postfix_str(f'seed {seed} (faults)')
            tracker, result = one_run(scenario, seed, args, onsets, grid)
            exc = result.diverged
            if exc is not None:
                first = min(o for o in onsets if o is not None)
                if exc.t_s < first - dc.TIME_TOLERANCE_S:
                    raise Diverged(divergence_line('faulty', seed, exc, controller)
                                   + f' (before the first fault, at {first:g} s)')
                fault_divergences.append({'seed': seed, 'agent': exc.agent, 't_s': exc.t_s,
                                          'what': exc.what})
                # Agents whose fault was not reached were healthy for the whole run.
                reached = [o if o is not None and o <= exc.t_s + dc.TIME_TOLERANCE_S else None
                           for o in onsets]
                tracker.onsets_s = np.array([np.inf if o is None else o for o in reached])
            faulty.append(tracker)
            if bar is not None:
                bar.update(1)
    except Diverged as exc:
        return fail(str(exc), EXIT_FAILED)
    finally:
        if bar is not None:
            bar.close()

    stats = statistics(args, free, cal, seeds, trackers, maxima, per_run)
    if with_faults:
        stats['tradeoff'] = dc.tradeoff(grid, maxima, faulty)
        stats['tradeoff'].update(
            factors=list(GRID_FACTORS), fault_seeds=fault_seeds,
            faulty_agents={names[i]: o for i, o in enumerate(onsets) if o is not None},
            fault_run_divergences=fault_divergences, pairs_per_fault_run=len(names))
    elif args.figure is not None:
        stats['tradeoff'] = dc.tradeoff(grid, maxima)
        stats['tradeoff'].update(factors=list(GRID_FACTORS), fault_seeds=[],
                                 faulty_agents={}, fault_run_divergences=[],
                                 pairs_per_fault_run=len(names))
        sys.stderr.write(f'{PROG}: no fault of the scenario starts within {args.duration:g} s: '
                         f'the figure has no detection delays\n')
    print(report(stats))
    code = EXIT_OK
    if args.json is not None:
        with open(args.json + '.partial', 'w', encoding='utf-8') as stream:
            json.dump(json_safe(stats), stream, indent=1, default=_json_default,
                      allow_nan=False)
        os.replace(args.json + '.partial', args.json)
    if args.figure is not None:
        draw_figure(stats, args.figure)
    if args.write is not None:
        problem = write_floor(args, stats, write_text)
        if problem:
            code = fail(problem, EXIT_FAILED)
        else:
            print(f'wrote floor: {dc.format_floor(cal.floor)} into {args.write}')
    return code


def _json_default(value):
    import numpy as np
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f'not JSON serialisable: {type(value).__name__}')


def json_safe(value):
    """``value`` with every non-finite float as None (a missed detection's delay: strict
    JSON has no Infinity)."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def statistics(args, scenario, cal, seeds, trackers, maxima, per_run) -> dict:
    """The JSON-ready statistics of the calibration."""
    import numpy as np
    names = scenario.agent_names
    worst_run = int(np.argmax(per_run))
    worst_agent = int(np.argmax(maxima[worst_run]))
    free_alarms = maxima > cal.floor
    settled = np.array([t.settled_max for t in trackers]).max(axis=1)
    return {
        'config': args.config, 'overrides': list(args.overrides),
        'controller': scenario.controller.type, 'runs': len(seeds), 'seeds': seeds,
        'duration_s': args.duration, 'fraction': cal.fraction, 'margin': cal.margin,
        'quantile_method': 'inverted_cdf: the ceil(fraction * runs)-th smallest m_r',
        'quantile': cal.quantile, 'quantile_rank': cal.rank, 'floor': cal.floor,
        'scenario_floor': scenario.detector.floor,
        'arm_after_s': scenario.detector.arm_after_s,
        'm_r': {'min': float(per_run.min()), 'median': float(np.median(per_run)),
                'quantile': cal.quantile, 'max': float(per_run.max()),
                'max_seed': seeds[worst_run], 'max_agent': names[worst_agent],
                'max_t_s': float(trackers[worst_run].max_t_s[worst_agent])},
        'settle_s': args.settle,
        'settled_m_r': {'median': float(np.median(settled)), 'max': float(settled.max())},
        'false_alarm_runs': int(free_alarms.any(axis=1).sum()),
        'false_alarm_rate': float(free_alarms.any(axis=1).mean()),
        'false_alarm_pairs': int(free_alarms.sum()), 'pairs': int(free_alarms.size),
        'scenario_floor_false_alarm_runs': int(
            (maxima > scenario.detector.floor).any(axis=1).sum()),
        'per_run': [{'seed': seed, 'm_r': float(per_run[r]),
                     'agent': names[int(np.argmax(maxima[r]))],
                     't_s': float(trackers[r].max_t_s[int(np.argmax(maxima[r]))]),
                     'per_agent': {n: float(maxima[r, a]) for a, n in enumerate(names)},
                     'settled_m_r': float(settled[r])}
                    for r, seed in enumerate(seeds)],
    }


def _seed_range(seeds) -> str:
    return f'{seeds[0]}' if len(seeds) == 1 else f'{seeds[0]}-{seeds[-1]}'


def _ordinal(k: int) -> str:
    suffix = 'th' if 10 <= k % 100 <= 20 else {1: 'st', 2: 'nd', 3: 'rd'}.get(k % 10, 'th')
    return f'{k}{suffix}'


def _ms(x: float) -> str:
    return 'never' if math.isinf(x) else ('-' if math.isnan(x) else f'{1e3 * x:.0f}')


def report(s: dict) -> str:
    """The printed summary of :func:`statistics` (and the trade-off, if any)."""
    m = s['m_r']
    p = s['fraction']
    out = [
        f'{s["runs"]} fault-free runs of {s["duration_s"]:g} s, {s["controller"]}, '
        f'seeds {_seed_range(s["seeds"])} ({s["config"]}'
        + ''.join(f' --set {o}' for o in s['overrides']) + ')',
        'm_r = max over t and agents of (|r| - chi(t)), one per run:',
        f'  min {m["min"]:.4g}  median {m["median"]:.4g}  {p:g}-quantile {m["quantile"]:.4g} '
        f'(the {_ordinal(s["quantile_rank"])} smallest of {s["runs"]})  max {m["max"]:.4g} '
        f'({m["max_agent"]}, seed {m["max_seed"]}, t = {m["max_t_s"]:.3f} s)',
        f'  times of the runs\' maxima: {min(r["t_s"] for r in s["per_run"]):.3f} to '
        f'{max(r["t_s"] for r in s["per_run"]):.3f} s; from t = {s["settle_s"]:g} s on: '
        f'median {s["settled_m_r"]["median"]:.4g}, max {s["settled_m_r"]["max"]:.4g} '
        + (f' (information only: the detector is armed from the first step)'
           if not s['arm_after_s'] else
           f' (the detector is armed from t = {s["arm_after_s"]:g} s, detector.arm_after_s)'),
        f'floor: {s["floor"]:.4g} = {s["margin"]:g} x the {p:g}-quantile {m["quantile"]:.4g} '
        f'(rounded up to 4 digits)',
        f'false alarms at this floor on the calibration runs: {s["false_alarm_runs"]} of '
        f'{s["runs"]} runs (rate {s["false_alarm_rate"]:.3g}), {s["false_alarm_pairs"]} of '
        f'{s["pairs"]} run-agent pairs; at the scenario\'s floor {s["scenario_floor"]:g}: '
        f'{s["scenario_floor_false_alarm_runs"]} of {s["runs"]} runs',
    ]
    t = s.get('tradeoff')
    if t is not None:
        faulty = ', '.join(f'{a} at {o:g} s' for a, o in t['faulty_agents'].items())
        n_fault = len(t['fault_seeds'])
        out.append(f'trade-off: {n_fault} runs with the scenario\'s faults, seeds '
                   f'{_seed_range(t["fault_seeds"]) if n_fault else "-"}; faulty agents: '
                   f'{faulty or "none within the runs"}')
        for d in t['fault_run_divergences']:
            out.append(f'  faulty run with seed {d["seed"]}: {d["agent"]} diverged at t = '
                       f'{d["t_s"]:.3f} s ({d["what"]}); its steps up to then are used')
        out.append(f'  {"x floor":>7} {"floor":>9} {"false alarms":>14} {"pre-onset":>10} '
                   f'{"delay median [min, max] ms":>28} {"missed":>7}')
        free_pairs = s['pairs']
        fault_pairs = n_fault * t['pairs_per_fault_run']
        for g, floor in enumerate(t['floors']):
            n_delay = len(t['delays_s'][g])
            delay = (f'{_ms(t["median_s"][g])} [{_ms(t["min_s"][g])}, {_ms(t["max_s"][g])}]'
                     if n_delay else '-')
            out.append(f'  {t["factors"][g]:>7.3f} {floor:>9.4g} '
                       f'{t["false_alarm_pairs"][g]:>7}/{free_pairs:<6} '
                       f'{t["faulty_false_alarm_pairs"][g]:>4}/{fault_pairs:<5} {delay:>28} '
                       f'{t["missed"][g]:>3}/{n_delay}')
    return '\n'.join(line.rstrip() for line in out)


def draw_figure(s: dict, path: str) -> None:
    """False alarms and detection delay against the floor (log), calibrated floor marked."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FormatStrFormatter, LogLocator, MaxNLocator, NullFormatter
    import numpy as np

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
    times = [r['t_s'] for r in s['per_run']]
    ax_a.text(0.98, 0.4, f'each fault-free run\'s max of |r| - chi\nis at t = {min(times):.3f}'
              f'-{max(times):.3f} s;\nfrom t = {s["settle_s"]:g} s on it stays below '
              f'{s["settled_m_r"]["max"]:.3g}', transform=ax_a.transAxes, ha='right',
              va='center', fontsize=8, color='0.3')
    ax_a.set_title(f'{os.path.basename(s["config"])}, {s["controller"]}: floor of the detector '
                   f'(|r| > chi(t) + floor)\ncalibrated on {s["runs"]} fault-free runs of '
                   f'{s["duration_s"]:g} s: {s["margin"]:g} x the {s["fraction"]:g}-quantile '
                   f'of max(|r| - chi) = {s["floor"]:.4g}', fontsize=9)
    delays = t['delays_s']
    if n_fault and any(delays):
        med, lo, hi = (np.array(t[k], dtype=float) for k in ('median_s', 'min_s', 'max_s'))
        finite_hi = np.where(np.isfinite(hi), hi, np.nan)
        ax_b.fill_between(floors, 1e3 * lo, 1e3 * finite_hi, color='tab:blue', alpha=0.25,
                          label='min-max over runs and faulty agents')
        ax_b.plot(floors, 1e3 * np.where(np.isfinite(med), med, np.nan), 'o-',
                  color='tab:blue', label='median')
        top = np.nanmax(1e3 * finite_hi) if np.isfinite(finite_hi).any() else 1.0
        crashes = [d['t_s'] - t['faulty_agents'][d['agent']]
                   for d in t['fault_run_divergences'] if d['agent'] in t['faulty_agents']]
        if crashes:
            crash_text = (f'{len(crashes)} of {n_fault} runs diverged after the fault, the '
                          f'first {1e3 * min(crashes):.0f} ms after its onset')
            if 1e3 * min(crashes) <= 5 * top:
                ax_b.axhline(1e3 * min(crashes), color='tab:gray', ls='--', lw=1,
                             label=crash_text)
                top = max(top, 1e3 * min(crashes))
            else:     # far above the delays: said, not drawn (it would flatten them)
                ax_b.text(0.98, 0.95, crash_text + '\n(off the scale)', ha='right', va='top',
                          fontsize=8, color='tab:gray', transform=ax_b.transAxes)
        missed = np.array(t['missed'])
        if missed.any():
            sel = missed > 0
            on_top = ax_b.get_xaxis_transform()       # x: floor, y: fraction of the axes
            ax_b.plot(floors[sel], np.full(sel.sum(), 0.9), 'x', color='tab:red', ms=9,
                      mew=2, transform=on_top,
                      label='missed: no crossing before the run ended (pairs)')
            for f, k in zip(floors[sel], missed[sel]):
                ax_b.annotate(f'{k}/{len(delays[0])}', (f, 0.9), xycoords=on_top,
                              textcoords='offset points', xytext=(0, 7), ha='center',
                              fontsize=7, color='tab:red')
        faulty = ', '.join(f'{a} at {o:g} s' for a, o in t['faulty_agents'].items())
        ax_b.set_ylabel('detection delay [ms]\n(first |r| - chi > floor after the onset)')
        ax_b.set_title(f'{n_fault} runs with the scenario\'s faults (seeds '
                       f'{_seed_range(t["fault_seeds"])}; faulty: {faulty})', fontsize=9)
        ax_b.legend(fontsize=8, loc='upper left')
        ax_b.set_ylim(bottom=0, top=top * 1.35)
    else:
        ax_b.text(0.5, 0.5, 'no fault of the scenario within the runs', ha='center',
                  va='center', transform=ax_b.transAxes)
    ax_b.axvline(s['floor'], color='k', lw=1.2, ls=':')
    for ax in (ax_a, ax_b):
        ax.grid(True, which='both', alpha=0.3)
    ax_b.set_xscale('log')
    ax_b.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 3.0, 5.0)))
    ax_b.xaxis.set_major_formatter(FormatStrFormatter('%g'))
    ax_b.xaxis.set_minor_formatter(NullFormatter())
    ax_b.set_xlabel('floor [mixed m/s, rad/s] (log)')
    fig.tight_layout()
    fig.savefig(path + '.partial.png', dpi=110)
    plt.close(fig)
    os.replace(path + '.partial.png', path)


def write_floor(args, s: dict, text: str) -> str | None:
    """Write the floor into ``--write``'s file (checked to load first); None or the problem."""
    from quav_core.config import load_scenario
    from quav_core.errors import ConfigError
    from quav_sim.study import detector_calibration as dc

    value = dc.format_floor(s['floor'])
    today = datetime.datetime.now(datetime.timezone.utc).date().isoformat()
    sets = ''.join(f' --set {o}' for o in s['overrides'])
    note = (f'on {today}: {s["margin"]:g} x the {s["fraction"]:g}-quantile of '
            f'max(|r| - chi) over {s["runs"]} fault-free runs of {s["duration_s"]:g} s, '
            f'seeds {_seed_range(s["seeds"])}, controller {s["controller"]}{sets}')
    new_text = dc.edit_floor_line(text, value, note)
    directory = os.path.dirname(os.path.abspath(args.write))
    tmp = os.path.join(directory, f'.{os.path.basename(args.write)}.partial')
    try:
        with open(tmp, 'w', encoding='utf-8', newline='') as stream:
            stream.write(new_text)
        try:
            loaded = load_scenario(tmp)
        except ConfigError as exc:
            return (f'--write: {args.write} would not load with the new floor ({exc}); '
                    f'left as it was')
        if loaded.detector.floor != float(value):
            return (f'--write: {args.write} would read detector.floor = '
                    f'{loaded.detector.floor!r}, not {value}; left as it was')
        try:
            os.chmod(tmp, os.stat(args.write).st_mode & 0o7777)
        except OSError:
            pass
        os.replace(tmp, args.write)
    except OSError as exc:
        return f'--write: cannot write {args.write}: {exc.strerror or exc}'
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    try:
        if load_scenario(args.write).detector.floor != float(value):
            return f'--write: {args.write} does not read back detector.floor = {value}'
    except ConfigError as exc:
        return f'--write: {args.write} does not load after the edit: {exc}'
    return None


if __name__ == '__main__':
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        sys.stderr.write(f'{PROG}: interrupted\n')
        sys.exit(130)
