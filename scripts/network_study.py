#!/usr/bin/env python3
"""How the consensus coupling, the network delay, loss and a link cut shape the formation.

    network_study.py [--out-dir docs] [--duration S] [--agents 4,16]
                     [--couplings 0.001,0.01,0.1,0.5,1] [--delays 0,1,5,20,50]
                     [--losses 0,0.1,0.5] [--policies hold,drop] [--cut both|with|without]
                     [--cut-window 15,20] [--workers N] [--resume] [--no-progress] [--quick]

For every grid point (agents N, coupling w, delay d, loss p, missing-data policy, cut), one
in-process run of ``--duration`` s of the paper scenario (N = 4: config/paper.yaml as it is;
other N: ``quav_sim.study.fleet_scaling.ring_fleet`` of it, N = 2 the same construction with two
agents) with its Nussbaum controller, its faults and its seed, and:

- ``controller.formation.omega2 = omega4 = w`` (the paper: 0.001),
- ``timing.neighbour_delay_steps = d`` on every edge,
- ``network.enabled: true``, ``network.loss`` independent with probability p on every link
  (p = 0: ``model: none``), ``network.missing_data`` = the policy,
- with the cut: the quav1-quav2 link down in both directions over ``--cut-window`` (default
  15-20 s; ``--quick`` 1-2 s).

Each finished run is appended at once to ``<out-dir>/network_study.jsonl`` (one JSON object a
line, flushed): the grid values, ``status`` (completed | diverged | error), the divergence
(time, agent, reason), the formation shape RMS after 10 s (``shape_rms_m``: RMS over the
graph's edges of |(x_i - x_i^d) - (x_j - x_j^d)|, ``quav_sim.run.metrics``; None when the run
diverged before; a run shorter than 20 s takes it over its second half, ``shape_after_s``),
the largest position error of the run and after that time, the samples lost and
the steps without fresh data over all edges, the wall time. ``--resume`` keeps the rows of that
file and runs only the grid points without a completed or diverged row (an error row is run
again; the newest row of a point is the one used, so no point counts twice). Without
``--resume`` the file is started afresh. At the end it writes ``network_study.csv`` (one row per
grid point), ``network_study.json`` (settings, the per-group tables below) and
``network_study.png`` (heat maps of the shape error over coupling x delay), and prints, per
(N, policy, loss, cut), the delay margin at each coupling (the largest grid delay up to which
no run diverges) and the coupling from which the shape error differs from the paper
coupling's by more than 10 % at each delay.

Runs go to a process pool (``--workers``, default os.cpu_count(); spawn start method, each
worker builds its own engines). Exit codes: 0 done, 1 some runs ended in an error (recorded as
error rows), 2 bad input (one line on stderr, nothing run), 130 interrupted (the rows finished
so far are kept in the JSONL: continue with --resume).
"""

import argparse
import csv
import json
import math
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PAPER_YAML = os.path.join(ROOT, 'config', 'paper.yaml')
PROG = 'network_study.py'
EXIT_OK, EXIT_ERRORS, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130

POLICIES = ('zero', 'hold', 'drop')
CUT_CHOICES = ('both', 'with', 'without')
CUT_AGENTS = ('quav1', 'quav2')
SHAPE_AFTER_S = 10.0       # quav_sim.run.metrics.SHAPE_AFTER_S: the shape error's window start
MATTERS_REL = 0.10         # "the consensus matters": shape error off the paper's by > 10 %

DEFAULTS = {'agents': '4,16', 'couplings': '0.001,0.01,0.1,0.5,1', 'delays': '0,1,5,20,50',
            'losses': '0,0.1,0.5', 'policies': 'hold,drop', 'duration': 30.0,
            'cut_window': '15,20'}
QUICK = {'agents': '4', 'couplings': '0.001,1', 'delays': '0,20', 'losses': '0,0.5',
         'policies': 'hold,drop', 'duration': 3.0, 'cut_window': '1,2'}

JSONL, CSV_NAME, PNG_NAME, JSON_NAME = ('network_study.jsonl', 'network_study.csv',
                                        'network_study.png', 'network_study.json')
CSV_FIELDS = ('agents', 'coupling', 'delay_steps', 'loss', 'policy', 'cut', 'cut_start_s',
              'cut_end_s', 'duration_s', 'seed', 'status', 'simulated_s', 'diverged_t_s',
              'diverged_agent', 'diverged_what', 'error', 'shape_after_s', 'shape_rms_m',
              'shape_max_m', 'pos_max_m', 'pos_max_after_m', 'missed_samples', 'stale_steps',
              'wall_s')


class BadInput(Exception):
    """Bad command-line input: the message is the one line to print."""


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line and exits 2."""

    def error(self, message: str) -> None:
        sys.stderr.write(f'{self.prog}: error: {message} (see --help)\n')
        sys.exit(EXIT_BAD_INPUT)


# ---------------------------------------------------------------------------------------------
# The grid


def _numbers(flag: str, text: str, kind, check, expected: str) -> list:
    """A comma-separated list of numbers, sorted, without repeats; BadInput otherwise."""
    values = []
    for item in (t.strip() for t in text.split(',')):
        if not item:
            continue
        try:
            value = kind(item)
        except ValueError:
            raise BadInput(f'{flag}: got {item!r}, expected {expected}') from None
        if isinstance(value, float) and not math.isfinite(value) or not check(value):
            raise BadInput(f'{flag}: got {item!r}, expected {expected}')
        values.append(value)
    if not values:
        raise BadInput(f'{flag}: got {text!r}, expected a comma-separated list of {expected}')
    return sorted(set(values))


def parse_grid(args) -> dict:
    """The grid and the study settings from the parsed flags (BadInput on bad values)."""
    q = QUICK if args.quick else DEFAULTS
    pick = lambda name: getattr(args, name) if getattr(args, name) is not None else q[name]
    grid = {
        'agents': _numbers('--agents', pick('agents'), int, lambda v: v >= 2,
                           'whole numbers of agents >= 2'),
        'couplings': _numbers('--couplings', pick('couplings'), float, lambda v: v >= 0,
                              'couplings >= 0'),
        'delays': _numbers('--delays', pick('delays'), int, lambda v: v >= 0,
                           'whole numbers of control steps >= 0'),
        'losses': _numbers('--losses', pick('losses'), float, lambda v: 0.0 <= v <= 1.0,
                           'loss probabilities in [0, 1]'),
    }
    policies = [p.strip() for p in pick('policies').split(',') if p.strip()]
    bad = [p for p in policies if p not in POLICIES]
    if bad or not policies:
        raise BadInput(f'--policies: got {",".join(bad) or pick("policies")!r}, expected '
                       f'a comma-separated list of {", ".join(POLICIES)}')
    grid['policies'] = list(dict.fromkeys(policies))
    duration = pick('duration')
    try:
        duration = float(duration)
    except (TypeError, ValueError):
        raise BadInput(f'--duration: got {duration!r}, expected a number of s > 0') from None
    if not math.isfinite(duration) or duration <= 0:
        raise BadInput(f'--duration: got {duration!r}, expected a number of s > 0')
    cut = args.cut or 'both'
    grid['cuts'] = {'both': [False, True], 'with': [True], 'without': [False]}[cut]
    window = None
    if True in grid['cuts']:
        text = pick('cut_window')
        try:
            start, end = (float(v) for v in text.split(','))
        except ValueError:
            raise BadInput(f'--cut-window: got {text!r}, expected START,END in s') from None
        if not (math.isfinite(start) and math.isfinite(end)) or not 0 <= start < end:
            raise BadInput(f'--cut-window: got {text!r}, expected 0 <= START < END')
        if end > duration + 1e-9:
            raise BadInput(f'--cut-window: got {text!r}, expected a window that ends within '
                           f'--duration ({duration:g} s): pass --cut-window or --cut without')
        window = (start, end)
    return {'grid': grid, 'duration_s': duration, 'cut_window_s': window}


def grid_points(study: dict) -> list[dict]:
    """Every grid point, in a fixed order (N, policy, loss, cut, coupling, delay)."""
    g, points = study['grid'], []
    window = study['cut_window_s']
    for n in g['agents']:
        for policy in g['policies']:
            for loss in g['losses']:
                for cut in g['cuts']:
                    for coupling in g['couplings']:
                        for delay in g['delays']:
                            points.append({
                                'agents': n, 'coupling': coupling, 'delay_steps': delay,
                                'loss': loss, 'policy': policy, 'cut': cut,
                                'cut_start_s': window[0] if cut else None,
                                'cut_end_s': window[1] if cut else None,
                                'duration_s': study['duration_s']})
    return points


def point_key(row: dict) -> tuple:
    """What identifies a grid point (a row of the JSONL belongs to it when these agree)."""
    r = lambda v: None if v is None else round(float(v), 9)
    return (int(row['agents']), r(row['coupling']), int(row['delay_steps']), r(row['loss']),
            str(row['policy']), bool(row['cut']), r(row['cut_start_s']), r(row['cut_end_s']),
            r(row['duration_s']))


# ---------------------------------------------------------------------------------------------
# One run (in a worker process)


def _fleet_raw(n: int) -> dict:
    """The raw mapping of the paper scenario with ``n`` agents."""
    from quav_core.config import read_yaml, scenario_from_dict, scenario_to_dict
    raw = read_yaml(PAPER_YAML)
    if n == 4:
        return raw
    from quav_sim.study.fleet_scaling import ring_fleet
    base = scenario_from_dict(raw)
    if n >= 3:
        return scenario_to_dict(ring_fleet(base, n))
    # Two agents: ring_fleet's construction (phases 0 and pi), one edge.
    ring = scenario_to_dict(ring_fleet(base, 4))
    agents = [ring['agents'][0], ring['agents'][2]]
    agents[1]['name'] = 'quav2'
    ring['agents'] = agents
    ring['graph'] = {'adjacency': [[0, 1], [1, 0]]}
    ring['faults'] = [f for f in ring['faults'] if f['agent'] in ('quav1', 'quav2')]
    ring['name'] = ring['name'].replace('ring4', 'ring2')
    return ring


def build_scenario(point: dict):
    """The scenario of one grid point (ConfigError if the scenario rejects it)."""
    from quav_core.config import scenario_from_dict
    raw = _fleet_raw(point['agents'])
    raw['controller']['formation']['omega2'] = float(point['coupling'])
    raw['controller']['formation']['omega4'] = float(point['coupling'])
    raw['timing']['neighbour_delay_steps'] = int(point['delay_steps'])
    loss = float(point['loss'])
    network = {'enabled': True,
               'loss': ({'model': 'independent', 'probability': loss} if loss > 0
                        else {'model': 'none'}),
               'missing_data': point['policy']}
    if point['cut']:
        network['cuts'] = [{'agents': list(CUT_AGENTS), 'start_s': float(point['cut_start_s']),
                            'end_s': float(point['cut_end_s']), 'direction': 'both'}]
    raw['network'] = network
    return scenario_from_dict(raw)


def shape_after_s(duration_s: float) -> float:
    """Where the shape error window starts: 10 s (quav_sim.run.metrics), or half a run shorter
    than 20 s (so that --quick has one)."""
    return SHAPE_AFTER_S if duration_s >= 2 * SHAPE_AFTER_S else duration_s / 2


def _max_or_none(values) -> float | None:
    values = [v for v in values if v is not None and math.isfinite(v)]
    return max(values) if values else None


def run_point(point: dict) -> dict:
    """One in-process run of ``point``: its row (never raises)."""
    import numpy as np
    start = time.perf_counter()
    row = dict(point)
    row.update({k: None for k in CSV_FIELDS if k not in row})
    try:
        from quav_core.errors import DivergenceError
        try:
            scenario = build_scenario(point)
            row['seed'] = scenario.seed
            from quav_sim.run.engine import fault_onsets_s, InProcessEngine
            from quav_sim.run.metrics import StreamingSummary, window_label
            duration = float(point['duration_s'])
            after = shape_after_s(duration)
            row['shape_after_s'] = after
            windows = ((0.0, duration), (after, duration))
            sinks = []
            if after != SHAPE_AFTER_S:       # a short run: its own shape error window
                shape = StreamingSummary(scenario.agent_names, fault_onsets_s(scenario), (),
                                         adjacency=np.asarray(scenario.graph.adjacency),
                                         shape_after_s=after)
                sinks.append(shape)
            result = InProcessEngine(scenario).run(duration_s=duration, keep_trace=False,
                                                   windows=windows, trace_sinks=sinks)
        except DivergenceError as exc:          # the engine reports its own; this is a guard
            row.update(status='diverged', diverged_t_s=exc.t_s, diverged_agent=exc.agent,
                       diverged_what=exc.what)
            return row
        period = scenario.timing.control_period_s
        exc = result.diverged
        row['status'] = 'completed' if exc is None else 'diverged'
        if exc is not None:
            row.update(diverged_t_s=float(exc.t_s), diverged_agent=exc.agent,
                       diverged_what=exc.what)
        row['simulated_s'] = result.steps_done * period
        formation = sinks[0].formation() if sinks else result.extra.get('formation', {})
        row['shape_rms_m'] = formation.get('shape_rms_m')
        row['shape_max_m'] = formation.get('shape_max_m')
        per_window = [[a['windows'].get(window_label(w), {}).get('pos_max_m')
                       for a in result.agents.values()] for w in windows]
        row['pos_max_m'] = _max_or_none(per_window[0])
        row['pos_max_after_m'] = _max_or_none(per_window[1])
        edges = result.extra.get('network', {}).get('edges', {})
        row['missed_samples'] = int(sum(e['missed_samples'] for e in edges.values()))
        row['stale_steps'] = int(sum(e['stale_steps'] for e in edges.values()))
    except Exception as exc:      # noqa: BLE001 - recorded as an error row, never a crash
        row['status'] = 'error'
        row['error'] = f'{type(exc).__name__}: {exc}'.splitlines()[0][:500]
    finally:
        row['wall_s'] = round(time.perf_counter() - start, 3)
    return row


# ---------------------------------------------------------------------------------------------
# The JSONL of finished runs


def read_jsonl(path: str) -> list[dict]:
    """The rows of ``path`` (a malformed line, e.g. one cut short by a crash, is skipped)."""
    rows, bad = [], 0
    try:
        with open(path, encoding='utf-8') as stream:
            for line in stream:
                line = line.strip()
                if not line:
                    continue
                try:
                    row = json.loads(line)
                    point_key(row)
                except (ValueError, KeyError, TypeError):
                    bad += 1
                    continue
                rows.append(row)
    except FileNotFoundError:
        return []
    if bad:
        sys.stderr.write(f'{PROG}: {bad} malformed line(s) of {path} skipped\n')
    return rows


def latest_by_key(rows: list[dict]) -> dict:
    """The newest row of every grid point."""
    out = {}
    for row in rows:
        out[point_key(row)] = row
    return out


class JsonlWriter:
    """Appends one row a line, flushed at once."""

    def __init__(self, path: str, fresh: bool):
        if not fresh and os.path.exists(path) and os.path.getsize(path) > 0:
            with open(path, 'rb') as stream:
                stream.seek(-1, os.SEEK_END)
                ends_clean = stream.read(1) == b'\n'
            self.stream = open(path, 'a', encoding='utf-8')
            if not ends_clean:               # a line cut short by a crash: start a new one
                self.stream.write('\n')
        else:
            self.stream = open(path, 'w', encoding='utf-8')
        self.stream.flush()

    def write(self, row: dict) -> None:
        self.stream.write(json.dumps(row, sort_keys=True) + '\n')
        self.stream.flush()

    def close(self) -> None:
        self.stream.close()


# ---------------------------------------------------------------------------------------------
# Running the grid


def progress_bar(total: int, enabled: bool):
    """A tqdm bar over the runs on stderr (with ETA), or None."""
    if not enabled or total == 0:
        return None
    import tqdm
    tqdm.tqdm.monitor_interval = 0
    return tqdm.tqdm(total=total, file=sys.stderr, unit='run', desc='network study',
                     dynamic_ncols=True, smoothing=0.05)


def _cost(point: dict) -> float:
    """A rough relative cost, to start the long runs first."""
    return point['agents'] ** 0.5 * point['duration_s']


def run_all(todo: list[dict], workers: int, writer: JsonlWriter, show_progress: bool) -> dict:
    """Run ``todo`` on a process pool, appending each row as it comes; {key: row}."""
    import concurrent.futures as cf
    import multiprocessing
    from concurrent.futures.process import BrokenProcessPool
    done: dict = {}
    bar = progress_bar(len(todo), show_progress)
    counts = {'diverged': 0, 'error': 0}

    def take(row: dict) -> None:
        writer.write(row)
        done[point_key(row)] = row
        if row['status'] in counts:
            counts[row['status']] += 1
        if bar is not None:
            bar.set_postfix(diverged=counts['diverged'], errors=counts['error'], refresh=False)
            bar.update(1)

    if not todo:
        return done
    # Small arrays: one thread per worker is all numpy should use.
    for var in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS'):
        os.environ.setdefault(var, '1')
    order = sorted(todo, key=_cost, reverse=True)
    pool = cf.ProcessPoolExecutor(max_workers=workers,
                                  mp_context=multiprocessing.get_context('spawn'))
    try:
        futures = {pool.submit(run_point, p): p for p in order}
        for future in cf.as_completed(futures):
            point = futures[future]
            try:
                row = future.result()
            except BrokenProcessPool as exc:
                row = dict(point, status='error', wall_s=None,
                           error=f'worker process died: {exc}'.splitlines()[0][:500])
            except Exception as exc:  # noqa: BLE001 - e.g. a row that failed to pickle
                row = dict(point, status='error', wall_s=None,
                           error=f'{type(exc).__name__}: {exc}'.splitlines()[0][:500])
            take(row)
    except KeyboardInterrupt:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    finally:
        if bar is not None:
            bar.close()
    pool.shutdown(wait=True)
    return done


# ---------------------------------------------------------------------------------------------
# Tables


def _fmt(value: float) -> str:
    return f'{value:g}'


def group_key(row: dict) -> tuple:
    return (row['agents'], row['policy'], row['loss'], bool(row['cut']))


def analyse(rows: list[dict], study: dict, paper_coupling: float) -> list[dict]:
    """Per (N, policy, loss, cut): the delay margin at each coupling and the coupling from
    which the shape error differs from the reference coupling's by more than 10 %."""
    g = study['grid']
    couplings, delays = g['couplings'], g['delays']
    ref = min(couplings, key=lambda c: abs(c - paper_coupling))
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
                            if r is None or r['status'] == 'error':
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
                            if r is None or r['status'] == 'error':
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


def table_text(groups: list[dict], study: dict) -> str:
    """The compact stdout table."""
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
    after = shape_after_s(study['duration_s'])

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
    import textwrap
    out += textwrap.wrap(f"margin: the largest grid delay up to which no run diverges ('>=D': no grid "
               f"delay diverges; '-': diverges already at d = {delays[0]}; '*': a longer grid "
               f"delay flies to the end again). Right: the "
               f"smallest coupling whose shape RMS (after {after:g} s) differs from "
               f"w = {ref}'s at the same delay by more than 10 % (a diverged run counts as "
               f"differing; '-': none does; 'div': w = {ref} itself diverges).", 100)
    return '\n'.join(out) + '\n'


# ---------------------------------------------------------------------------------------------
# Outputs


def write_csv(path: str, rows: list[dict]) -> None:
    with open(path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.DictWriter(stream, fieldnames=CSV_FIELDS, extrasaction='ignore')
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ('' if row.get(k) is None else row.get(k)) for k in CSV_FIELDS})


def write_png(path: str, rows: list[dict], study: dict, paper_coupling: float) -> None:
    """Heat maps of the shape error [mm] over coupling (y) x delay (x): a row of panels per
    (N, cut), a column per (policy, loss); diverged cells hatched with 'div' and the time."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm
    import numpy as np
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
                    if r['status'] == 'diverged':
                        t = r.get('diverged_t_s')
                        label = 'div' if t is None else f'div\n{t:.1f}s'
                    else:
                        label = 'err'
                    ax.text(xi, yi, label, ha='center', va='center', fontsize=6.5,
                            color='darkred', fontweight='bold',
                            bbox=dict(boxstyle='round,pad=0.1', fc='white', ec='none',
                                      alpha=0.8))
            ax.set_xticks(range(len(delays)), [str(d) for d in delays], fontsize=8)
            ax.set_yticks(range(len(couplings)), [_fmt(c) for c in couplings], fontsize=8)
            for label, c in zip(ax.get_yticklabels(), couplings):
                if abs(c - paper_coupling) < 1e-12:
                    label.set_fontweight('bold')
            ax.set_xlim(-0.5, len(delays) - 0.5)
            ax.set_ylim(-0.5, len(couplings) - 0.5)
            cut_text = f'cut {window[0]:g}-{window[1]:g} s' if cut else 'no cut'
            ax.set_title(f'N={n}, {policy}, loss {loss:g}, {cut_text}', fontsize=10)
            if ri == nr - 1:
                ax.set_xlabel('delay d [steps of 1 ms]', fontsize=8)
            if ci == 0:
                ax.set_ylabel('coupling w2 = w4', fontsize=8)
    fig.suptitle(f'Formation shape error RMS after {shape_after_s(study["duration_s"]):g} s '
                 f'[mm], paper scenario (Nussbaum controller, its faults), '
                 f'{study["duration_s"]:g} s runs, loss independent per link\n'
                 f'hatched: diverged (at the time given); bold tick: the paper coupling; '
                 f'cut: the quav1-quav2 link down both ways', fontsize=10)
    right = 1.0 - 1.5 / fig.get_figwidth()
    fig.tight_layout(rect=(0, 0, right, 1.0 - 0.75 / fig.get_figheight()))
    cax = fig.add_axes((right + 0.15 / fig.get_figwidth(), 0.12, 0.18 / fig.get_figwidth(), 0.76))
    bar = fig.colorbar(image, cax=cax)
    from matplotlib.ticker import FuncFormatter, LogLocator
    bar.ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 1.5, 2.0, 3.0, 5.0, 7.0)))
    bar.ax.yaxis.set_minor_locator(LogLocator(subs='all'))
    bar.ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f'{v:g}'))
    bar.ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: ''))
    bar.set_label('shape error RMS [mm] (log scale)')
    fig.savefig(path, dpi=100)
    plt.close(fig)


def paper_coupling_value() -> float:
    from quav_core.config import read_yaml
    return float(read_yaml(PAPER_YAML)['controller']['formation']['omega2'])


# ---------------------------------------------------------------------------------------------
# Command line


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog=PROG, description=__doc__.split('\n\n')[0])
    parser.add_argument('--out-dir', default=os.path.join(ROOT, 'docs'),
                        help='where the JSONL, CSV, JSON and PNG go (default: docs/)')
    parser.add_argument('--duration', help='simulated time of each run [s] (default 30)')
    parser.add_argument('--agents', help='fleet sizes, comma-separated (default 4,16)')
    parser.add_argument('--couplings', help='omega2 = omega4 values (default '
                        '0.001,0.01,0.1,0.5,1)')
    parser.add_argument('--delays', help='neighbour delays [control steps] (default 0,1,5,20,50)')
    parser.add_argument('--losses', help='independent loss probabilities (default 0,0.1,0.5)')
    parser.add_argument('--policies', help='missing-data policies zero|hold|drop (default '
                        'hold,drop)')
    parser.add_argument('--cut', choices=CUT_CHOICES, help='runs with the quav1-quav2 cut, '
                        'without it, or both (default)')
    parser.add_argument('--cut-window', dest='cut_window', metavar='START,END',
                        help='the cut [s] (default 15,20; with --quick 1,2)')
    parser.add_argument('--workers', help='worker processes (default: os.cpu_count())')
    parser.add_argument('--resume', action='store_true', help='keep the rows of '
                        'network_study.jsonl and run only the grid points it lacks')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar')
    parser.add_argument('--quick', action='store_true', help='a tiny grid (couplings 0.001,1; '
                        'delays 0,20; losses 0,0.5; policies hold,drop; N 4; 3 s)')
    return parser


def check_out_dir(path: str) -> str:
    """``path``, created if needed and writable; BadInput otherwise."""
    path = os.path.abspath(path)
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise BadInput(f'--out-dir: got {path!r}, expected a writable directory '
                       f'({exc.strerror})') from None
    if not os.path.isdir(path):
        raise BadInput(f'--out-dir: got {path!r}, expected a directory')
    probe = os.path.join(path, f'.network_study.{os.getpid()}.probe')
    try:
        with open(probe, 'w', encoding='utf-8'):
            pass
        os.remove(probe)
    except OSError as exc:
        raise BadInput(f'--out-dir: got {path!r}, expected a writable directory '
                       f'({exc.strerror})') from None
    for name in (JSONL, CSV_NAME, PNG_NAME, JSON_NAME):
        target = os.path.join(path, name)
        if os.path.exists(target) and not os.access(target, os.W_OK):
            raise BadInput(f'--out-dir: {target} exists and is not writable')
    return path


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        study = parse_grid(args)
        workers = os.cpu_count() or 1
        if args.workers is not None:
            try:
                workers = int(args.workers)
            except ValueError:
                raise BadInput(f'--workers: got {args.workers!r}, expected an integer >= 1') \
                    from None
            if workers < 1:
                raise BadInput(f'--workers: got {workers}, expected an integer >= 1')
        out_dir = check_out_dir(args.out_dir)
        points = grid_points(study)
        # Every grid point must make a valid scenario (e.g. the cut needs quav1 - quav2 to be
        # an edge): check one per fleet size and policy before anything runs.
        from quav_core.errors import ConfigError
        seen = set()
        for p in points:
            sig = (p['agents'], p['policy'], p['cut'], p['loss'] > 0)
            if sig not in seen:
                seen.add(sig)
                try:
                    build_scenario(p)
                except ConfigError as exc:
                    raise BadInput(f'N = {p["agents"]}: {exc}') from None
    except BadInput as exc:
        sys.stderr.write(f'{PROG}: error: {exc}\n')
        return EXIT_BAD_INPUT
    paper_coupling = paper_coupling_value()
    jsonl = os.path.join(out_dir, JSONL)
    kept = latest_by_key(read_jsonl(jsonl)) if args.resume else {}
    keys = [point_key(p) for p in points]
    todo = [p for p, k in zip(points, keys)
            if k not in kept or kept[k].get('status') not in ('completed', 'diverged')]
    sys.stderr.write(f'{PROG}: {len(points)} grid points, {len(points) - len(todo)} already '
                     f'in {jsonl}, {len(todo)} to run on {min(workers, max(len(todo), 1))} '
                     f'worker(s)\n')
    writer = JsonlWriter(jsonl, fresh=not args.resume)
    start = time.perf_counter()
    try:
        new = run_all(todo, min(workers, max(len(todo), 1)), writer, not args.no_progress)
    except KeyboardInterrupt:
        writer.close()
        sys.stderr.write(f'{PROG}: interrupted; the finished runs are in {jsonl} '
                         '(continue with --resume)\n')
        return EXIT_INTERRUPTED
    writer.close()
    wall = time.perf_counter() - start
    kept.update(new)
    rows = [kept[k] for k in keys if k in kept]
    groups = analyse(rows, study, paper_coupling)
    write_csv(os.path.join(out_dir, CSV_NAME), rows)
    write_png(os.path.join(out_dir, PNG_NAME), rows, study, paper_coupling)
    status = {s: sum(r['status'] == s for r in rows) for s in ('completed', 'diverged', 'error')}
    summary = {
        'settings': {'duration_s': study['duration_s'], 'grid': study['grid'],
                     'cut_agents': list(CUT_AGENTS), 'cut_window_s': study['cut_window_s'],
                     'paper_coupling': paper_coupling,
                     'shape_after_s': shape_after_s(study['duration_s']),
                     'matters_relative': MATTERS_REL, 'scenario': 'config/paper.yaml'},
        'runs': len(rows), 'status': status, 'ran_now': len(new),
        'wall_s_this_call': round(wall, 1),
        'cpu_s_of_runs': round(sum(r.get('wall_s') or 0.0 for r in rows), 1),
        'groups': groups,
    }
    with open(os.path.join(out_dir, JSON_NAME), 'w', encoding='utf-8') as stream:
        json.dump(summary, stream, indent=1)
    sys.stdout.write(table_text(groups, study))
    sys.stderr.write(f'{PROG}: {len(new)} run(s) in {wall:.1f} s; {status["completed"]} '
                     f'completed, {status["diverged"]} diverged, {status["error"]} error(s); '
                     f'wrote {CSV_NAME}, {PNG_NAME}, {JSON_NAME} in {out_dir}\n')
    if status['error']:
        first = next(r for r in rows if r['status'] == 'error')
        sys.stderr.write(f'{PROG}: {status["error"]} run(s) ended in an error, e.g. '
                         f'{first["error"]} (rerun them with --resume)\n')
        return EXIT_ERRORS
    return EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
