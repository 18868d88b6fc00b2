"""Controller node of one agent: a thin adapter over a quav_controller FormationController.

On ``state`` stamped k it computes its shared errors (``formation_error``) and, as soon as every
neighbour's errors of step k - d are in (d = timing.neighbour_delay_steps; none are needed
before step d), its ``command`` stamped k; the errors go out before the command when d = 0,
right after it otherwise (with the network model: before it when some neighbour hears this
agent with no delay). Telemetry (``controller_state``: Nussbaum variables and attitude
reference, and with the network model, per neighbour N, ``age_N`` (steps; NaN: none used),
``missed_N`` (samples lost so far) and ``stale_N`` (steps without fresh data so far);
``reference``) goes out every ``distributed.telemetry_period_s``; with the network model the
same per-neighbour values go to ``/diagnostics`` too.

With ``distributed.on_agent_loss: continue`` it follows the simulator's ``/formation/lost``: a
lost neighbour is taken out of its consensus from the step of the notice (and no step waits for
it again); when its own agent is lost, the node finishes (LockstepNode.follow_losses).

With ``distributed.timing: realtime`` nothing waits: the command of each state is computed as
soon as the state comes, from the neighbour errors that have arrived by then (ControllerRole
with real arrivals: the network model's rules, or the newest errors without it), read best
effort (quav_msgs_py.qos.NEIGHBOUR_REALTIME_QOS); the per-neighbour values go to
``/diagnostics`` once a second of sim time.
"""

import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from quav_controller.controller_role import ControllerRole
from quav_controller.interface import E1, E3
from quav_msgs_py import names
from quav_core.config import Scenario
from quav_msgs_py.cdr_codec import CdrError
from quav_msgs_py.converters import (CommandWire, CONTROLLER_FIELDS, decode_errors, ErrorsWire,
                                     NamedValuesWire, network_fields, ns_of_step, PoseWire,
                                     status, step_of_ns, time_of_ns)
from quav_core.errors import DivergenceError
from quav_core import trace_layout
from quav_runtime.lockstep_node import checked_state, LockstepNode, run_nodes
from quav_msgs_py.qos import CONTROL_QOS, NEIGHBOUR_REALTIME_QOS, TELEMETRY_QOS


class ControllerNode(LockstepNode):
    """Formation controller of the agent named by the ``agent`` parameter or the namespace."""

    def __init__(self, namespace: str | None = None, **kwargs):
        super().__init__(names.CONTROLLER_NODE, namespace=namespace, **kwargs)
        sc: Scenario = self.load_scenario()
        self.agent = self.agent_name(sc)
        i = sc.agent_index(self.agent)
        self.period_s = sc.timing.control_period_s
        self.steps = sc.steps
        self.telemetry_every = max(1, int(round(sc.distributed.telemetry_period_s
                                                / self.period_s)))
        self.realtime = sc.distributed.timing == 'realtime'
        self.role = ControllerRole(sc, (i,), arrivals='real' if self.realtime else 'modelled')
        self.controller = self.role.controller
        self.inbox = self.role.inbox
        self.neighbours = [sc.agent_names[j] for j in self.inbox.senders]
        self.scenario_agents = sc.agent_names

        self.error_pub = self.create_handoff_publisher(JointState, names.FORMATION_ERROR,
                                                       CONTROL_QOS)
        self.command_pub = self.create_handoff_publisher(WrenchStamped, names.COMMAND,
                                                         CONTROL_QOS)
        self.telemetry_pub = self.create_handoff_publisher(JointState, names.CONTROLLER_STATE,
                                                           TELEMETRY_QOS)
        self.reference_pub = self.create_handoff_publisher(PoseStamped, names.REFERENCE,
                                                           TELEMETRY_QOS)
        self.state_sub = self.create_handoff_subscription(Odometry, names.STATE,
                                                          self._on_state, CONTROL_QOS)
        self.error_subs = [self.create_handoff_subscription(
            JointState, names.agent_topic(nbr, names.FORMATION_ERROR),
            lambda data, info, nbr=nbr, j=j: self._on_neighbour_error(nbr, j, data, info),
            NEIGHBOUR_REALTIME_QOS if self.realtime else CONTROL_QOS)
            for nbr, j in zip(self.neighbours, self.inbox.senders)]
        # A neighbour's errors are needed with the next state: they wake this process only
        # while a step waits for them.
        self.quiet_subscriptions = list(self.error_subs)
        self.waiting_for_neighbours = False
        self.error_wire, self.command_wire = ErrorsWire(), CommandWire(self.agent)
        self.network_names = (network_fields(self.neighbours) if self.role.network else [])
        self.telemetry_wire = NamedValuesWire(CONTROLLER_FIELDS + self.network_names)
        self.reference_wire = PoseWire()
        self.network_status_every = (max(1, int(round(1.0 / self.period_s))) if self.realtime
                                     else self.telemetry_every)
        # In real time each agent at its own step of the second (the simulator's is step 0),
        # so that no step carries every node's report.
        self.network_status_step = ((i + 1) * self.network_status_every // (sc.n_agents + 1)
                                    if self.realtime else 0)
        if self.role.network:
            # A first call's (and its type's first serialization's) cost: now, not in the run.
            serialize_message(self._network_status(0, self._network_values()))
        # /diagnostics: LockstepNode's publisher (its rejection reports) carries the links too.
        self.expect_peers(self.state_sub, 1, 'state publisher')
        # The simulator and (in lockstep) the detector; in real time the detector takes the
        # command the plant applied, from the simulator.
        self.expect_peers(self.command_pub, 1 if self.realtime else 2, 'command subscribers')
        self.expect_peers(self.error_pub, len(self.neighbours), 'formation_error subscribers')
        for nbr, sub in zip(self.neighbours, self.error_subs):
            self.expect_peers(sub, 1, f'/{nbr}/formation_error publisher')
        self.follow_run_status(watch_simulator=True)
        if sc.distributed.on_agent_loss == 'continue':
            self.follow_losses(self._on_neighbour_lost)

        self.next_step = 0
        self.pending: dict[int, np.ndarray] = {}
        self.own: dict[int, tuple[np.ndarray, bool]] = {}
        self.diverged: DivergenceError | None = None
        # The state as received too: the run's summary survives the simulator's death.
        self.trace = self.open_trace(trace_layout.row_shapes(
            1, self.role.trace_fields + (trace_layout.RECEIVED_STATE,), with_time=False))

    def _on_state(self, data: bytes, info) -> None:
        checked = checked_state(self, data, info, self.next_step, self.pending, self.steps)
        if checked is not None:
            self.pending[checked[0]] = checked[1]
            self._advance()

    def _on_neighbour_error(self, nbr: str, j: int, data: bytes, info) -> None:
        topic = names.agent_topic(nbr, names.FORMATION_ERROR)
        try:
            stamp_ns, errors, left = decode_errors(data)
        except CdrError as exc:
            self.rejections.reject('error_malformed', f'{topic}: {exc}')
            return
        k = step_of_ns(stamp_ns, self.period_s)
        if not self.inbox.accepts(j, k, self.next_step) or self.inbox.has(j, k):
            self.rejections.reject('error_out_of_order', f'{topic} stamped for step {k}')
            return
        if not self.in_sequence(info, k):
            self.rejections.reject('error_other_publisher', f'{topic}: a sample of step {k} '
                                   f'from a writer other than /{nbr}/controller')
            return
        if not np.isfinite(errors).all():
            self.rejections.reject('error_non_finite', f'{topic} step {k} is not finite')
            return
        self.inbox.put(j, k, errors, left)
        self._advance()

    def _on_neighbour_lost(self, entry: dict) -> None:
        """Another agent lost (/formation/lost): a neighbour is out of the consensus from the
        notice's step and never waited for again."""
        j = self.scenario_agents.index(entry['agent'])
        if j in self.inbox.senders:
            self.inbox.leave(j, entry['step'], gone=True)
            self._advance()

    def needs_quiet(self) -> bool:
        return self.waiting_for_neighbours

    def _advance(self) -> None:
        """Do every step whose inputs are all in, in order.

        With d = 0 the errors of step k go out before its command (the neighbours' commands
        of step k need them); with d >= 1 after it, so that the simulator, which waits for the
        command, gets it first (the neighbours need these errors only at step k + d).
        """
        while self.next_step in self.pending and self.diverged is None and not self.finished:
            k = self.next_step
            t = k * self.period_s
            x = self.pending[k][None]
            if k not in self.own:
                # Shared with whether the agent had left the formation when it computed them
                # (the engine's put_all(k, own, left)); the command may change that.
                own = self.role.shared_errors(k, x), bool(self.role.left[0])
                self.own[k] = own
                if self.role.errors_before_command:
                    self._publish_errors(k, *own)
            if self.inbox.missing(k):
                self.waiting_for_neighbours = True
                return
            self.waiting_for_neighbours = False
            own, left = self.own.pop(k)
            self._step(k, t, x, own)
            if not self.role.errors_before_command:
                self._publish_errors(k, own, left)
            del self.pending[k]
            self.next_step = k + 1
        self.check_finished()

    def _publish_errors(self, k: int, own: np.ndarray, left: bool) -> None:
        self.error_pub.publish(self.error_wire.encode(ns_of_step(k, self.period_s), own[0],
                                                      left))

    def _step(self, k: int, t: float, x: np.ndarray, own: np.ndarray) -> None:
        """Command of step k from this agent's errors ``own`` (1, 5, 3) and its inbox."""
        stamp_ns = ns_of_step(k, self.period_s)
        self.last_stamp_ns = stamp_ns
        ctrl = self.controller
        errors = own[0]
        try:
            cmd = self.role.command(k, x, own)
            thrust, torque = float(cmd.thrust_n[0]), cmd.torque_b_nm[0]
        except DivergenceError as exc:
            # The simulator's guard stops the run on the non-finite command; the reason is
            # kept in this node's trace part and log.
            self.diverged = exc
            self.get_logger().error(str(exc))
            thrust, torque = float('nan'), np.full(3, np.nan)
        self.command_pub.publish(self.command_wire.encode(stamp_ns, thrust, torque))
        r = self.trace.next_row()
        self.role.record(self.trace.arrays, r, k, thrust, torque)
        self.trace.arrays[trace_layout.RECEIVED_STATE.name][r] = x
        if k % self.telemetry_every == 0:
            network = self._network_values()
            self.telemetry_pub.publish(self.telemetry_wire.encode(stamp_ns, np.concatenate(
                (ctrl.nussbaum_xi[0], ctrl.nussbaum_zeta[0], ctrl.attitude_ref_rad[0],
                 errors[E1], errors[E3], [thrust], torque, network))))
            self.reference_pub.publish(self.reference_wire.encode(
                stamp_ns, ctrl.reference_at(t)[0][0], ctrl.attitude_ref_rad[0]))
        if (self.role.network
                and (k - self.network_status_step) % self.network_status_every == 0):
            self._publish_network_status(stamp_ns, self._network_values())

    def _network_values(self) -> np.ndarray:
        """Per neighbour (slot order = ``neighbours``): age, missed, stale (network_fields)."""
        if not self.network_names:
            return np.zeros(0)
        inbox, width = self.inbox, len(self.neighbours)
        return np.stack((inbox.age_steps[0, :width], inbox.missed[0, :width],
                         inbox.stale[0, :width]), axis=1).ravel().astype(float)

    def _publish_network_status(self, stamp_ns: int, values: np.ndarray) -> None:
        self.diagnostics_pub.publish(self._network_status(stamp_ns, values))

    def _network_status(self, stamp_ns: int, values: np.ndarray) -> DiagnosticArray:
        stale = values[2::3]
        unheard = bool(np.any(np.isnan(values[0::3])))
        level = DiagnosticStatus.WARN if unheard else DiagnosticStatus.OK
        msg = status(f'{self.agent}: neighbour links', level,
                     'a neighbour without data' if unheard else 'every neighbour heard',
                     self.agent, dict(zip(self.network_names, (float(v) for v in values)))
                     | {'stale_steps_total': int(stale.sum())})
        array = DiagnosticArray()
        array.header.stamp = time_of_ns(stamp_ns)
        array.status = [msg]
        return array

    def check_finished(self) -> None:
        # A controller that diverged computes nothing more: it is done once the run is over
        # (in real time the simulator may integrate steps past it, with the command held).
        if self.caught_up(self.next_step) or (self.diverged is not None
                                              and self.steps_in_run() is not None):
            self.finished = True

    def steps_done_here(self) -> int:
        return self.next_step

    def on_shutdown(self) -> None:
        n = min(self.next_step, self.steps)
        meta = {'steps_done': n, 'agent': self.agent, 'diverged': (
            None if self.diverged is None else {'agent': self.diverged.agent,
                                                't_s': self.diverged.t_s,
                                                'what': self.diverged.what})}
        self.close_trace(meta)


def main(args=None) -> None:
    """Console entry point ``controller_node`` (run it in the agent's namespace)."""
    sys.exit(run_nodes([ControllerNode], args=args))


if __name__ == '__main__':
    main()
