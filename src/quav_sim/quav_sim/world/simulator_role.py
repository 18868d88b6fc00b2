"""The simulator role: the fault schedule, the plant and the divergence guard of the whole
fleet for one control step, without any transport (the in-process engine and the simulator
node both hold one).

A step k (t = k h) is: ``measured = observe(k)`` (the guard checks the true x_k, the fault
factors of t_k come into force, the sensor errors of step k are drawn), the commands of step k
arrive, ``accept(k, thrust, torque)`` (the guard checks them), ``record(...)``, then
``integrate()`` to x_{k+1} with the accepted commands, through the actuator limits, the rotor
model and the air loads when the scenario has them (quav_sim.world.conditions).

``lose(i)`` takes agent i out of the simulation (its controller node stopped answering,
distributed.on_agent_loss continue): from then on it stays where it was, at rest, the guard no
longer checks it and its commands are not used.
"""

import numpy as np

from quav_controller.reference import make_reference
from quav_core.agent_vehicles import agent_bodies
from quav_core.config import Scenario
from quav_core.jit import float_array
from quav_core.state_layout import EULER, OMEGA, POS, VEL
from quav_core.trace_layout import fields_for, SIMULATOR, role_fields
from quav_sim.world.conditions import air_loads, rotor_faults, rotor_model, sensor_noise
from quav_sim.world.faults import FaultSchedule
from quav_sim.world.guard import check_command_arrays, check_state_arrays, DivergenceCollector
from quav_sim.world.plant import initial_state, QuadrotorFleet, saturate


class SimulatorRole:
    """Plants, faults and guard of every agent of ``scenario``; ``stream_keys``: each agent's
    (seed, agent index) of its random streams when not ``(scenario.seed, i)`` (a batch of runs,
    quav_sim.study.batch)."""

    def __init__(self, scenario: Scenario, stream_keys=None):
        self.scenario = scenario
        self.agent_names = scenario.agent_names
        self.period_s = scenario.timing.control_period_s
        self.trace_fields = role_fields(SIMULATOR, fields_for(scenario))
        bodies = agent_bodies(scenario)
        self.plant = QuadrotorFleet(bodies.mass_kg, bodies.gravity_m_s2, bodies.inertia_kg_m2,
                                    bodies.drag_n_s_m, bodies.rotational_drag_nm_s_rad)
        self.substeps = int(round(self.period_s / scenario.timing.plant_step_s))
        self.faults = FaultSchedule(scenario)
        self.sensors = sensor_noise(scenario, stream_keys)
        self.air = air_loads(scenario, stream_keys)
        self.rotors = rotor_model(scenario)
        self.rotor_faults = rotor_faults(scenario)
        self.reference = make_reference(scenario)
        self.state = initial_state(scenario.agents)
        self.measured = self.state
        self.factors = self.faults.factors(0.0)
        # A batch of runs (quav_sim.study.batch) collects divergences per run instead of raising.
        self.divergence: DivergenceCollector | None = None
        # Agents taken out (``lose``): their rows of ``state`` stay ``_frozen``'s.
        self.lost = np.zeros(len(self.agent_names), dtype=bool)
        self._frozen = None

    def lose(self, i: int) -> None:
        """Take agent ``i`` out of the simulation from now on (module docstring)."""
        if self.lost[i]:
            return
        self.lost[i] = True
        if self._frozen is None:
            self._frozen = self.state.copy()
        self._frozen[i] = self.state[i]
        self._frozen[i, VEL] = 0.0
        self._frozen[i, OMEGA] = 0.0
        self.state = self.state.copy()
        self.state[i] = self._frozen[i]
        self._live = np.flatnonzero(~self.lost)
        self._live_names = tuple(self.agent_names[j] for j in self._live)

    def observe(self, k: int, pos_ref_w_m: np.ndarray | None = None) -> np.ndarray:
        """The measured states ``(n, 12)`` of step k (the true states, ``state``, when the
        sensors are exact) after the guard's check of the true states (raises
        DivergenceError); the fault factors of t_k come into force. ``pos_ref_w_m``
        ``(n, 3)``: the reference positions of step k when the caller has them already (else
        computed)."""
        t = k * self.period_s
        if pos_ref_w_m is None:
            pos_ref_w_m = self.reference.at(t)[0]
        else:
            pos_ref_w_m = float_array(pos_ref_w_m, (len(self.agent_names), 3), 'pos_ref_w_m')
        return self.observe_arrays(k, pos_ref_w_m)

    def observe_arrays(self, k: int, pos_ref_w_m: np.ndarray) -> np.ndarray:
        """``observe`` with reference positions that are C-contiguous float64 ``(n, 3)``
        already (the in-process engine's, computed by its controller role)."""
        t = k * self.period_s
        if self._frozen is not None:
            live = self._live
            check_state_arrays(self._live_names, t, np.ascontiguousarray(self.state[live]),
                               np.ascontiguousarray(pos_ref_w_m[live]), self.scenario.guard)
        elif self.divergence is None:
            check_state_arrays(self.agent_names, t, self.state, pos_ref_w_m,
                               self.scenario.guard)
        else:
            self.divergence.state(self.agent_names, t, self.state, pos_ref_w_m,
                                  self.scenario.guard)
        self.factors = self.faults.factors(t)
        if self.air is not None:
            self._air = self.air.at(k)
        if self.sensors is not None:
            self.measured = self.sensors.measure(k, self.state)
        else:
            self.measured = self.state
        return self.measured

    def accept(self, k: int, thrust_n, torque_b_nm) -> None:
        """Take the commands of step k, thrust ``(n,)`` [N] and torque ``(n, 3)`` [N m; body],
        after the guard's check (raises DivergenceError; ValueError for a wrong shape)."""
        n = len(self.agent_names)
        self.accept_arrays(k, float_array(thrust_n, (n,), 'thrust_n'),
                           float_array(torque_b_nm, (n, 3), 'torque_b_nm'))

    def accept_arrays(self, k: int, thrust_n: np.ndarray, torque_b_nm: np.ndarray) -> None:
        """``accept`` for commands that are C-contiguous float64 of their shapes already (a
        controller role's: the in-process engine's path)."""
        if self._frozen is not None:
            live = self._live
            check_command_arrays(self._live_names, k * self.period_s,
                                 np.ascontiguousarray(thrust_n[live]),
                                 np.ascontiguousarray(torque_b_nm[live]), self.scenario.guard)
        elif self.divergence is None:
            check_command_arrays(self.agent_names, k * self.period_s, thrust_n, torque_b_nm,
                                 self.scenario.guard)
        else:
            self.divergence.command(self.agent_names, k * self.period_s, thrust_n,
                                    torque_b_nm, self.scenario.guard)
        thrust, torque = saturate(thrust_n, torque_b_nm, self.scenario.limits)
        if self.rotors is not None:
            # What the rotors make of the command (saturation, lag, rotor faults of t_k).
            thrust, torque = self.rotors.step(k * self.period_s, thrust, torque,
                                              self.rotor_faults)
        self._wrench = (thrust, torque)

    def integrate(self) -> np.ndarray:
        """Advance every plant one control period with the accepted commands held and the
        factors in force (the wrench ``accept`` made of the command, the air loads of the
        step, then RK4); returns the new true states."""
        thrust, torque = self._wrench
        self.state = self.plant.step_arrays(self.state, thrust, torque, self.factors,
                                            self.period_s, self.substeps,
                                            None if self.air is None else self._air)
        if self._frozen is not None:
            self.state[self.lost] = self._frozen[self.lost]
        return self.state

    def record(self, rows: dict, r: int, k: int) -> None:
        """Write this role's trace fields of step k (before ``integrate``) into row ``r``."""
        x = self.state
        rows['t_s'][r] = k * self.period_s
        rows['pos_w_m'][r] = x[:, POS]
        rows['vel_w_m_s'][r] = x[:, VEL]
        rows['euler_rad'][r] = x[:, EULER]
        rows['omega_b_rad_s'][r] = x[:, OMEGA]
        rows['fault_k'][r] = self.factors
        if self.sensors is not None:
            rows['state_measured'][r] = self.measured
        if self.air is not None:
            rows['wind_w_m_s'][r] = self.air.wind_w_m_s()
        if self.rotors is not None:
            rows['rotor_thrust_n'][r] = self.rotors.rotor_thrust_n
