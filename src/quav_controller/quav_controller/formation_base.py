"""What every formation controller shares: parameters, references, errors, backstepping laws.

The position and attitude laws are those of DESIGN 1.4 and 1.5 (eqs 24, 27, 37, 40) up to the
point where a controller turns the nominal inputs ``u`` and ``ua`` into commands; the
subclasses differ only in that last step.
"""

import math

import numpy as np

from quav_controller.attitude_extraction import desired_attitude
from quav_controller.command_filter import CommandFilter
from quav_controller.interface import Command, E1_DOT
from quav_controller.reference import CircleReference
from quav_core.config import Scenario
from quav_core.errors import ConfigError, DivergenceError
from quav_core.graph import laplacian
from quav_core.jit import kernel


class FormationControllerBase:
    """Shared machinery of the controllers for the agents ``indices`` of ``scenario``."""

    def __init__(self, scenario: Scenario, indices: tuple[int, ...]):
        if not indices or any(not 0 <= i < scenario.n_agents for i in indices):
            raise ConfigError('agent indices', indices, f'indices in 0..{scenario.n_agents - 1}')
        idx = list(indices)
        self.agent_names = tuple(scenario.agent_names[i] for i in idx)
        self.period_s = scenario.timing.control_period_s
        veh = scenario.vehicle
        self.mass_kg = float(veh.mass_kg)
        self.inertia_kg_m2 = np.array(veh.inertia_kg_m2)
        self.gravity_m_s2 = float(veh.gravity_m_s2)
        self.gravity_w_m_s2 = np.array([0.0, 0.0, -veh.gravity_m_s2])
        weights = scenario.controller.formation
        lap_diag = np.diag(laplacian(np.asarray(scenario.graph.adjacency)))[idx]
        self.x1 = np.ascontiguousarray((weights.omega1 + weights.omega2 * lap_diag)[:, None])
        self.x2 = np.ascontiguousarray((weights.omega3 + weights.omega4 * lap_diag)[:, None])
        self.omega2 = float(weights.omega2)
        self.omega4 = float(weights.omega4)
        self.reference = CircleReference.from_agents([scenario.agents[i] for i in idx])
        self._yaw_rad = np.ascontiguousarray(self.reference.yaw_rad, dtype=float)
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
        self._zeros = np.zeros((len(idx), 3))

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
        has_prev = self._prev_vel_err is not None
        prev = self._prev_vel_err if has_prev else pos_ref
        out = np.empty((state.shape[0], 5, 3))
        _shared_errors(state, pos_ref, vel_ref, prev,
                       has_prev, self._attitude_filter.value, self._attitude_filter.rate,
                       self.period_s, out)
        return out

    # -- pieces for the subclasses ------------------------------------------------------------

    def _position_law(self, t_s: float, state: np.ndarray, own: np.ndarray, nsum: np.ndarray,
                      k11: np.ndarray, k12: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nominal input u of eq 27 and the velocity error e2 = x2 - x2d (eq 24)."""
        _, vel_ref, acc_ref = self.reference_at(t_s)
        u, vel_err = np.empty_like(vel_ref), np.empty_like(vel_ref)
        _position_law(state, own,
                      nsum, vel_ref, acc_ref, self.x1,
                      self.omega2, k11, k12, self.gravity_m_s2, u, vel_err)
        return u, vel_err

    def _thrust_and_attitude(self, t_s: float, accel_cmd: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
        """Thrust [N] and desired attitude x3d [rad] from R U (eq 31)."""
        m = accel_cmd.shape[0]
        attitude, thrust = np.empty((m, 3)), np.empty(m)
        bad = desired_attitude(accel_cmd, self._yaw_rad,
                               self.mass_kg, attitude, thrust)
        if bad >= 0:
            raise DivergenceError(self.agent_names[bad], t_s,
                                  f'vertical acceleration command Uz = {accel_cmd[bad, 2]:.4g} '
                                  'm/s^2 is not positive (eq 31 needs Uz > 0)')
        return thrust, attitude

    def _attitude_law(self, state: np.ndarray, own: np.ndarray, nsum: np.ndarray,
                      k21: np.ndarray, k22: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nominal input ua of eq 40, the rate error e4 and the rate reference x4d (eq 37)."""
        filt = self._rate_filter
        m = state.shape[0]
        ua, rate_err, rate_des = np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3))
        _attitude_law(
            state, own, nsum,
            self._attitude_filter.rate, self._zeros if filt is None else filt.rate, self.x2,
            self.omega4, k21, k22, self.inertia_kg_m2, ua, rate_err, rate_des)
        if filt is None:
            self._rate_filter = CommandFilter(*self._filter_args, initial=rate_des)
        return ua, rate_err, rate_des

    def _commit(self, own: np.ndarray, attitude_des: np.ndarray,
                rate_des: np.ndarray | None) -> None:
        """Advance the filters and the backward difference to the next step."""
        # The filters' updates make new arrays, so the old ones can be kept without copies.
        self._attitude_ref = self._attitude_filter.value
        self._attitude_filter.update(attitude_des)
        if rate_des is not None and self._rate_filter is not None:
            self._rate_filter.update(rate_des)
        self._prev_vel_err = np.ascontiguousarray(own[:, E1_DOT])

    def _command(self, thrust_n: np.ndarray, ang_accel_cmd: np.ndarray) -> Command:
        return Command(thrust_n=thrust_n, torque_b_nm=self.inertia_kg_m2 * ang_accel_cmd)


# -- kernels (quav_core.jit): the laws of DESIGN 1.4-1.5 written out per agent and axis. The
# Euler-rate matrix H, its inverse and f(omega) are those of quav_core.rigid_body;
# test_formation_laws checks these kernels against the rigid_body forms.

@kernel
def _wrap(angle):
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@kernel
def _shared_errors(state, pos_ref, vel_ref, prev_vel_err, has_prev, att_value, att_rate,
                   period_s, out):
    for i in range(state.shape[0]):
        for c in range(3):
            vel_err = state[i, 3 + c] - vel_ref[i, c]
            out[i, 0, c] = state[i, c] - pos_ref[i, c]
            out[i, 1, c] = vel_err
            out[i, 2, c] = (vel_err - prev_vel_err[i, c]) / period_s if has_prev else 0.0
            out[i, 3, c] = _wrap(state[i, 6 + c] - att_value[i, c])
        sphi, cphi = math.sin(state[i, 6]), math.cos(state[i, 6])
        p, q, r = state[i, 9], state[i, 10], state[i, 11]
        q_s_r_c = q * sphi + r * cphi
        out[i, 4, 0] = (p + q_s_r_c * math.tan(state[i, 7])) - att_rate[i, 0]
        out[i, 4, 1] = (q * cphi - r * sphi) - att_rate[i, 1]
        out[i, 4, 2] = q_s_r_c / math.cos(state[i, 7]) - att_rate[i, 2]


@kernel
def _position_law(state, own, nsum, vel_ref, acc_ref, x1, omega2, k11, k12, gravity_m_s2, u,
                  vel_err):
    for i in range(state.shape[0]):
        for c in range(3):
            e_sync = x1[i, 0] * own[i, 0, c] + omega2 * nsum[i, 0, c]
            e_sync_dot = x1[i, 0] * own[i, 1, c] + omega2 * nsum[i, 1, c]
            vel_des = vel_ref[i, c] - (k11[c] * e_sync + omega2 * nsum[i, 1, c]) / x1[i, 0]
            vel_des_dot = acc_ref[i, c] - (k11[c] * e_sync_dot + omega2 * nsum[i, 2, c]) / x1[i, 0]
            err = state[i, 3 + c] - vel_des
            gravity = gravity_m_s2 if c == 2 else 0.0
            u[i, c] = vel_des_dot + gravity - x1[i, 0] * e_sync - k12[c] * err
            vel_err[i, c] = err


@kernel
def _attitude_law(state, own, nsum, att_rate, rate_filter_rate, x2, omega4, k21, k22,
                  inertia_kg_m2, ua, rate_err, rate_des):
    m = state.shape[0]
    jx, jy, jz = inertia_kg_m2[0], inertia_kg_m2[1], inertia_kg_m2[2]
    e_sync = np.empty(3)
    inner = np.empty(3)
    for i in range(m):
        for c in range(3):
            e_sync[c] = x2[i, 0] * own[i, 3, c] + omega4 * nsum[i, 3, c]
            inner[c] = att_rate[i, c] - (k21[c] * e_sync[c] + omega4 * nsum[i, 4, c]) / x2[i, 0]
        sphi, cphi = math.sin(state[i, 6]), math.cos(state[i, 6])
        sth, cth = math.sin(state[i, 7]), math.cos(state[i, 7])
        tth = math.tan(state[i, 7])
        # x4d = H^-1 inner, H^-1 = [[1, 0, -sth], [0, cphi, sphi cth], [0, -sphi, cphi cth]]
        rate_des[i, 0] = inner[0] - sth * inner[2]
        rate_des[i, 1] = cphi * inner[1] + sphi * cth * inner[2]
        rate_des[i, 2] = -sphi * inner[1] + cphi * cth * inner[2]
        # H^T (x2 E3), H = [[1, sphi tth, cphi tth], [0, cphi, -sphi], [0, sphi/cth, cphi/cth]]
        v0, v1, v2 = x2[i, 0] * e_sync[0], x2[i, 0] * e_sync[1], x2[i, 0] * e_sync[2]
        coupling0 = v0
        coupling1 = sphi * tth * v0 + cphi * v1 + sphi / cth * v2
        coupling2 = cphi * tth * v0 - sphi * v1 + cphi / cth * v2
        p, q, r = state[i, 9], state[i, 10], state[i, 11]
        gyro0 = (jy - jz) / jx * q * r
        gyro1 = (jz - jx) / jy * r * p
        gyro2 = (jx - jy) / jz * p * q
        for c in range(3):
            rate_err[i, c] = state[i, 9 + c] - rate_des[i, c]
        ua[i, 0] = rate_filter_rate[i, 0] - gyro0 - k22[0] * rate_err[i, 0] - coupling0
        ua[i, 1] = rate_filter_rate[i, 1] - gyro1 - k22[1] * rate_err[i, 1] - coupling1
        ua[i, 2] = rate_filter_rate[i, 2] - gyro2 - k22[2] * rate_err[i, 2] - coupling2
