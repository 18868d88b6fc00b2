"""The paper's distributed consensus fault-tolerant controller (eqs 24, 27, 31, 37, 40).

The unknown fault factors multiply the control direction; a Nussbaum gain Y(xi) on each axis
of the position loop and Y(zeta) on each axis of the attitude loop finds its magnitude and sign
by itself. ``update='semi_implicit'`` advances xi and zeta first and uses Y of the new value in
the same step (docs/design.md 1.6); ``'forward_euler'`` uses the old value and is unstable at 1 ms.
Y(s) = s^2 cos(s) is quav_controller.nussbaum's, inlined in the update kernel.
"""

import math

import numpy as np

from quav_controller.formation_base import (ATTITUDE_LOOP, FormationControllerBase,
                                            POSITION_LOOP)
from quav_controller.interface import Command
from quav_core.config import Scenario
from quav_core.jit import kernel

# Columns of NussbaumController's update parameters ``(2, 4)``, one row per loop
# (POSITION_LOOP: xi, ATTITUDE_LOOP: zeta): the adaptation gain, the control period [s],
# 1.0 for the semi-implicit update (0.0: forward Euler), and the leakage sigma [1/s] of the
# sigma-modification (0: none, the paper's law).
GAMMA, PERIOD, SEMI_IMPLICIT, LEAKAGE = range(4)


class NussbaumController(FormationControllerBase):
    """Nussbaum FTC for the agents ``indices`` of ``scenario``."""

    def __init__(self, scenario: Scenario, indices: tuple[int, ...]):
        super().__init__(scenario, indices)
        nussbaum = scenario.controller.nussbaum
        self.gamma_xi, self.gamma_zeta = float(nussbaum.gamma_xi), float(nussbaum.gamma_zeta)
        self.semi_implicit = nussbaum.update == 'semi_implicit'
        self._update_params = np.empty((2, 4))
        self._update_params[POSITION_LOOP, GAMMA] = self.gamma_xi
        self._update_params[ATTITUDE_LOOP, GAMMA] = self.gamma_zeta
        self._update_params[:, PERIOD] = self.period_s
        self._update_params[:, SEMI_IMPLICIT] = 1.0 if self.semi_implicit else 0.0
        self._update_params[:, LEAKAGE] = float(nussbaum.leakage)
        # Where the leakage pulls xi and zeta back to: their starts (rows POSITION_LOOP,
        # ATTITUDE_LOOP).
        self._origin = np.array([nussbaum.xi0, nussbaum.zeta0], dtype=float)
        m = len(self.agent_names)
        self._xi = np.tile(np.array(nussbaum.xi0, dtype=float), (m, 1))
        self._zeta = np.tile(np.array(nussbaum.zeta0, dtype=float), (m, 1))
        self._before = (self._xi, self._zeta)     # xi, zeta before the last step (anti-windup)

    @property
    def nussbaum_xi(self) -> np.ndarray:
        """Position-loop Nussbaum variables xi after the last step, ``(m, 3)``."""
        return self._xi

    @property
    def nussbaum_zeta(self) -> np.ndarray:
        """Attitude-loop Nussbaum variables zeta after the last step, ``(m, 3)``."""
        return self._zeta

    def step_arrays(self, t_s: float, state: np.ndarray, own_errors: np.ndarray,
             neighbour_sum: np.ndarray) -> Command:
        """Thrust and torque of eqs 27, 31 and 40; advances xi, zeta and the filters."""
        u, vel_err = self._position_law(t_s, state, own_errors, neighbour_sum)
        self._before = (self._xi, self._zeta)
        self._xi, accel_cmd = self._update(self._xi, POSITION_LOOP, vel_err, u)
        thrust, attitude_des = self._thrust_and_attitude(t_s, accel_cmd)
        ua, rate_err, rate_des = self._attitude_law(state, own_errors, neighbour_sum)
        self._zeta, ang_accel_cmd = self._update(self._zeta, ATTITUDE_LOOP, rate_err, ua)
        self._commit(own_errors, attitude_des, rate_des)
        return self._command(thrust, ang_accel_cmd)

    def _hold(self, thrust_saturated: np.ndarray, torque_saturated: np.ndarray) -> None:
        """Conditional integration: xi of an agent whose thrust saturated, and zeta of each
        saturated torque axis, keep their values of before the step (the updates made new
        arrays, so the old ones are intact)."""
        xi_before, zeta_before = self._before
        self._xi = np.where(thrust_saturated[:, None], xi_before, self._xi)
        self._zeta = np.where(torque_saturated, zeta_before, self._zeta)

    def _update(self, var: np.ndarray, loop: int, err: np.ndarray, u: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        """(new Nussbaum variable, Y u) of ``loop`` for the configured discrete update."""
        new, out = np.empty_like(var), np.empty_like(var)
        _nussbaum_update(var, err, u, self._update_params, self._origin, loop, new, out)
        return new, out


@kernel
def _nussbaum_update(var, err, u, params, origin, loop, new, out):
    """``new = var + h gamma err u`` (with the leakage sigma > 0: ``- h sigma (var - origin)``,
    Ioannou's sigma-modification) and ``out = Y(.) u`` with Y of the new (semi-implicit) or
    the old (forward Euler) variable; ``params[loop]`` holds gamma, h, the scheme and sigma,
    ``origin[loop]`` the starts."""
    gamma, period_s = params[loop, GAMMA], params[loop, PERIOD]
    semi_implicit = params[loop, SEMI_IMPLICIT] != 0.0
    sigma = params[loop, LEAKAGE]
    for i in range(var.shape[0]):
        for c in range(var.shape[1]):
            new[i, c] = var[i, c] + period_s * (gamma * err[i, c] * u[i, c])
            if sigma > 0.0:
                new[i, c] -= period_s * sigma * (var[i, c] - origin[loop, c])
            s = new[i, c] if semi_implicit else var[i, c]
            out[i, c] = (s * s * math.cos(s)) * u[i, c]
