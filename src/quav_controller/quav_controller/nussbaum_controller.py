"""The paper's distributed consensus fault-tolerant controller (eqs 24, 27, 31, 37, 40).

The unknown fault factors multiply the control direction; a Nussbaum gain Y(xi) on each axis
of the position loop and Y(zeta) on each axis of the attitude loop finds its magnitude and sign
by itself. ``update='semi_implicit'`` advances xi and zeta first and uses Y of the new value in
the same step (DESIGN 1.6); ``'forward_euler'`` uses the old value and is unstable at 1 ms.
"""

import numpy as np

from quav_controller.formation_base import FormationControllerBase
from quav_controller.interface import Command
from quav_controller.nussbaum import nussbaum
from quav_msgs_py.config import Scenario


class NussbaumController(FormationControllerBase):
    """Nussbaum FTC for the agents ``indices`` of ``scenario``."""

    def __init__(self, scenario: Scenario, indices: tuple[int, ...]):
        super().__init__(scenario, indices)
        gains = scenario.controller.nussbaum
        self.k11, self.k12 = np.array(gains.k11), np.array(gains.k12)
        self.k21, self.k22 = np.array(gains.k21), np.array(gains.k22)
        self.gamma_xi, self.gamma_zeta = gains.gamma_xi, gains.gamma_zeta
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

    def _nussbaum_gain(self, var: np.ndarray, rate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(new variable, gain Y used this step) for the configured discrete update."""
        new = var + self.period_s * rate
        return new, nussbaum(new if self.semi_implicit else var)

    def step(self, t_s: float, state: np.ndarray, own_errors: np.ndarray,
             neighbour_sum: np.ndarray) -> Command:
        """Thrust and torque of eqs 27, 31 and 40; advances xi, zeta and the filters."""
        u, vel_err = self._position_law(t_s, state, own_errors, neighbour_sum,
                                        self.k11, self.k12)
        self._xi, gain_xi = self._nussbaum_gain(self._xi, self.gamma_xi * vel_err * u)
        thrust, attitude_des = self._thrust_and_attitude(t_s, gain_xi * u)
        ua, rate_err, rate_des = self._attitude_law(state, own_errors, neighbour_sum,
                                                    self.k21, self.k22)
        self._zeta, gain_zeta = self._nussbaum_gain(self._zeta, self.gamma_zeta * rate_err * ua)
        self._commit(own_errors, attitude_des, rate_des)
        return self._command(thrust, gain_zeta * ua)
