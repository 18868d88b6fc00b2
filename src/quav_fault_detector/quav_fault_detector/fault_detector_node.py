"""Fault detector node of one agent: a thin adapter over quav_fault_detector.FaultDetector.

Consumes ``state`` and ``command`` of its agent (in real time ``command_applied``, the command
the plant integrated, from the simulator) and processes every control step in order
(it may lag, it never skips: the simulator bounds its lag). Publishes ``residual`` telemetry
every ``distributed.telemetry_period_s`` and at the alarm, and the latched ``fault_alarm``
(``diagnostic_msgs/DiagnosticStatus``) plus an aggregate on ``/diagnostics`` when the alarm
state changes. With ``detector.diagnosis`` the latched ``fault_diagnosis`` (a DiagnosticStatus:
the isolated actuators, when, and each actuator's effectiveness and its deviation) when the
isolation changes and once a second of sim time while diagnosing.
"""

import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from sensor_msgs.msg import JointState

from quav_core import trace_layout
from quav_fault_detector.detector_role import DetectorRole
from quav_msgs_py import names
from quav_msgs_py.cdr_codec import CdrError
from quav_msgs_py.converters import (decode_command, NamedValuesWire, ns_of_step,
                                     RESIDUAL_FIELDS, status, step_of_ns, time_of_ns)
from quav_runtime.lockstep_node import checked_state, LockstepNode, run_nodes
from quav_msgs_py.qos import CONTROL_QOS, LATCHED_QOS, TELEMETRY_QOS


class FaultDetectorNode(LockstepNode):
    """Theorem 1 detector of the agent named by the ``agent`` parameter or the namespace."""

    def __init__(self, namespace: str | None = None, **kwargs):
        super().__init__(names.DETECTOR_NODE, namespace=namespace, **kwargs)
        sc = self.load_scenario()
        self.busy_wait_s = 0.0          # off the lockstep's critical path: batches instead
        self.batch_period_s = sc.distributed.off_path_batch_s
        self.off_critical_path = True
        self.agent = self.agent_name(sc)
        self.period_s = sc.timing.control_period_s
        self.steps = sc.steps
        self.telemetry_every = max(1, int(round(sc.distributed.telemetry_period_s
                                                / self.period_s)))
        self.role = DetectorRole(sc, (sc.agent_index(self.agent),))
        self.residual_pub = self.create_handoff_publisher(JointState, names.RESIDUAL,
                                                          TELEMETRY_QOS)
        self.alarm_pub = self.create_publisher(DiagnosticStatus, names.FAULT_ALARM, LATCHED_QOS)
        self.state_sub = self.create_handoff_subscription(Odometry, names.STATE,
                                                          self._on_state, CONTROL_QOS)
        # In real time the command the plant integrated (the simulator's): the controller's
        # may have come late, and the plant held the previous one meanwhile.
        self.command_topic = (names.COMMAND_APPLIED if sc.distributed.timing == 'realtime'
                              else names.COMMAND)
        self.command_sub = self.create_handoff_subscription(WrenchStamped, self.command_topic,
                                                            self._on_command, CONTROL_QOS)
        self.residual_wire = NamedValuesWire(RESIDUAL_FIELDS)
        diagnosis = self.role.diagnosis
        self.diagnosis_pub = (self.create_publisher(DiagnosticStatus, names.FAULT_DIAGNOSIS,
                                                    LATCHED_QOS)
                              if diagnosis is not None else None)
        self._diagnosis_every = max(1, int(round(1.0 / self.period_s)))
        self._isolated = 0
        self.expect_peers(self.state_sub, 1, 'state publisher')
        self.expect_peers(self.command_sub, 1, f'{self.command_topic} publisher')
        self.follow_run_status(watch_simulator=True)
        if sc.distributed.on_agent_loss == 'continue':
            self.follow_losses()          # its agent lost: the node finishes
        self.next_step = 0
        self.states: dict[int, np.ndarray] = {}
        self.commands: dict[int, tuple[float, np.ndarray]] = {}
        self.trace = self.open_trace(trace_layout.row_shapes(1, self.role.trace_fields,
                                                             with_time=False))
        self._publish_alarm(None, 0, diagnostics=False)
        if self.diagnosis_pub is not None:
            self.diagnosis_pub.publish(self.diagnosis_status())

    def _on_state(self, data: bytes, info) -> None:
        checked = checked_state(self, data, info, self.next_step, self.states, self.steps)
        if checked is not None:
            self.states[checked[0]] = checked[1]
            self._advance()

    def _on_command(self, data: bytes, info) -> None:
        try:
            stamp_ns, thrust, torque = decode_command(data)
        except CdrError as exc:
            self.rejections.reject('command_malformed', str(exc))
            return
        k = step_of_ns(stamp_ns, self.period_s)
        if not self.next_step <= k < self.steps or k in self.commands:
            self.rejections.reject('command_out_of_order', f'command stamped for step {k}')
            return
        if not self.in_sequence(info, k):
            self.rejections.reject('command_other_publisher', f'command of step {k} from a '
                                   f'writer other than the {self.command_topic} writer')
            return
        self.commands[k] = (thrust, torque)
        self._advance()

    def _advance(self) -> None:
        while self.next_step in self.states and self.next_step in self.commands:
            k = self.next_step
            x = self.states.pop(k)[None]
            thrust, torque = self.commands.pop(k)
            was_alarmed = bool(self.role.alarm[0])
            sample = self.role.step(k, x, np.array([thrust]), torque[None])
            self.role.record(self.trace.arrays, self.trace.next_row(), sample)
            stamp_ns = ns_of_step(k, self.period_s)
            self.last_stamp_ns = stamp_ns
            raised = bool(sample.alarm[0]) and not was_alarmed
            if k % self.telemetry_every == 0 or raised:
                self.residual_pub.publish(self.residual_wire.encode(stamp_ns, np.concatenate(
                    (sample.residual[0], sample.residual_norm, sample.threshold,
                     sample.exceeded.astype(float)))))
            if raised:
                self._publish_alarm(sample, stamp_ns)
            if self.diagnosis_pub is not None:
                self._diagnose(k)
            elif k == 0:
                # The alarm's first state on /diagnostics once the run (and a recorder) is
                # there: the latched alarm itself went out when the node started.
                self._publish_diagnostics(self.alarm_status(None), stamp_ns)
            self.next_step = k + 1
        self.check_finished()

    def alarm_status(self, sample) -> DiagnosticStatus:
        """The alarm's status: no fault (``sample`` None) or the fault ``sample`` raised."""
        name = f'{self.agent}: actuator fault detector'
        if sample is None:
            msg = status(name, DiagnosticStatus.OK, 'no fault', self.agent,
                         {'agent': self.agent, 'alarm': False})
        else:
            msg = status(name, DiagnosticStatus.ERROR, 'actuator fault detected', self.agent,
                         {'agent': self.agent, 'alarm': True,
                          'detected_s': float(sample.detected_s[0]),
                          'residual_norm': float(sample.residual_norm[0]),
                          'threshold': float(sample.threshold[0])})
        return msg

    def _diagnose(self, k: int) -> None:
        """Publish the diagnosis when the isolation changed, and each second while the
        detector diagnoses (its estimates converge)."""
        diag = self.role.diagnosis
        changed = int(diag.isolated[0]) != self._isolated
        if changed or (diag.diagnosing[0] and k % self._diagnosis_every == 0):
            self._isolated = int(diag.isolated[0])
            self.diagnosis_pub.publish(self.diagnosis_status(k * self.period_s))

    def diagnosis_status(self, t_s: float | None = None) -> DiagnosticStatus:
        """The diagnosis as a DiagnosticStatus: OK before an alarm, WARN while diagnosing
        without isolation, ERROR with the isolated actuators; key-values ``agent``,
        ``isolated`` (names, comma-separated), ``isolated_s``, ``t_s`` and per actuator
        ``effectiveness.<name>`` and ``effectiveness_std.<name>``."""
        diag = self.role.diagnosis
        name = f'{self.agent}: actuator fault diagnosis'
        isolated = diag.isolated_names(0)
        values = {'agent': self.agent, 'isolated': ','.join(isolated),
                  'isolated_s': float(diag.isolated_s[0])}
        if t_s is not None:
            values['t_s'] = float(t_s)
        for j in range(4):
            actuator = diag.actuator_name(j)
            values[f'effectiveness.{actuator}'] = float(diag.effectiveness[0, j])
            values[f'effectiveness_std.{actuator}'] = float(diag.effectiveness_std[0, j])
        if not diag.diagnosing[0]:
            return status(name, DiagnosticStatus.OK, 'no fault', self.agent, values)
        if not isolated:
            return status(name, DiagnosticStatus.WARN, 'fault not isolated yet', self.agent,
                          values)
        return status(name, DiagnosticStatus.ERROR, 'isolated: ' + ', '.join(isolated),
                      self.agent, values)

    def _publish_alarm(self, sample, stamp_ns: int, diagnostics: bool = True) -> None:
        msg = self.alarm_status(sample)
        self.alarm_pub.publish(msg)
        if diagnostics:
            self._publish_diagnostics(msg, stamp_ns)

    def _publish_diagnostics(self, msg: DiagnosticStatus, stamp_ns: int) -> None:
        array = DiagnosticArray()
        array.header.stamp = time_of_ns(stamp_ns)
        array.status = [msg]
        self.diagnostics_pub.publish(array)

    def check_finished(self) -> None:
        if self.caught_up(self.next_step):
            self.finished = True

    def steps_done_here(self) -> int:
        return self.next_step

    def on_shutdown(self) -> None:
        n = min(self.next_step, self.steps)
        self.close_trace({'steps_done': n, 'agent': self.agent})


def main(args=None) -> None:
    """Console entry point ``fault_detector_node`` (run it in the agent's namespace)."""
    sys.exit(run_nodes([FaultDetectorNode], args=args))


if __name__ == '__main__':
    main()
