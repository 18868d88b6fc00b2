"""What every formation controller shares: parameters, references, errors, backstepping laws.

The position and attitude laws are those of DESIGN 1.4 and 1.5 (eqs 24, 27, 37, 40) up to the
point where a controller turns the nominal inputs ``u`` and ``ua`` into commands; the
subclasses differ only in that last step.
"""

import numpy as np

from quav_controller.attitude_extraction import extract_attitude
from quav_controller.command_filter import CommandFilter
from quav_controller.interface import Command, E1, E1_DDOT, E1_DOT, E3, E3_DOT
from quav_controller.reference import CircleReference
from quav_msgs_py.state_layout import EULER, OMEGA, POS, VEL
from quav_msgs_py.config import Scenario
from quav_msgs_py.errors import ConfigError, DivergenceError
from quav_msgs_py.graph import laplacian
from quav_msgs_py.rigid_body import (euler_rate_matrix, euler_rate_matrix_inv, euler_rates,
                                     gyroscopic_accel, wrap_angle)


class FormationControllerBase:
    """Shared machinery of the controllers for the agents ``indices`` of ``scenario``."""

    def __init__(self, scenario: Scenario, indices: tuple[int, ...]):
        if not indices or any(not 0 <= i < scenario.n_agents for i in indices):
            raise ConfigError('agent indices', indices, f'indices in 0..{scenario.n_agents - 1}')
        idx = list(indices)
        self.agent_names = tuple(scenario.agent_names[i] for i in idx)
        self.period_s = scenario.timing.control_period_s
        veh = scenario.vehicle
        self.mass_kg = veh.mass_kg
        self.inertia_kg_m2 = np.array(veh.inertia_kg_m2)
        self.gravity_w_m_s2 = np.array([0.0, 0.0, -veh.gravity_m_s2])
        weights = scenario.controller.formation
        lap_diag = np.diag(laplacian(np.asarray(scenario.graph.adjacency)))[idx]
        self.x1 = (weights.omega1 + weights.omega2 * lap_diag)[:, None]
        self.x2 = (weights.omega3 + weights.omega4 * lap_diag)[:, None]
        self.omega2 = weights.omega2
        self.omega4 = weights.omega4
        self.reference = CircleReference.from_agents([scenario.agents[i] for i in idx])
        filt = scenario.controller.command_filter
        self._filter_args = (filt.natural_freq_rad_s, filt.damping, self.period_s)
        level = np.zeros((len(idx), 3))
        level[:, 2] = self.reference.yaw_rad
        self._attitude_filter = CommandFilter(*self._filter_args, initial=level)
        self._rate_filter: CommandFilter | None = None
        self._prev_vel_err: np.ndarray | None = None
        self._ref_t_s: float | None = None
        self._ref: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._attitude_ref = self._attitude_filter.value.copy()
        self._nan = np.full((len(idx), 3), np.nan)

    # -- the shared part of the contract ------------------------------------------------------

    @property
    def attitude_ref_rad(self) -> np.ndarray:
        """Attitude reference used at the last step, ``(m, 3)`` [rad]."""
        return self._attitude_ref

    @property
    def nussbaum_xi(self) -> np.ndarray:
        """NaN: this controller has no position-loop Nussbaum variables."""
        return self._nan

    @property
    def nussbaum_zeta(self) -> np.ndarray:
        """NaN: this controller has no attitude-loop Nussbaum variables."""
        return self._nan

    def reference_at(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference position, velocity, acceleration at ``t_s``, each ``(m, 3)`` (cached)."""
        if self._ref_t_s != t_s:
            self._ref = self.reference.at(t_s)
            self._ref_t_s = t_s
        return self._ref

    def local_errors(self, t_s: float, state: np.ndarray) -> np.ndarray:
        """Errors e1, e1', e1'', e3, e3' of each agent at the start of the step, ``(m, 5, 3)``.

        e1'' is the backward difference of e1' (zero at the first step); e3 is measured
        against the command-filtered attitude reference.
        """
        pos_ref, vel_ref, _ = self.reference_at(t_s)
        vel_err = state[:, VEL] - vel_ref
        if self._prev_vel_err is None:
            acc_err = np.zeros_like(vel_err)
        else:
            acc_err = (vel_err - self._prev_vel_err) / self.period_s
        euler = state[:, EULER]
        att_err = wrap_angle(euler - self._attitude_filter.value)
        euler_rate = euler_rates(euler, state[:, OMEGA])
        att_rate_err = euler_rate - self._attitude_filter.rate
        return np.stack((state[:, POS] - pos_ref, vel_err, acc_err, att_err, att_rate_err),
                        axis=1)

    # -- pieces for the subclasses ------------------------------------------------------------

    def _synchronised_position(self, own: np.ndarray, nsum: np.ndarray
                               ) -> tuple[np.ndarray, np.ndarray]:
        """E1 and its derivative (eqs 22-23)."""
        e_sync = self.x1 * own[:, E1] + self.omega2 * nsum[:, E1]
        e_sync_dot = self.x1 * own[:, E1_DOT] + self.omega2 * nsum[:, E1_DOT]
        return e_sync, e_sync_dot

    def _synchronised_attitude(self, own: np.ndarray, nsum: np.ndarray
                               ) -> tuple[np.ndarray, np.ndarray]:
        """E3 and its derivative (eqs 35-36)."""
        e_sync = self.x2 * own[:, E3] + self.omega4 * nsum[:, E3]
        e_sync_dot = self.x2 * own[:, E3_DOT] + self.omega4 * nsum[:, E3_DOT]
        return e_sync, e_sync_dot

    def _position_law(self, t_s: float, state: np.ndarray, own: np.ndarray, nsum: np.ndarray,
                      k11: np.ndarray, k12: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nominal input u of eq 27 and the velocity error e2 = x2 - x2d (eq 24)."""
        _, vel_ref, acc_ref = self.reference_at(t_s)
        e_sync, e_sync_dot = self._synchronised_position(own, nsum)
        vel_des = vel_ref - (k11 * e_sync + self.omega2 * nsum[:, E1_DOT]) / self.x1
        vel_des_dot = acc_ref - (k11 * e_sync_dot + self.omega2 * nsum[:, E1_DDOT]) / self.x1
        vel_err = state[:, VEL] - vel_des
        u = vel_des_dot - self.gravity_w_m_s2 - self.x1 * e_sync - k12 * vel_err
        return u, vel_err

    def _thrust_and_attitude(self, t_s: float, accel_cmd: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
        """Thrust [N] and desired attitude x3d [rad] from R U (eq 31)."""
        bad = ~(accel_cmd[:, 2] > 0.0)
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise DivergenceError(self.agent_names[k], t_s,
                                  f'vertical acceleration command Uz = {accel_cmd[k, 2]:.4g} '
                                  'm/s^2 is not positive (eq 31 needs Uz > 0)')
        roll, pitch, thrust = extract_attitude(accel_cmd, self.reference.yaw_rad, self.mass_kg)
        return thrust, np.stack((roll, pitch, self.reference.yaw_rad), axis=-1)

    def _attitude_law(self, state: np.ndarray, own: np.ndarray, nsum: np.ndarray,
                      k21: np.ndarray, k22: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nominal input ua of eq 40, the rate error e4 and the rate reference x4d (eq 37)."""
        euler, omega = state[:, EULER], state[:, OMEGA]
        e_sync, _ = self._synchronised_attitude(own, nsum)
        inner = (self._attitude_filter.rate
                 - (k21 * e_sync + self.omega4 * nsum[:, E3_DOT]) / self.x2)
        rate_des = np.einsum('mij,mj->mi', euler_rate_matrix_inv(euler), inner)
        if self._rate_filter is None:
            self._rate_filter = CommandFilter(*self._filter_args, initial=rate_des)
        rate_err = omega - rate_des
        coupling = np.einsum('mji,mj->mi', euler_rate_matrix(euler), self.x2 * e_sync)
        ua = (self._rate_filter.rate - gyroscopic_accel(omega, self.inertia_kg_m2)
              - k22 * rate_err - coupling)
        return ua, rate_err, rate_des

    def _commit(self, own: np.ndarray, attitude_des: np.ndarray,
                rate_des: np.ndarray | None) -> None:
        """Advance the filters and the backward difference to the next step."""
        self._attitude_ref = self._attitude_filter.value.copy()
        self._attitude_filter.update(attitude_des)
        if rate_des is not None and self._rate_filter is not None:
            self._rate_filter.update(rate_des)
        self._prev_vel_err = own[:, E1_DOT].copy()

    def _command(self, thrust_n: np.ndarray, ang_accel_cmd: np.ndarray) -> Command:
        return Command(thrust_n=thrust_n, torque_b_nm=self.inertia_kg_m2 * ang_accel_cmd)
