#!/usr/bin/env python3
"""Run a Monte Carlo campaign: many runs of a scenario, batched, on local cores or on Dask.

    run_campaign.py CAMPAIGN [--out DIR] [--resume] [--workers N | --dask ADDRESS]
                    [--batch-runs N] [--samples N] [--no-progress] [--no-report]

CAMPAIGN is a campaign file (config/campaigns/*.yaml; quav_sim.campaign documents the format).
Runs that share their fleet-wide settings step together as one fleet in batches of up to
--batch-runs runs (quav_sim.batch); each run of a batch equals the same run alone, whose
command is in the table's `replay` column. Batches run on a process pool of --workers local
processes (default: one per core), or with --dask on an existing Dask cluster (a scheduler
address such as tcp://10.0.0.5:8786). Every finished batch is kept in DIR/parts at once:
after a kill (even SIGKILL), --resume runs only the batches not yet done. At the end,
DIR/results.parquet holds one row per run and agent, and DIR/report.md its statistics and
figures (scripts/campaign_report.py DIR redraws them).

Exit codes: 0 done, 1 some batches failed (named; --resume runs them again), 2 bad input (one
line on stderr, nothing run), 130 interrupted (the finished batches are kept).
"""

import argparse
import json
import os
import sys
import time

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130
PROG = 'run_campaign.py'
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SUMMARY_NAME = 'campaign_summary.json'
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from run_formation import OneLineParser, positive_int  # noqa: E402 - the scripts' own CLI parts


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog=PROG, description=__doc__.split('\n\n')[0])
    parser.add_argument('campaign', help='campaign file (config/campaigns/*.yaml)')
    parser.add_argument('--out', metavar='DIR',
                        help='output directory (default: out/campaigns/<name>)')
    parser.add_argument('--resume', action='store_true',
                        help='continue the campaign in DIR with the batches not yet done')
    parser.add_argument('--workers', type=positive_int, metavar='N',
                        help='local worker processes (default: one per core)')
    parser.add_argument('--dask', metavar='ADDRESS',
                        help='run the batches on the Dask cluster of this scheduler')
    parser.add_argument('--batch-runs', type=positive_int, default=None, metavar='N',
                        help='runs stepped together as one fleet (default: 64)')
    parser.add_argument('--samples', type=positive_int, metavar='N',
                        help='only the first N samples of the campaign (a quick try)')
    parser.add_argument('--trace-runs', metavar='ID,...',
                        help="keep these runs' traces in DIR/traces (default: the campaign's "
                        'trace_runs)')
    parser.add_argument('--no-progress', action='store_true', help='no progress output')
    parser.add_argument('--no-report', action='store_true', help='no report.md and figures')
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from quav_core.errors import ConfigError
    from quav_sim import campaign_runner as cr
    from quav_sim.campaign import load_campaign, plan
    if args.dask and args.workers:
        sys.stderr.write(f'{PROG}: error: --workers and --dask exclude each other\n')
        return EXIT_BAD_INPUT
    try:
        campaign = load_campaign(args.campaign)
        runs = plan(campaign, limit=args.samples)
        by_id = {r.run: r for r in runs}
        trace_runs = None
        if args.trace_runs is not None:
            from quav_sim.campaign import check_trace_runs
            try:
                ids = [int(v) for v in args.trace_runs.split(',') if v.strip()]
            except ValueError:
                raise ConfigError('--trace-runs', args.trace_runs, 'run ids: ID,ID,...') \
                    from None
            trace_runs = check_trace_runs(campaign, ids, '--trace-runs')
        tasks = cr.plan_batches(campaign, runs, args.batch_runs or cr.DEFAULT_BATCH_RUNS,
                                trace_runs=trace_runs)
        digest = cr.plan_digest(campaign, tasks)
        out_dir = args.out or os.path.join(ROOT, 'out', 'campaigns', campaign.name)
        store = cr.ResultStore(out_dir)
        store.prepare(campaign, digest, args.resume, len(runs), len(tasks))
    except ConfigError as exc:
        sys.stderr.write(f'{PROG}: error: {exc}\n')
        return EXIT_BAD_INPUT
    except OSError as exc:
        sys.stderr.write(f'{PROG}: error: --out: cannot write {args.out!r} ({exc.strerror})\n')
        return EXIT_BAD_INPUT
    done = store.done_batches() if args.resume else set()
    todo = [t for t in tasks if t.batch not in done]
    workers = args.workers or os.cpu_count() or 1
    where = (f'the Dask cluster at {args.dask}' if args.dask
             else f'{min(workers, max(1, len(todo)))} local worker(s)')
    cr.log(f'{PROG}: {campaign.name}: {len(runs)} runs in {len(tasks)} batches'
           f'{f", {len(tasks) - len(todo)} done before" if args.resume else ""}; '
           f'{len(todo)} batches on {where}; results in {out_dir}')
    from quav_sim.progress import ProgressReport
    progress = ProgressReport(PROG, sum(len(t.runs) for t in todo), not args.no_progress,
                              unit='runs')
    diverged_runs = [0]

    def take(task, result) -> None:
        # The traces first: a batch with a part is done, with everything it keeps.
        for run, trace in result['traces'].items():
            store.write_trace(run, trace)
        rows = result['rows']
        for row in rows:
            row.update(cr.parameter_columns(campaign, by_id[row['run']]))
        store.write_part(task.batch, rows)
        diverged_runs[0] += len({r['run'] for r in rows if r['diverged']})
        progress.update(progress.done + len(task.runs), f'{diverged_runs[0]} diverged')

    start = time.perf_counter()
    try:
        if args.dask:
            failed = cr.run_dask(todo, args.dask, take)
        else:
            failed = cr.run_local(todo, min(workers, max(1, len(todo))), take)
    except KeyboardInterrupt:
        progress.close()
        cr.log(f'{PROG}: interrupted; the finished batches are in {store.parts_dir} (continue '
               'with --resume)')
        return EXIT_INTERRUPTED
    except OSError as exc:
        progress.close()
        cr.log(f'{PROG}: error: {exc}; the finished batches are in {store.parts_dir} '
               '(continue with --resume)')
        return EXIT_FAILED
    progress.close()
    wall = time.perf_counter() - start
    if failed:
        for task, error in failed:
            runs_of = ', '.join(str(r) for r, _ in task.runs[:5])
            more = ', ...' if len(task.runs) > 5 else ''
            cr.log(f'{PROG}: error: batch {task.batch} (runs {runs_of}{more}) failed: {error}')
        cr.log(f'{PROG}: {len(failed)} of {len(todo)} batches failed; the others are kept in '
               f'{store.parts_dir}: run again with --resume')
        return EXIT_FAILED
    path = store.combine(by_id)
    import pyarrow.parquet as pq
    table = pq.read_table(path, columns=['run', 'simulated_s', 'agent_index', 'diverged'])
    first_rows = [i for i, a in enumerate(table.column('agent_index').to_pylist()) if a == 0]
    sim = table.column('simulated_s').to_pylist()
    div = table.column('diverged').to_pylist()
    simulated = sum(sim[i] for i in first_rows)
    ran = sum(len(t.runs) for t in todo)
    summary = {
        'campaign': campaign.name, 'runs': len(runs), 'runs_this_call': ran,
        'batches': len(tasks), 'diverged_runs': sum(bool(div[i]) for i in first_rows),
        'wall_s': wall, 'workers': None if args.dask else min(workers, max(1, len(todo))),
        'dask': args.dask, 'runs_per_minute': ran / wall * 60.0 if wall > 0 and ran else None,
        'simulated_s': simulated,
        'aggregate_real_time_factor': (simulated * ran / len(runs) / wall
                                       if wall > 0 and ran else None),
        'results': path,
    }
    with open(os.path.join(out_dir, SUMMARY_NAME), 'w', encoding='utf-8') as stream:
        json.dump(summary, stream, indent=2)
        stream.write('\n')
    if not args.no_report:
        from quav_sim.campaign_report import write_report
        report = write_report(out_dir)
        cr.log(f'{PROG}: report: {report}')
    rpm = summary['runs_per_minute']
    cr.log(f'{PROG}: {ran} runs in {wall:.1f} s'
           + (f' ({rpm:.0f} runs/min, aggregate {summary["aggregate_real_time_factor"]:.0f}x '
              'real time)' if rpm else '')
           + f'; {summary["diverged_runs"]} of {len(runs)} runs diverged; table: {path}')
    return EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
