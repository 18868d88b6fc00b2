#!/usr/bin/env python3
"""Measure the distributed system in real time against its lockstep run on this host.

    realtime_benchmark.py [--config PATH] [--duration S] [--layouts per-node,per-agent]
                          [--reference-layout per-agent] [--out DIR]

Runs ``run_formation.py`` on ``--config`` (default config/paper_5ms.yaml, 60 s): once in
lockstep (the reference: neighbour delay d = 1, what a real-time run equals when every command
is in time), then once in real time per layout (``--timing realtime``), and compares:

- the simulator's lateness against the wall clock (p99.9 and max) with one control period;
- the deadline misses (commands not at the simulator by the next control step) with 0.1 %;
- every fault's detection time with the lockstep run's (within 10 ms);
- each agent's 5-10 s position error (rms) with the lockstep run's (within 10 %);
- the command latency (p50, p99, max) and the neighbour samples lost.

Writes ``<out>/<label>.json`` (each run's summary), ``<out>/realtime_benchmark.json`` (the
comparison) and ``<out>/<label>_realtime.png`` (each real-time run's figure), and prints a table.
Exit 0 when every real-time run met every target, 1 otherwise, 2 on bad input. One run at a
time: a benchmark beside another load measures the load.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAYOUTS = ('per-node', 'per-agent', 'single')
DETECTION_TOLERANCE_S = 0.010
ERROR_TOLERANCE = 0.10
MISS_FRACTION = 0.001


def run(label: str, config: str, duration: float, layout: str, timing: str, out: str) -> dict:
    """One run_formation.py run; its summary (with ``exit_code``)."""
    summary = os.path.join(out, f'{label}.json')
    cmd = [sys.executable, os.path.join(ROOT, 'scripts', 'run_formation.py'), '--config', config,
           '--duration', str(duration), '--layout', layout, '--timing', timing,
           '--summary', summary, '--no-progress']
    if timing == 'realtime':
        cmd += ['--realtime-figure', os.path.join(out, f'{label}_realtime.png')]
    print(f'realtime_benchmark: {label}: {" ".join(cmd[1:])}', flush=True)
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if not os.path.isfile(summary):
        sys.stderr.write(proc.stderr)
        raise SystemExit(f'realtime_benchmark: {label}: no summary (exit {proc.returncode})')
    with open(summary, encoding='utf-8') as stream:
        result = json.load(stream)
    result['exit_code'] = proc.returncode
    return result


def compare(reference: dict, realtime: dict, period_s: float) -> dict:
    """The targets of one real-time run against the lockstep reference."""
    block = realtime.get('realtime') or {}
    late = block.get('simulator_lateness') or {}
    detection = {}
    for name, ref in reference['agents'].items():
        got = realtime['agents'].get(name, {})
        if ref.get('detected_s') is None and got.get('detected_s') is None:
            continue
        diff = (None if ref.get('detected_s') is None or got.get('detected_s') is None
                else got['detected_s'] - ref['detected_s'])
        detection[name] = {'lockstep_s': ref.get('detected_s'), 'realtime_s': got.get('detected_s'),
                           'difference_s': diff}
    errors = {}
    for name, ref in reference['agents'].items():
        a = (ref['windows'].get('5-10') or {}).get('pos_rms_m')
        b = (realtime['agents'][name]['windows'].get('5-10') or {}).get('pos_rms_m')
        errors[name] = {'lockstep_m': a, 'realtime_m': b,
                        'ratio': None if not a or b is None else b / a}
    misses = block.get('deadline_miss_fraction')
    targets = {
        'completed': realtime.get('completed') and realtime['exit_code'] == 0,
        'lateness_p99.9_under_one_period': (late.get('p99.9_ms') is not None
                                            and late['p99.9_ms'] < period_s * 1e3),
        'deadline_misses_under_0.1%': misses is not None and misses < MISS_FRACTION,
        'detection_within_10_ms': bool(detection) and all(
            d['difference_s'] is not None and abs(d['difference_s']) <= DETECTION_TOLERANCE_S
            for d in detection.values()),
        'error_5_10_s_within_10%': all(
            e['ratio'] is not None and abs(e['ratio'] - 1.0) <= ERROR_TOLERANCE
            for e in errors.values()),
    }
    return {'targets': targets, 'met': all(targets.values()), 'detection': detection,
            'error_5_10_s': errors, 'line': block.get('line'),
            'simulator_lateness': late, 'deadline_miss_fraction': misses,
            'agents': block.get('agents'),
            'lost': {e: v['lost'] for e, v in (block.get('edges') or {}).items()},
            'due': {e: v['due'] for e, v in (block.get('edges') or {}).items()}}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='realtime_benchmark.py',
                                     description=__doc__.split('\n\n')[0])
    parser.add_argument('--config', default=os.path.join(ROOT, 'config', 'paper_5ms.yaml'))
    parser.add_argument('--duration', type=float, default=60.0, help='[s] (default 60)')
    parser.add_argument('--layouts', default='per-node,per-agent',
                        help='real-time runs, one per layout (default per-node,per-agent)')
    parser.add_argument('--reference-layout', default='per-agent',
                        help='layout of the lockstep reference (default per-agent)')
    parser.add_argument('--out', help='directory for the summaries (default: a new one)')
    args = parser.parse_args(argv)
    layouts = [x.strip() for x in args.layouts.split(',') if x.strip()]
    bad = [x for x in layouts + [args.reference_layout] if x not in LAYOUTS]
    if bad or not layouts or not args.duration > 0 or not os.path.isfile(args.config):
        sys.stderr.write('realtime_benchmark.py: error: layouts among ' + ', '.join(LAYOUTS)
                         + ', a positive --duration and an existing --config\n')
        return 2
    out = args.out or tempfile.mkdtemp(prefix='quav_rt_bench_')
    os.makedirs(out, exist_ok=True)
    stem = os.path.splitext(os.path.basename(args.config))[0]
    reference = run(f'{stem}_lockstep_{args.reference_layout}', args.config, args.duration,
                    args.reference_layout, 'lockstep', out)
    period_s = reference['control_period_s']
    results = {'config': os.path.abspath(args.config), 'duration_s': args.duration,
               'reference': {'layout': args.reference_layout,
                             'wall_s': reference['wall_s']}, 'runs': {}}
    for layout in layouts:
        label = f'{stem}_realtime_{layout}'
        results['runs'][layout] = compare(reference, run(label, args.config, args.duration,
                                                         layout, 'realtime', out), period_s)
    with open(os.path.join(out, 'realtime_benchmark.json'), 'w', encoding='utf-8') as stream:
        json.dump(results, stream, indent=2)
    print(f'\n{stem}, {args.duration:g} s, control period {period_s * 1e3:g} ms; '
          f'lockstep reference {args.reference_layout}')
    for layout, r in results['runs'].items():
        print(f'\n{layout}: {r["line"]}')
        for name, ok in r['targets'].items():
            print(f'  {"met " if ok else "MISS"} {name}')
        for name, d in r['detection'].items():
            diff = d['difference_s']
            print(f'  {name}: detected {d["realtime_s"]} s (lockstep {d["lockstep_s"]} s'
                  + ('' if diff is None else f', {diff * 1e3:+.1f} ms') + ')')
        for name, e in r['error_5_10_s'].items():
            ratio = '-' if e['ratio'] is None else f'{e["ratio"]:.3f}'
            print(f'  {name}: 5-10 s rms {e["realtime_m"]} m (lockstep {e["lockstep_m"]} m, '
                  f'ratio {ratio})')
    print(f'\nrealtime_benchmark: summaries in {out}')
    return 0 if all(r['met'] for r in results['runs'].values()) else 1


if __name__ == '__main__':
    sys.exit(main())
