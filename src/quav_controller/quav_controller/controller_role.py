"""The controller role: one control step of the formation controllers of a set of agents,
without any transport. The in-process engine holds one for the whole fleet; a controller node
holds one for its agent and feeds its inbox from its neighbours' messages.

A step k (t = k h) is: ``own = shared_errors(k, state)`` (what the agents share), then, once
the inbox holds what the step needs (``inbox.missing(k)`` is empty), ``command(k, state, own)``.

With ``allocation.enabled`` the controller's demanded (T, M) goes through the priority
allocation (quav_core.allocation) and the command is the allocated wrench ``B f``, inside the
rotors' limits. A controller that asks for it (``uses_actuation``: the saturation-aware ones,
or any with ``controller.anti_windup``) is told after each step what became of its demand:
``actuation(demanded, allocated, achieved)``, the allocated wrench (the naive clip of the rotor
model without the allocation) and the wrench the healthy rotors make of it after the motor lag
(quav_core.allocation.AchievedWrench), each a Command. With
``allocation.motor_lag_compensation_s`` the rotor commands are overdriven from the motor model
(quav_core.allocation.MotorLagCompensation): the command is ``B f_cmd``, the allocated wrench
stays ``B f_alloc`` and the achieved one is the modelled rotors' ``B f``.

With ``allocation.use_diagnosis`` the role holds its own copy of its agents' detector and
diagnosis (quav_fault_detector.detector_role, fed the same measured state and command as the
detector, so the same numbers in process and in a controller node) and, from an isolation on,
allocates for the rotors' diagnosed effectiveness ``lambda``: ``f`` such that ``B diag(lambda) f``
is the demand, blended in from 1 with the time constant ``allocation.diagnosis_blend_s``. The
command stays ``B f`` (what the rotor model inverts); the controller is told the wrenches
``B diag(lambda) f`` of the allocated and the reached thrusts.

With ``rotor_loss.enabled``, an agent whose diagnosis isolates a rotor below
``rotor_loss.failed_below`` of its thrust flies on three rotors from the next step on
(quav_controller.reduced_attitude, holding the measured position of that step, from the
force disturbance its nominal flight estimated: quav_controller.disturbance_estimate): its
command is ``B f`` of that controller's rotor thrusts, and its formation controller's command
is no longer used. ``flight_mode`` (0: the formation controller, 1: three rotors) says which flies.
With ``rotor_loss.leave_consensus`` (the default) such an agent also leaves the formation:
``left`` says so, and is shared with the errors from that step on (the engine's
``inbox.put_all(k, own, leaving)``, ``leaving`` being ``left`` once an agent has left and None
before; a controller node's flag in its error message); each neighbour then takes it out of
its consensus (quav_controller.neighbour_inbox), with X1, X2 over the neighbours still in.

With ``arrivals='real'`` (a controller node with ``distributed.timing: realtime``) the inbox is a
NetworkInbox of real arrivals, with or without the network model: each step uses what has
arrived by then (quav_controller.network_inbox), and no step waits.
"""

import numpy as np

from quav_controller.disturbance_estimate import DisturbanceEstimate
from quav_controller.factory import make_controller
from quav_controller.interface import Command, ERROR_ROWS
from quav_controller.network_inbox import network_links, NetworkInbox
from quav_controller.neighbour_inbox import NeighbourInbox
from quav_controller.reduced_attitude import ReducedAttitudeController
from quav_core.agent_vehicles import agent_bodies, agent_rotors, rotor_constants
from quav_core.allocation import AchievedWrench, MotorLagCompensation, PriorityAllocator
from quav_core.config import Scenario
from quav_core.errors import ConfigError
from quav_core.jit import float_array
from quav_core.state_layout import PX, PZ, STATE_SIZE
from quav_core.trace_layout import CONTROLLER, fields_for, role_fields


class ControllerRole:
    """Controllers ``kind`` (default: the scenario's) of the agents ``indices``; ``streams``:
    each agent's (seed, index) of its network streams in a batch of runs (NetworkInbox)."""

    TRACE_FIELDS = role_fields(CONTROLLER)

    def __init__(self, scenario: Scenario, indices: tuple[int, ...], kind: str | None = None,
                 streams: list[tuple[int, int]] | None = None, arrivals: str = 'modelled'):
        self.indices = tuple(indices)
        self.period_s = scenario.timing.control_period_s
        self.controller = ctrl = make_controller(scenario, self.indices, kind)
        m = len(self.indices)
        self._state_shape, self._errors_shape = (m, STATE_SIZE), (m, ERROR_ROWS, 3)
        # The built-ins' entries for checked arrays; a plugin with only the protocol's
        # local_errors and step has its outputs checked and converted at every step.
        if hasattr(ctrl, 'local_errors_arrays') and hasattr(ctrl, 'step_arrays'):
            self._local_errors, self._step = ctrl.local_errors_arrays, ctrl.step_arrays
        else:
            self._local_errors, self._step = self._plugin_local_errors, self._plugin_step
        self.trace_fields = role_fields(CONTROLLER, fields_for(scenario))
        # A node on the wall clock (arrivals 'real', distributed.timing realtime) takes what
        # has arrived through a NetworkInbox, with or without the network model.
        self.network = scenario.network.enabled or arrivals == 'real'
        self._sets_weights = self.network and hasattr(ctrl, 'sync_weights')
        if scenario.network.enabled and not hasattr(ctrl, 'sync_weights'):
            raise ConfigError('controller.type', kind or scenario.controller.type,
                              'a controller with sync_weights (m, 2) for network.enabled: the '
                              'network model sets the weights of the live edges each step '
                              '(FormationControllerBase has them; docs/plugins.md)')
        if self.network:
            self.inbox = NetworkInbox(scenario, self.indices, streams, arrivals)
            # Errors needed by a neighbour in the same step (an outgoing link of delay 0)
            # go out before the command in the distributed system.
            outgoing = [lk for lk in network_links(scenario, tuple(range(scenario.n_agents)))
                        if lk.sender in self.indices]
            self.errors_before_command = any(lk.delay_steps == 0 for lk in outgoing)
        else:
            self.inbox = NeighbourInbox(scenario.graph.adjacency, self.indices,
                                        scenario.timing.neighbour_delay_steps)
            self.errors_before_command = scenario.timing.neighbour_delay_steps == 0
        self._checked: tuple = (None, None)
        weights = scenario.controller.formation
        self._omegas = (weights.omega1, weights.omega2, weights.omega3, weights.omega4)
        # The rotors of these agents (each its own where agents differ: agent_vehicles).
        *geometry, motor_time_constant_s = rotor_constants(agent_rotors(scenario, self.indices))
        self.allocator = (PriorityAllocator(*geometry, airmode=scenario.allocation.airmode)
                          if scenario.allocation.enabled else None)
        compensation_s = scenario.allocation.motor_lag_compensation_s
        self._compensation = (
            MotorLagCompensation(m, geometry[3], motor_time_constant_s, compensation_s,
                                 self.period_s)
            if self.allocator is not None and compensation_s > 0.0 else None)
        self._feedback = scenario.rotors.enabled and getattr(ctrl, 'uses_actuation', False)
        # allocation.use_diagnosis: this role's own copy of its agents' detectors and diagnosis
        # (the detector role's very computation, on the same state and command), whose
        # effectiveness estimates the allocation uses from the isolation on (module docstring).
        self._diagnoser = None
        if self.allocator is not None and scenario.allocation.use_diagnosis:
            from quav_fault_detector.detector_role import DetectorRole
            self._diagnoser = DetectorRole(scenario, self.indices)
            self._applied = np.ones((m, 4))
            self._blend = 1.0 - np.exp(-self.period_s
                                       / scenario.allocation.diagnosis_blend_s)
        # rotor_loss: the agents flying on three rotors (row -> ReducedAttitudeController).
        self.flight_mode = np.zeros(m, dtype=np.int64)
        self.left = np.zeros(m, dtype=bool)
        self.leaving = None          # ``left`` once an agent has left (the engine passes it on)
        self._three_rotor: dict = {}
        self._rotor_loss = scenario.rotor_loss if scenario.rotor_loss.enabled else None
        self._leave = self._rotor_loss is not None and self._rotor_loss.leave_consensus
        if self._leave and not hasattr(ctrl, 'sync_weights'):
            raise ConfigError('controller.type', kind or scenario.controller.type,
                              'a controller with sync_weights (m, 2) for '
                              'rotor_loss.leave_consensus: the weights of a receiver change '
                              'when a neighbour leaves (FormationControllerBase has them; '
                              'docs/plugins.md)')
        self.disturbance = None
        if self._rotor_loss is not None:
            self._bodies = agent_bodies(scenario, self.indices, believed=True).per_agent(m)
            self._rotors = agent_rotors(scenario, self.indices)
            if self._rotor_loss.disturbance_time_constant_s > 0.0:
                self.disturbance = DisturbanceEstimate(
                    self._bodies.mass_kg, self._bodies.gravity_m_s2, self.period_s,
                    self._rotor_loss.disturbance_time_constant_s)
        if self._feedback:
            # The allocated wrench without the allocation is the rotor model's clip (no lag).
            self._clip = (None if self.allocator is not None
                          else AchievedWrench(m, *geometry, 0.0, self.period_s))
            # With the lag compensation its own rotor model is the achieved wrench's.
            self._achieved = (None if self._compensation is not None else
                              AchievedWrench(m, *geometry, motor_time_constant_s,
                                             self.period_s))

    def shared_errors(self, k: int, state) -> np.ndarray:
        """Errors e1, e1', e1'', e3, e3' ``(m, 5, 3)`` of step k from the states ``(m, 12)``
        (any layout or dtype: checked once here, quav_core.jit.float_array)."""
        state = float_array(state, self._state_shape, 'state')
        own = self.shared_errors_arrays(k, state)
        self._checked = (state, own)
        return own

    def shared_errors_arrays(self, k: int, state: np.ndarray) -> np.ndarray:
        """``shared_errors`` of states that are C-contiguous float64 ``(m, 12)`` already (a
        simulator role's: the in-process engine's path)."""
        return self._local_errors(k * self.period_s, state)

    def command(self, k: int, state, own) -> Command:
        """The command of step k from the states ``(m, 12)``, the own errors ``(m, 5, 3)``
        and the inbox; advances the controllers. The arrays ``shared_errors`` checked and
        returned are not checked again."""
        checked_state, checked_own = self._checked
        if state is not checked_state:
            state = float_array(state, self._state_shape, 'state')
        if own is not checked_own:
            own = float_array(own, self._errors_shape, 'own errors')
        return self.command_arrays(k, state, own)

    def command_arrays(self, k: int, state: np.ndarray, own: np.ndarray) -> Command:
        """``command`` for arrays that are C-contiguous float64 of their shapes already (the
        in-process engine's path: the states of a simulator role, the errors of
        ``shared_errors_arrays``)."""
        nsum = self.inbox.sums(k)
        if self._sets_weights:
            # X1 = omega1 + omega2 deg, X2 = omega3 + omega4 deg over the edges of this step.
            w1, w2, w3, w4 = self._omegas
            sync = self.controller.sync_weights
            sync[:, 0] = w1 + w2 * self.inbox.degree
            sync[:, 1] = w3 + w4 * self.inbox.degree
        elif self.inbox.anyone_left:
            out = self.inbox.left_slots(k)
            if hasattr(self.controller, 'sync_weights'):
                # The receivers with a neighbour out: X1, X2 over those still in (the others
                # keep the weights they were built with, bit for bit).
                rows = out.any(axis=1)
                w1, w2, w3, w4 = self._omegas
                sync, degree = self.controller.sync_weights, self.inbox.degree[rows]
                sync[rows, 0] = w1 + w2 * degree
                sync[rows, 1] = w3 + w4 * degree
        demanded = self._step(k * self.period_s, state, own, nsum)
        if self.allocator is None and not self._feedback:
            return demanded
        if self._diagnoser is None:
            return self._actuate(demanded)
        command = self._actuate_diagnosed(demanded)
        if self._three_rotor:
            command = self._fly_three_rotors(state, command)
        if self.disturbance is not None:
            self.disturbance.step(state, command.thrust_n)
        self._diagnoser.step_arrays(k, state, command.thrust_n, command.torque_b_nm)
        diag = self._diagnoser.diagnosis
        if not (diag.isolated != 0).any():
            return command
        isolated = ((diag.isolated[:, None] >> np.arange(4)) & 1).astype(bool)
        if self._rotor_loss is not None:
            self._switch_failed(state, diag, isolated)
        target = np.where(isolated, diag.effectiveness, 1.0)
        # Blended in with allocation.diagnosis_blend_s (first order): the controller's states,
        # which adapted to the fault before its isolation, unwind as the allocation takes it
        # over (a switch at once makes torque demands that saturate the weak rotor).
        self._applied = self._applied + (target - self._applied) * self._blend
        self.allocator.set_effectiveness(self._applied)
        return command

    def _switch_failed(self, state: np.ndarray, diag, isolated: np.ndarray) -> None:
        """Put every agent with a rotor isolated (``isolated`` (m, 4)) below
        rotor_loss.failed_below on three rotors (from the next step), holding its measured
        position."""
        failed = isolated & (diag.effectiveness < self._rotor_loss.failed_below)
        for i in np.flatnonzero(failed.any(axis=1) & (self.flight_mode == 0)):
            rotor = int(np.argmin(np.where(failed[i], diag.effectiveness[i], np.inf)))
            self._three_rotor[int(i)] = self._three_rotor_controller(int(i), rotor, state[i])
            self.flight_mode[i] = 1
            self.left[i] = self._leave
            if self._leave:
                self.leaving = self.left
            if hasattr(self.controller, 'retired'):
                self.controller.retired = self.flight_mode != 0

    def _three_rotor_controller(self, i: int, rotor: int, state: np.ndarray
                                ) -> ReducedAttitudeController:
        """Agent row ``i``'s three-rotor controller for the failed rotor index ``rotor``, from
        the disturbance its nominal flight estimated."""
        loss, bodies, rotors = self._rotor_loss, self._bodies, self._rotors
        row = min(i, rotors.rows - 1)
        disturbance = (None if self.disturbance is None
                       else self.disturbance.accel_w_m_s2(i))
        return ReducedAttitudeController(
            rotors.allocation()[row], rotor, bodies.mass_kg[i], bodies.gravity_m_s2,
            bodies.inertia_kg_m2[i], bodies.rotational_drag_nm_s_rad, rotors.limit(row), loss,
            state[PX:PZ + 1], disturbance)

    def _fly_three_rotors(self, state: np.ndarray, command: Command) -> Command:
        """``command`` with the rows of the agents on three rotors replaced by ``B f`` of
        their three-rotor controllers."""
        thrust, torque = command.thrust_n.copy(), command.torque_b_nm.copy()
        for i, ctrl in self._three_rotor.items():
            wrench = ctrl.allocation @ ctrl.rotor_thrust_n(state[i], self.period_s)
            thrust[i], torque[i] = wrench[0], wrench[1:]
        return Command(thrust, torque)

    def _actuate_diagnosed(self, demanded: Command) -> Command:
        """``_actuate`` with the allocation for the diagnosed effectiveness: the command is
        ``B f`` (the rotor model inverts B), the allocated and achieved wrenches the
        controller is told are ``B diag(effectiveness) f`` of the allocated and the reached
        thrusts."""
        alloc = self.allocator
        rotor_n = alloc.allocate(demanded.thrust_n, demanded.torque_b_nm)
        if self._compensation is not None:
            command_n, reached_n = self._compensation.step(rotor_n)
            command = Command(*alloc.wrench(command_n))
        else:
            command = Command(*alloc.wrench(rotor_n))
            reached_n = None
        if self._feedback:
            if reached_n is None:
                self._achieved.step(command.thrust_n, command.torque_b_nm)
                reached_n = self._achieved.rotor_thrust_n
            self.controller.actuation(demanded, Command(*alloc.effective_wrench(rotor_n)),
                                      Command(*alloc.effective_wrench(reached_n)))
        return command

    def _actuate(self, demanded: Command) -> Command:
        """The allocated command of ``demanded``, and the controller told (module docstring)."""
        if self._compensation is not None:
            rotor_n = self.allocator.allocate(demanded.thrust_n, demanded.torque_b_nm)
            command_n, reached_n = self._compensation.step(rotor_n)
            if self._feedback:
                self.controller.actuation(demanded, Command(*self.allocator.wrench(rotor_n)),
                                          Command(*self.allocator.wrench(reached_n)))
            return Command(*self.allocator.wrench(command_n))
        if self.allocator is not None:
            allocated = Command(*self.allocator.wrench(
                self.allocator.allocate(demanded.thrust_n, demanded.torque_b_nm)))
        else:
            allocated = Command(*self._clip.step(demanded.thrust_n, demanded.torque_b_nm))
        if self._feedback:
            achieved = Command(*self._achieved.step(allocated.thrust_n, allocated.torque_b_nm))
            self.controller.actuation(demanded, allocated, achieved)
        return allocated if self.allocator is not None else demanded

    def _plugin_local_errors(self, t_s: float, state: np.ndarray) -> np.ndarray:
        return float_array(self.controller.local_errors(t_s, state), self._errors_shape,
                           'local_errors of controller.type')

    def _plugin_step(self, t_s: float, state: np.ndarray, own: np.ndarray,
                     nsum: np.ndarray) -> Command:
        cmd = self.controller.step(t_s, state, own, nsum)
        return Command(float_array(cmd.thrust_n, self._state_shape[:1],
                                   'thrust_n of controller.type'),
                       float_array(cmd.torque_b_nm, (self._state_shape[0], 3),
                                   'torque_b_nm of controller.type'))

    def reference_w_m(self, k: int) -> np.ndarray:
        """Reference positions ``(m, 3)`` [m; world] at step k."""
        return self.controller.reference_at(k * self.period_s)[0]

    def record(self, rows: dict, r: int, k: int, thrust_n, torque_b_nm) -> None:
        """Write this role's trace fields of step k into row ``r`` of ``rows``."""
        ctrl = self.controller
        rows['pos_ref_w_m'][r] = ctrl.reference_at(k * self.period_s)[0]
        rows['euler_ref_rad'][r] = ctrl.attitude_ref_rad
        rows['thrust_n'][r] = thrust_n
        rows['torque_b_nm'][r] = torque_b_nm
        rows['nussbaum_xi'][r] = ctrl.nussbaum_xi
        rows['nussbaum_zeta'][r] = ctrl.nussbaum_zeta
        if 'flight_mode' in rows:
            rows['flight_mode'][r] = self.flight_mode
        if self.network and 'neighbour_age_steps' in rows:   # a batch keeps its own counts
            self.inbox.write_counts(rows, r)
