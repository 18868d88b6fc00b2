#!/usr/bin/env python3
"""Soak: run the distributed system for a long simulated time and watch it age.

    soak.py [--minutes 20] [--layout per-agent] [--out DIR] [--sample-s 5] [--window-s 30]
            [--set key=value ...]

Runs the paper scenario (``run_formation.py --record``, the given layout) for as much simulated
time as ``--minutes`` of wall allow (the speed measured by a short run first), samples the RSS
of every process of the run every ``--sample-s`` seconds, and reports:

- per process, its RSS one minute in and its peak after (target: no more than 10 % growth);
- the bag's messages per periodic topic against the steps run (quav_sim.record.bag_completeness:
  target: none missing);
- the simulator's wall time per control step, p50 and p99 per ``--window-s`` of sim time, and
  the drift of p99 over the run (target: no upward drift);

into DIR/soak.json and DIR/soak.png (default DIR: a new out/soak-<time>). Exit 0 when every
target is met, 1 when one is not, 2 for a bad flag.
"""

import argparse
import json
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RUN = os.path.join(ROOT, 'scripts', 'run_formation.py')
RSS_GROWTH_MAX = 0.10
DRIFT_MAX = 0.10


def process_label(pid: int) -> str | None:
    """'simulator', 'recorder', 'quav1' ... of a node host process (its node specs), or None."""
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as stream:
            argv = stream.read().decode(errors='replace').split('\0')
    except OSError:
        return None
    if 'quav_sim.ros.node_host_node' not in argv:
        return None
    specs = []
    for arg in argv[argv.index('quav_sim.ros.node_host_node') + 1:]:
        if not arg or arg.startswith('-'):
            break
        specs.append(arg)
    return '+'.join(specs) if specs else None


def children_of(root_pid: int) -> list[int]:
    """Every descendant of ``root_pid`` (from /proc)."""
    parents: dict[int, list[int]] = {}
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                with open(f'/proc/{entry}/stat', 'rb') as stream:
                    ppid = int(stream.read().rsplit(b')', 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            parents.setdefault(ppid, []).append(int(entry))
    out, todo = [], [root_pid]
    while todo:
        for child in parents.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out


def rss_mb(pid: int) -> float | None:
    try:
        with open(f'/proc/{pid}/statm', encoding='ascii') as stream:
            return int(stream.read().split()[1]) * os.sysconf('SC_PAGE_SIZE') / 2**20
    except (OSError, ValueError, IndexError):
        return None


def run(args, duration_s: float, out: str, name: str, sample_s: float) -> dict:
    """One recorded run; RSS samples per process while it runs."""
    run_dir = os.path.join(out, f'{name}-run')
    cmd = [sys.executable, RUN, '--no-progress', '--duration', f'{duration_s:g}', '--layout',
           args.layout, '--record', os.path.join(out, f'{name}-bag'), '--run-dir', run_dir,
           '--summary', os.path.join(out, f'{name}-summary.json')]
    for assignment in args.set or []:
        cmd += ['--set', assignment]
    log = open(os.path.join(out, f'{name}.log'), 'w', encoding='utf-8')
    started = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT)
    samples: dict[str, list[tuple[float, float]]] = {}
    last_print = 0.0
    while proc.poll() is None:
        now = time.monotonic() - started
        for pid in [proc.pid] + children_of(proc.pid):
            label = 'launcher' if pid == proc.pid else process_label(pid)
            value = rss_mb(pid) if label else None
            if value is not None:
                samples.setdefault(label, []).append((now, value))
        if now - last_print > 60.0 and name == 'soak':
            progress = os.path.join(run_dir, 'progress')
            sim = open(progress).read().split()[0] if os.path.exists(progress) else '?'
            print(f'soak: {now / 60:5.1f} min wall, {sim} s simulated', flush=True)
            last_print = now
        time.sleep(sample_s)
    log.close()
    with open(os.path.join(out, f'{name}-summary.json'), encoding='utf-8') as stream:
        summary = json.load(stream) if proc.returncode == 0 else {}
    return {'code': proc.returncode, 'summary': summary, 'rss': samples, 'run_dir': run_dir,
            'wall_s': time.monotonic() - started}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='soak.py', description=__doc__.split('\n\n')[0])
    parser.add_argument('--minutes', type=float, default=20.0, help='wall time of the soak')
    parser.add_argument('--layout', default='per-agent', choices=('per-node', 'per-agent',
                                                                   'single'))
    parser.add_argument('--out', help='output directory (default: out/soak-<time>)')
    parser.add_argument('--sample-s', type=float, default=5.0, help='RSS sampling period [s]')
    parser.add_argument('--window-s', type=float, default=30.0,
                        help='sim-time window of the step wall statistics [s]')
    parser.add_argument('--set', action='append', metavar='KEY=VALUE',
                        help='scenario override (as run_formation.py --set)')
    parser.add_argument('--reanalyse', action='store_true',
                        help='only analyse the soak already in --out DIR again')
    args = parser.parse_args(argv)
    if args.reanalyse and not args.out:
        parser.error('--reanalyse needs --out DIR (the soak to analyse)')
    if args.minutes <= 0 or args.sample_s <= 0 or args.window_s <= 0:
        parser.error('--minutes, --sample-s and --window-s must be positive')

    out = args.out or os.path.join(ROOT, 'out', time.strftime('soak-%Y%m%d-%H%M%S'))
    os.makedirs(out, exist_ok=True)
    # The speed of this layout here, now: a 20 s run (start-up included) sets the duration.
    if args.reanalyse:
        with open(os.path.join(out, 'soak.json'), encoding='utf-8') as stream:
            saved = json.load(stream)
        with open(os.path.join(out, 'soak-summary.json'), encoding='utf-8') as stream:
            summary = json.load(stream)
        soak = {'code': 0, 'summary': summary, 'rss': saved['rss_samples'],
                'run_dir': os.path.join(out, 'soak-run'), 'wall_s': saved['wall_s']}
        return report(args, out, soak)
    probe = run(args, 20.0, out, 'probe', 1.0)
    if probe['code'] != 0:
        sys.stderr.write(f'soak.py: the 20 s probe run failed ({probe["code"]}): see '
                         f'{out}/probe.log\n')
        return 1
    rtf = probe['summary']['real_time_factor']
    startup_s = probe['wall_s'] - probe['summary']['wall_s']
    duration_s = max(60.0, int((args.minutes * 60.0 - 2 * startup_s) * rtf / 10.0) * 10.0)
    print(f'soak: {args.layout}, real-time factor {rtf:.2f} in the probe: {duration_s:g} s '
          f'simulated for about {args.minutes:g} min', flush=True)
    soak = run(args, duration_s, out, 'soak', args.sample_s)
    if soak['code'] != 0:
        sys.stderr.write(f'soak.py: the run failed ({soak["code"]}): see {out}/soak.log\n')
        return 1
    return report(args, out, soak)


def report(args, out: str, soak: dict) -> int:
    """Analyse a finished soak run: write soak.json and soak.png, print the table."""
    import numpy as np
    from quav_core import trace_layout
    from quav_core.trace_store import RawTrace
    from quav_sim.record.bag_completeness import bag_completeness
    from quav_sim.study.soak_analysis import memory_growth, step_wall_windows

    summary = soak['summary']
    period_s = summary['control_period_s']
    steps = int(round(summary['duration_s'] / period_s))
    sim = RawTrace(os.path.join(soak['run_dir'], 'trace_parts', 'simulator'))
    step_wall = sim.read(trace_layout.STEP_WALL, 1, steps)
    windows = step_wall_windows(step_wall, period_s, args.window_s)
    # The run's memory: while the simulator lives (the launcher reads the trace and the bag
    # after it, which is not growth over the run).
    run_end_s = max(t for t, _ in soak['rss'].get('simulator', [(float('inf'), 0.0)]))
    growth = [g for label, s in sorted(soak['rss'].items())
              if (g := memory_growth([t for t, _ in s if t <= run_end_s],
                                     [v for t, v in s if t <= run_end_s], label))]
    bag = bag_completeness(os.path.join(out, 'soak-bag'))
    drift = windows.p99_drift()
    result = {
        'layout': args.layout, 'duration_s': summary['duration_s'], 'wall_s': soak['wall_s'],
        'real_time_factor': summary['real_time_factor'], 'steps': steps,
        'memory_until_s': run_end_s,
        'memory': [{'process': g.process, 'rss_at_1min_mb': g.rss_at_settle_mb,
                    'rss_peak_after_mb': g.rss_peak_after_mb, 'rss_last_mb': g.rss_last_mb,
                    'growth': g.growth} for g in growth],
        'bag': {'complete': bag['complete'], 'missing_total': bag['missing_total'],
                'steps_done': bag['steps_done'],
                'topics': {t: {'messages': v['messages'], 'expected': v['expected'],
                               'missing': v['missing']} for t, v in bag['topics'].items()}},
        'step_wall': {'window_s': args.window_s, 'start_s': windows.start_s.tolist(),
                      'p50_ms': windows.p50_ms.tolist(), 'p99_ms': windows.p99_ms.tolist(),
                      'p99_drift': drift},
        'rss_samples': soak['rss'],
    }
    met = {'rss_growth': all(g.growth <= RSS_GROWTH_MAX for g in growth) and bool(growth),
           'no_sample_missing': bag['complete'], 'p99_stable': drift <= DRIFT_MAX}
    result['targets_met'] = met
    with open(os.path.join(out, 'soak.json'), 'w', encoding='utf-8') as stream:
        json.dump(result, stream, indent=1)
    figure(result, os.path.join(out, 'soak.png'))
    print(f'soak: {summary["duration_s"]:g} s simulated in {soak["wall_s"] / 60:.1f} min '
          f'(real-time factor {summary["real_time_factor"]:.2f}), {steps} steps')
    print(f'{"process":<34}{"RSS 1 min MB":>14}{"peak after MB":>15}{"growth":>9}')
    for g in growth:
        print(f'{g.process:<34}{g.rss_at_settle_mb:>14.1f}{g.rss_peak_after_mb:>15.1f}'
              f'{g.growth * 100:>8.1f}%')
    print(f'bag: {sum(v["messages"] for v in bag["topics"].values())} messages in '
          f'{len(bag["topics"])} periodic topics, {bag["missing_total"]} missing of the '
          f'{steps} steps run')
    print(f'step wall p50 {np.median(windows.p50_ms):.3f} ms, p99 first window '
          f'{windows.p99_ms[0]:.3f} ms, last {windows.p99_ms[-1]:.3f} ms, drift of p99 '
          f'{drift * 100:+.1f} % over the run')
    print('targets: ' + ', '.join(f'{k} {"met" if v else "NOT met"}' for k, v in met.items()))
    print(f'wrote {out}/soak.json and {out}/soak.png')
    return 0 if all(met.values()) else 1


def figure(result: dict, path: str) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, (ax_rss, ax_wall) = plt.subplots(2, 1, figsize=(9, 7))
    for label, samples in sorted(result['rss_samples'].items()):
        t = [s[0] / 60.0 for s in samples]
        ax_rss.plot(t, [s[1] for s in samples], label=label)
    ax_rss.axvline(1.0, color='grey', lw=0.8, ls=':')
    if result.get('memory_until_s') is not None:
        ax_rss.axvline(result['memory_until_s'] / 60.0, color='grey', lw=0.8, ls='--')
        ax_rss.annotate('run ends (after it: the launcher reads\nthe trace and the bag)',
                        (result['memory_until_s'] / 60.0, 10), ha='right', fontsize=7)
    ax_rss.set_xlabel('wall time [min]')
    ax_rss.set_ylabel('RSS [MB]')
    ax_rss.set_title(f'soak, {result["layout"]}: {result["duration_s"]:g} s simulated, '
                     f'bag {"complete" if result["bag"]["complete"] else "INCOMPLETE"}')
    ax_rss.legend(fontsize=7, ncol=3)
    sw = result['step_wall']
    ax_wall.plot(sw['start_s'], sw['p50_ms'], marker='.', label='p50')
    ax_wall.plot(sw['start_s'], sw['p99_ms'], marker='.', label='p99')
    ax_wall.set_xlabel(f'sim time [s] (windows of {sw["window_s"]:g} s)')
    ax_wall.set_ylabel('wall time per control step [ms]')
    ax_wall.set_ylim(bottom=0)
    ax_wall.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == '__main__':
    sys.exit(main())
