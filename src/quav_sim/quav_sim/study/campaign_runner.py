"""Running a campaign (quav_sim.study.campaign): batches, workers, results that survive a kill.

The plan groups the runs by ``quav_sim.study.batch.batch_key`` (runs that can step as one fleet) and
cuts each group, in run order, into batches of at most ``batch_runs`` runs. A batch is a
self-contained task (the base scenario as data and each run's overrides), run by
``run_batch`` in any process: a local process pool, or the workers of a Dask cluster. Each
finished batch is written as its own Parquet part, ``parts/batch-NNNNN.parquet``, through a
temporary file and a rename, so that a killed campaign leaves only whole parts; ``--resume``
checks the plan is the same (``plan.json``) and runs the batches without a part. The table
``results.parquet`` is the union of the parts, one row per run and agent, each run once.
"""

from dataclasses import dataclass
import datetime
import hashlib
import json
import os
import resource
import sys
import time
from typing import Callable, Iterable

import numpy as np

from quav_core import jit
from quav_core.config import scenario_to_dict
from quav_core.errors import ConfigError
from quav_sim.run.provenance import code_and_versions, scenario_sha256
from quav_sim.study.batch import batch_key, BatchedEngine
from quav_sim.study.campaign import Campaign, plan, RunSpec, scenario_of
from quav_sim.study.campaign import scenario_from_overrides
from quav_sim.run.engine import InProcessEngine
from quav_sim.study.result_rows import (excess_columns, excess_sink, parameter_columns,
                                       result_rows)

PLAN_NAME = 'plan.json'
PARTS_DIR = 'parts'
RESULTS_NAME = 'results.parquet'
DEFAULT_BATCH_RUNS = 64
# The columns that differ between two identical campaigns: time and the worker's memory.
TIMING_COLUMNS = ('batch_wall_s', 'wall_share_s', 'worker_peak_rss_mb',
                  'provenance.started_utc')


@dataclass(frozen=True)
class BatchTask:
    """What a worker needs to run one batch (plain data, picklable)."""

    batch: int
    base_raw: dict
    runs: tuple[tuple[int, tuple[str, ...]], ...]      # (run id, overrides)
    batchable: bool
    trace: tuple[int, ...] = ()                         # run ids whose trace is returned
    # With a grid over the base scenario: the bases and each run's index into them.
    bases: tuple[dict, ...] = ()
    run_bases: tuple[int, ...] = ()
    windows: tuple[tuple[float, float], ...] | None = None   # scoring windows (None: default)
    shape_after_s: float | None = None                  # shape error window start (None: 10 s)
    excess: bool = False              # keep each agent's detector excess (report: [floor])

    def base_raws(self) -> list[dict]:
        """Each run's base scenario mapping."""
        if not self.run_bases:
            return [self.base_raw] * len(self.runs)
        return [self.bases[b] for b in self.run_bases]


def plan_batches(campaign: Campaign, runs: list[RunSpec] | None = None,
                 batch_runs: int = DEFAULT_BATCH_RUNS,
                 check: Callable[[int], None] | None = None,
                 trace_runs: Iterable[int] | None = None) -> list[BatchTask]:
    """The campaign's batches, in a fixed order (ConfigError for a run whose scenario is
    invalid, naming the run; ``check(i)`` after each scenario built, for progress);
    ``trace_runs``: the runs whose traces are kept (default: the campaign's)."""
    traced = set(campaign.trace_runs if trace_runs is None else trace_runs)
    if batch_runs < 1:
        raise ConfigError('--batch-runs', batch_runs, 'an integer >= 1')
    runs = plan(campaign) if runs is None else runs
    groups: dict[str | None, list[RunSpec]] = {}
    alone = []
    for i, run in enumerate(runs):
        key = batch_key(scenario_of(campaign, run))
        if key is None:
            alone.append(run)
        else:
            groups.setdefault(key, []).append(run)
        if check is not None:
            check(i)
    tasks = []
    chunks = []
    for members in groups.values():
        chunks += [(members[i:i + batch_runs], True) for i in range(0, len(members), batch_runs)]
    chunks += [([run], False) for run in alone]
    chunks.sort(key=lambda c: c[0][0].run)
    several = len(campaign.bases) > 1
    for b, (members, batchable) in enumerate(chunks):
        tasks.append(BatchTask(batch=b, base_raw=campaign.base_raw,
                               runs=tuple((r.run, r.overrides) for r in members),
                               batchable=batchable,
                               trace=tuple(r.run for r in members if r.run in traced),
                               bases=tuple(raw for _, raw in campaign.bases) if several else (),
                               run_bases=tuple(r.base for r in members) if several else (),
                               windows=campaign.windows,
                               shape_after_s=campaign.shape_after_s,
                               excess='floor' in campaign.report))
    return tasks


def plan_digest(campaign: Campaign, tasks: list[BatchTask]) -> str:
    """A hash of what the runs are (bases, overrides, batches, windows): equal plans, equal
    results."""
    plan_of = {'base': campaign.base_raw,
               'batches': [[list(r) for r in t.runs] for t in tasks]}
    if len(campaign.bases) > 1:
        plan_of['bases'] = [raw for _, raw in campaign.bases]
        plan_of['run_bases'] = [list(t.run_bases) for t in tasks]
    if campaign.windows is not None:
        plan_of['windows'] = [list(w) for w in campaign.windows]
    if campaign.shape_after_s is not None:
        plan_of['shape_after_s'] = campaign.shape_after_s
    text = json.dumps(plan_of, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run_batch(task: BatchTask) -> dict:
    """Run one batch: ``{'rows': one per run and agent (without the campaign's parameter
    columns, which the driver adds), 'traces': {run id: trace arrays} of task.trace}``. Runs
    in any process: a pool or a Dask worker."""
    scenarios = [scenario_from_overrides(base, overrides, run)
                 for base, (run, overrides) in zip(task.base_raws(), task.runs)]
    ids = [run for run, _ in task.runs]
    traced = [j for j, run in enumerate(ids) if run in task.trace]
    windows = {} if task.windows is None else {'windows': task.windows}
    if task.shape_after_s is not None:
        windows['shape_after_s'] = task.shape_after_s
    sinks = [[excess_sink(sc)] if task.excess else [] for sc in scenarios]
    started_utc = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds')
    start = time.perf_counter()
    if task.batchable:
        results = BatchedEngine(scenarios, trace_runs=traced).run(run_sinks=sinks, **windows)
    else:
        results = [InProcessEngine(sc).run(keep_trace=j in traced, trace_sinks=sinks[j],
                                           **windows)
                   for j, sc in enumerate(scenarios)]
    wall = time.perf_counter() - start
    rows = []
    rss = _peak_rss_mb()
    where = provenance_columns(started_utc)
    for run, sc, result, more in zip(ids, scenarios, results, sinks):
        new = result_rows(run, result, task.batch, wall, len(task.runs), rss)
        digest = scenario_sha256(scenario_to_dict(sc))
        for i, row in enumerate(new):
            row.update(where, **{'provenance.scenario_sha256': digest})
            for sink in more:
                row.update(excess_columns(sink, i))
        rows += new
    return {'rows': rows, 'traces': {ids[j]: results[j].trace for j in traced}}


def provenance_columns(started_utc: str) -> dict:
    """What every row of a batch says about where and with what it ran
    (quav_sim.run.provenance): the code's version, commit and dirty flag, the package versions
    (JSON text), the kernel backend, the worker's host and the batch's start. With the run's
    ``replay`` command and ``provenance.scenario_sha256`` (of its resolved scenario), a row
    names everything that produced it."""
    info = code_and_versions()
    return {'provenance.code_version': info['code']['version'],
            'provenance.code_commit': info['code']['commit'],
            'provenance.code_dirty': info['code']['dirty'],
            'provenance.versions': json.dumps(info['versions'], sort_keys=True),
            'provenance.kernel_backend': jit.backend(),
            'provenance.host': info['host'],
            'provenance.started_utc': started_utc}


# -- the output directory ---------------------------------------------------------------------

class ResultStore:
    """The campaign's output directory: plan, parts, results."""

    def __init__(self, out_dir: str):
        self.out_dir = out_dir
        self.parts_dir = os.path.join(out_dir, PARTS_DIR)

    def part_path(self, batch: int) -> str:
        return os.path.join(self.parts_dir, f'batch-{batch:05d}.parquet')

    def write_trace(self, run: int, trace: dict) -> str:
        """Keep a run's trace as ``traces/run-NNNNN.npz`` (quav_sim.run.run_output layout)."""
        from quav_sim.run.run_output import write_trace
        path = os.path.join(self.out_dir, 'traces', f'run-{run:05d}.npz')
        os.makedirs(os.path.dirname(path), exist_ok=True)
        write_trace(path, trace)
        return path

    def prepare(self, campaign: Campaign, digest: str, resume: bool, total_runs: int,
                batches: int) -> None:
        """Make the directory (fresh) or check it holds this plan (``resume``); ConfigError
        otherwise."""
        plan_path = os.path.join(self.out_dir, PLAN_NAME)
        if resume:
            if not os.path.isfile(plan_path):
                raise ConfigError('--resume', self.out_dir, 'a directory of a campaign started '
                                  f'before ({plan_path} is missing)')
            with open(plan_path, encoding='utf-8') as stream:
                old = json.load(stream)
            if old.get('digest') != digest:
                raise ConfigError('--resume', self.out_dir,
                                  f'the campaign started there ({old.get("campaign")}): this '
                                  'campaign file or its base scenario changed since')
            return
        if os.path.exists(plan_path) or (os.path.isdir(self.parts_dir)
                                         and os.listdir(self.parts_dir)):
            raise ConfigError('--out', self.out_dir, 'a new directory (it holds a campaign: '
                              'continue it with --resume, or choose another --out)')
        os.makedirs(self.parts_dir, exist_ok=True)
        _atomic_text(plan_path, json.dumps({
            'campaign': campaign.path, 'name': campaign.name, 'digest': digest,
            'description': campaign.description, 'runs': total_runs, 'batches': batches,
            'sample_keys': [k for k, _ in campaign.sample],
            'grid_keys': [k for k, _ in campaign.grid], 'report': list(campaign.report),
            'base_coupling': campaign.base_raw['controller']['formation']['omega2'],
            'calibration': campaign.calibration,
            }, indent=2) + '\n')

    def done_batches(self) -> set[int]:
        """The batches with a complete part (a part that does not read is removed)."""
        import pyarrow.parquet as pq
        done = set()
        if not os.path.isdir(self.parts_dir):
            return done
        for name in sorted(os.listdir(self.parts_dir)):
            path = os.path.join(self.parts_dir, name)
            if name.endswith('.partial'):
                os.remove(path)
                continue
            if not (name.startswith('batch-') and name.endswith('.parquet')):
                continue
            try:
                pq.read_metadata(path)
            except Exception:  # noqa: BLE001 - any unreadable file is run again
                os.remove(path)
                continue
            done.add(int(name[len('batch-'):-len('.parquet')]))
        return done

    def write_part(self, batch: int, rows: list[dict]) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq
        path = self.part_path(batch)
        tmp = path + '.partial'
        pq.write_table(pa.Table.from_pylist(rows), tmp)
        os.replace(tmp, path)

    def combine(self, expected_runs: Iterable[int]) -> str:
        """Write ``results.parquet`` from the parts, sorted by run and agent; a ValueError when
        a run is missing or appears twice."""
        import pyarrow as pa
        import pyarrow.parquet as pq
        names = sorted(n for n in os.listdir(self.parts_dir) if n.endswith('.parquet'))
        tables = [pq.read_table(os.path.join(self.parts_dir, n)) for n in names]
        table = pa.concat_tables(tables, promote_options='default')
        table = table.sort_by([('run', 'ascending'), ('agent_index', 'ascending')])
        runs = np.asarray(table.column('run').to_numpy())
        agents = np.asarray(table.column('agent_index').to_numpy())
        pairs = set(zip(runs.tolist(), agents.tolist()))
        if len(pairs) != len(runs):
            raise ValueError('a run appears twice in the parts')
        missing = sorted(set(expected_runs) - set(runs.tolist()))
        if missing:
            raise ValueError(f'{len(missing)} runs have no result (first: {missing[:5]})')
        path = os.path.join(self.out_dir, RESULTS_NAME)
        tmp = path + '.partial'
        pq.write_table(table, tmp)
        os.replace(tmp, path)
        return path


def _atomic_text(path: str, text: str) -> None:
    tmp = path + '.partial'
    with open(tmp, 'w', encoding='utf-8') as stream:
        stream.write(text)
    os.replace(tmp, path)


# -- executors --------------------------------------------------------------------------------

def run_local(tasks: list[BatchTask], workers: int, take: Callable[[BatchTask, dict], None]
              ) -> list[tuple[BatchTask, str]]:
    """Run ``tasks`` on a pool of ``workers`` processes (in this process for 1), calling
    ``take(task, result)`` in this process as each batch ends; returns the batches that
    failed, each with its error (the others go on)."""
    failed = []
    if workers == 1 or len(tasks) <= 1:
        for task in tasks:
            try:
                result = run_batch(task)
            except Exception as exc:  # noqa: BLE001 - reported, the other batches go on
                failed.append((task, _error_text(exc)))
                continue
            take(task, result)
        return failed
    import concurrent.futures as cf
    import multiprocessing
    for var in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS'):
        os.environ.setdefault(var, '1')
    pool = cf.ProcessPoolExecutor(max_workers=workers,
                                  mp_context=multiprocessing.get_context('spawn'))
    try:
        futures = {pool.submit(run_batch, t): t for t in tasks}
        for future in cf.as_completed(futures):
            try:
                result = future.result()
            except Exception as exc:  # noqa: BLE001 - a worker's error or death
                failed.append((futures[future], _error_text(exc)))
                continue
            take(futures[future], result)
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return failed


def run_dask(tasks: list[BatchTask], address, take: Callable[[BatchTask, dict], None]
             ) -> list[tuple[BatchTask, str]]:
    """Run ``tasks`` on the Dask cluster at ``address`` (a scheduler address, or a
    distributed.Client), calling ``take`` here as each batch ends; returns the batches that
    failed with their errors."""
    from distributed import as_completed, Client
    if isinstance(address, Client):
        client = address
    else:
        try:
            client = Client(address, timeout='10s')
        except (OSError, ValueError) as exc:
            raise OSError(f'cannot reach the Dask scheduler at {address} ({exc})') from None
    failed = []
    try:
        futures = {client.submit(run_batch, t, pure=False, key=f'quav-batch-{t.batch}-'
                                 f'{os.getpid()}-{time.monotonic_ns()}'): t for t in tasks}
        for future in as_completed(futures):
            try:
                result = future.result()
            except Exception as exc:  # noqa: BLE001 - a worker's error
                failed.append((futures[future], _error_text(exc)))
                continue
            take(futures[future], result)
    finally:
        if client is not address:
            client.close()
    return failed


def _error_text(exc: BaseException) -> str:
    return f'{type(exc).__name__}: {exc}'.splitlines()[0][:300]


def log(text: str) -> None:
    sys.stderr.write(text + '\n')
    sys.stderr.flush()


SUMMARY_NAME = 'campaign_summary.json'
# The project's root (default campaign outputs in out/campaigns/<name>).
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__))))))


@dataclass
class CampaignResult:
    """A campaign's outcome: ``summary`` (what campaign_summary.json holds), the batches that
    failed (each with its error; ``resume=True`` runs them again), the results table's path
    (one row per run and agent) and the report's."""

    summary: dict | None
    failed: list
    out_dir: str
    results_path: str | None
    report_path: str | None = None

    def table(self):
        """The results as a pyarrow Table (``.to_pandas()`` where pandas is installed)."""
        import pyarrow.parquet as pq
        if self.results_path is None:
            raise ValueError('the campaign has no results table (some batches failed)')
        return pq.read_table(self.results_path)


def run_campaign(campaign_path, *, out: str | None = None, resume: bool = False,
                 workers: int | None = None, dask=None, batch_runs: int | None = None,
                 samples: int | None = None, trace_runs=None, report: bool = True,
                 progress: bool = False, log: Callable[[str], None] | None = None,
                 prog: str = 'campaign', windows=None):
    """Run a campaign file end to end (quav_sim.api.run_campaign documents it): plan its
    batches, run those not done, combine the table, write the summary and the report.
    Returns a quav_sim.api.CampaignResult; ConfigError for bad input, before any run."""
    from quav_sim.study.campaign import check_trace_runs, load_campaign
    from quav_sim.run.progress import ProgressReport
    say = log or (lambda text: None)
    if dask is not None and workers:
        raise ConfigError('workers', workers, 'nothing with dask (they exclude each other)')
    campaign = load_campaign(os.fspath(campaign_path), windows=windows)
    runs = plan(campaign, limit=samples)
    by_id = {r.run: r for r in runs}
    if trace_runs is not None:
        trace_runs = check_trace_runs(campaign, list(trace_runs), '--trace-runs')
    tasks = plan_batches(campaign, runs, batch_runs or DEFAULT_BATCH_RUNS,
                         trace_runs=trace_runs)
    digest = plan_digest(campaign, tasks)
    out_dir = out or os.path.join(ROOT, 'out', 'campaigns', campaign.name)
    store = ResultStore(out_dir)
    try:
        store.prepare(campaign, digest, resume, len(runs), len(tasks))
    except OSError as exc:
        raise ConfigError('--out', out, f'a directory that can be written ({exc.strerror})') \
            from None
    done = store.done_batches() if resume else set()
    todo = [t for t in tasks if t.batch not in done]
    workers = workers or os.cpu_count() or 1
    pool = min(workers, max(1, len(todo)))
    where = f'the Dask cluster at {dask}' if dask is not None else f'{pool} local worker(s)'
    say(f'{prog}: {campaign.name}: {len(runs)} runs in {len(tasks)} batches'
        f'{f", {len(tasks) - len(todo)} done before" if resume else ""}; '
        f'{len(todo)} batches on {where}; results in {out_dir}')
    bar = ProgressReport(prog, sum(len(t.runs) for t in todo), progress, unit='runs')
    diverged_runs = [0]

    def take(task, result) -> None:
        # The traces first: a batch with a part is done, with everything it keeps.
        for run, trace in result['traces'].items():
            store.write_trace(run, trace)
        rows = result['rows']
        for row in rows:
            row.update(parameter_columns(campaign, by_id[row['run']]))
        store.write_part(task.batch, rows)
        diverged_runs[0] += len({r['run'] for r in rows if r['diverged']})
        bar.update(bar.done + len(task.runs), f'{diverged_runs[0]} diverged')

    start = time.perf_counter()
    try:
        failed = run_dask(todo, dask, take) if dask is not None else run_local(todo, pool, take)
    except KeyboardInterrupt:
        bar.close()
        say(f'{prog}: interrupted; the finished batches are in {store.parts_dir} (continue '
            'with --resume)')
        raise
    except OSError as exc:
        bar.close()
        say(f'{prog}: error: {exc}; the finished batches are in {store.parts_dir} '
            '(continue with --resume)')
        return CampaignResult(summary=None, failed=[(None, str(exc))], out_dir=out_dir,
                              results_path=None)
    bar.close()
    wall = time.perf_counter() - start
    if failed:
        for task, error in failed:
            runs_of = ', '.join(str(r) for r, _ in task.runs[:5])
            more = ', ...' if len(task.runs) > 5 else ''
            say(f'{prog}: error: batch {task.batch} (runs {runs_of}{more}) failed: {error}')
        say(f'{prog}: {len(failed)} of {len(todo)} batches failed; the others are kept in '
            f'{store.parts_dir}: run again with --resume')
        return CampaignResult(summary=None, failed=failed, out_dir=out_dir, results_path=None)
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
        'wall_s': wall, 'workers': None if dask is not None else pool,
        'dask': None if dask is None else str(dask),
        'runs_per_minute': ran / wall * 60.0 if wall > 0 and ran else None,
        'simulated_s': simulated,
        'aggregate_real_time_factor': (simulated * ran / len(runs) / wall
                                       if wall > 0 and ran else None),
        'results': path,
    }
    with open(os.path.join(out_dir, SUMMARY_NAME), 'w', encoding='utf-8') as stream:
        json.dump(summary, stream, indent=2)
        stream.write('\n')
    report_path = None
    if report:
        from quav_sim.study.campaign_report import write_report
        report_path = write_report(out_dir)
        say(f'{prog}: report: {report_path}')
    rpm = summary['runs_per_minute']
    say(f'{prog}: {ran} runs in {wall:.1f} s'
        + (f' ({rpm:.0f} runs/min, aggregate {summary["aggregate_real_time_factor"]:.0f}x '
           'real time)' if rpm else '')
        + f'; {summary["diverged_runs"]} of {len(runs)} runs diverged; table: {path}')
    return CampaignResult(summary=summary, failed=[], out_dir=out_dir, results_path=path,
                          report_path=report_path)
