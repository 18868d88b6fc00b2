"""PID baseline on the same synchronised errors (DESIGN 1.7), for the Figure 11 comparison.

Position: ``a = x1d'' - Kp E1 - Kd E1' - Ki int E1``, ``R U = a - G``, then eq 31.
Attitude: ``J^-1 M = -Kpa E3 - Kda E3' - Kia int E3``.

Gain rule (not tuned to win or lose): the closed loop of each axis has the poles of the
Nussbaum loop at its nominal point Y = 1, ``s^2 + (K11 + K12) s + (K11 K12 + 1)`` (and
``K21, K22`` for attitude), plus one integral pole at ``-r wn`` with ``wn = sqrt(K11 K12 + 1)``
and ``r = controller.pid.integral_pole_ratio``:
``(s^2 + a1 s + a0)(s + r wn) = s^3 + Kd s^2 + Kp s + Ki``.
"""

import numpy as np

from quav_controller.formation_base import FormationControllerBase
from quav_controller.interface import Command
from quav_msgs_py.config import Scenario


def pid_gains(k_a: np.ndarray, k_b: np.ndarray, integral_pole_ratio: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Kp, Kd, Ki) placing the nominal backstepping poles plus one integral pole."""
    a1 = k_a + k_b
    a0 = k_a * k_b + 1.0
    pole = integral_pole_ratio * np.sqrt(a0)
    return a0 + pole * a1, a1 + pole, pole * a0


class PidController(FormationControllerBase):
    """PID formation controller for the agents ``indices`` of ``scenario``."""

    def __init__(self, scenario: Scenario, indices: tuple[int, ...]):
        super().__init__(scenario, indices)
        gains = scenario.controller.nussbaum
        ratio = scenario.controller.pid.integral_pole_ratio
        self.kp, self.kd, self.ki = pid_gains(np.array(gains.k11), np.array(gains.k12), ratio)
        self.kpa, self.kda, self.kia = pid_gains(np.array(gains.k21), np.array(gains.k22), ratio)
        m = len(self.agent_names)
        self._int_pos = np.zeros((m, 3))
        self._int_att = np.zeros((m, 3))

    def step(self, t_s: float, state: np.ndarray, own_errors: np.ndarray,
             neighbour_sum: np.ndarray) -> Command:
        """PID thrust and torque; advances the integrators and the filters."""
        _, _, acc_ref = self.reference_at(t_s)
        e_pos, e_pos_dot = self._synchronised_position(own_errors, neighbour_sum)
        self._int_pos = self._int_pos + self.period_s * e_pos
        accel = acc_ref - self.kp * e_pos - self.kd * e_pos_dot - self.ki * self._int_pos
        thrust, attitude_des = self._thrust_and_attitude(t_s, accel - self.gravity_w_m_s2)
        e_att, e_att_dot = self._synchronised_attitude(own_errors, neighbour_sum)
        self._int_att = self._int_att + self.period_s * e_att
        ang_accel = -self.kpa * e_att - self.kda * e_att_dot - self.kia * self._int_att
        self._commit(own_errors, attitude_des, None)
        return self._command(thrust, ang_accel)
