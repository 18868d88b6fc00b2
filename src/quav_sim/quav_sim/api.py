"""The Python API of quav-ftc: load a scenario, run it in process or distributed, run a
campaign, from a script or a notebook. The command-line scripts are thin wrappers over it.

    from quav_sim import api

    scenario = api.load_scenario('config/paper.yaml', {'timing.duration_s': 12})
    result = api.run(scenario)                       # in process, the trace in memory
    print(result.detected_s())                       # {'quav1': 10.009, ...}
    t, pos = result.time_s, result.trace['pos_w_m']  # (steps,), (steps, agents, 3)

``load_scenario`` takes a YAML path, a mapping (the YAML's content) or a Scenario, and
overrides in the ``--set`` language: ``'key=value'`` strings or a mapping ``{key: value}``
(values as YAML would read them). ``run_distributed`` starts the ROS 2 node processes as
``scripts/run_formation.py`` does and returns the same Result; ``analyze_bag`` reads a recorded
run back into one; ``run_campaign`` runs a campaign file (quav_sim.study.campaign) and returns
its summary and results table.

Bad input raises quav_core.errors.ConfigError (its message names the key); a diverged run is
a Result with ``diverged`` set, not an exception.
"""

from dataclasses import dataclass, field
import os
from typing import Any, Callable, Iterable, Mapping

import numpy as np
import yaml

from quav_core import yaml_text
from quav_core import config as _config
from quav_core import trace_layout
from quav_core.config import Scenario
from quav_core.errors import ConfigError, DivergenceError
from quav_sim.run.metrics import DEFAULT_WINDOWS_S, parse_windows

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))))
PAPER_YAML = os.path.join(ROOT, 'config', 'paper.yaml')
LAYOUTS = ('per-node', 'per-agent', 'single')
COMPRESSIONS = ('none', 'lz4', 'zstd')      # quav_sim.record.bag_writer's (no rosbags import)


def load_scenario(source: str | os.PathLike | Mapping | Scenario | None = None,
                  overrides: Iterable[str] | Mapping[str, Any] = ()) -> Scenario:
    """A validated Scenario from ``source`` (a YAML path, a raw mapping, a Scenario; default
    the paper's config/paper.yaml) with ``overrides`` applied in order."""
    if source is None:
        source = PAPER_YAML
    if isinstance(source, Scenario):
        raw = _config.scenario_to_dict(source)
    elif isinstance(source, Mapping):
        raw = yaml_text.safe_load(yaml.safe_dump(_plain(source)))   # a deep copy of plain data
    elif isinstance(source, (str, os.PathLike)):
        raw = _config.read_yaml(os.fspath(source))
    else:
        raise ConfigError('scenario', source, 'a YAML path, a mapping or a Scenario')
    for assignment in assignments(overrides):
        _config.apply_override(raw, assignment)
    return _config.scenario_from_dict(raw)


def assignments(overrides: Iterable[str] | Mapping[str, Any]) -> list[str]:
    """``overrides`` as ``key=value`` strings (a mapping's values written as YAML)."""
    if isinstance(overrides, str):
        return [overrides]
    if isinstance(overrides, Mapping):
        return [f'{key}={yaml.safe_dump(_plain(value), default_flow_style=True).strip()}'
                .removesuffix('\n...') for key, value in overrides.items()]
    return list(overrides)


def _plain(value: Any) -> Any:
    """Numpy scalars and arrays, tuples: as plain YAML data."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


@dataclass
class Result:
    """One run: its summary (the documented JSON layout of ``--summary``) and, when kept,
    its trace as named arrays (``t_s`` ``(steps,)``, then ``(steps, agents, ...)`` per field:
    quav_core.trace_layout)."""

    scenario: Scenario
    summary: dict
    trace: dict | None = None
    diverged: DivergenceError | None = None
    extra: dict = field(default_factory=dict)

    @property
    def completed(self) -> bool:
        """True when the run reached its end without diverging or failing."""
        return bool(self.summary.get('completed')) and not self.summary.get('failure')

    @property
    def agent_names(self) -> tuple[str, ...]:
        if self.scenario is None:            # a bag recorded without its scenario
            return tuple(self.summary['agents'])
        return tuple(self.scenario.agent_names)

    @property
    def time_s(self) -> np.ndarray:
        """Sim time of each trace row [s]."""
        return self._trace()[trace_layout.TIME_FIELD]

    def detected_s(self) -> dict[str, float | None]:
        """Each agent's detection time [s] (None: no alarm), from the summary."""
        return {name: a.get('detected_s') for name, a in self.summary['agents'].items()}

    def of_agent(self, agent: str | int) -> dict[str, np.ndarray]:
        """The trace fields of one agent (by name or index): ``(steps, ...)`` each, and
        ``t_s``."""
        trace = self._trace()
        i = agent if isinstance(agent, int) else self.agent_names.index(agent)
        return {name: (a if name == trace_layout.TIME_FIELD else a[:, i])
                for name, a in trace.items()}

    def position_error_m(self) -> np.ndarray:
        """|p - p_ref| of every agent [m], ``(steps, agents)``."""
        trace = self._trace()
        return np.linalg.norm(trace['pos_w_m'] - trace['pos_ref_w_m'], axis=-1)

    def _trace(self) -> dict:
        if self.trace is None:
            raise ValueError('this run kept no trace (keep_trace=False)')
        return self.trace


def _result(run_result) -> Result:
    from quav_sim.run.provenance import provenance
    from quav_sim.run.run_output import summary_dict
    summary = summary_dict(run_result)
    # The scenario as it ran (the API is handed a Scenario: no file, no overrides to name).
    summary['provenance'] = dict(provenance(run_result.scenario),
                                 kernel_backend=summary['kernel_backend'])
    return Result(scenario=run_result.scenario, summary=summary,
                  trace=run_result.trace, diverged=run_result.diverged,
                  extra=run_result.extra)


def _windows(windows) -> tuple:
    if windows is None:
        return DEFAULT_WINDOWS_S
    if isinstance(windows, str):
        try:
            return parse_windows(windows)
        except ValueError as exc:
            raise ConfigError('windows', windows, f'windows LO-HI,LO-HI,... in s ({exc})') \
                from None
    return tuple(tuple(float(v) for v in w) for w in windows)


def run(scenario: Scenario | str | Mapping | None = None, *, controller: str | None = None,
        duration_s: float | None = None, keep_trace: bool = True, trace_every: int = 1,
        trace_sinks: list = (), windows=None,
        progress: Callable[[float], None] | None = None) -> Result:
    """Run ``scenario`` (a Scenario, or what load_scenario takes) in this process.

    ``controller`` overrides controller.type; ``keep_trace``: the trace in memory (every
    ``trace_every``-th step); ``trace_sinks``: more receivers of its rows (a
    quav_core.trace_store.RawTraceWriter streams them to disk); ``windows``: the summary's
    error windows (pairs of seconds or '0-10,5-10'); ``progress(sim_s)`` every 1000 steps.
    """
    from quav_sim.run.engine import InProcessEngine
    scenario = _scenario(scenario, controller)
    engine = InProcessEngine(scenario)
    return _result(engine.run(duration_s=duration_s, progress=progress, keep_trace=keep_trace,
                              trace_every=trace_every, trace_sinks=list(trace_sinks),
                              windows=_windows(windows)))


def _scenario(scenario, controller: str | None) -> Scenario:
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if controller is not None:
        scenario = load_scenario(scenario, [f'controller.type={controller}'])
    return scenario


def check(scenario: Scenario) -> None:
    """Raise ConfigError when ``scenario`` cannot run: its controller and detector (built-ins
    or plugins: controller.type, detector.type) are built for the fleet and checked as every
    run does before step 0."""
    from quav_controller.controller_role import ControllerRole
    from quav_fault_detector.detector_role import DetectorRole
    indices = tuple(range(scenario.n_agents))
    sc = _config.resolve_delay(scenario, distributed=False)
    ControllerRole(sc, indices)
    DetectorRole(sc, indices)


def run_distributed(scenario: Scenario | str | Mapping | None = None, *,
                    controller: str | None = None, layout: str = 'per-node',
                    record: str | None = None, record_all: bool = False,
                    record_compression: str = 'zstd',
                    run_dir: str | None = None, domain_id: int | None = None,
                    discovery_range: str | None = 'LOCALHOST', keep_trace: bool = True,
                    trace_every: int = 1, trace_sink=None, windows=None,
                    on_progress: Callable[[float, float], None] | None = None,
                    should_stop: Callable[[], str | None] = lambda: None,
                    jit: str | None = None, nodes: list[str] | None = None,
                    peers: list[str] = (), run_id: str | None = None,
                    dds_profile: str | None = None,
                    on_started: Callable[[Any], None] | None = None,
                    provenance: dict | None = None, paused: bool = False) -> Result:
    """Run ``scenario`` as the distributed system: a simulator node, a controller and a
    detector node per agent, in plain processes on an isolated ROS 2 domain (``layout``:
    one process per node, per agent, or one). ``record``: a new directory for a rosbag2 bag
    (MCAP), ``record_all`` with the full-rate control-loop topics, ``record_compression`` of
    its chunks ('zstd', 'lz4', 'none': quav_sim.record.bag_writer); ``run_dir`` keeps the
    params, logs and trace parts (default: a temporary directory, removed after a run that
    ended well). ``on_progress(sim_s, wall_s)`` while it runs; ``should_stop()`` returning a
    reason ('SIGINT') stops it. The Result's summary has the launcher's entries (``bag`` with
    ``record``: whether it holds every sample). A node that dies or hangs is named in
    ``summary['failure']``. ``nodes``, ``peers``, ``run_id``: a run spread over several hosts
    (scripts/run_formation.py --nodes); this process must host the simulator.
    ``on_started(launch)``: called once the processes are started (quav_sim.ros.launcher.Launch).
    ``provenance``: what produced the run (quav_sim.run.provenance; default: the scenario's as
    it is), stored in the bag's metadata with ``record``. ``paused``: step 0 waits, once every
    node is ready, for a call of /simulator/start (quav_sim.ros.start_request).
    A launch that cannot start (no free domain, a node that does not start) raises
    quav_core.errors.QuavError; a stop requested before the processes start raises
    quav_sim.ros.launcher.StartInterrupted (one of them).
    """
    import shutil
    import tempfile
    from quav_sim.ros.launcher import Launch
    if layout not in LAYOUTS:
        raise ConfigError('layout', layout, 'one of ' + ', '.join(LAYOUTS))
    if record_compression not in COMPRESSIONS:
        raise ConfigError('record_compression', record_compression,
                          'one of ' + ', '.join(COMPRESSIONS))
    scenario = _scenario(scenario, controller)
    check(scenario)
    windows = _windows(windows)
    if provenance is None:
        from quav_sim.run.provenance import provenance as provenance_of
        provenance = provenance_of(scenario, windows=windows, distributed=True)
    own_dir = run_dir is None
    run_dir = run_dir or tempfile.mkdtemp(prefix='quav_run_')
    launch = Launch(scenario, layout=layout, run_dir=run_dir, domain_id=domain_id,
                    discovery_range=discovery_range, bag_dir=record, record_all=record_all,
                    record_compression=record_compression,
                    jit=jit, nodes=nodes, peers=list(peers), run_id=run_id,
                    dds_profile=dds_profile, provenance=provenance, paused=paused)
    try:
        launch.start(should_stop)
    except BaseException:
        if own_dir:
            shutil.rmtree(run_dir, ignore_errors=True)
        raise
    if not launch.owns_run:
        launch.stop()
        raise ConfigError('nodes', nodes, 'the simulator among them (run_distributed runs '
                          'the host that owns the run; scripts/run_formation.py --nodes the '
                          'others)')
    if on_started is not None:
        on_started(launch)
    launch.wait(on_progress, should_stop)
    if nodes is not None:
        launch.receive_remote_parts()
    run_result = launch.collect(scenario.controller.type, windows=windows,
                                trace_every=trace_every, trace_sink=trace_sink,
                                keep_trace=keep_trace)
    realtime_record = None
    if run_result.extra.get('timing') == 'realtime':
        from quav_msgs_py import names
        from quav_sim.run.timing_stats import RealTimeRecord
        realtime_record = RealTimeRecord.load(os.path.join(launch.trace_dir,
                                                           names.SIMULATOR_NODE))
    bag_line = None
    if record:
        from quav_sim.record.bag_completeness import bag_report
        bag_line, run_result.extra['bag'] = bag_report(record)
    result = _result(run_result)
    result.extra = dict(result.extra, bag_line=bag_line, run_dir=run_dir,
                        realtime_record=realtime_record)
    ended_well = not (run_result.extra.get('failure') or run_result.extra.get('interrupted'))
    if own_dir and ended_well and result.diverged is None:
        shutil.rmtree(run_dir, ignore_errors=True)
        result.extra['run_dir'] = None
    return result


def analyze_bag(bag: str | os.PathLike, *, windows=None) -> Result:
    """A recorded run (a bag of ``run_formation.py --record``) as a Result: its summary from the
    recorded topics (the layout of ``--summary``, with ``formation_shape_error`` per window and
    ``bag_completeness``: which topic lacks how many samples), its trace from the telemetry, its
    scenario when the bag has it (``extra['completeness']``: the whole report, per topic).
    ``windows``: as ``run``. A bag that does not read raises ConfigError naming it."""
    from quav_core.errors import QuavError
    from quav_sim.record.bag_analysis import (formation_shape_error_m, lost_times_s,
                                              summary_from_run, trace_from_run)
    from quav_sim.record.bag_completeness import bag_completeness
    from quav_sim.record.bag_reader import read_run
    from quav_sim.run.metrics import window_stats
    windows = _windows(windows)
    bag = os.fspath(bag)
    try:
        data = read_run(bag)
        summary = summary_from_run(data, windows)
        trace = trace_from_run(data)
        completeness = bag_completeness(bag)
    except (QuavError, ValueError, OSError, KeyError) as exc:
        raise ConfigError('bag', bag, f'a bag of a recorded run ({exc})') from None
    agents = data.agent_names
    raw = yaml_text.safe_load(data.custom['scenario']) if data.custom.get('scenario') else None
    scenario = _config.scenario_from_dict(raw) if raw else None
    adjacency = (np.asarray(raw['graph']['adjacency']) if raw
                 else np.ones((len(agents), len(agents))) - np.eye(len(agents)))
    shape_err = formation_shape_error_m(trace, adjacency, lost_times_s(data)[1])
    summary['formation_shape_error'] = {}
    for window in windows:
        stats = window_stats(trace['t_s'], shape_err[:, None], window)
        label = '-'.join(f'{v:g}' for v in window)
        summary['formation_shape_error'][label] = None if stats is None else {
            'rms_m': float(stats[0][0]), 'max_m': float(stats[1][0])}
    summary['bag_completeness'] = {k: v for k, v in completeness.items() if k != 'topics'}
    summary['bag_completeness']['missing'] = {t: v['missing'] for t, v in
                                              completeness['topics'].items() if v['missing']}
    return Result(scenario=scenario, summary=summary, trace=trace,
                  extra={'completeness': completeness, 'adjacency': adjacency,
                         'message_counts': dict(data.counts)})


def run_campaign(campaign: str | os.PathLike, *, out: str | None = None,
                 resume: bool = False, workers: int | None = None, dask=None,
                 batch_runs: int | None = None, samples: int | None = None,
                 trace_runs: Iterable[int] | None = None, report: bool = True,
                 progress: bool = False,
                 log: Callable[[str], None] | None = None,
                 prog: str = 'campaign', windows=None) -> 'CampaignResult':
    """Run the campaign file ``campaign`` (quav_sim.study.campaign documents the format): batches
    of runs on ``workers`` local processes (default: one per core) or on the Dask cluster
    ``dask`` (an address or a distributed.Client); every finished batch is kept in
    ``out``/parts (default out/campaigns/<name>) at once, ``resume`` runs only those not yet
    done. ``samples``: only the first N samples. Bad input raises ConfigError before any run;
    KeyboardInterrupt keeps the finished batches. ``windows``: the scoring windows
    ``[(lo, hi), ...]`` [s] instead of the campaign file's (each inside every run)."""
    from quav_sim.study import campaign_runner
    return campaign_runner.run_campaign(
        campaign, out=out, resume=resume, workers=workers, dask=dask, batch_runs=batch_runs,
        samples=samples, trace_runs=trace_runs, report=report, progress=progress, log=log,
        prog=prog, windows=windows)


def __getattr__(name: str):
    # CampaignResult without importing the campaign machinery (and scipy) with this module:
    # the scripts import the API before they know what they will run.
    if name == 'CampaignResult':
        from quav_sim.study.campaign_runner import CampaignResult
        return CampaignResult
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
