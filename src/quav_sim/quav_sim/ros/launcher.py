"""Start the distributed system as plain processes, watch it, stop it cleanly, collect its trace.

There is no ``launch`` here: each process is ``python -m quav_sim.ros.node_host_node NODE...`` with
the run's params file. Layouts: ``per-node`` (one process per node), ``per-agent`` (the
simulator alone, each agent's controller and detector together), ``single`` (everything in one
process). Every child runs in its own session on an isolated ROS domain (it imports while the
domain is probed, and joins it once it is free), dies with the launcher (PR_SET_PDEATHSIG), and
is stopped with SIGINT, then SIGKILL after a grace period.
"""

import contextlib
import functools
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import yaml

from quav_msgs_py import names
from quav_core.config import resolve_delay, Scenario, scenario_to_dict
from quav_core.errors import DivergenceError, QuavError
from quav_core.plugins import import_roots
from quav_runtime.interrupts import EXIT_CODE as SIGNAL_EXIT_CODE
from quav_core import jit, trace_layout
from quav_core.trace_store import RawTrace, Sink
from quav_sim.run.engine import summary_extra, RunResult
from quav_sim.run.metrics import DEFAULT_WINDOWS_S
from quav_sim.ros.domain_probe import probe_domain, StartInterrupted  # noqa: F401 (API)
from quav_sim.ros.part_transfer import SEND_ACK_WAIT_S
from quav_sim.ros.trace_merge import merge_trace_parts, realtime_block
from quav_sim.ros.processes import (_child_setup, check_run_id, Child, DomainLock, node_fqns,
                                    hung_in_teardown, ParamsDumper, process_groups,
                                    rss_total_mb, select_groups, set_dds_profile, START_GATE)

GRACE_S = 3.0
# A process that wrote its statistics (its work done) but is still there this long after is
# killed: its ROS teardown hung.
TEARDOWN_S = 5.0
# Exit codes of a node process that stopped in order: done, interrupted, terminated, or ended
# by the SIGINT itself (it came while the interpreter was starting, before any node existed).
CLEAN_STOP_CODES = (0, *SIGNAL_EXIT_CODE.values(), -signal.SIGINT)
# The simulator's host gives up on another host's trace parts after this long without news [s].
RECEIVE_PATIENCE_S = 20.0
# ... and after this long when the run failed (a host may be gone) [s], as a sender does then.
FAILED_RUN_PATIENCE_S = 5.0


@dataclass
class Launch:
    """A distributed run: configuration, processes and outcome."""

    scenario: Scenario
    layout: str = 'per-node'
    run_dir: str = ''
    domain_id: int | None = None
    discovery_range: str | None = 'LOCALHOST'
    bag_dir: str | None = None
    record_all: bool = False
    record_compression: str = 'zstd'    # the bag's MCAP chunks: none, lz4 or zstd
    jit: str | None = None          # QUAV_JIT the user set (quav_core.jit); None: not set
    nodes: list[str] | None = None  # --nodes: the processes of this host (None: all of them)
    peers: list[str] = field(default_factory=list)   # --peers: ROS_STATIC_PEERS
    run_id: str | None = None       # --run-id: the same on every host of a run
    dds_profile: str | None = None  # Fast DDS XML profile of runs spread over hosts
    provenance: dict | None = None  # what produced the run (quav_sim.run.provenance), for the bag
    paused: bool = False            # --paused: step 0 waits for /simulator/start
    children: list[Child] = field(default_factory=list)
    teardown_killed: set = field(default_factory=set)     # labels killed by _hung_in_teardown
    # on_agent_loss continue: processes of agents' nodes that died (label -> what happened)
    agent_processes_lost: dict = field(default_factory=dict)
    interrupted: str | None = None
    failure: str | None = None
    noticed_monotonic_s: float | None = None
    member_stepping_since: float | None = None   # monotonic s this host's nodes first wrote
    rss_peak_mb: float = 0.0        # largest RSS of all processes at once (sampled), launcher in

    def start(self, should_stop: Callable[[], str | None] = lambda: None) -> None:
        """Write the run's files and start every process. ``should_stop()`` returning a reason
        ('SIGINT') before the processes start ends the start with StartInterrupted (nothing
        left behind)."""
        sc = self.scenario = resolve_delay(self.scenario, distributed=True)
        os.makedirs(self.run_dir, exist_ok=True)
        self.trace_dir = os.path.join(self.run_dir, 'trace_parts')
        self.log_dir = os.path.join(self.run_dir, 'logs')
        os.makedirs(self.trace_dir, exist_ok=True)
        os.makedirs(self.log_dir, exist_ok=True)
        for stale in os.listdir(self.trace_dir):
            path = os.path.join(self.trace_dir, stale)
            shutil.rmtree(path) if os.path.isdir(path) else os.remove(path)
        scenario_file = os.path.join(self.run_dir, 'scenario.yaml')
        with open(scenario_file, 'w', encoding='utf-8') as stream:
            stream.write('# The resolved scenario of this run (config plus --set overrides).\n')
            yaml.safe_dump(scenario_to_dict(sc), stream, sort_keys=False)
        self.progress_file = os.path.join(self.run_dir, 'progress')
        if os.path.exists(self.progress_file):
            os.remove(self.progress_file)
        params_file = os.path.join(self.run_dir, 'params.yaml')
        sim_params = {'progress_file': self.progress_file, 'start_paused': self.paused}
        self.run_id = check_run_id(self.run_id) if self.run_id else uuid.uuid4().hex[:12]
        groups = process_groups(self.layout, sc.agent_names, bool(self.bag_dir))
        if self.nodes is not None:
            groups = select_groups(groups, self.layout, sc.agent_names, self.nodes)
        self.groups = groups
        params = {'/**': {'ros__parameters': {'scenario_file': scenario_file,
                                              'trace_dir': self.trace_dir,
                                              'run_id': self.run_id}},
                  '/simulator': {'ros__parameters': sim_params}}
        if self.bag_dir:
            sim_params['wait_for_nodes'] = [names.node_fqn(None, names.RECORDER_NODE)]
            sim_params['record'] = 'all' if self.record_all else 'telemetry'
            params['/recorder'] = {'ros__parameters': {
                'bag_dir': os.path.abspath(self.bag_dir), 'record_all': self.record_all,
                'compression': self.record_compression}}
            if self.provenance is not None:
                provenance_file = os.path.join(self.run_dir, 'provenance.json')
                with open(provenance_file, 'w', encoding='utf-8') as stream:
                    json.dump(self.provenance, stream, indent=1)
                params['/recorder']['ros__parameters']['provenance_file'] = provenance_file
        with open(params_file, 'w', encoding='utf-8') as stream:
            yaml.dump(params, stream, Dumper=ParamsDumper)
        self.lock = DomainLock(self.domain_id)
        env = dict(os.environ, ROS_DOMAIN_ID=str(self.lock.domain_id), PYTHONUNBUFFERED='1')
        # Plugins (controller.type, detector.type) import in the nodes from where they do here.
        paths = [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p]
        roots = [r for r in import_roots((sc.controller.type, sc.detector.type))
                 if r not in paths]
        if roots:
            env['PYTHONPATH'] = os.pathsep.join(roots + paths)
        if self.discovery_range:
            env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = self.discovery_range
        if self.peers:
            env['ROS_STATIC_PEERS'] = ';'.join(self.peers)
        set_dds_profile(env, self.nodes is not None and self.dds_profile or None)
        self.env = env
        self.started = time.monotonic()
        # SCHED_BATCH buys throughput with wake-up latency: lockstep only.
        batch = sc.distributed.cpu_scheduling == 'batch' and sc.distributed.timing == 'lockstep'
        for label, nodes in groups:
            log_path = os.path.join(self.log_dir, f'{label}.log')
            # Kernels built ahead of time everywhere (quav_core.jit); without them, numba
            # (~120 MB a process) only in the simulator's, which integrates the whole fleet,
            # and one agent's maths interpreted elsewhere. QUAV_JIT as the user set it wins.
            child_env = dict(env, QUAV_JIT=self.jit or (
                '1' if names.SIMULATOR_NODE in nodes else 'aot'), **{START_GATE: '1'})
            with open(log_path, 'wb') as log:
                proc = subprocess.Popen(
                    [sys.executable, '-m', 'quav_sim.ros.node_host_node', *nodes,
                     '--ros-args', '--params-file', params_file],
                    stdin=subprocess.PIPE, stdout=log, stderr=subprocess.STDOUT, env=child_env,
                    preexec_fn=functools.partial(_child_setup, batch=batch))
            self.children.append(Child(label, nodes, proc, log_path))
        # The processes import while the domain is probed; they join it once it is free.
        try:
            self._check_domain_free(env, should_stop)
            request = should_stop()
            if request:
                raise StartInterrupted(request)
        except QuavError:
            for child in self.children:
                child.open_gate(go=False)      # each ends without having joined the domain
            self.children.clear()
            self.lock.release()
            raise
        for child in self.children:
            child.open_gate(go=True)

    def _check_domain_free(self, env: dict,
                           should_stop: Callable[[], str | None] = lambda: None) -> None:
        """Refuse (QuavError) when nodes of another run of this system are on the domain:
        two runs under the same names would take each other's messages. The probe's answer is
        its first line; its ROS teardown is not waited for (it may hang on a loaded host), and
        a stop requested meanwhile (``should_stop``) ends the probe and the start at once."""
        # Spread over hosts, the other hosts' nodes may show first: watch the whole time.
        whole = ['4', '--whole-wait'] if self.nodes is not None else []
        found = probe_domain(env, whole, should_stop)
        if self.nodes is not None:
            # Spread over hosts: the other hosts' nodes of this scenario belong here (which
            # run they are of, the run id tells once the run starts); nodes under this
            # host's names, or not of this scenario, do not.
            everything = process_groups(self.layout, self.scenario.agent_names, True)
            ours = set(node_fqns([n for _, nodes in self.groups for n in nodes]))
            others = set(node_fqns([n for _, nodes in everything for n in nodes])) - ours
            found = [fqn for fqn in found if fqn not in others]
        if not found:
            return
        free = DomainLock()
        suggestion = free.domain_id
        free.release()
        shown = ', '.join(found[:6]) + (f' and {len(found) - 6} more' if len(found) > 6 else '')
        raise QuavError(f'--domain-id: ROS_DOMAIN_ID={self.lock.domain_id} already has nodes '
                        f'of another run ({shown}); a second run there would take its '
                        f'messages: choose a free domain, e.g. --domain-id {suggestion}')

    @property
    def simulator(self) -> Child:
        """The process hosting the simulator."""
        return next(c for c in self.children if 'simulator' in c.nodes)

    @property
    def owns_run(self) -> bool:
        """True on the host of the simulator (every host when the run is not spread)."""
        return any(names.SIMULATOR_NODE in nodes for _, nodes in self.groups)

    def remote_parts(self) -> list[str]:
        """Trace parts (directory names) of the agents' nodes on other hosts."""
        here = {n for c in self.children for n in c.nodes}
        return [f'{a}__{kind}' for a in self.scenario.agent_names
                for kind in (names.CONTROLLER_NODE, names.DETECTOR_NODE)
                if f'{a}/{kind}' not in here]

    def receive_remote_parts(self) -> list[str]:
        """On the simulator's host of a run spread over hosts: take the other hosts' trace
        parts (quav_sim.ros.part_transfer) into the trace directory; the parts not received."""
        wanted = self.remote_parts()
        if not wanted:
            return []
        failed = self.failure is not None or self.interrupted is not None
        patience = FAILED_RUN_PATIENCE_S if failed else RECEIVE_PATIENCE_S
        sys.stderr.write(f'run_formation.py: receiving the trace parts of {len(wanted)} nodes '
                         f'on other hosts (giving up after {patience:g} s without data)\n')
        try:
            done = subprocess.run(
                [sys.executable, '-m', 'quav_sim.ros.part_transfer', 'receive', self.run_id,
                 self.trace_dir, str(patience), *wanted], capture_output=True, text=True,
                env=self.env, stdin=subprocess.DEVNULL, timeout=patience + 600,
                preexec_fn=_child_setup)
            self._log_transfer('receive', done)
            missing = json.loads(done.stdout) if done.returncode == 0 else wanted
        except (subprocess.TimeoutExpired, ValueError):
            missing = wanted
        if missing:
            sys.stderr.write(f'run_formation.py: no trace part from {", ".join(missing)}: '
                             'their fields stay zero in the trace\n')
        return missing

    def _log_transfer(self, what: str, done: subprocess.CompletedProcess) -> None:
        """Keep the output of a part transfer that failed in ``logs/part_transfer_<what>.log``
        (a stuck one prints its stacks there)."""
        if done.returncode != 0:
            path = os.path.join(self.log_dir, f'part_transfer_{what}.log')
            with open(path, 'w', encoding='utf-8') as log:
                log.write(f'exit code {done.returncode}\n{done.stdout or ""}{done.stderr or ""}')

    def _dead(self, keep=lambda c: True) -> list[Child]:
        """The children (those ``keep`` says) that ended with an error and end the run: with
        on_agent_loss continue, a process of agents' nodes only does not (the simulator loses
        its agents after lockstep_timeout_s); said once on stderr."""
        dead = [c for c in self.children if c.proc.poll() not in (None, 0) and keep(c)
                and c.label not in self.agent_processes_lost]
        if self.scenario.distributed.on_agent_loss != 'continue':
            return dead
        for c in (c for c in dead if c.hosts_agents_only):
            self.agent_processes_lost[c.label] = what = c.failure(' before the run ended')
            sys.stderr.write(f'run_formation.py: {what}; the run goes on without its agents '
                             '(on_agent_loss continue)\n')
        return [c for c in dead if not c.hosts_agents_only]

    def _lost_simulator(self, child: Child) -> bool:
        """True when ``child`` ended because its nodes lost the simulator (their meta)."""
        for spec in child.nodes:
            try:
                meta = RawTrace(os.path.join(self.trace_dir, spec.replace('/', '__'))).meta
            except (OSError, ValueError):
                continue
            if meta and meta.get('simulator_lost'):
                return True
        return False

    def member_progress(self) -> tuple[float, float] | None:
        """On a host without the simulator: (sim time [s] this host's nodes have written to
        their trace parts, by whole chunks; wall time since they started stepping [s])."""
        rows = []
        for c in self.children:
            for spec in c.nodes:
                try:
                    rows.append(RawTrace(os.path.join(self.trace_dir,
                                                      spec.replace('/', '__'))).rows)
                except (OSError, ValueError):
                    return None
        done = min(rows, default=0)
        if done == 0:
            return None
        now = time.monotonic()
        if self.member_stepping_since is None:
            self.member_stepping_since = now
        return done * self.scenario.timing.control_period_s, now - self.member_stepping_since

    def wait_as_member(self, should_stop: Callable[[], str | None] = lambda: None,
                       on_progress: Callable[[float, float], None] | None = None
                       ) -> tuple[int, str]:
        """On a host without the simulator: run this host's nodes until the run ends, send
        their trace parts to the simulator's host, and return (exit code, what happened):
        the run's own status (0 complete, 3 diverged, 1 failed or the simulator lost)."""
        while True:
            request = should_stop()
            if request:
                self.interrupted = request
                self.stop()
                return SIGNAL_EXIT_CODE.get(signal.Signals[request], 1), f'stopped by {request}'
            if all(c.proc.poll() is not None for c in self.children):
                break
            dead = self._dead(lambda c: not self._lost_simulator(c))
            if dead:
                self.failure = dead[0].failure()
                break
            if on_progress is not None:
                prog = self.member_progress()
                if prog is not None:
                    on_progress(*prog)
            self._sample_rss()
            time.sleep(0.1)
        self.stop()
        parts = sorted(f for f in os.listdir(self.trace_dir)
                       if os.path.isdir(os.path.join(self.trace_dir, f)))
        metas = [RawTrace(os.path.join(self.trace_dir, f)).meta or {} for f in parts]
        lost = next((m['simulator_lost'] for m in metas if m.get('simulator_lost')), None)
        statuses = [m['run_status'] for m in metas if m.get('run_status')]
        status = next((st for st in statuses if st.get('message') in ('complete', 'diverged',
                                                                     'failed')), None)
        if parts:
            ack_wait = FAILED_RUN_PATIENCE_S if lost or self.failure else SEND_ACK_WAIT_S
            sent = subprocess.run(
                [sys.executable, '-m', 'quav_sim.ros.part_transfer', 'send', self.run_id,
                 f'{os.uname().nodename}-{os.getpid()}', self.trace_dir, str(ack_wait), *parts],
                env=self.env, stdin=subprocess.DEVNULL, capture_output=True, text=True,
                preexec_fn=_child_setup)
            self._log_transfer('send', sent)
        if self.failure:
            return 1, self.failure
        if lost:
            return 1, lost
        if status is None:
            return 1, 'the run ended without a final run status'
        steps = f'{status.get("steps_done")} of {status.get("steps")} steps'
        if status['message'] == 'complete':
            return 0, f'run {self.run_id} complete ({steps})'
        what = status.get('what', '')
        if status['message'] == 'diverged':
            return 3, f'run {self.run_id} diverged ({steps}): {what}'
        return 1, f'run {self.run_id} failed ({steps}): {what}'

    def progress(self) -> tuple[float, float] | None:
        """(sim time [s], wall time of the stepping [s]) from the simulator, once running."""
        try:
            with open(self.progress_file, encoding='utf-8') as stream:
                sim_s, wall_s = stream.read().split()
            return float(sim_s), float(wall_s)
        except (OSError, ValueError):
            return None

    def wait(self, on_progress: Callable[[float, float], None] | None = None,
             should_stop: Callable[[], str | None] = lambda: None) -> None:
        """Watch the children until the run ends; stop everything on trouble or request."""
        sim = self.simulator
        while True:
            request = should_stop()
            if request:
                self.interrupted = request
                break
            if sim.proc.poll() is not None:
                if sim.proc.returncode not in (0, 1, 3):
                    self.noticed_monotonic_s = time.monotonic()
                break
            if self._hung_in_teardown(sim):
                break
            dead = self._dead(lambda c: c is not sim)
            if dead:
                self.failure = dead[0].failure(' before the run ended')
                self.noticed_monotonic_s = time.monotonic()
                sys.stderr.write(f'run_formation.py: {self.failure}; stopping the rest\n')
                break
            if on_progress is not None:
                prog = self.progress()
                if prog is not None:
                    on_progress(*prog)
            self._sample_rss()
            time.sleep(0.05)
        if self.failure is None and self.interrupted is None:
            # The simulator is done: the others finish on the run status by themselves.
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline and any(c.proc.poll() is None
                                                      for c in self.children):
                time.sleep(0.05)
        self.stop()
        if on_progress is not None:
            prog = self.progress()
            if prog is not None:
                on_progress(*prog)
        if (self.failure is None and self.interrupted is None and sim.proc.returncode not in (0, 3)
                and sim.label not in self.teardown_killed):
            line = sim.last_log_line()
            self.failure = f'the simulator {sim.describe_exit()}' + (f': {line}' if line else '')

    def _hung_in_teardown(self, child: Child) -> bool:
        """processes.hung_in_teardown, the killed one remembered."""
        if not hung_in_teardown(child, self.trace_dir, TEARDOWN_S):
            return False
        self.teardown_killed.add(child.label)
        return True

    def _sample_rss(self) -> None:
        """Every half second: the RSS of every live process of the run, summed (Linux)."""
        now = time.monotonic()
        if now - getattr(self, '_rss_sampled_at', 0.0) < 0.5:
            return
        self._rss_sampled_at = now
        self.rss_peak_mb = max(self.rss_peak_mb, rss_total_mb(
            [os.getpid()] + [c.proc.pid for c in self.children if c.proc.poll() is None]))

    def stop(self) -> None:
        """SIGINT every live child, SIGKILL what is left after the grace period."""
        live = [c for c in self.children if c.proc.poll() is None]
        for c in live:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(c.proc.pid, signal.SIGINT)
        deadline = time.monotonic() + GRACE_S
        while time.monotonic() < deadline and any(c.proc.poll() is None for c in live):
            time.sleep(0.02)
        for c in live:
            if c.proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(c.proc.pid, signal.SIGKILL)
                c.proc.wait()
                sys.stderr.write(f'run_formation.py: process {c.label} did not stop within '
                                 f'{GRACE_S:.0f} s of SIGINT and was killed; its log: '
                                 f'{c.log_path}\n')
            elif c.proc.returncode not in CLEAN_STOP_CODES:
                # A clean-up that failed (an error while closing the bag, say) is not silent.
                line = c.last_log_line()
                sys.stderr.write(f'run_formation.py: process {c.label} {c.describe_exit()} while '
                                 f'stopping' + (f': {line}' if line else '') + '\n')
        self.lock.release()

    def process_stats(self) -> list[dict]:
        """CPU time, peak RSS and message counts of every node process that finished (from
        its ``process-<pid>.json``), labelled, then the launcher's own as ``launcher``."""
        labels = {c.proc.pid: c.label for c in self.children}
        stats = []
        for fname in sorted(os.listdir(self.trace_dir)):
            if fname.startswith('process-') and fname.endswith('.json'):
                with open(os.path.join(self.trace_dir, fname), encoding='utf-8') as stream:
                    entry = json.load(stream)
                entry['label'] = labels.get(entry['pid'], str(entry['pid']))
                stats.append(entry)
        usage = resource.getrusage(resource.RUSAGE_SELF)
        stats.append({'label': 'launcher', 'pid': os.getpid(), 'nodes': [],
                      'cpu_user_s': usage.ru_utime, 'cpu_system_s': usage.ru_stime,
                      'max_rss_mb': usage.ru_maxrss / 1024.0,
                      'kernel_backend': jit.backend()})
        return stats

    def collect(self, controller: str, windows=DEFAULT_WINDOWS_S, trace_every: int = 1,
                trace_sink: Sink | None = None, keep_trace: bool = True) -> RunResult:
        """Merge the nodes' trace parts, chunk by chunk, into the rows of the in-process
        engine's layout (quav_core.trace_layout): the summary's metrics are computed online,
        every ``trace_every``-th row goes to ``trace_sink`` and, with ``keep_trace``, into the
        result's ``trace``. Memory does not grow with the run's length."""
        sc = self.scenario
        merged = merge_trace_parts(sc, self.trace_dir, windows, trace_every, trace_sink,
                                   keep_trace)
        parts, agent_parts, sim = merged.parts, merged.agent_parts, merged.simulator
        steps, summary, memory, missing = (merged.steps, merged.summary, merged.memory,
                                           merged.missing)
        period = sc.timing.control_period_s
        diverged = None
        for (i, role), part in agent_parts.items():
            info = (part.meta or {}).get('diverged')
            if info is not None:
                diverged = DivergenceError(info['agent'], info['t_s'], info['what'])
        sim_meta = (sim.meta or {}) if sim is not None else {}
        if sim_meta.get('phase') == 'diverged' and diverged is None:
            info = sim_meta['failure']
            diverged = DivergenceError(info['agent'], float(info['diverged_t_s']), info['what'])
        if sim_meta.get('phase') == 'failed' and self.failure is None:
            self.failure = (sim_meta.get('failure') or {}).get('what', 'the simulator failed')
        wall = float(sim_meta['wall_s']) if 'wall_s' in sim_meta else (
            time.monotonic() - self.started)
        stats = self.process_stats()
        sim_stats = [p for p in stats if names.node_fqn(None, names.SIMULATOR_NODE) in
                     p.get('nodes', ())]
        # Messages the nodes refused (another run on the domain, a stray publisher), per node.
        rejected = {name: part.meta['rejected'] for name, part in sorted(parts.items())
                    if part.meta and part.meta.get('rejected')}
        extra = {'layout': self.layout, 'domain_id': self.lock.domain_id,
                 'run_id': self.run_id, 'rejected_messages': rejected,
                 'nodes_here': None if self.nodes is None else [
                     fqn for c in self.children for fqn in node_fqns(c.nodes)],
                 'processes': len(self.children),
                 # The simulator's kernels (every process's are in process_stats).
                 'kernel_backend': sim_stats[0].get('kernel_backend') if sim_stats else None,
                 'process_stats': stats,
                 'rss_total_peak_mb': self.rss_peak_mb,
                 'total_wall_s': time.monotonic() - self.started,
                 'missing_trace_parts': missing, 'failure': self.failure,
                 'failure_noticed_monotonic_s': self.noticed_monotonic_s,
                 'interrupted': self.interrupted, **summary_extra(sc, summary)}
        if self.agent_processes_lost:
            extra['lost_processes'] = dict(self.agent_processes_lost)
        extra['timing'] = sim_meta.get('timing', sc.distributed.timing)
        if extra['timing'] == 'realtime' and sim is not None:
            extra['realtime'] = realtime_block(sc, sim, agent_parts)
        if sim is not None and steps > 1:
            step_wall = sim.read(trace_layout.STEP_WALL, 1, steps)
            extra['step_wall_p50_ms'] = float(np.percentile(step_wall, 50) * 1e3)
            extra['step_wall_p99_ms'] = float(np.percentile(step_wall, 99) * 1e3)
        return RunResult(scenario=sc, controller=controller, steps_done=steps,
                         agents=summary.result(steps * period), wall_s=wall,
                         trace=None if memory is None else memory.arrays(),
                         diverged=diverged, mode='distributed', extra=extra)
