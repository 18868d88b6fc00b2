"""The paper's distributed consensus fault-tolerant controller (eqs 24, 27, 31, 37, 40).

The unknown fault factors multiply the control direction; a Nussbaum gain Y(xi) on each axis
of the position loop and Y(zeta) on each axis of the attitude loop finds its magnitude and sign
by itself. ``update='semi_implicit'`` advances xi and zeta first and uses Y of the new value in
the same step (DESIGN 1.6); ``'forward_euler'`` uses the old value and is unstable at 1 ms.
Y(s) = s^2 cos(s) is quav_controller.nussbaum's, inlined in the update kernel.
"""

import math

import numpy as np

from quav_controller.formation_base import FormationControllerBase
from quav_controller.interface import Command
from quav_core.config import Scenario
from quav_core.jit import kernel


class NussbaumController(FormationControllerBase):
    """Nussbaum FTC for the agents ``indices`` of ``scenario``."""

    def __init__(self, scenario: Scenario, indices: tuple[int, ...]):
        super().__init__(scenario, indices)
        gains = scenario.controller.nussbaum
        self.k11, self.k12 = np.array(gains.k11), np.array(gains.k12)
        self.k21, self.k22 = np.array(gains.k21), np.array(gains.k22)
        self.gamma_xi, self.gamma_zeta = float(gains.gamma_xi), float(gains.gamma_zeta)
        self.semi_implicit = gains.update == 'semi_implicit'
        m = len(self.agent_names)
        self._xi = np.tile(np.array(gains.xi0, dtype=float), (m, 1))
        self._zeta = np.tile(np.array(gains.zeta0, dtype=float), (m, 1))

    @property
    def nussbaum_xi(self) -> np.ndarray:
        """Position-loop Nussbaum variables xi after the last step, ``(m, 3)``."""
        return self._xi

    @property
    def nussbaum_zeta(self) -> np.ndarray:
        """Attitude-loop Nussbaum variables zeta after the last step, ``(m, 3)``."""
        return self._zeta

    def step(self, t_s: float, state: np.ndarray, own_errors: np.ndarray,
             neighbour_sum: np.ndarray) -> Command:
        """Thrust and torque of eqs 27, 31 and 40; advances xi, zeta and the filters."""
        u, vel_err = self._position_law(t_s, state, own_errors, neighbour_sum,
                                        self.k11, self.k12)
        self._xi, accel_cmd = self._update(self._xi, self.gamma_xi, vel_err, u)
        thrust, attitude_des = self._thrust_and_attitude(t_s, accel_cmd)
        ua, rate_err, rate_des = self._attitude_law(state, own_errors, neighbour_sum,
                                                    self.k21, self.k22)
        self._zeta, ang_accel_cmd = self._update(self._zeta, self.gamma_zeta, rate_err, ua)
        self._commit(own_errors, attitude_des, rate_des)
        return self._command(thrust, ang_accel_cmd)

    def _update(self, var: np.ndarray, gamma: float, err: np.ndarray, u: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        """(new Nussbaum variable, Y u) for the configured discrete update."""
        new, out = np.empty_like(var), np.empty_like(var)
        _nussbaum_update(var, gamma, err, u, self.period_s, self.semi_implicit, new, out)
        return new, out


@kernel
def _nussbaum_update(var, gamma, err, u, period_s, semi_implicit, new, out):
    """``new = var + h gamma err u`` and ``out = Y(.) u`` with Y of the new (semi-implicit)
    or the old (forward Euler) variable."""
    for i in range(var.shape[0]):
        for c in range(var.shape[1]):
            new[i, c] = var[i, c] + period_s * (gamma * err[i, c] * u[i, c])
            s = new[i, c] if semi_implicit else var[i, c]
            out[i, c] = (s * s * math.cos(s)) * u[i, c]
