"""The simulator node: owns sim time, integrates every agent's plant, runs the lockstep.

Lockstep (docs/design.md 2.2): publish ``/<agent>/state`` for step k, integrate to k + 1 only when
every controller's ``/<agent>/command`` stamped k has arrived and no detector lags more than
``distributed.detector_max_lag_steps``. A node that keeps the step waiting longer than
``distributed.lockstep_timeout_s`` ends the run with an error naming it, or, with
``distributed.on_agent_loss: continue``, loses the agents whose nodes are late: they leave the
simulation (quav_sim.world.simulator_role ``lose``), the lockstep stops waiting for them and the
latched ``/formation/lost`` (every agent lost so far, with the step and why) tells their
neighbours to take them out of their consensus and their own nodes to stop. ``/<agent>/state`` is
the measured state (the simulator role adds the scenario's sensor errors); the true state goes
to ``/<agent>/ground_truth`` at the telemetry rate. Also publishes ``/clock``, the true fault
factors ``/<agent>/fault_truth`` (latched, on change) and the latched
``/quav_sim/run_status``.

With ``distributed.timing: realtime`` there is no lockstep: the node runs on the wall clock
(quav_sim.ros.realtime_simulator, whose methods it has). With the parameter ``start_paused``
(``run_formation.py --paused``) step 0 waits for a call of ``/simulator/start``
(quav_sim.ros.start_request).
"""

import functools
import os
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Header, String
from visualization_msgs.msg import MarkerArray

from quav_msgs_py import names
from quav_msgs_py import cdr_codec
from quav_msgs_py.converters import (decode_command, FAULT_FIELDS,
                                     lost_agents_array, named_values, ns_of_step,
                                     odometry_fields, stamp_of_step,
                                     StateWire, status, status_values, step_of_ns, time_of_ns)
from quav_core.agent_vehicles import agent_rotors
from quav_core.errors import DivergenceError, QuavError
from quav_core import trace_layout
from quav_core.state_layout import POS
from quav_msgs_py.markers import FormationMarkers
from quav_runtime.lockstep_node import (LockstepNode, parse_ready, recorder_max_lag_steps,
                                        run_nodes)
from quav_msgs_py.qos import (CONTROL_QOS, LATCHED_MANY_QOS, LATCHED_QOS, PROGRESS_QOS,
                              TELEMETRY_QOS)
from quav_msgs_py.topics import RECORD_MODES
from quav_sim.run.engine import warm_up_kernels
from quav_sim.ros.realtime_simulator import RealTimeSimulator
from quav_sim.ros.start_request import StartRequest
from quav_sim.world.simulator_role import SimulatorRole

LEVEL = {'waiting': DiagnosticStatus.OK, 'paused': DiagnosticStatus.OK,
         'running': DiagnosticStatus.OK,
         'complete': DiagnosticStatus.OK, 'diverged': DiagnosticStatus.ERROR,
         'failed': DiagnosticStatus.ERROR}
EXIT = {'complete': 0, 'diverged': 3, 'failed': 1}


def _displayed_links(scenario):
    """The links the markers draw (every directed edge of any graph of the run) and, with the
    network model on, a NetworkModel of them (None otherwise)."""
    from quav_controller.network_inbox import network_links
    from quav_controller.network_model import NetworkModel
    links = network_links(scenario, tuple(range(scenario.n_agents)))
    if not scenario.network.enabled:
        return links, None
    return links, NetworkModel(links, scenario.seed)


class SimulatorNode(RealTimeSimulator, StartRequest, LockstepNode):
    """One simulator for the whole fleet."""

    def __init__(self, namespace: str | None = None, **kwargs):
        super().__init__(names.SIMULATOR_NODE, namespace=namespace, **kwargs)
        self.declare_parameter('progress_file', '', ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING,
            description="file rewritten with 'sim_time_s wall_s' twice a second; '' = none"))
        self.declare_parameter('wait_for_nodes', [''], ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING_ARRAY,
            description='more nodes (fully qualified names) that must be ready before step 0, '
            'e.g. /recorder'))
        self.declare_parameter('record', '', ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING,
            description="what the run's recorder records: '' (no recorder), 'telemetry' or "
            "'all'; every writer of a recorded topic waits for it before step 0"))
        sc = self.scenario = self.load_scenario()
        self.record_mode = self.get_parameter('record').value
        if self.record_mode not in RECORD_MODES:
            raise QuavError(f'{self.get_fully_qualified_name()}: parameter record: got '
                            f'{self.record_mode!r}, expected one of '
                            + ', '.join(repr(m) for m in RECORD_MODES))
        n = sc.n_agents
        self.agents = sc.agent_names
        self.period_s = sc.timing.control_period_s
        self.steps = sc.steps
        self.role = SimulatorRole(sc)
        warm_up_kernels(sc)      # before readiness: step 0 must not load compiled code
        odometry_fields(self.role.state)
        dist = sc.distributed
        self.clock_every = max(1, int(round(dist.clock_period_s / self.period_s)))
        self.telemetry_every = max(1, int(round(dist.telemetry_period_s / self.period_s)))
        self.markers_every = max(1, int(round(dist.markers_period_s / self.period_s)))
        self.max_lag = dist.detector_max_lag_steps
        self.timeout_s = dist.lockstep_timeout_s
        self.startup_timeout_s = dist.startup_timeout_s

        self.state_pubs = [self.create_handoff_publisher(
            Odometry, names.agent_topic(a, names.STATE), CONTROL_QOS) for a in self.agents]
        self.state_wires = [StateWire(a) for a in self.agents]
        self.ground_truth_pubs = [self.create_handoff_publisher(
            Odometry, names.agent_topic(a, names.GROUND_TRUTH), TELEMETRY_QOS)
            for a in self.agents]
        self.ground_truth_wires = [StateWire(a) for a in self.agents]
        self.truth_pubs = [self.create_publisher(JointState,
                                                 names.agent_topic(a, names.FAULT_TRUTH),
                                                 LATCHED_QOS) for a in self.agents]
        self.clock_pub = self.create_handoff_publisher(Clock, names.CLOCK, TELEMETRY_QOS)
        # The formation for RViz and Foxglove: poses, references, alarms, the links' delivery.
        self.markers_pub = self.create_handoff_publisher(MarkerArray, names.MARKERS,
                                                         TELEMETRY_QOS)
        self.alarmed = np.zeros(n, dtype=bool)
        self._links, self._network = _displayed_links(sc)
        self._delivered = [True] * len(self._links)
        self.markers = FormationMarkers(self.agents, [(lk.sender, lk.receiver)
                                                      for lk in self._links],
                                        agent_rotors(sc).arm_length_m,
                                        self.markers_every * self.period_s)
        self.status_pub = self.create_publisher(DiagnosticStatus, names.RUN_STATUS, LATCHED_QOS)
        # distributed.on_agent_loss continue: the agents lost so far (``_lose``).
        self.continue_on_loss = dist.on_agent_loss == 'continue'
        self.lost = np.zeros(n, dtype=bool)
        self.lost_agents: list[dict] = []
        self.lost_pub = (self.create_publisher(DiagnosticArray, names.FORMATION_LOST,
                                               LATCHED_QOS) if self.continue_on_loss else None)
        self.command_subs = []
        for i, agent in enumerate(self.agents):
            self.command_subs.append(self.create_handoff_subscription(
                WrenchStamped, names.agent_topic(agent, names.COMMAND),
                lambda data, info, i=i: self._on_command(i, data, info), CONTROL_QOS))
            # The detectors' progress matters only when one lags too far: quiet until then
            # (in real time never: nothing waits for them).
            if dist.timing == 'lockstep':
                self.quiet_subscriptions.append(self.create_handoff_subscription(
                    JointState, names.agent_topic(agent, names.RESIDUAL),
                    lambda data, i=i: self._on_residual(i, data), TELEMETRY_QOS))
            self.expect_peers(self.state_pubs[i], 2, f'{names.agent_topic(agent, names.STATE)} '
                              'subscribers')
            self.expect_peers(self.command_subs[i], 1,
                              f'{names.agent_topic(agent, names.COMMAND)} publisher')
        # The recorder's progress: a recorder that lags too far holds the run back (its readers
        # never overflow), as a detector does. Needed only then: quiet until then.
        self.recorder_step = -1
        self.waiting_for_recorder = False
        self.recorder_max_lag = recorder_max_lag_steps(sc)
        if self.record_mode:
            self.recorder_sub = self.create_handoff_subscription(
                Header, names.RECORDER_PROGRESS, self._on_recorder_progress, PROGRESS_QOS)
            self.quiet_subscriptions.append(self.recorder_sub)
            self.expect_peers(self.recorder_sub, 1, f'{names.RECORDER_PROGRESS} publisher')
        self.create_subscription(String, names.READY, self._on_ready, LATCHED_MANY_QOS)
        for i, agent in enumerate(self.agents):
            self.create_subscription(
                DiagnosticStatus, names.agent_topic(agent, names.FAULT_ALARM),
                lambda msg, i=i: self._on_alarm(i, msg), LATCHED_QOS)
        self.expected_nodes = {names.node_fqn(a, n_) for a in self.agents
                               for n_ in (names.CONTROLLER_NODE, names.DETECTOR_NODE)}
        self.expected_nodes |= {fqn for fqn in self.get_parameter('wait_for_nodes').value if fqn}
        self.ready_nodes: set[str] = set()

        self.k = 0
        self.phase = 'waiting'
        self.thrust = np.zeros(n)
        self.torque = np.zeros((n, 3))
        self.received = np.zeros(n, dtype=bool)
        self.received_count = 0
        self.detector_step = np.full(n, -1)
        self.slowest_detector_step = -1
        self.waiting_for_detectors = False
        self.init_realtime(sc)          # distributed.timing realtime (RealTimeSimulator)
        self.init_start_request()       # start_paused (StartRequest)
        self.started_wall = time.monotonic()
        self.step_wall = self.started_wall
        self.run_wall_start: float | None = None
        self.failure: dict | None = None
        shapes = trace_layout.row_shapes(n, self.role.trace_fields)
        shapes[trace_layout.STEP_WALL] = ((), np.dtype(np.float64))
        self.trace = self.open_trace(shapes)
        self._publish_status('waiting')
        self.watchdog = self.create_timer(0.1, self._watchdog)
        self.last_progress = 0.0

    # -- start-up ------------------------------------------------------------------------------

    def _on_ready(self, msg: String) -> None:
        fqn, run_id = parse_ready(msg.data)
        if not self.same_run(run_id):
            self.rejections.reject('intruder_ready', f'{fqn} is ready for run '
                                   f'{run_id or "(unnamed)"}, not {self.run_id}')
            return
        self.ready_nodes.add(fqn)

    def not_ready(self) -> list[str]:
        """What step 0 still waits for: the nodes not ready, the endpoints short of peers."""
        return sorted(self.expected_nodes - self.ready_nodes) + self.missing_peers()

    def _start(self) -> None:
        self.phase = 'running'
        self.run_wall_start = time.monotonic()
        self._publish_status('running')
        self._publish_truth()
        if self.realtime:
            self.command_wall[:] = time.monotonic()
        self._publish_state()

    # -- lockstep ------------------------------------------------------------------------------

    def _on_command(self, i: int, data: bytes, info) -> None:
        """Accept the command of the step being waited for from the agent's controller only.

        Rejected (counted, never integrated): a stamp of another step, a sample of another
        writer on the topic, a second command for the step. A non-finite or out-of-bounds
        command from the controller itself ends the run as diverged (the guard) and is never
        integrated either.
        """
        if self.phase != 'running' or self.lost[i]:
            return
        topic = names.agent_topic(self.agents[i], names.COMMAND)
        try:
            stamp_ns, thrust, torque = decode_command(data)
        except cdr_codec.CdrError as exc:
            self.rejections.reject('command_malformed', f'{topic}: {exc}')
            return
        k = step_of_ns(stamp_ns, self.period_s)
        if self.realtime:
            self._on_command_realtime(i, k, thrust, torque, info, topic)
            return
        if k != self.k:
            self.rejections.reject('command_wrong_step', f'{topic} stamped for step {k} while '
                                   f'waiting for step {self.k}')
            return
        if not self.from_controller(info, k, topic):
            return
        if self.received[i]:
            self.rejections.reject('command_duplicate', f'{topic}: second command for step {k}')
            return
        self.thrust[i], self.torque[i] = thrust, torque
        self.received[i] = True
        self.received_count += 1
        self._try_advance()

    def from_controller(self, info, k: int, topic: str) -> bool:
        """True for the controller's own sample of step k on ``topic``; else counted."""
        if self.in_sequence(info, k):
            return True
        self.rejections.reject('command_other_publisher', f'{topic}: a sample of step {k} '
                               'from a writer other than the controller')
        return False

    def _on_residual(self, i: int, data: bytes) -> None:
        try:
            step = step_of_ns(cdr_codec.stamp_ns_of(data), self.period_s)
        except cdr_codec.CdrError as exc:
            self.rejections.reject('residual_malformed', str(exc))
            return
        if step > self.detector_step[i]:
            self.detector_step[i] = step
            self._update_slowest_detector()
        if self.phase == 'running' and not self.realtime:
            self._try_advance()

    def _on_recorder_progress(self, data: bytes) -> None:
        try:
            step = step_of_ns(cdr_codec.stamp_ns_of(data), self.period_s)
        except cdr_codec.CdrError as exc:
            self.rejections.reject('recorder_progress_malformed', str(exc))
            return
        self.recorder_step = max(self.recorder_step, step)
        if self.phase == 'running' and not self.realtime:
            self._try_advance()

    def _update_slowest_detector(self) -> None:
        live = self.detector_step[~self.lost]
        self.slowest_detector_step = int(live.min()) if live.size else self.k

    def needs_quiet(self) -> bool:
        return self.waiting_for_detectors or self.waiting_for_recorder

    def _try_advance(self) -> None:
        if self.received_count < len(self.agents):
            return
        self.waiting_for_detectors = self.k - self.slowest_detector_step > self.max_lag
        self.waiting_for_recorder = (bool(self.record_mode)
                                     and self.k - self.recorder_step > self.recorder_max_lag)
        if self.waiting_for_detectors or self.waiting_for_recorder:
            return
        k = self.k
        role = self.role
        try:
            role.accept(k, self.thrust, self.torque)
        except DivergenceError as exc:
            self._end('diverged', exc)
            return
        now = time.monotonic()
        r = self.trace.next_row()
        role.record(self.trace.arrays, r, k)
        self.trace.arrays[trace_layout.STEP_WALL][r] = now - self.step_wall
        self.step_wall = now
        role.integrate()
        self.received[:] = self.lost          # a lost agent's command is not waited for
        self.received_count = int(self.lost.sum())
        self.k += 1
        if self.k == self.steps:
            self._end('complete')
            return
        self._publish_state()

    def _publish_state(self) -> None:
        """Publish the state of step k, after the guard's check and, when the fault factors
        changed, the new factors."""
        sends = self._prepare_state()
        for send in sends or ():
            send()

    def _prepare_state(self) -> list | None:
        """What publishing the state of step k takes, encoded (the guard's check done): the
        publications in order, as calls; None when the guard ended the run."""
        k, role = self.k, self.role
        before = role.factors
        try:
            state = role.observe(k)
        except DivergenceError as exc:
            self._end('diverged', exc)
            return None
        sends = []
        if role.factors is not before and not np.array_equal(role.factors, before):
            sends.append(self._publish_truth)
        stamp_ns = ns_of_step(k, self.period_s)
        self.last_stamp_ns = stamp_ns
        quats, body_vels = odometry_fields(state)
        for i, wire in enumerate(self.state_wires):
            if not self.lost[i]:
                sends.append(functools.partial(self.state_pubs[i].publish, wire.encode(
                    stamp_ns, state[i], quats[i], body_vels[i])))
        if self._network is not None:
            # Whether the sample each link carries at this step arrives (the controllers' own
            # network model, same seed: it is deterministic).
            self._delivered = [self._network.send(e, k) >= 0 for e in range(len(self._links))]
        telemetry, view = k % self.telemetry_every == 0, k % self.markers_every == 0
        if telemetry or view:
            truth = role.state
            if truth is not state:
                quats, body_vels = odometry_fields(truth)
        if telemetry:
            for i, wire in enumerate(self.ground_truth_wires):
                sends.append(functools.partial(self.ground_truth_pubs[i].publish, wire.encode(
                    stamp_ns, truth[i], quats[i], body_vels[i])))
        if view:
            reference = role.reference.at(k * self.period_s)[0]
            sends.append(functools.partial(self.markers_pub.publish, self.markers.update(
                time_of_ns(stamp_ns), truth[:, POS], quats, reference, self.alarmed,
                self._delivered)))
        if k % self.clock_every == 0:
            sends.append(functools.partial(self.clock_pub.publish,
                                           cdr_codec.encode_clock(stamp_ns)))
        return sends

    def _on_alarm(self, i: int, msg: DiagnosticStatus) -> None:
        self.alarmed[i] = status_values(msg).get('alarm') == 'True'

    def _publish_truth(self) -> None:
        stamp = stamp_of_step(self.k, self.period_s)
        for i in range(len(self.agents)):
            self.truth_pubs[i].publish(named_values(stamp, FAULT_FIELDS, self.role.factors[i]))

    # -- watchdog, progress, end ---------------------------------------------------------------

    def _watchdog(self) -> None:
        now = time.monotonic()
        if self.phase in ('waiting', 'paused'):
            missing = self.not_ready()
            if not missing:
                if self.may_start():
                    self._start()
                elif self.phase == 'waiting':
                    self.pause()
            elif self.phase == 'waiting' and now - self.started_wall > self.startup_timeout_s:
                self._end('failed', what='start-up timed out after '
                          f'{self.startup_timeout_s:g} s waiting for: ' + ', '.join(missing))
            return
        if self.phase != 'running':
            return
        self._write_progress(now)
        if self.realtime:
            self._watch_commands(now)
            return
        if now - self.step_wall > self.timeout_s:
            t = self.k * self.period_s
            late = [names.node_fqn(a, names.CONTROLLER_NODE)
                    for a, got in zip(self.agents, self.received) if not got]
            late += [names.node_fqn(a, names.DETECTOR_NODE)
                     for a, s in zip(self.agents, self.detector_step) if self.k - s > self.max_lag]
            if self.continue_on_loss and not self.waiting_for_recorder:
                self._lose_late_agents(now, t)
                return
            if self.waiting_for_recorder:
                late.append(f'{names.node_fqn(None, names.RECORDER_NODE)} (it has taken the '
                            f'samples up to step {self.recorder_step})')
            self._end('failed', what=f'step {self.k} (t = {t:.3f} s) waited more than '
                      f'{self.timeout_s:g} s for: ' + ', '.join(late))

    def _lose_late_agents(self, now: float, t: float) -> None:
        """on_agent_loss continue: every agent whose controller has not sent the command of
        this step, or whose detector lags past its bound, is lost from this step on."""
        for i, agent in enumerate(self.agents):
            if self.lost[i]:
                continue
            silent = []
            if not self.received[i]:
                silent.append(names.node_fqn(agent, names.CONTROLLER_NODE))
            if self.k - self.detector_step[i] > self.max_lag:
                silent.append(names.node_fqn(agent, names.DETECTOR_NODE))
            if silent:
                self._lose(i, ' and '.join(silent) + f' silent for {self.timeout_s:g} s '
                           f'(step {self.k}, t = {t:.3f} s)')
        if self.lost.all():
            self._end('failed', what='every agent lost: ' + '; '.join(
                f'{e["agent"]}: {e["why"]}' for e in self.lost_agents))
            return
        self.step_wall = now
        self._update_slowest_detector()
        self._try_advance()

    def _lose(self, i: int, why: str) -> None:
        """Take agent ``i`` out from the current step on and announce it (/formation/lost)."""
        self.lost[i] = True
        self.role.lose(i)
        if not self.received[i]:
            self.received[i] = True
            self.received_count += 1
        self.thrust[i], self.torque[i] = 0.0, 0.0
        entry = {'agent': self.agents[i], 'step': self.k, 't_s': self.k * self.period_s,
                 'why': why}
        self.lost_agents.append(entry)
        self.get_logger().warning(f'{self.agents[i]} lost at t = {entry["t_s"]:.3f} s: {why}; '
                                  'the run goes on without it (on_agent_loss continue)')
        self.lost_pub.publish(lost_agents_array(stamp_of_step(self.k, self.period_s),
                                                self.lost_agents))

    def _write_progress(self, now: float) -> None:
        path = self.get_parameter('progress_file').value
        if not path or now - self.last_progress < 0.5:
            return
        self.last_progress = now
        with open(path + '.partial', 'w', encoding='utf-8') as stream:
            stream.write(f'{self.k * self.period_s:.6f} {now - self.run_wall_start:.6f}\n')
        os.replace(path + '.partial', path)

    def _publish_status(self, phase: str, extra: dict | None = None) -> None:
        values = {'steps_done': self.k, 't_s': self.k * self.period_s, 'steps': self.steps,
                  'run_id': self.run_id, 'record': self.record_mode}
        if self.lost_agents:
            values['lost_agents'] = ' '.join(e['agent'] for e in self.lost_agents)
        values.update({f'rejected_{kind}': n for kind, n in self.rejections.counts.items()})
        if self.run_wall_start is not None:
            values['wall_s'] = time.monotonic() - self.run_wall_start
        values.update(extra or {})
        self.status_pub.publish(status(names.SIMULATOR_NODE, LEVEL[phase], phase,
                                       names.SIMULATOR_NODE, values))

    def _end(self, phase: str, exc: DivergenceError | None = None, what: str = '') -> None:
        self._run_deferred()          # the detectors get every step that was integrated
        extra = {}
        if exc is not None:
            extra = {'agent': exc.agent, 'diverged_t_s': exc.t_s, 'what': exc.what}
            self.get_logger().error(str(exc))
        elif what:
            extra = {'what': what}
            self.get_logger().error(what)
        self.failure = extra or None
        self.phase = phase
        if self.run_wall_start is not None:
            self._write_progress(time.monotonic() + 1.0)
        self._publish_status(phase, extra)
        self.publish_rejections()
        # Let every reader (the other nodes, the recorder) have the final status before this
        # process, and its DDS writer with it, goes away.
        self.status_pub.wait_for_all_acked(Duration(seconds=2.0))
        self.exit_code = EXIT[phase]
        self.finished = True
        self.watchdog.cancel()

    def on_shutdown(self) -> None:
        wall = 0.0 if self.run_wall_start is None else time.monotonic() - self.run_wall_start
        meta = {'phase': self.phase, 'steps_done': self.k, 'wall_s': wall,
                'failure': self.failure, 'lost': self.lost_agents,
                'timing': self.scenario.distributed.timing}
        if self.realtime_record is not None and self.trace_part_dir() is not None:
            self.realtime_record.save(self.trace_part_dir())
        self.close_trace(meta)


def main(args=None) -> None:
    """Console entry point ``simulator_node``."""
    sys.exit(run_nodes([SimulatorNode], args=args))


if __name__ == '__main__':
    main()
