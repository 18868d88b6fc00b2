"""PID baseline on the same synchronised errors (docs/design.md 1.7), for the Figure 11 comparison.

Position: ``a = x1d'' - Kp E1 - Kd E1' - Ki int E1``, ``R U = a - G``, then eq 31.
Attitude: ``J^-1 M = -Kpa E3 - Kda E3' - Kia int E3``.

Gain rule (not tuned to win or lose): the closed loop of each axis has the poles of the
Nussbaum loop at its nominal point Y = 1, ``s^2 + (K11 + K12) s + (K11 K12 + 1)`` (and
``K21, K22`` for attitude; all four from ``controller.gains``), plus one integral pole at
``-r wn`` with ``wn = sqrt(K11 K12 + 1)`` and ``r = controller.pid.integral_pole_ratio``:
``(s^2 + a1 s + a0)(s + r wn) = s^3 + Kd s^2 + Kp s + Ki``.
"""

import numpy as np

from quav_controller.formation_base import (ATTITUDE_LOOP, FormationControllerBase, K11, K12,
                                            K21, K22, POSITION_LOOP)
from quav_controller.interface import Command, E1, E1_DOT, E3, E3_DOT
from quav_core.config import Scenario
from quav_core.jit import kernel

# Columns of PidController's parameters ``(2, PID_PARAMS)``, one row per loop (POSITION_LOOP,
# ATTITUDE_LOOP): the weight of the neighbours' errors (omega2, omega4), the control period
# [s], the constant added on z (g in the position loop, for R U = a - G; 0 in the attitude
# loop), and Kp, Kd, Ki (three entries each, per axis).
NEIGHBOUR_WEIGHT, PERIOD, LIFT, KP, KD, KI = 0, 1, 2, 3, 6, 9
PID_PARAMS = 12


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
        self._ratio = scenario.controller.pid.integral_pole_ratio
        self.kp, self.kd, self.ki = pid_gains(self.k11, self.k12, self._ratio)
        self.kpa, self.kda, self.kia = pid_gains(self.k21, self.k22, self._ratio)
        m = len(self.agent_names)
        # Per agent and loop (the gains may differ between agents: set_gains).
        self._pid_params = np.empty((m, 2, PID_PARAMS))
        for loop, weight, lift in ((POSITION_LOOP, self.omega2, self.gravity_m_s2),
                                   (ATTITUDE_LOOP, self.omega4, 0.0)):
            row = self._pid_params[:, loop]
            row[:, NEIGHBOUR_WEIGHT], row[:, PERIOD], row[:, LIFT] = weight, self.period_s, lift
        self._gains_changed(slice(None))
        self._int_pos = np.zeros((m, 3))
        self._int_att = np.zeros((m, 3))

    def _gains_changed(self, rows) -> None:
        """Kp, Kd, Ki of the agents ``rows`` from their law_params gains."""
        k = self.law_params[rows]
        for loop, (a, b) in ((POSITION_LOOP, (K11, K12)),
                             (ATTITUDE_LOOP, (K21, K22))):
            gains = pid_gains(k[:, a:a + 3], k[:, b:b + 3], self._ratio)
            for first, gain in zip((KP, KD, KI), gains):
                self._pid_params[rows, loop, first:first + 3] = gain

    def step_arrays(self, t_s: float, state: np.ndarray, own_errors: np.ndarray,
             neighbour_sum: np.ndarray) -> Command:
        """PID thrust and torque; advances the integrators and the filters."""
        _, _, acc_ref = self.reference_at(t_s)
        self._before = (self._int_pos, self._int_att)
        self._int_pos, accel = self._pid(own_errors, neighbour_sum, POSITION_LOOP,
                                         self._int_pos, acc_ref)
        thrust, attitude_des = self._thrust_and_attitude(t_s, accel)
        self._int_att, ang_accel = self._pid(own_errors, neighbour_sum, ATTITUDE_LOOP,
                                             self._int_att, self._zeros)
        self._commit(own_errors, attitude_des, None)
        return self._command(thrust, ang_accel)

    def _hold(self, thrust_saturated: np.ndarray, torque_saturated: np.ndarray) -> None:
        """Conditional integration: the position integrators of an agent whose thrust
        saturated, and the attitude integrator of each saturated torque axis, keep their
        values of before the step."""
        pos_before, att_before = self._before
        self._int_pos = np.where(thrust_saturated[:, None], pos_before, self._int_pos)
        self._int_att = np.where(torque_saturated, att_before, self._int_att)

    def _pid(self, own, nsum, loop, integral, base):
        new_integral, out = np.empty_like(integral), np.empty_like(integral)
        _pid_law(own, nsum, loop, self.sync_weights, self._pid_params, integral, base,
                 new_integral, out)
        return new_integral, out


@kernel
def _pid_law(own, nsum, loop, sync_weights, params, integral, base, new_integral, out):
    """For the error rows of ``loop`` (E1 and E1' or E3 and E3'): the synchronised error
    ``E = X e + omega sum`` (eqs 22-23, 35-36), its integral advanced one period, and
    ``out = base - Kp E - Kd E' - Ki int E`` plus LIFT on z (gravity, for R U = a - G), with
    the gains of ``params[i, loop]`` for agent i."""
    row = E1 if loop == POSITION_LOOP else E3
    rate_row = E1_DOT if loop == POSITION_LOOP else E3_DOT
    for i in range(own.shape[0]):
        omega, period_s = params[i, loop, NEIGHBOUR_WEIGHT], params[i, loop, PERIOD]
        lift = params[i, loop, LIFT]
        weight = sync_weights[i, loop]
        for c in range(3):
            e = weight * own[i, row, c] + omega * nsum[i, row, c]
            e_dot = weight * own[i, rate_row, c] + omega * nsum[i, rate_row, c]
            new_integral[i, c] = integral[i, c] + period_s * e
            out[i, c] = (base[i, c] - params[i, loop, KP + c] * e
                         - params[i, loop, KD + c] * e_dot
                         - params[i, loop, KI + c] * new_integral[i, c])
            if c == 2:
                out[i, c] = out[i, c] + lift
