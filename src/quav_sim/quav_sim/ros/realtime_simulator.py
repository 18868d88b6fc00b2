"""The simulator node on the wall clock (``distributed.timing: realtime``): what SimulatorNode
adds to the lockstep for it, as a mixin of its methods (quav_sim.ros.simulator_node).

No lockstep: the node is paced by the wall clock (``wake_at_ns``: the spin loop wakes it, no
timer). Its clock starts (``t0``) when every controller has answered state 0 (once: a first
computation and a first delivery on each path cost what they cost once; the latency of step 0
is not measured); then it sends state k + 1 at ``t0 + (k + 1) h``, integrating step k with the
newest command each agent's controller has sent by then (zero-order hold: a late command acts
late, a missing one leaves the previous in force), whatever the detectors and the recorder have
taken. Once every command of state k is in, step k is integrated at once and state k + 1 waits,
encoded, for its time: no newer command can come (it would answer state k + 1), so the plant
integrates what it would have, and the state goes out on time. What the run measured
(quav_sim.run.timing_stats.RealTimeRecord: its lateness, the commands applied, their latencies)
goes to ``realtime.npz`` in its trace part and, once a second of sim time, to ``/diagnostics``
(``simulator: real time``); the command each plant integrated over step k goes to
``/<agent>/command_applied`` (stamped k) for the agent's detector. A controller that sends
nothing for ``lockstep_timeout_s`` ends the run, or with ``on_agent_loss: continue`` its agent is
lost, as in lockstep.
"""

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
import numpy as np
from rclpy.serialization import serialize_message

from quav_core.errors import DivergenceError
from quav_core import trace_layout
from quav_msgs_py import names
from quav_msgs_py.converters import CommandWire, ns_of_step, stamp_of_step, status
from quav_msgs_py.qos import CONTROL_QOS
from quav_sim.run.timing_stats import column_ranks, RealTimeRecord


class RealTimeSimulator:
    """The real-time methods of SimulatorNode (module docstring); ``init_realtime`` from its
    constructor, once its publishers, agents and role exist."""

    def init_realtime(self, sc) -> None:
        """The real-time state (inert in lockstep: ``realtime`` False)."""
        n = sc.n_agents
        dist = sc.distributed
        self.realtime = dist.timing == 'realtime'
        self.period_ns = int(round(self.period_s * 1e9))
        self.t0_ns = 0
        self.command_step = np.full(n, -1, dtype=np.int64)   # the newest command's stamp
        self.command_wall = np.zeros(n)                      # when it came (monotonic)
        self.realtime_record = RealTimeRecord(self.steps, n, self.period_s) if self.realtime \
            else None
        # Real time: the command each plant integrated over step k, for the agent's detector
        # (the controller's command of state k may have come late: the previous one held).
        self.applied_pubs = [self.create_handoff_publisher(
            WrenchStamped, names.agent_topic(a, names.COMMAND_APPLIED), CONTROL_QOS)
            for a in self.agents] if self.realtime else []
        self.applied_wires = [CommandWire(a) for a in self.agents] if self.realtime else []
        for agent, pub in zip(self.agents, self.applied_pubs):
            self.expect_peers(pub, 1, f'{names.agent_topic(agent, names.COMMAND_APPLIED)} '
                              'subscriber')
        self.diagnostics_every = max(1, int(round(1.0 / self.period_s)))
        self._deferred: list = []     # (publish, args) of real time, off the critical moment
        self._ahead = None            # real time: (step, commands applied, sends) of the state
        self._ahead_due_ns = 0        #   integrated ahead, and when it is due
        if self.realtime:
            # Its first call (and the first serialization of its type) costs what first calls
            # cost: now, not at the first second of the run.
            self.realtime_record.lateness_s[0] = 0.0
            serialize_message(self._realtime_status(1))
            self.realtime_record.lateness_s[0] = np.nan

    def wake_at_ns(self) -> int | None:
        if not self.realtime or self.phase != 'running' or not self.t0_ns:
            return None
        if self._ahead is not None:
            return self._ahead_due_ns
        return self.t0_ns + (self.k + 1) * self.period_ns

    def on_wake(self, now_ns: int) -> None:
        """Send the state that is due (integrated ahead once every command of its step was
        in), or integrate the step that is due with the commands there are and send it; every
        step that is due by now (several when the node fell behind: it catches up with the
        schedule, each step late by what it measured)."""
        while self.phase == 'running':
            if self._ahead is not None:
                due = self._ahead_due_ns
                if now_ns < due:
                    return
            else:
                due = self.t0_ns + (self.k + 1) * self.period_ns
                if now_ns < due:
                    return
                self._run_deferred()
                if not self._integrate_realtime(now_ns * 1e-9):
                    return
            self._release((time.monotonic_ns() - due) * 1e-9)
            now_ns = time.monotonic_ns()

    def _on_command_realtime(self, i: int, k: int, thrust: float, torque, info,
                             topic: str) -> None:
        """The newest command of agent ``i`` (stamped k, answering state k): held from the next
        step the plant integrates until a newer one comes. Once every command of the newest
        state is in, that step is integrated at once, and its state sent when it is due."""
        if not 0 <= k <= self.k or k <= self.command_step[i]:
            self.rejections.reject('command_wrong_step', f'{topic} stamped for step {k} '
                                   f'(newest state {self.k}, newest command '
                                   f'{self.command_step[i]})')
            return
        if not self.from_controller(info, k, topic):
            return
        now = time.monotonic_ns()
        self.thrust[i], self.torque[i] = thrust, torque
        self.command_step[i] = k
        self.command_wall[i] = now * 1e-9
        if not self.t0_ns:
            if (self.command_step[~self.lost] >= 0).all():
                # The start: the wall clock runs from the moment every controller has
                # answered state 0 (its first computation, and the first delivery on each
                # path, cost what they cost once); step 0 is sent one period later.
                self.t0_ns = now
                self._integrate_realtime(now * 1e-9)
            return
        self.realtime_record.arrived(i, k, (now - self.t0_ns - k * self.period_ns) * 1e-9)
        if (self._ahead is None and k == self.k
                and (self.command_step[~self.lost] == k).all()):
            # Every command of this step is in: the newest the plant can have by its time.
            self._run_deferred()
            self._integrate_realtime(now * 1e-9)

    def _integrate_realtime(self, now_s: float) -> bool:
        """Integrate step k with the commands held now and prepare state k + 1, sent when due
        (``_release``); False when the run ended (diverged)."""
        k, role = self.k, self.role
        try:
            role.accept(k, self.thrust, self.torque)
        except DivergenceError as exc:
            self._end('diverged', exc)
            return False
        r = self.trace.next_row()
        role.record(self.trace.arrays, r, k)
        self.trace.arrays[trace_layout.STEP_WALL][r] = now_s - self.step_wall
        self.step_wall = now_s
        applied = self.command_step.copy()
        role.integrate()
        self.k += 1
        # The commands as integrated (newer ones may come before these go out).
        self._deferred.append((self._publish_applied, (k, self.thrust.copy(),
                                                       self.torque.copy())))
        if self.k % self.diagnostics_every == 0:
            self._deferred.append((self._publish_realtime_status, (self.k,)))
        sends = [] if self.k == self.steps else self._prepare_state()
        if sends is None:
            return False
        self._ahead = (k, applied, sends)
        self._ahead_due_ns = self.t0_ns + self.k * self.period_ns
        return True

    def _release(self, lateness_s: float) -> None:
        """Send the state prepared by ``_integrate_realtime``, ``lateness_s`` after its time."""
        k, applied, sends = self._ahead
        self._ahead = None
        for send in sends:
            send()
        self.realtime_record.applied(k, applied, lateness_s)
        if self.k == self.steps:
            self._end('complete')

    def _run_deferred(self) -> None:
        """What the detectors and /diagnostics get of the last step, once the commands of
        the new one are in (or, at the latest, before the next step is integrated): off the
        moment the controllers compute, which only the states must reach at once."""
        for publish, args in self._deferred:
            publish(*args)
        self._deferred.clear()

    def _publish_applied(self, k: int, thrust: np.ndarray, torque: np.ndarray) -> None:
        """The commands ``thrust`` (n,), ``torque`` (n, 3) the plants integrated over step k
        (stamped k)."""
        stamp_ns = ns_of_step(k, self.period_s)
        for i, (pub, wire) in enumerate(zip(self.applied_pubs, self.applied_wires)):
            if not self.lost[i]:
                pub.publish(wire.encode(stamp_ns, float(thrust[i]), torque[i]))

    def realtime_values(self, start: int, stop: int) -> dict:
        """What the steps ``start:stop`` measured, as /diagnostics key-values: the
        simulator's lateness, and per agent the deadline misses and the command latency."""
        record = self.realtime_record
        lateness, _, latency = record.window(start, stop)
        ranks = column_ranks(np.column_stack((lateness, latency)))   # p50, p99, max [ms]
        ranks = [[float(v) if np.isfinite(v) else None for v in row] for row in ranks]
        values = {'steps': stop - start, 'lateness_p99_ms': ranks[1][0],
                  'lateness_max_ms': ranks[2][0]}
        misses = record.misses(start, stop)
        for i, agent in enumerate(self.agents):
            values[f'{agent}.deadline_misses'] = int(misses[i])
            values[f'{agent}.latency_p50_ms'] = ranks[0][i + 1]
            values[f'{agent}.latency_max_ms'] = ranks[2][i + 1]
        return values

    def _publish_realtime_status(self, k: int) -> None:
        """The second of sim time before step k on /diagnostics (WARN with a miss or a step
        integrated a period or more late)."""
        self.diagnostics_pub.publish(self._realtime_status(k))

    def _realtime_status(self, stop: int) -> DiagnosticArray:
        values = self.realtime_values(max(0, stop - self.diagnostics_every), stop)
        missed = sum(values[f'{a}.deadline_misses'] for a in self.agents)
        late = (values['lateness_max_ms'] or 0.0) >= self.period_s * 1e3
        warn = bool(missed or late)
        level = DiagnosticStatus.WARN if warn else DiagnosticStatus.OK
        message = (f'{missed} deadline misses, lateness up to {values["lateness_max_ms"]:.2f} ms'
                   if warn else 'every command in time')
        values = {k: ('nan' if v is None else v) for k, v in values.items()}
        array = DiagnosticArray()
        array.header.stamp = stamp_of_step(stop, self.period_s)
        array.status = [status(f'{names.SIMULATOR_NODE}: real time', level, message,
                               names.SIMULATOR_NODE, values)]
        return array

    def _watch_commands(self, now: float) -> None:
        """Real time: a controller that has sent nothing for ``lockstep_timeout_s`` ends the
        run, or loses its agent (on_agent_loss continue)."""
        silent = [i for i in range(len(self.agents))
                  if not self.lost[i] and now - self.command_wall[i] > self.timeout_s]
        if not silent:
            return
        t = self.k * self.period_s
        what = [f'{names.node_fqn(self.agents[i], names.CONTROLLER_NODE)} (newest command '
                f'stamped for step {self.command_step[i]})' for i in silent]
        if not self.continue_on_loss:
            self._end('failed', what=f'step {self.k} (t = {t:.3f} s): no command for more than '
                      f'{self.timeout_s:g} s from: ' + ', '.join(what))
            return
        for i, why in zip(silent, what):
            self._lose(i, f'{why} silent for {self.timeout_s:g} s (step {self.k}, '
                       f't = {t:.3f} s)')
        if self.lost.all():
            self._end('failed', what='every agent lost: ' + '; '.join(
                f'{e["agent"]}: {e["why"]}' for e in self.lost_agents))
