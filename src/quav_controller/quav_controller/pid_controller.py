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
from quav_core.config import Scenario
from quav_core.jit import kernel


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
        m = acc_ref.shape[0]
        self._int_pos, accel = self._pid(own_errors, neighbour_sum, 0, self.x1, self.omega2,
                                         self._int_pos, acc_ref, self.kp, self.kd, self.ki,
                                         self.gravity_m_s2)
        thrust, attitude_des = self._thrust_and_attitude(t_s, accel)
        self._int_att, ang_accel = self._pid(own_errors, neighbour_sum, 3, self.x2, self.omega4,
                                             self._int_att, np.zeros((m, 3)), self.kpa,
                                             self.kda, self.kia, 0.0)
        self._commit(own_errors, attitude_des, None)
        return self._command(thrust, ang_accel)

    def _pid(self, own, nsum, row, weight, omega, integral, base, kp, kd, ki, lift):
        new_integral, out = np.empty_like(integral), np.empty_like(integral)
        _pid_law(own, nsum, row, weight, omega, integral, self.period_s, base, kp, kd, ki, lift,
                 new_integral, out)
        return new_integral, out


@kernel
def _pid_law(own, nsum, row, weight, omega, integral, period_s, base, kp, kd, ki, lift,
             new_integral, out):
    """For error rows ``row`` (E1 or E3) and ``row + 1``: the synchronised error
    ``E = weight e + omega sum`` (eqs 22-23, 35-36), its integral advanced one period, and
    ``out = base - Kp E - Kd E' - Ki int E`` plus ``lift`` on z (gravity, for R U = a - G)."""
    for i in range(own.shape[0]):
        for c in range(3):
            e = weight[i, 0] * own[i, row, c] + omega * nsum[i, row, c]
            e_dot = weight[i, 0] * own[i, row + 1, c] + omega * nsum[i, row + 1, c]
            new_integral[i, c] = integral[i, c] + period_s * e
            out[i, c] = base[i, c] - kp[c] * e - kd[c] * e_dot - ki[c] * new_integral[i, c]
            if c == 2:
                out[i, c] = out[i, c] + lift
