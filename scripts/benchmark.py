#!/usr/bin/env python3
"""Measure quav-ftc's speed on this machine and write BENCHMARKS.md (tables and a plot).

    benchmark.py [--quick] [--runs N] [--out BENCHMARKS.md] [--work-dir DIR]
                 [--only inprocess,realistic,scaling,ceiling,distributed,period5,dscaling]

Every figure is the median of ``--runs`` runs (default 3), each in a fresh process started the
way a user starts it (``run_formation.py``):

- in-process engine, paper scenario (60 s at 1 ms), each controller: wall time, real-time
  factor (RTF = simulated / wall time of the stepping);
- in-process engine, config/realistic.yaml (sensor noise, turbulence, drag, model mismatch,
  rotor model, allocation, achieved wrench), 10 s before the first rotor fault, the
  saturation-aware Nussbaum controller, PID and AFO (the paper's law diverges there at 0.3 s);
- in-process engine, ring fleets of 4 to 256 agents (``quav_sim.study.fleet_scaling``);
- the bare lockstep ceiling (``quav_sim.ros.bare_lockstep``): the same exchange with no maths;
- distributed paper scenario in each layout with recording on: RTF, per-step wall latency
  p50 / p99, CPU and peak RSS of each process and in total, DDS deliveries, wake-ups and
  in-process hand-offs per step, and the RTF as a fraction of the bare ceiling of the same
  layout, measured right before each run (ceiling, run, ceiling, run: the fraction holds on a
  host whose speed moves);
- the same at a 5 ms control period (config/paper_5ms.yaml);
- distributed ring fleets of 4, 8 and 16 agents (per-agent, 1 kHz);
- the Monte Carlo campaign config/campaigns/paper_faults.yaml (1,000 runs of 60 s) through
  ``run_campaign.py`` on the local cores: wall time, runs per minute, aggregate RTF (simulated
  time of all runs / wall time) and the peak RSS of its process tree (sampled every 0.2 s).

``--quick`` runs every part once on tiny durations (a smoke test of the benchmark itself, not
a measurement) and writes into the work directory unless ``--out`` is given.
"""

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, 'scripts'))
RUN = os.path.join(ROOT, 'scripts', 'run_formation.py')
PAPER = os.path.join(ROOT, 'config', 'paper.yaml')
PAPER_5MS = os.path.join(ROOT, 'config', 'paper_5ms.yaml')
REALISTIC = os.path.join(ROOT, 'config', 'realistic.yaml')
CAMPAIGN = os.path.join(ROOT, 'config', 'campaigns', 'paper_faults.yaml')
PARTS = ('inprocess', 'realistic', 'scaling', 'ceiling', 'distributed', 'period5', 'dscaling',
         'campaign')
LAYOUTS = ('per-node', 'per-agent', 'single')

FULL = {'paper_s': 60.0, 'realistic_s': 10.0, 'scaling_agents': (4, 8, 16, 32, 64, 128, 256),
        'scaling_s': 10.0, 'ceiling_steps': 5000, 'dscaling_agents': (4, 8, 16), 'dscaling_s': 5.0,
        'campaign_samples': None, 'errors_ceiling_everywhere': True}
QUICK = {'paper_s': 0.3, 'realistic_s': 0.3, 'scaling_agents': (4, 8), 'scaling_s': 0.2,
         'ceiling_steps': 200, 'dscaling_agents': (4,), 'dscaling_s': 0.2, 'campaign_samples': 4,
         'errors_ceiling_everywhere': False}     # quick: only at 1 kHz


def log(message: str) -> None:
    """Progress on stderr, with the time."""
    sys.stderr.write(time.strftime('[%H:%M:%S] ') + message + '\n')
    sys.stderr.flush()


def run_formation(args: list[str], work: str, tag: str) -> dict:
    """One run_formation.py run; returns its summary (raises with its output on failure)."""
    summary = os.path.join(work, f'{tag}.json')
    cmd = [sys.executable, RUN, '--no-progress', '--summary', summary, *args]
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=3600)
    if proc.returncode != 0:
        raise RuntimeError(f'{" ".join(cmd)} exited {proc.returncode}:\n{proc.stderr[-2000:]}')
    with open(summary, encoding='utf-8') as stream:
        result = json.load(stream)
    result['total_wall_s'] = time.perf_counter() - start
    return result


def cpu_jiffies() -> tuple[int, int]:
    """(steal, total) jiffies of all CPUs so far (/proc/stat): time the hypervisor gave this
    machine's virtual CPUs to others, and all time."""
    try:
        with open('/proc/stat', encoding='ascii') as stream:
            fields = [int(v) for v in stream.readline().split()[1:]]
    except (OSError, ValueError):
        return 0, 0
    return (fields[7] if len(fields) > 7 else 0), sum(fields[:8])


def steal_pct(before: tuple[int, int], after: tuple[int, int]) -> float | None:
    """Share of the machine's CPU time stolen by the hypervisor between two readings [%]."""
    total = after[1] - before[1]
    return 100.0 * (after[0] - before[0]) / total if total > 0 else None


def median(values) -> float:
    """Median of the values that are not None."""
    values = [v for v in values if v is not None]
    return statistics.median(values) if values else float('nan')


def scaled_config(n: int, base: str, work: str) -> str:
    """A scenario file with ``n`` agents on a ring (quav_sim.study.fleet_scaling)."""
    import yaml
    from quav_core.config import load_scenario, scenario_to_dict
    from quav_sim.study.fleet_scaling import ring_fleet
    path = os.path.join(work, f'ring{n}-{os.path.basename(base)}')
    with open(path, 'w', encoding='utf-8') as stream:
        yaml.safe_dump(scenario_to_dict(ring_fleet(load_scenario(base), n)), stream,
                       sort_keys=False)
    return path


def in_process(config: str, duration_s: float, runs: int, work: str, tag: str,
               extra: list[str] = ()) -> dict:
    """Median wall time and RTF of in-process runs."""
    walls = []
    for r in range(runs):
        s = run_formation(['--in-process', '--config', config, '--duration', str(duration_s),
                           *extra], work, f'{tag}-{r}')
        walls.append(s['wall_s'])
    wall = median(walls)
    return {'duration_s': duration_s, 'wall_s': wall, 'rtf': duration_s / wall,
            'walls_s': walls}


def ceiling_layout(layout: str) -> str:
    """The bare ceiling a layout is measured against: the single process for ``single``, the
    agents in separate processes otherwise (per-node has no cheaper exchange than that)."""
    return 'single' if layout == 'single' else 'per-agent'


def distributed(config: str, layout: str, duration_s: float, runs: int, work: str, tag: str,
                record: bool = True, agents: int = 4, ceiling_steps: int = 5000,
                period_ms: float = 1.0, errors_ceiling: bool = True) -> dict:
    """Median figures of distributed runs (recording on unless ``record`` is False), each run
    right after a bare lockstep ceiling of the same agents and layout (ceiling, run, ceiling,
    run...): ``fraction_of_ceiling`` is the median of the runs' RTFs over their own ceiling's
    (at the scenario's control period), so a slower host does not read as a regression."""
    rows = []
    for r in range(runs):
        bare = ceiling(agents, ceiling_layout(layout), ceiling_steps, 1, work)
        bare_rtf = period_ms / bare['step_ms']
        # The same with the neighbour errors: what the middleware leaves for the maths.
        bare_errors_rtf = None
        if errors_ceiling:
            bare_errors_rtf = period_ms / ceiling(agents, ceiling_layout(layout), ceiling_steps,
                                                  1, work, errors=True)['step_ms']
        run_dir = os.path.join(work, f'{tag}-{r}')
        args = ['--config', config, '--layout', layout, '--duration', str(duration_s),
                '--run-dir', run_dir]
        if record:
            args += ['--record', os.path.join(run_dir, 'bag')]
        before = cpu_jiffies()
        s = run_formation(args, work, f'{tag}-{r}')
        stolen = steal_pct(before, cpu_jiffies())
        stats = s.get('process_stats', [])
        steps = max(1, round(s['duration_s'] / s['control_period_s']))
        taken = sum(p.get('messages_taken', 0) for p in stats)
        wakeups = sum(p.get('wakeups', 0) for p in stats)
        handed = sum(p.get('handed_off', 0) for p in stats)
        rows.append({'wall_s': s['wall_s'], 'rtf': duration_s / s['wall_s'],
                     'p50_ms': s.get('step_wall_p50_ms'), 'p99_ms': s.get('step_wall_p99_ms'),
                     'cpu_s': sum(p['cpu_user_s'] + p['cpu_system_s'] for p in stats),
                     # all processes at once (sampled by the launcher), else the sum of peaks
                     'rss_mb': s.get('rss_total_peak_mb') or sum(p['max_rss_mb'] for p in stats),
                     'deliveries_per_step': taken / steps, 'wakeups_per_step': wakeups / steps,
                     'handed_off_per_step': handed / steps, 'steal_pct': stolen,
                     'ceiling_rtf': bare_rtf, 'fraction': duration_s / s['wall_s'] / bare_rtf,
                     'errors_ceiling_rtf': bare_errors_rtf,
                     'fraction_of_errors_ceiling': (duration_s / s['wall_s'] / bare_errors_rtf
                                                    if bare_errors_rtf else None),
                     'processes': {p['label']: {'cpu_s': p['cpu_user_s'] + p['cpu_system_s'],
                                                'rss_mb': p['max_rss_mb']} for p in stats},
                     'total_wall_s': s['total_wall_s']})
    out = {key: median(r[key] for r in rows) for key in
           ('wall_s', 'rtf', 'p50_ms', 'p99_ms', 'cpu_s', 'rss_mb', 'deliveries_per_step',
            'wakeups_per_step', 'handed_off_per_step', 'steal_pct', 'ceiling_rtf',
            'fraction', 'errors_ceiling_rtf', 'fraction_of_errors_ceiling')}
    out['fraction_of_ceiling'] = out.pop('fraction')
    out['ceiling_rtfs'] = [r['ceiling_rtf'] for r in rows]
    out['fractions'] = [r['fraction'] for r in rows]
    out['ceiling_layout'] = ceiling_layout(layout)
    labels = rows[0]['processes'].keys()
    out['processes'] = {lb: {k: median(r['processes'].get(lb, {}).get(k) for r in rows)
                             for k in ('cpu_s', 'rss_mb')} for lb in labels}
    out['rtfs'] = [r['rtf'] for r in rows]
    out['steal_pcts'] = [r['steal_pct'] for r in rows]
    out['duration_s'] = duration_s
    out['layout'] = layout
    return out


def ceiling(n: int, layout: str, steps: int, runs: int, work: str,
            errors: bool = False) -> dict:
    """Median bare lockstep step time [ms] and its 1 kHz RTF (``errors``: with the neighbour
    errors too)."""
    from quav_sim.ros.bare_lockstep import measure
    from quav_sim.ros.processes import DomainLock
    results = []
    for r in range(runs):
        lock = DomainLock()
        env_before = dict(os.environ)
        os.environ.update(ROS_DOMAIN_ID=str(lock.domain_id),
                          ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        try:
            results.append(measure(n, steps, layout, os.path.join(work, f'bare-{n}-{layout}'),
                                   errors=errors))
        finally:
            os.environ.clear()
            os.environ.update(env_before)
            lock.release()
    step_ms = median(r['step_ms'] for r in results)
    return {'agents': n, 'layout': layout, 'steps': steps, 'step_ms': step_ms,
            'rtf_1khz': 1.0 / step_ms, 'rss_mb': median(r['rss_mb'] for r in results)}


def campaign(samples: int | None, runs: int, work: str) -> dict:
    """``run_campaign.py paper_faults.yaml`` ``runs`` times: the median wall time, runs per
    minute and aggregate RTF, and the largest peak RSS of its process tree (all processes)."""
    import psutil
    walls, summaries, peaks = [], [], []
    for k in range(runs):
        out = os.path.join(work, f'campaign-{k}')
        cmd = [sys.executable, os.path.join(ROOT, 'scripts', 'run_campaign.py'), CAMPAIGN,
               '--out', out, '--no-progress', '--no-report']
        if samples:
            cmd += ['--samples', str(samples)]
        start = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        root, peak = psutil.Process(proc.pid), 0.0
        while proc.poll() is None:
            try:
                tree = [root] + root.children(recursive=True)
                total = 0
                for p in tree:
                    try:
                        total += p.memory_info().rss
                    except psutil.Error:
                        pass
                peak = max(peak, total / 2**20)
            except psutil.Error:
                pass
            time.sleep(0.2)
        output = proc.stdout.read().decode(errors='replace')
        if proc.returncode != 0:
            raise RuntimeError(f'run_campaign.py failed ({proc.returncode}):\n{output[-2000:]}')
        walls.append(time.perf_counter() - start)
        with open(os.path.join(out, 'campaign_summary.json'), encoding='utf-8') as stream:
            summaries.append(json.load(stream))
        peaks.append(peak)
    i = walls.index(median(walls)) if median(walls) in walls else 0
    s = summaries[i]
    return {'runs': s['runs'], 'wall_s': walls[i], 'stepping_wall_s': s['wall_s'],
            'runs_per_minute': s['runs'] / walls[i] * 60.0,
            'aggregate_rtf': s['simulated_s'] / walls[i], 'peak_rss_mb': max(peaks),
            'walls_s': walls, 'workers': s['workers'], 'diverged_runs': s['diverged_runs']}


def machine() -> dict:
    """What the figures were measured on."""
    import numba
    import numpy
    model = ''
    try:
        with open('/proc/cpuinfo', encoding='utf-8') as stream:
            model = next((ln.split(':', 1)[1].strip() for ln in stream
                          if ln.startswith('model name')), '')
    except OSError:
        pass
    from importlib.metadata import version
    return {'cores': os.cpu_count(), 'cpu': model, 'python': platform.python_version(),
            'numpy': numpy.__version__, 'numba': numba.__version__,
            'rclpy': version('ros-jazzy-rclpy'), 'date': time.strftime('%Y-%m-%d %H:%M UTC',
                                                                        time.gmtime())}


def collect(parts: tuple[str, ...], sizes: dict, runs: int, work: str) -> dict:
    """Run the requested parts; returns everything measured. What is measured so far is also
    in ``<work>/partial.json`` after each figure, so that a failure loses nothing."""
    res: dict = {'machine': machine(), 'runs': runs, 'sizes': sizes}
    res['measured_at'] = {part: res['machine']['date'] for part in parts}
    return _collect(res, parts, sizes, runs, work)


def _save_partial(res: dict, work: str) -> None:
    with open(os.path.join(work, 'partial.json'), 'w', encoding='utf-8') as stream:
        json.dump(res, stream, indent=1, default=str)


def _collect(res: dict, parts: tuple[str, ...], sizes: dict, runs: int, work: str) -> dict:
    d = sizes['paper_s']
    if 'inprocess' in parts:
        res['inprocess'] = {}
        for ctrl in ('nussbaum', 'pid', 'afo'):
            log(f'in-process paper scenario, {ctrl}, {runs} x {d:g} s')
            res['inprocess'][ctrl] = in_process(PAPER, d, runs, work, f'ip-{ctrl}',
                                                ['--controller', ctrl])
            _save_partial(res, work)
    if 'realistic' in parts:
        res['realistic'] = {}
        for ctrl in ('nussbaum_sat', 'pid', 'afo'):
            d_r = sizes['realistic_s']
            log(f'in-process realistic scenario, {ctrl}, {runs} x {d_r:g} s')
            res['realistic'][ctrl] = in_process(REALISTIC, d_r, runs, work, f'real-{ctrl}',
                                                ['--controller', ctrl])
            _save_partial(res, work)
    if 'scaling' in parts:
        res['scaling'] = {}
        for n in sizes['scaling_agents']:
            log(f'in-process ring of {n} agents, {runs} x {sizes["scaling_s"]:g} s')
            res['scaling'][n] = in_process(scaled_config(n, PAPER, work), sizes['scaling_s'],
                                           runs, work, f'scale-{n}')
            _save_partial(res, work)
    if 'ceiling' in parts:
        res['ceiling'] = {}
        for n, layout in [(4, 'per-agent'), (4, 'single')] + [
                (n, 'per-agent') for n in sizes['dscaling_agents'] if n != 4]:
            log(f'bare lockstep ceiling, {n} agents, {layout}, {runs} x '
                f'{sizes["ceiling_steps"]} steps')
            res['ceiling'][f'{n}-{layout}'] = ceiling(n, layout, sizes['ceiling_steps'], runs,
                                                      work)
            _save_partial(res, work)
    if 'distributed' in parts:
        res['distributed'] = {}
        for layout in LAYOUTS:
            log(f'distributed paper scenario, {layout}, recording, {runs} x {d:g} s')
            res['distributed'][layout] = distributed(PAPER, layout, d, runs, work, f'd-{layout}',
                                                     ceiling_steps=sizes['ceiling_steps'])
            _save_partial(res, work)
    if 'period5' in parts:
        res['period5'] = {}
        for layout in LAYOUTS:
            log(f'distributed paper scenario at 5 ms, {layout}, recording, {runs} x {d:g} s')
            res['period5'][layout] = distributed(PAPER_5MS, layout, d, runs, work,
                                                 f'd5-{layout}', period_ms=5.0,
                                                 ceiling_steps=sizes['ceiling_steps'],
                                                 errors_ceiling=sizes['errors_ceiling_everywhere'])
            _save_partial(res, work)
    if 'dscaling' in parts:
        res['dscaling'] = {}
        for n in sizes['dscaling_agents']:
            log(f'distributed ring of {n} agents, per-agent, recording, {runs} x '
                f'{sizes["dscaling_s"]:g} s')
            res['dscaling'][n] = distributed(scaled_config(n, PAPER, work), 'per-agent',
                                             sizes['dscaling_s'], runs, work, f'ds-{n}',
                                             agents=n, ceiling_steps=sizes['ceiling_steps'],
                                             errors_ceiling=sizes['errors_ceiling_everywhere'])
            _save_partial(res, work)
    if 'campaign' in parts:
        log(f'campaign paper_faults.yaml ({sizes["campaign_samples"] or 1000} runs), {runs} x')
        res['campaign'] = campaign(sizes['campaign_samples'], runs, work)
        _save_partial(res, work)
    return res


def _runs(r: dict) -> str:
    return ' / '.join(f'{v:.3f}' for v in r.get('rtfs', []))


def _per_step(r: dict, key: str) -> str:
    """A per-step count of a result (a part measured before it was counted: '-')."""
    return '-' if r.get(key) is None else f'{r[key]:.1f}'


def _steal(r: dict) -> str:
    pcts = [p for p in r.get('steal_pcts', []) if p is not None]
    return ' / '.join(f'{p:.0f}' for p in pcts) if pcts else '-'


def _fraction(r: dict) -> str:
    """'0.31 (0.30 / 0.33 / 0.31)': the run's RTF over its own interleaved ceiling."""
    if 'fractions' not in r:
        return '-'
    return (f'{r["fraction_of_ceiling"]:.2f} ('
            + ' / '.join(f'{f:.2f}' for f in r['fractions']) + ')')


def _errors_fraction(r: dict) -> str:
    """The run's RTF over the ceiling with neighbour errors, and that ceiling's RTF."""
    value = r.get('fraction_of_errors_ceiling')
    if value is None or value != value:         # not measured (a quick run), or before
        return '- | -'
    return f'{r["fraction_of_errors_ceiling"]:.2f} | {r["errors_ceiling_rtf"]:.2f}'


def _ceiling_rtfs(r: dict) -> str:
    return ' / '.join(f'{c:.2f}' for c in r.get('ceiling_rtfs', [])) or '-'


def markdown(res: dict, plot_name: str | None) -> str:
    """BENCHMARKS.md text."""
    m = res['machine']
    lines = ['# Benchmarks', '',
             f'Measured by `scripts/benchmark.py` on {m["date"]}: {m["cores"]} cores '
             f'({m["cpu"] or "unknown CPU"}), Python {m["python"]}, numpy {m["numpy"]}, '
             f'numba {m["numba"]}, rclpy {m["rclpy"]}. Every figure is the median of '
             f'{res["runs"]} runs; RTF = simulated time / wall time of the stepping '
             '(start-up excluded). Rerun with `.venv/bin/python scripts/benchmark.py`.', '']
    when = res.get('measured_at', {})
    if len(set(when.values())) > 1:
        lines += ['Parts measured at different times (`--only`): ' + '; '.join(
            f'{part} {date}' for part, date in when.items()) + '.', '']
    if plot_name:
        lines += [f'![real-time factors]({plot_name})', '']
    ceil = res.get('ceiling', {})
    ceil4 = ceil.get('4-per-agent', {}).get('rtf_1khz')
    if 'inprocess' in res:
        lines += ['## In-process engine, paper scenario (60 s, 1 ms)', '',
                  '| controller | wall [s] | RTF |', '|---|---:|---:|']
        for ctrl, r in res['inprocess'].items():
            lines.append(f'| {ctrl} | {r["wall_s"]:.2f} | {r["rtf"]:.2f} |')
        lines.append('')
    if 'realistic' in res:
        d_r = res['sizes'].get('realistic_s', 10.0)
        paper_rtf = res.get('inprocess', {}).get('pid', {}).get('rtf')
        lines += [f'## In-process engine, config/realistic.yaml ({d_r:g} s, 1 ms)', '',
                  'Sensor noise, Dryden turbulence with drag, 5 % model mismatch, the rotor '
                  'model with limits and lag, the priority allocation and the achieved wrench '
                  '(the target is 8x real time).', '',
                  '| controller | wall [s] | RTF | RTF / paper PID RTF (same run) |',
                  '|---|---:|---:|---:|']
        for ctrl, r in res['realistic'].items():
            ratio = f'{r["rtf"] / paper_rtf:.2f}' if paper_rtf else '-'
            lines.append(f'| {ctrl} | {r["wall_s"]:.2f} | {r["rtf"]:.2f} | {ratio} |')
        lines.append('')
    if 'scaling' in res:
        lines += [f'## In-process engine, ring fleets ({res["sizes"]["scaling_s"]:g} s, 1 ms)',
                  '', '| agents | wall [s] | RTF |', '|---:|---:|---:|']
        for n, r in res['scaling'].items():
            lines.append(f'| {n} | {r["wall_s"]:.2f} | {r["rtf"]:.2f} |')
        lines.append('')
    if ceil:
        lines += ['## Bare lockstep ceiling (no maths, one Odometry out and one WrenchStamped '
                  'back per agent and step)', '',
                  '| agents | layout | step [ms] | RTF at 1 kHz | RSS total [MB] |',
                  '|---:|---|---:|---:|---:|']
        for r in ceil.values():
            lines.append(f'| {r["agents"]} | {r["layout"]} | {r["step_ms"]:.3f} | '
                         f'{r["rtf_1khz"]:.2f} | {r["rss_mb"]:.0f} |')
        lines.append('')
    for key, title in (('distributed', 'paper scenario at 1 kHz'),
                       ('period5', 'paper scenario at 5 ms (config/paper_5ms.yaml)')):
        if key not in res:
            continue
        lines += [f'## Distributed, {title}, recording on', '',
                  'Each run follows a bare lockstep ceiling of the same layout (per-node against '
                  'the per-agent one), measured at this control period: "of ceiling" is the '
                  "run's RTF over that ceiling's, the median over the runs (each run's). "
                  '"With errors": against the same ceiling with the neighbour errors too (each '
                  'agent to its two ring neighbours, every step), the middleware cost of the '
                  "messages the design needs besides the maths. Deliveries: samples taken from "
                  'DDS; wake-ups: waits that found work; in process: samples handed over '
                  'without DDS (quav_runtime.intra_process); all per control step, summed over '
                  'the processes.', '',
                  '| layout | of ceiling (runs) | RTF (runs) | ceiling RTF (runs) | '
                  'of ceiling with errors | its RTF | step p50 [ms] | step p99 [ms] | CPU [s] | '
                  'RSS [MB] | deliveries / step | '
                  'wake-ups / step | in process / step | host steal [%] |',
                  '|---|' + '---:|' * 13]
        for layout, r in res[key].items():
            lines.append(f'| {layout} | {_fraction(r)} | {r["rtf"]:.3f} ({_runs(r)}) | '
                         f'{_ceiling_rtfs(r)} | {_errors_fraction(r)} | '
                         f'{r["p50_ms"]:.2f} | {r["p99_ms"]:.2f} | {r["cpu_s"]:.0f} | '
                         f'{r["rss_mb"]:.0f} | {r["deliveries_per_step"]:.1f} | '
                         f'{_per_step(r, "wakeups_per_step")} | '
                         f'{_per_step(r, "handed_off_per_step")} | {_steal(r)} |')
        lines += ['', 'CPU [s] and peak RSS [MB] of each process:', '',
                  '| layout | process | CPU [s] | RSS [MB] |', '|---|---|---:|---:|']
        for layout, r in res[key].items():
            for label, p in r['processes'].items():
                lines.append(f'| {layout} | {label} | {p["cpu_s"]:.1f} | {p["rss_mb"]:.0f} |')
        lines.append('')
    if 'dscaling' in res:
        lines += [f'## Distributed ring fleets, per-agent, 1 kHz, recording on '
                  f'({res["sizes"]["dscaling_s"]:g} s)', '',
                  '| agents | of ceiling (runs) | RTF (runs) | ceiling RTF (runs) | '
                  'of ceiling with errors | its RTF | step p50 [ms] | step p99 [ms] | RSS [MB] | '
                  'deliveries / step | '
                  'wake-ups / step | in process / step | host steal [%] |',
                  '|' + '---:|' * 13]
        for n, r in res['dscaling'].items():
            lines.append(f'| {n} | {_fraction(r)} | {r["rtf"]:.3f} ({_runs(r)}) | '
                         f'{_ceiling_rtfs(r)} | {_errors_fraction(r)} | '
                         f'{r["p50_ms"]:.2f} | {r["p99_ms"]:.2f} | {r["rss_mb"]:.0f} | '
                         f'{r["deliveries_per_step"]:.1f} | '
                         f'{_per_step(r, "wakeups_per_step")} | '
                         f'{_per_step(r, "handed_off_per_step")} | {_steal(r)} |')
        lines.append('')
    if 'campaign' in res:
        r = res['campaign']
        lines += ['## Monte Carlo campaign, config/campaigns/paper_faults.yaml', '',
                  f'`run_campaign.py` on the local cores ({r["workers"]} workers, batches of '
                  'runs stepped as one fleet); wall time from start to the results table, '
                  'the aggregate RTF is the simulated time of all runs over it, the RSS the '
                  'largest sum over the process tree (target: 1,000 runs of 60 s in 5 min, '
                  'below 2 GB).', '',
                  '| runs | wall [s] (runs) | runs / min | aggregate RTF | peak RSS [MB] |',
                  '|---:|---:|---:|---:|---:|',
                  f'| {r["runs"]} | {r["wall_s"]:.1f} ('
                  + ' / '.join(f'{w:.1f}' for w in r['walls_s'])
                  + f') | {r["runs_per_minute"]:.0f} | {r["aggregate_rtf"]:.0f} | '
                  f'{r["peak_rss_mb"]:.0f} |', '']
    if ceil4:
        lines += [f'The bare ceiling of 4 agents in separate processes is {ceil4:.2f}x real '
                  'time at 1 kHz here.', '']
    lines += ['RSS [MB] of a distributed run is the largest sum over its processes at one '
              'time (sampled by the launcher), or the sum of their peaks where a run has no '
              'sample. What sets these figures, and what each change bought: the History '
              'section below.', '']
    return '\n'.join(lines)


def plot(res: dict, path: str) -> None:
    """Bar chart of the RTFs and the scaling curves."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.5))
    labels, values = [], []
    for ctrl, r in res.get('inprocess', {}).items():
        labels.append(f'in-process\n{ctrl}')
        values.append(r['rtf'])
    for key, tag in (('distributed', '1 kHz'), ('period5', '5 ms')):
        for layout, r in res.get(key, {}).items():
            labels.append(f'{layout}\n{tag}')
            values.append(r['rtf'])
    for name, r in res.get('ceiling', {}).items():
        if name.startswith('4-'):
            labels.append(f'bare {name[2:]}\n1 kHz')
            values.append(r['rtf_1khz'])
    colors = ['tab:gray' if lb.startswith('bare') else 'tab:blue' for lb in labels]
    ax1.bar(range(len(values)), values, color=colors)
    ax1.axhline(1.0, color='k', lw=0.8, ls='--')
    ax1.set_xticks(range(len(values)), [lb.replace('\n', ', ') for lb in labels], fontsize=7,
                   rotation=40, ha='right')
    ax1.set_yscale('log')
    ax1.set_ylabel('real-time factor')
    ax1.set_title('paper scenario (4 agents)')
    for key, style, label in (('scaling', 'o-', 'in-process'),
                              ('dscaling', 's-', 'distributed per-agent')):
        if key in res:
            rows = sorted((int(n), r['rtf']) for n, r in res[key].items())
            ax2.plot([n for n, _ in rows], [v for _, v in rows], style, label=label)
    ax2.axhline(1.0, color='k', lw=0.8, ls='--')
    ax2.set_xscale('log', base=2)
    ax2.set_yscale('log')
    ax2.set_xlabel('agents (ring graph)')
    ax2.set_ylabel('real-time factor at 1 kHz')
    ax2.set_title('scaling')
    ax2.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _json_path(out: str) -> str:
    """The JSON beside the markdown file ``out`` (BENCHMARKS.md: benchmarks.json)."""
    stem = os.path.splitext(os.path.basename(out))[0].lower()
    return os.path.join(os.path.dirname(os.path.abspath(out)), f'{stem}.json')


def previous_clash(json_path: str, sizes: dict, runs: int) -> str | None:
    """Why the parts of the earlier run in ``json_path`` cannot stand beside parts measured now
    with ``sizes`` and ``runs`` (None when they can, or when there is none)."""
    if not os.path.exists(json_path):
        return None
    with open(json_path, encoding='utf-8') as stream:
        previous = json.load(stream)
    if previous.get('runs') != runs:
        return (f'{json_path} holds parts measured with {previous.get("runs")} run(s) per '
                f'figure, this run makes {runs} (--runs {previous.get("runs")})')
    # (compared as JSON: the sizes' tuples come back from the file as lists) A size new since
    # that run (a part added later) takes this run's value.
    now = json.loads(json.dumps(sizes))
    then = {**now, **previous.get('sizes', {})}
    differ = sorted(k for k in now if then[k] != now[k])
    if differ:
        return (f'{json_path} holds parts measured with other sizes ({", ".join(differ)}: '
                'with --quick one, without the other)')
    return None


HISTORY = '## History'


def kept_history(path: str) -> str:
    """The hand-written ``## History`` section of an existing BENCHMARKS.md (to its end), kept
    when the tables above it are rewritten."""
    try:
        with open(path, encoding='utf-8') as stream:
            text = stream.read()
    except OSError:
        return ''
    at = text.find('\n' + HISTORY + '\n')
    return text[at + 1:] if at >= 0 else ''


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--quick', action='store_true', help='tiny smoke run of every part')
    parser.add_argument('--runs', type=int, help='runs per figure (default 3, quick 1)')
    parser.add_argument('--out', help='markdown file (default BENCHMARKS.md; quick: in the '
                        'work directory)')
    parser.add_argument('--work-dir', help='where runs leave their files (default: a new '
                        'temporary directory)')
    parser.add_argument('--only', help='comma-separated parts: ' + ','.join(PARTS) + ' (the '
                        "other parts of an earlier run's JSON beside --out are kept)")
    args = parser.parse_args()
    parts = tuple(args.only.split(',')) if args.only else PARTS
    unknown = [p for p in parts if p not in PARTS]
    if unknown:
        parser.error(f'--only: unknown part(s) {", ".join(unknown)}; expected {", ".join(PARTS)}')
    runs = args.runs or (1 if args.quick else 3)
    if runs < 1:
        parser.error('--runs: at least 1')
    out = args.out or (None if args.quick else os.path.join(ROOT, 'BENCHMARKS.md'))
    if args.only and out is not None:
        # The parts not remeasured are kept only when they were measured alike: say so before
        # an hour of measuring, never drop them silently afterwards.
        clash = previous_clash(_json_path(out), QUICK if args.quick else FULL, runs)
        if clash:
            parser.error(f'--only: {clash}; measure every part (no --only), or match it')
    work = args.work_dir or tempfile.mkdtemp(prefix='quav_benchmark_')
    os.makedirs(work, exist_ok=True)
    out = out or os.path.join(work, 'BENCHMARKS.md')
    log(f'benchmark: parts {",".join(parts)}, {runs} run(s) each, files in {work}')
    res = collect(parts, QUICK if args.quick else FULL, runs, work)
    out_dir = os.path.dirname(os.path.abspath(out))
    stem = os.path.splitext(os.path.basename(out))[0].lower()
    json_path = _json_path(out)
    if args.only and os.path.exists(json_path) and not previous_clash(json_path, res['sizes'],
                                                                      runs):
        # Remeasure some parts, keep the others of the previous run.
        with open(json_path, encoding='utf-8') as stream:
            previous = json.load(stream)
        when = previous.get('measured_at') or {
            k: previous['machine']['date'] for k in PARTS if k in previous}
        previous.update({k: v for k, v in res.items() if k in parts or k == 'machine'})
        previous['measured_at'] = {**when, **res['measured_at']}
        res = previous
        log(f'benchmark: kept the other parts of the previous {json_path}')
    with open(json_path, 'w', encoding='utf-8') as stream:
        json.dump(res, stream, indent=1, default=str)
    plot_name = f'{stem}.png'
    plot(res, os.path.join(out_dir, plot_name))
    history = kept_history(out)
    with open(out, 'w', encoding='utf-8') as stream:
        stream.write(markdown(res, plot_name))
        if history:
            stream.write('\n' + history)
    log(f'benchmark: wrote {out}, {stem}.json and {plot_name}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
