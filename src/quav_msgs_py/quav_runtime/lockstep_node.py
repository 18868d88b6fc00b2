"""What every node of the lockstep system shares: parameters, readiness, run status, trace file.

A node declares ``scenario_file`` (the resolved scenario YAML every node and the in-process
engine read) and ``trace_dir`` (where it streams its part of the run's trace in chunks).
It announces itself on ``/quav_sim/ready`` once all its endpoints have matched their peers,
and it finishes when the simulator's latched ``/quav_sim/run_status`` says the run is over and
the node has processed every step of it.
"""

from contextlib import ExitStack
import gc
import json
import os
import resource
import time

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor, ParameterType, SetParametersResult
import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from std_msgs.msg import String
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

from quav_msgs_py import names
from quav_core.config import load_scenario, resolve_delay, Scenario
from quav_msgs_py.cdr_codec import CdrError
from quav_msgs_py.converters import (decode_state, lost_agents_of, status, status_values,
                                     step_of_ns, time_of_ns)
from quav_core import jit
from quav_core.errors import QuavError
from quav_core.trace_store import ChunkBuffer, RawTraceWriter
from quav_runtime.intra_process import info_callback, process_bus
from quav_runtime.interrupts import caused_by_interrupt, EXIT_CODE as SIGNAL_EXIT_CODE, StopRequests
from quav_msgs_py.qos import LATCHED_QOS, TELEMETRY_QOS
from quav_msgs_py.topics import recorded_topic_names

RUN_OVER = ('complete', 'diverged', 'failed')
# How long a process that ends waits for its readers to acknowledge its last samples [s]:
# after a run it finished, long (a recorder on a loaded host may receive a second or more
# behind: its samples would be lost with the writer); when stopped or failed, briefly.
LAST_MESSAGES_WAIT_S = 10.0
LAST_MESSAGES_WAIT_STOPPED_S = 1.0
# The longest the spin loop runs handed-over samples before it looks at its timers again [s].
HANDOFF_BUDGET_S = 0.005


def recorder_max_lag_steps(scenario: Scenario) -> int:
    """How far [control steps] the recorder's progress may fall behind the step being run
    before the simulator waits for it: a detector's bound, plus the spacing of the samples the
    recorder always gets (its progress is the newest stamp it has taken: with everything taken
    it lags by up to that spacing)."""
    dt, dist = scenario.timing.control_period_s, scenario.distributed
    spacing = max(1, min(int(round(dist.telemetry_period_s / dt)),
                         int(round(dist.clock_period_s / dt))))
    return dist.detector_max_lag_steps + spacing


def recorder_history_depth(scenario: Scenario) -> int:
    """Depth of the recorder's readers: every sample (one a step at most per topic) that can
    arrive between two of its takes while it lags the most it may, from a writer that lags the
    most it may (a detector), with a margin."""
    return recorder_max_lag_steps(scenario) + scenario.distributed.detector_max_lag_steps + 100


def ready_text(fqn: str, run_id: str) -> str:
    """The /quav_sim/ready message of a node: its fully qualified name and its run."""
    return f'{fqn} {run_id}' if run_id else fqn


def parse_ready(text: str) -> tuple[str, str]:
    """(fqn, run id) of a /quav_sim/ready message."""
    fqn, _, run_id = text.partition(' ')
    return fqn, run_id


def sequence_of(info) -> int | None:
    """The DDS sequence number of a received sample (rclpy message info), if known."""
    if isinstance(info, dict):
        return info.get('publication_sequence_number')
    return None


class Rejections:
    """Messages a node refused, counted per kind; each kind is logged once at WARN and the
    counts go to ``/diagnostics``."""

    def __init__(self, node: 'LockstepNode'):
        self.node = node
        self.counts: dict[str, int] = {}
        self.dirty = False

    def reject(self, kind: str, detail: str) -> None:
        """Count one rejected message of ``kind``."""
        first = kind not in self.counts
        self.counts[kind] = self.counts.get(kind, 0) + 1
        self.dirty = True
        if first:
            self.node.get_logger().warn(f'rejected a message ({kind}): {detail}; further '
                                        f'{kind} rejections are counted on /diagnostics')


class LockstepNode(Node):
    """Base of the simulator, controller and detector nodes."""

    def __init__(self, node_name: str, namespace: str | None = None, **kwargs):
        super().__init__(node_name, namespace=namespace, **kwargs)
        self.declare_parameter('scenario_file', '', ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING,
            description='path of the scenario YAML (config/paper.yaml or a resolved copy)'))
        self.declare_parameter('trace_dir', '', ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING,
            description="directory for this node's trace part, written in chunks as the run goes; '' = none"))
        self.declare_parameter('run_id', '', ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING,
            description="the run this node belongs to (set by the launcher); another run's "
            "status and readiness on the same names are rejected and counted"))
        self.run_id = self.get_parameter('run_id').value
        self.finished = False
        self.exit_code = 0
        # Every parameter is read once, while the node is built (fix_parameters ends that):
        # a change during the run is refused with the reason, never half applied.
        self._parameters_fixed = False
        self.add_on_set_parameters_callback(self._refuse_parameter_changes)
        # Poll this long after a message before blocking (distributed.busy_wait_s, set by
        # load_scenario); nodes off the lockstep's critical path set it back to 0.
        self.busy_wait_s = 0.0
        # Nodes off the critical path take their messages in batches this far apart [s] when
        # no node of their process needs to answer at once (0: answer at once).
        self.batch_period_s = 0.0
        # Off the critical path (detectors, recorder): in a process with a node on it, this
        # node's subscriptions never wake the process; they are drained at every wake-up.
        self.off_critical_path = False
        # Subscriptions whose messages are needed only with another one (a neighbour's errors
        # with the next state): they wake the process only while ``needs_quiet()`` says the
        # node is stuck waiting for them, and are drained at every wake-up.
        self.quiet_subscriptions: list[Subscription] = []
        self.run_status: dict[str, str] | None = None
        self.simulator_lost: str | None = None
        self.heard_simulator_s = 0.0    # when a message of the simulator last came (monotonic)
        # After the run's end: the step this node had reached, and since when (monotonic).
        self._over_progress: tuple[int | None, float] | None = None
        self._expected: list[tuple[object, int, str]] = []
        # What the run's recorder records (quav_msgs_py.topics.RECORD_MODES), once known: the
        # simulator's parameter, the recorder's own; the other nodes learn it from the run
        # status. Every writer of a recorded topic waits for the recorder before readiness,
        # so that the bag holds every sample from step 0 on.
        self.record_mode: str | None = None
        self._agent_names: tuple[str, ...] = ()
        # Drain this node's subscriptions once more after the loop (the recorder: samples
        # received but not yet taken when the run's last writer left).
        self.drain_at_end = False
        self._ready_pub = self.create_publisher(String, names.READY, LATCHED_QOS)
        self._ready_sent = False
        self._ready_timer = self.create_timer(0.02, self._check_ready)
        self.rejections = Rejections(self)
        self.last_stamp_ns = 0          # sim time of the latest step this node handled [ns]
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS,
                                                     TELEMETRY_QOS)
        self._rejection_timer = self.create_timer(0.5, self.publish_rejections)

    def create_handoff_publisher(self, msg_type, topic: str, qos):
        """A publisher whose samples reach the subscriptions of this process in process
        (quav_runtime.intra_process), and DDS while a reader outside the process matches."""
        publisher = self.create_publisher(msg_type, topic, qos)
        return process_bus().publisher(self, publisher, self.resolve_topic_name(topic))

    def create_handoff_subscription(self, msg_type, topic: str, callback, qos, raw: bool = True
                                    ) -> Subscription:
        """A subscription that takes the samples of this process's hand-off publishers in
        process and shares one DDS delivery with the other nodes of the process."""
        subscription = self.create_subscription(msg_type, topic, callback, qos, raw=raw)
        process_bus().subscription(self, subscription, self.resolve_topic_name(topic))
        return subscription

    def fix_parameters(self) -> None:
        """From now on refuse every parameter change (the node is built and running)."""
        self._parameters_fixed = True

    def _refuse_parameter_changes(self, parameters) -> SetParametersResult:
        if not self._parameters_fixed:
            return SetParametersResult(successful=True)
        names_ = ', '.join(p.name for p in parameters)
        return SetParametersResult(
            successful=False,
            reason=f'{names_}: read once when the node starts and fixed for the run; start a '
                   'new run with the new value (run_formation.py --set, or --ros-args -p)')

    def needs_quiet(self) -> bool:
        """True while the node cannot go on without a message of ``quiet_subscriptions``."""
        return False

    def wake_at_ns(self) -> int | None:
        """When (``time.monotonic_ns``) the spin loop must call ``on_wake`` next, or None: a
        node on the wall clock (the real-time simulator) is paced by its loop, not by a timer."""
        return None

    def on_wake(self, now_ns: int) -> None:
        """Hook: the time ``wake_at_ns`` asked for has come (``now_ns``, monotonic)."""

    def publish_rejections(self) -> None:
        """Publish the rejection counts on /diagnostics when they changed."""
        if not self.rejections.dirty:
            return
        self.rejections.dirty = False
        fqn = self.get_fully_qualified_name()
        array = DiagnosticArray()
        array.header.stamp = time_of_ns(self.last_stamp_ns)
        array.status = [status(f'{fqn}: rejected messages', DiagnosticStatus.WARN,
                               f'{sum(self.rejections.counts.values())} messages rejected', fqn,
                               dict(self.rejections.counts))]
        self.diagnostics_pub.publish(array)

    def in_sequence(self, info, step: int) -> bool:
        """True when a control-loop sample stamped ``step`` is its writer's (step + 1)-th.

        Every control-loop writer (simulator states, controller errors and commands) writes
        exactly one sample per step, so the genuine sample of step k carries DDS sequence
        number k + 1; a sample from any other writer on the topic does not.
        """
        seq = sequence_of(info)
        return seq is None or seq == step + 1

    # -- parameters and scenario ---------------------------------------------------------------

    def load_scenario(self) -> Scenario:
        """Load and validate the scenario named by the ``scenario_file`` parameter."""
        path = self.get_parameter('scenario_file').value
        if not path:
            raise QuavError(f'{self.get_fully_qualified_name()}: parameter scenario_file is '
                            'not set')
        scenario = resolve_delay(load_scenario(path), distributed=True)
        self._agent_names = scenario.agent_names
        self._diagnosis = scenario.detector.diagnosis.enabled
        self._agent_loss = scenario.distributed.on_agent_loss == 'continue'
        self.busy_wait_s = scenario.distributed.busy_wait_s
        dist = scenario.distributed
        self.scenario_timing = dist.timing
        self.realtime_priority = dist.realtime_priority
        # The simulator fails a step that waits lockstep_timeout_s and says so at once: a
        # node that hears nothing from it for twice that (its link down, its host gone) has
        # lost it. Before the run starts, the simulator may wait startup_timeout_s for the
        # nodes of other hosts.
        self.simulator_lost_after_s = 2.0 * dist.lockstep_timeout_s + 2.0
        self.simulator_absent_after_s = dist.startup_timeout_s + self.simulator_lost_after_s
        return scenario

    def agent_name(self, scenario: Scenario) -> str:
        """The agent this node serves: the ``agent`` parameter, else its namespace; it must
        be one of the scenario's agents."""
        self.declare_parameter('agent', '', ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING,
            description="agent name (default: the node's namespace, e.g. quav1)"))
        agent = self.get_parameter('agent').value or self.get_namespace().strip('/')
        if not agent:
            raise QuavError(f'{self.get_fully_qualified_name()}: no agent: set the agent '
                            'parameter or start the node in the agent namespace')
        if agent not in scenario.agent_names:
            raise QuavError(f'{self.get_fully_qualified_name()}: agent {agent!r} is not in '
                            'the scenario (' + ', '.join(scenario.agent_names) + ')')
        return agent

    # -- readiness -----------------------------------------------------------------------------

    def expect_peers(self, endpoint, count: int, what: str) -> None:
        """Before announcing readiness, wait until ``endpoint`` has ``count`` matched peers."""
        self._expected.append((endpoint, count, what))

    def _matched(self, endpoint) -> int:
        if hasattr(endpoint, 'get_subscription_count'):
            return endpoint.get_subscription_count()
        return endpoint.get_publisher_count()

    def missing_peers(self) -> list[str]:
        """Descriptions of the endpoints still short of peers (the recorder counted among the
        subscribers of every recorded topic)."""
        if self.record_mode is None:
            if getattr(self, '_status_sub', None) is not None:
                return [f'{names.RUN_STATUS} (whether the run records)']
            self.record_mode = ''         # a node that does not follow the run: no recorder
        recorded = recorded_topic_names(self._agent_names, self.record_mode,
                                        getattr(self, '_diagnosis', False),
                                        getattr(self, '_agent_loss', False))
        required, covered = [], set()
        for endpoint, count, what in self._expected:
            publisher = getattr(endpoint, 'publisher', endpoint)    # a hand-off publisher's
            if hasattr(endpoint, 'get_subscription_count') and publisher.topic_name in recorded:
                count, what = count + 1, f'{what} and the recorder'
                covered.add(id(publisher))
            required.append((endpoint, count, what))
        for publisher in self.publishers:
            if id(publisher) not in covered and publisher.topic_name in recorded:
                required.append((publisher, 1, f'{publisher.topic_name} recorder'))
        return [f'{what} ({self._matched(e)}/{n})' for e, n, what in required
                if self._matched(e) < n]

    def _check_ready(self) -> None:
        if self._ready_sent or self.missing_peers():
            return
        self._ready_pub.publish(String(data=ready_text(self.get_fully_qualified_name(),
                                                       self.run_id)))
        self._ready_sent = True
        self._ready_timer.cancel()

    # -- run status ----------------------------------------------------------------------------

    def follow_run_status(self, watch_simulator: bool = False) -> None:
        """Subscribe to the simulator's run status (non-simulator nodes); with
        ``watch_simulator`` (nodes that take every state) the node also ends, with exit code 1,
        when the simulator is lost (``simulator_lost``)."""
        self._status_sub = self.create_subscription(
            DiagnosticStatus, names.RUN_STATUS, self._on_run_status, LATCHED_QOS)
        if watch_simulator:
            self.heard_simulator_s = self._created_s = time.monotonic()
            self._lost_timer = self.create_timer(0.5, self._watch_simulator)

    def follow_losses(self, on_neighbour_lost=None) -> None:
        """Follow the agents the simulator announces lost on the latched /formation/lost
        (distributed.on_agent_loss continue; entries: ``lost_agents_of``): this node's own
        agent (``self.agent``) lost, the node finishes (no state comes any more); another,
        ``on_neighbour_lost(entry)`` once per agent."""
        self._lost_heard: set[str] = set()

        def heard(msg) -> None:
            for entry in lost_agents_of(msg):
                if entry['agent'] in self._lost_heard:
                    continue
                self._lost_heard.add(entry['agent'])
                if entry['agent'] == self.agent:
                    self.get_logger().warning(f'{self.agent} lost: {entry["why"]}; stopping')
                    self.finished = True
                elif on_neighbour_lost is not None:
                    on_neighbour_lost(entry)
        self.create_subscription(DiagnosticArray, names.FORMATION_LOST, heard, LATCHED_QOS)

    def _watch_simulator(self) -> None:
        if self.finished:
            self._lost_timer.cancel()
            return
        now = time.monotonic()
        phase = (self.run_status or {}).get('message')
        if phase == 'running':
            silent, limit = now - self.heard_simulator_s, self.simulator_lost_after_s
            what = f'nothing from {names.node_fqn(None, names.SIMULATOR_NODE)} for {silent:.0f} s'
        elif phase == 'paused':
            # A paused run waits for its user (quav_sim.ros.start_request) as long as its
            # simulator is there: its latched status has a writer.
            if self._status_sub.get_publisher_count() > 0:
                self.heard_simulator_s = now
            silent, limit = now - self.heard_simulator_s, self.simulator_lost_after_s
            what = (f'{names.node_fqn(None, names.SIMULATOR_NODE)} gone from the paused run '
                    f'for {silent:.0f} s')
        elif phase is None or phase == 'waiting':
            silent, limit = now - self._created_s, self.simulator_absent_after_s
            what = (f'no {names.node_fqn(None, names.SIMULATOR_NODE)} of run '
                    f'{self.run_id or "(unnamed)"} started within {silent:.0f} s')
        elif phase in RUN_OVER:
            # The run is over and this node still waits for some of its steps: it goes on
            # while they come, and gives up, saying so, when none has for as long.
            step = self.steps_done_here()
            if step is None:
                return
            if self._over_progress is None or self._over_progress[0] != step:
                self._over_progress = (step, now)
                return
            silent, limit = now - self._over_progress[1], self.simulator_lost_after_s
            what = (f'the run ended after {self.run_status.get("steps_done")} steps, this '
                    f'node has done {step} and none more for {silent:.0f} s')
        else:
            return
        if silent > limit:
            self.simulator_lost = f'lost the simulator: {what}'
            self.get_logger().error(self.simulator_lost)
            self.exit_code = 1
            self.finished = True
            self._lost_timer.cancel()

    def _on_run_status(self, msg: DiagnosticStatus) -> None:
        values = status_values(msg)
        if not self.same_run(values.get('run_id', '')):
            # Another run's simulator under our names (a second run on this domain): its
            # end must not end this run.
            self.rejections.reject('intruder_run_status', f'run status {msg.message!r} of run '
                                   f'{values.get("run_id") or "(unnamed)"}, not {self.run_id}')
            return
        self.run_status = values
        self.run_status['message'] = msg.message
        if self.record_mode is None:
            self.record_mode = values.get('record', '')
        self.heard_simulator_s = time.monotonic()
        self.check_finished()

    def same_run(self, run_id: str) -> bool:
        """True for a message of this node's run (or when the run is not named)."""
        return not self.run_id or run_id == self.run_id

    def steps_in_run(self) -> int | None:
        """Steps of the run once it is over, else None."""
        if self.run_status is None or self.run_status['message'] not in RUN_OVER:
            return None
        return int(self.run_status['steps_done'])

    def run_ended_well(self) -> bool:
        """True once the run is complete or diverged (every node alive to its end), not when
        it failed or is still going."""
        phase = (self.run_status or {}).get('message') or getattr(self, 'phase', None)
        return phase in ('complete', 'diverged')

    def caught_up(self, next_step: int) -> bool:
        """True once the run is over and this node has processed every step of it.

        After a complete or diverged run every step the simulator recorded has reached this
        node, so it waits for them; after a failed run (a node stopped answering) it stops at
        once.
        """
        steps = self.steps_in_run()
        if steps is None:
            return False
        return next_step >= steps or self.run_status['message'] == 'failed'

    def check_finished(self) -> None:
        """Hook: subclasses finish once they have processed ``steps_in_run()`` steps."""

    def steps_done_here(self) -> int | None:
        """Hook: the steps this node has processed (what it waits for after the run's
        end)."""
        return None

    def on_shutdown(self) -> None:
        """Hook: called once before the node is destroyed (write the trace part here)."""

    # -- trace ---------------------------------------------------------------------------------

    def open_trace(self, shapes) -> ChunkBuffer:
        """A chunk buffer of this node's trace rows (quav_core.trace_layout), streamed as the
        run goes to ``<trace_dir>/<fqn>/`` (quav_core.trace_store); rows are dropped when no
        trace_dir is set."""
        trace_dir = self.get_parameter('trace_dir').value
        self._trace_writer = None
        sinks = []
        if trace_dir:
            stem = self.get_fully_qualified_name().strip('/').replace('/', '__')
            self._trace_writer = RawTraceWriter(os.path.join(trace_dir, stem), shapes)
            sinks.append(self._trace_writer)
        self._trace_rows = ChunkBuffer(shapes, sinks)
        return self._trace_rows

    def trace_part_dir(self) -> str | None:
        """The directory of this node's trace part (None without trace_dir, or once
        closed)."""
        writer = getattr(self, '_trace_writer', None)
        return None if writer is None else writer.directory

    def close_trace(self, meta: dict | None = None) -> None:
        """Write the last rows and this node's ``meta.json`` (with the messages it
        rejected, per kind, the last run status it had and, if so, how it lost the simulator:
        what the launcher of a host without the simulator reports)."""
        rows = getattr(self, '_trace_rows', None)
        if rows is None:
            return
        rows.flush()
        if self._trace_writer is not None:
            self._trace_writer.close({**(meta or {}), 'rejected': dict(self.rejections.counts),
                                      'run_status': self.run_status,
                                      'simulator_lost': self.simulator_lost})
            self._trace_writer = None


def checked_state(node: LockstepNode, data: bytes, info, next_step: int, pending: dict,
                  steps: int) -> tuple[int, np.ndarray] | None:
    """(step, state vector) of a serialized ``/<agent>/state`` sample, or None when it must
    not be used.

    Rejected (counted): a malformed sample, a step already handled or already received, a
    step past the run, a sample from a writer other than the simulator, a non-finite state.
    """
    try:
        stamp_ns, state = decode_state(data)
    except CdrError as exc:
        node.rejections.reject('state_malformed', str(exc))
        return None
    k = step_of_ns(stamp_ns, node.period_s)
    if k < next_step or k in pending or k >= steps:
        node.rejections.reject('state_out_of_order', f'state stamped for step {k} (next '
                               f'expected {next_step})')
        return None
    if not node.in_sequence(info, k):
        node.rejections.reject('state_other_publisher', f'state of step {k} from a writer '
                               'other than the simulator')
        return None
    if not np.isfinite(state).all():
        node.rejections.reject('state_non_finite', f'state of step {k} is not finite')
        return None
    node.heard_simulator_s = time.monotonic()
    return k, state


def spin_until_finished(nodes: list[LockstepNode], timeout_s: float = 0.05,
                        busy_wait_s: float = 0.0, batch_period_s: float = 0.0,
                        counts: dict | None = None,
                        stop_requests: StopRequests | None = None) -> int:
    """Spin ``nodes`` until all finish; return their worst exit code.

    A single-threaded loop over one wait set built once (the nodes create every entity in
    their constructors): it waits, then answers every waiting service request (the nodes'
    parameter services), drains every ready subscription and fires every ready timer, calling
    the callbacks directly. Same semantics as SingleThreadedExecutor for these
    nodes (one thread, callbacks in arrival order per subscription), without rebuilding the
    wait set and the callback generators for every single callback.

    The nodes' hand-off publishers and subscriptions (``quav_runtime.intra_process``) exchange
    samples in process: the loop runs the queue of samples handed over on the critical path
    right after the subscriptions that woke it (at most ``HANDOFF_BUDGET_S`` at a time, so
    that timers and services keep their turn), and the deferred one (nodes off the critical
    path) only when nothing urgent waits.

    Fewer wake-ups (each costs the middleware's listener thread, the scheduler and a round of
    this loop): a node's ``quiet_subscriptions`` are left out of the wait while the node does
    not need them (``needs_quiet``), and the subscriptions of nodes ``off_critical_path`` are
    left out while a node on the critical path shares the process and has not finished. Quiet
    subscriptions are drained at every wake-up before the subscriptions that woke the process;
    those off the critical path after the urgent work, so that they never delay it. Nothing
    is lost or reordered within a subscription.

    A node on the wall clock (``wake_at_ns`` not None: the real-time simulator) bounds every
    wait by its next time, and its ``on_wake`` runs once that time has come, after the samples
    that arrived by then were taken.

    For ``busy_wait_s`` after the last message the loop polls (a zero-timeout wait, then
    ``sched_yield`` so that runnable processes go first) instead of blocking: a process that
    blocks is woken by the middleware's listener thread and the scheduler, which costs far
    more here than the poll. After that it blocks for up to ``timeout_s``.

    With ``batch_period_s`` the loop sleeps that long after each round of work, so that the
    messages of several steps are taken in one wake-up (processes off the critical path).

    With ``stop_requests`` (installed by the caller), a SIGINT or SIGTERM ends the loop
    within ``timeout_s`` and the function returns its exit code (130, 143).

    ``counts`` (if given) receives ``wakeups`` (waits that found work), ``polls`` (waits that
    found none), ``messages_taken`` (samples taken from DDS for this process's callbacks),
    ``handed_off`` (samples handed over in process), ``dds_skipped`` (samples of hand-off
    publishers not put on DDS: no reader outside the process), ``dds_renumbered`` (local
    samples that reached a local reader through DDS under a DDS sequence number behind the
    node's) and ``dds_duplicates_dropped`` (DDS copies of samples a node of the process got
    from its primary reader).
    """
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    bus = process_bus()
    readers = bus.link(nodes)
    subs = [s for n in nodes for s in n.subscriptions]
    # Readers whose samples come from the process's primary reader of the topic: their DDS
    # copies are taken off the critical path and dropped.
    duplicate_ids = {sid for sid, r in readers.items() if r.mode == 'secondary'}
    timers = [t for n in nodes for t in n.timers]
    services = [s for n in nodes for s in n.services]
    context = nodes[0].context
    critical = [n for n in nodes if not n.off_critical_path]
    off_path = [n for n in nodes if n.off_critical_path]
    handoff_budget_ns = int(HANDOFF_BUDGET_S * 1e9)
    with ExitStack() as stack:
        for entity in subs + timers + services:
            stack.enter_context(entity.handle)
        stack.enter_context(context.handle)
        wait_set = _rclpy.WaitSet(len(subs), 0, len(timers), 0, len(services), 0,
                                  context.handle)
        timeout_ns = int(timeout_s * 1e9)
        busy_ns = int(busy_wait_s * 1e9)
        wakeups = polls = taken_count = 0
        last_work_ns = time.perf_counter_ns()

        def deliver_to(sub):
            """The function a sample taken from ``sub`` goes to (its callback, after the
            hand-off's checks)."""
            reader = readers.get(id(sub))
            if reader is None or reader.mode == 'plain':
                return info_callback(sub)
            if reader.mode == 'secondary':
                def drop(msg, info):
                    bus.counts['dds_duplicates_dropped'] += 1
                return drop
            if reader.mode == 'local':
                def deliver_local(msg, info):
                    if reader.renumbered:
                        renumbered = reader.renumber(msg, info)
                        if renumbered is not info:
                            bus.counts['dds_renumbered'] += 1
                        info = renumbered
                    reader.call(msg, info)
                return deliver_local
            secondaries = reader.secondaries

            def deliver_primary(msg, info):
                reader.call(msg, info)
                data, obj = (msg, None) if sub.raw else (None, msg)
                for other in secondaries:
                    bus.enqueue(other, other.adapt(data, obj), info)
            return deliver_primary

        # Everything the loop needs per entity, looked up once (handles, pointers, callbacks).
        entry = {s.handle.pointer: (s.handle, s.msg_type, s.raw, deliver_to(s)) for s in subs}
        quiet_ids = {id(s) for n in nodes for s in n.quiet_subscriptions}
        off_path_ids = {id(s) for n in off_path for s in n.subscriptions}
        late_ids = off_path_ids | duplicate_ids
        loud = [s.handle for s in subs if id(s) not in quiet_ids | late_ids]
        quiet = [(n, [s.handle for s in n.quiet_subscriptions if id(s) not in late_ids])
                 for n in nodes if n.quiet_subscriptions]
        off_path_handles = [s.handle for s in subs if id(s) in off_path_ids]
        quiet_drained = [entry[h.pointer] for _, handles in quiet for h in handles]
        late_drained = [entry[s.handle.pointer] for s in subs if id(s) in late_ids]
        timer_handles = [t.handle for t in timers]
        timer_of = {t.handle.pointer: (t.handle, t.callback) for t in timers}
        service_handles = [s.handle for s in services]
        service_of = {s.handle.pointer: s for s in services}

        def take_all(handle, msg_type, raw, deliver) -> int:
            taken_here = 0
            while (taken := handle.take_message(msg_type, raw)) is not None:
                taken_here += 1
                deliver(taken[0], taken[1])
            return taken_here

        def serve(service) -> None:
            # Every request waiting (parameter services: list, get, describe, set, ...),
            # answered at once: the callbacks are plain functions.
            while True:
                taken = service.handle.service_take_request(service.srv_type.Request)
                if taken is None or taken[1] is None:
                    return
                request, header = taken
                response = service.callback(request, service.srv_type.Response())
                service.send_response(response, header)

        # Nodes on the wall clock (``wake_at_ns``): the wait ends when the first is due.
        paced = [n for n in nodes if paces_itself(n)
                 and getattr(n, 'scenario_timing', None) == 'realtime']

        def wake_due() -> None:
            now = time.monotonic_ns()
            for node in paced:
                wake = node.wake_at_ns()
                if wake is not None and now >= wake:
                    node.on_wake(now)

        stopped = stop_requests if stop_requests is not None else StopRequests()
        # Samples still queued in process are delivered before the loop ends (the recorder
        # finishes only after every writer it records, and then takes what they left).
        while context.ok() and not stopped and not (all(n.finished for n in nodes)
                                                    and not bus.urgent and not bus.deferred):
            wait_set.clear_entities()
            for handle in loud:
                wait_set.add_subscription(handle)
            for node, handles in quiet:
                if node.needs_quiet():
                    for handle in handles:
                        wait_set.add_subscription(handle)
            off_path_quiet = any(not n.finished for n in critical)
            if not off_path_quiet:
                for handle in off_path_handles:
                    wait_set.add_subscription(handle)
            for handle in timer_handles:
                wait_set.add_timer(handle)
            for handle in service_handles:
                wait_set.add_service(handle)
            queued = bool(bus.urgent or bus.deferred)
            polling = time.perf_counter_ns() - last_work_ns < busy_ns
            wait_ns = 0 if polling or queued else timeout_ns
            if paced:
                wake = min((w for n in paced if (w := n.wake_at_ns()) is not None),
                           default=None)
                if wake is not None:
                    wait_ns = min(wait_ns, max(0, wake - time.monotonic_ns()))
            wait_set.wait(wait_ns)
            ready_subs = wait_set.get_ready_entities('subscription')
            ready_timers = wait_set.get_ready_entities('timer')
            for pointer in wait_set.get_ready_entities('service') if services else ():
                serve(service_of[pointer])
            for args in quiet_drained:
                taken_count += take_all(*args)
            if not ready_subs and not ready_timers and not queued:
                if paced:
                    wake_due()
                for args in late_drained:
                    taken_count += take_all(*args)
                if polling:
                    polls += 1
                    os.sched_yield()
                continue
            if ready_subs or ready_timers:
                wakeups += 1          # a round that only ran the hand-off queue did not wait
            for pointer in ready_timers:
                handle, callback = timer_of[pointer]
                if handle.is_timer_ready():
                    handle.call_timer()
                    callback()
            for pointer in ready_subs:
                taken_count += take_all(*entry[pointer])
            bus.run_urgent(handoff_budget_ns)
            if paced:
                wake_due()         # after what arrived by now (a command due at this step)
            if not bus.urgent:
                # Off the critical path: once the urgent work is out.
                for args in late_drained:
                    taken_count += take_all(*args)
                bus.run_deferred(handoff_budget_ns)
            if ready_subs or queued:
                last_work_ns = time.perf_counter_ns()
                if batch_period_s > 0.0 and not bus.urgent:
                    time.sleep(batch_period_s)
        finished = all(n.finished for n in nodes)
        if finished:
            # Every node's last rejection counts (the 0.5 s timer may not have fired since
            # them), also for a recorder in this process.
            for node in nodes:
                node.publish_rejections()
        if context.ok():
            # What reached the recorder's readers but was not yet taken goes into the bag,
            # also when a signal stopped the run (the recorder may lag by its bound: up to
            # half a second of samples would be lost).
            for node in nodes:
                if node.drain_at_end:
                    for sub in node.subscriptions:
                        if readers.get(id(sub)) is None or readers[id(sub)].mode != 'secondary':
                            taken_count += take_all(*entry[sub.handle.pointer])
            if finished:
                bus.run_urgent(timeout_ns)
                bus.run_deferred(timeout_ns)
            else:
                # Stopped: the other nodes do no more work; the recorder gets its share.
                for queue in (bus.urgent, bus.deferred):
                    for reader, msg, info in list(queue):
                        if reader.node.drain_at_end:
                            reader.call(msg, info)
                    queue.clear()
        if counts is not None:
            counts.update(wakeups=wakeups, polls=polls, messages_taken=taken_count,
                          **bus.counts)
    if all(n.finished for n in nodes):
        return max(n.exit_code for n in nodes)
    if stopped:
        return stopped.exit_code
    raise ExternalShutdownException()


def paces_itself(node: 'LockstepNode') -> bool:
    """True for a node on the wall clock (it overrides ``wake_at_ns``: the simulator)."""
    return type(node).wake_at_ns is not LockstepNode.wake_at_ns


def realtime_scheduling(nodes: list['LockstepNode']) -> str:
    """In a real-time run (``distributed.timing: realtime``), the process's CPU policy, set
    once its nodes are built: SCHED_FIFO at ``distributed.realtime_priority`` for a process with
    a node on the control loop (a controller; the simulator's one above), so that it runs as
    soon as its message comes, before anything else of the host; a process with only nodes off it (the
    detectors, the recorder) stays at the normal policy, niced by 10, and takes what is left.
    Where the policy is not allowed (no CAP_SYS_NICE) the process stays as it is. Returns what
    it got ('fifo N', 'nice 10', 'normal', or 'lockstep')."""
    if not any(getattr(n, 'scenario_timing', None) == 'realtime' for n in nodes):
        return 'lockstep'
    priority = max(getattr(n, 'realtime_priority', 0) for n in nodes)
    if priority > 0 and any(paces_itself(n) for n in nodes):
        # The node on the wall clock (the simulator) one above the controllers: its commands
        # are taken, and its states sent, the moment they come due, whatever a controller is
        # computing.
        priority = min(priority + 1, 99)
    try:
        if any(not n.off_critical_path for n in nodes):
            if priority > 0:
                # Every thread of the process: the middleware's receiving threads hand the
                # samples to this one, and wait for a core as much as it would.
                for tid in os.listdir('/proc/self/task'):
                    os.sched_setscheduler(int(tid), os.SCHED_FIFO, os.sched_param(priority))
                return f'fifo {priority}'
            return 'normal'
        os.nice(10)
        return 'nice 10'
    except (OSError, AttributeError):
        return 'normal'


def run_nodes(factories, args=None) -> int:
    """``main`` body shared by every node executable: init, build, spin, clean up.

    ``factories`` is a list of callables returning nodes; returns the process exit code
    (0 done, 1 failure, also of a clean-up, 2 bad configuration, 3 diverged, 130 interrupted,
    143 terminated).
    """
    # Without rclpy's signal handlers: theirs shut the context down from another thread, so a
    # Ctrl-C while the nodes are built could fail the next rcl call instead of interrupting;
    # here it raises KeyboardInterrupt while building, and is a stop request afterwards.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    nodes: list[LockstepNode] = []
    code = 0
    counts: dict = {}
    stop_requests = StopRequests()
    cleanup_failed = False
    try:
        for make in factories:            # a Ctrl-C while building raises KeyboardInterrupt
            nodes.append(make())
        for node in nodes:
            node.fix_parameters()
        gc.freeze()   # nothing built so far needs the cyclic collector's scans
        counts['scheduling'] = realtime_scheduling(nodes)
        # From here on a signal is a request to stop: the loop ends at its next round and
        # every node's clean-up runs to its end (a bag is closed, a trace written).
        stop_requests.install()
        code = spin_until_finished(
            nodes, busy_wait_s=max(n.busy_wait_s for n in nodes),
            batch_period_s=min(n.batch_period_s for n in nodes), counts=counts,
            stop_requests=stop_requests)
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 130
    except QuavError as exc:
        print(f'error: {exc}', flush=True)
        code = 2
    except Exception as exc:
        if not caused_by_interrupt(exc):   # a Ctrl-C in a node's import, wrapped: else a bug
            raise
        code = 130
    finally:
        stop_requests.install()           # a late or second signal cannot cut the clean-up
        for node in nodes:
            try:
                node.on_shutdown()
            except Exception as exc:  # noqa: BLE001 - report and keep shutting down
                print(f'error while shutting down {node.get_name()}: '
                      f'{type(exc).__name__}: {exc}', flush=True)
                cleanup_failed = True
        for node in nodes:
            # The last rejection counts (the 0.5 s timer may not have fired since them).
            try:
                node.publish_rejections()
            except Exception:  # noqa: BLE001 - a context already shut down: nothing to send
                pass
        deliver_last_messages(nodes, LAST_MESSAGES_WAIT_S if code in (0, 3) and nodes and all(
            n.finished and n.run_ended_well() for n in nodes) else LAST_MESSAGES_WAIT_STOPPED_S)
        write_process_stats(nodes, counts)
        process_bus().forget(nodes)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        stop_requests.restore()
    if stop_requests and code == 0:
        code = stop_requests.exit_code    # stopped by a signal during the clean-up
    if cleanup_failed and code in (0, *SIGNAL_EXIT_CODE.values()):
        code = 1                          # a clean-up that failed is a failure
    return code


def deliver_last_messages(nodes: list[LockstepNode], timeout_s: float) -> None:
    """Wait (``timeout_s`` in all) until every reader has acknowledged every reliable sample
    these nodes published.

    A DDS writer that goes away with its process takes the samples its readers have not yet
    received with it: a detector's last residual, published just before its process ends,
    would otherwise be missing from the bag now and then.
    """
    deadline = time.monotonic() + timeout_s
    for node in nodes:
        for publisher in node.publishers:
            remaining_ns = int((deadline - time.monotonic()) * 1e9)
            try:
                publisher.wait_for_all_acked(Duration(nanoseconds=max(remaining_ns, 0)))
            except Exception:  # noqa: BLE001 - the context is gone: nothing left to deliver
                return


def write_process_stats(nodes: list[LockstepNode], counts: dict) -> None:
    """Write this process's CPU time, peak RSS and message counts to
    ``<trace_dir>/process-<pid>.json`` (when the nodes have a trace_dir)."""
    if not nodes:
        return
    trace_dir = nodes[0].get_parameter('trace_dir').value
    if not trace_dir:
        return
    usage = resource.getrusage(resource.RUSAGE_SELF)
    stats = {'pid': os.getpid(), 'nodes': [n.get_fully_qualified_name() for n in nodes],
             'cpu_user_s': usage.ru_utime, 'cpu_system_s': usage.ru_stime,
             'max_rss_mb': usage.ru_maxrss / 1024.0, 'kernel_backend': jit.backend(),
             **counts}
    os.makedirs(trace_dir, exist_ok=True)
    path = os.path.join(trace_dir, f'process-{os.getpid()}.json')
    with open(path + '.partial', 'w', encoding='utf-8') as stream:
        json.dump(stats, stream)
    os.replace(path + '.partial', path)
