r"""The force disturbance an agent flies against (the mean wind, a mass it does not know), per
unit mass, from its measured state and its thrust command: what the three-rotor controller
starts its position loop from at the switch (quav_controller.reduced_attitude), so that the
wind the formation controller's integrators carried is not dropped when the agent is worst
placed to take it back.

From ``m dv/dt = R e_z T - m g e_z + m d`` (world ENU), ``d = dv/dt - R e_z T / m + g e_z``.
The velocity is not differentiated: both sides go through the same first-order low pass
``H`` of time constant ``tau`` (discrete, ``y_k = y_{k-1} + alpha (x_k - y_{k-1})``,
``alpha = 1 - exp(-h / tau)``), and the low pass of the velocity's differences is
``alpha / (h (1 - alpha)) (v_k - H v_k)`` exactly. So ``d_hat = alpha / (h (1 - alpha))
(v - H v) - H(R e_z T / m) + g e_z = H d``: the translational part of the momentum-based
external force estimator of Ruggiero, Cacace, Sadeghian and Lippiello ("Impedance control of
VToL UAVs with a momentum-based external generalized forces estimator", ICRA 2014), whose
estimate obeys ``dF_hat/dt = K_I (F - F_hat)``, with ``K_I = 1 / tau`` (the estimate lags a
change of the disturbance by ``tau``; its noise is the velocity's over ``tau`` and the
attitude's times ``g``). It starts at rest in hover: ``H v`` at the first
velocity, ``H(R e_z T / m)`` at ``g e_z``.

Pure numpy. Units SI, world ENU.
"""

import numpy as np

from quav_core.rigid_body import rotation_matrix
from quav_core.state_layout import ROLL, VX, VZ, YAW


class DisturbanceEstimate:
    """The disturbance accelerations ``(m, 3)`` [m/s^2; world] of ``m`` agents of masses
    ``mass_kg`` (m,) [kg] (the controller's belief) under ``gravity_m_s2``, updated every
    ``period_s`` with the time constant ``time_constant_s`` (module docstring)."""

    def __init__(self, mass_kg, gravity_m_s2: float, period_s: float, time_constant_s: float):
        if not time_constant_s > 0.0:
            raise ValueError(f'time_constant_s must be > 0, not {time_constant_s!r}')
        self.mass_kg = np.asarray(mass_kg, dtype=float)
        self.gravity_m_s2 = float(gravity_m_s2)
        self.alpha = 1.0 - np.exp(-float(period_s) / float(time_constant_s))
        self._gain = self.alpha / (float(period_s) * (1.0 - self.alpha))
        m = self.mass_kg.shape[0]
        self._force = np.zeros((m, 3))
        self._force[:, 2] = self.gravity_m_s2
        self._velocity = np.zeros((m, 3))          # H v
        self._last_velocity = np.zeros((m, 3))     # v of the last step
        self._started = False

    def step(self, state: np.ndarray, thrust_n: np.ndarray) -> None:
        """Take in the measured states ``(m, 12)`` (quav_core.state_layout) and the collective
        thrusts commanded with them ``(m,)`` [N] (float arrays)."""
        velocity = state[:, VX:VZ + 1]
        if not self._started:
            self._velocity[...] = velocity
            self._started = True
        axis = rotation_matrix(state[:, ROLL:YAW + 1])[:, :, 2]      # R e_z
        force = axis * (thrust_n / self.mass_kg)[:, None]
        self._force += self.alpha * (force - self._force)
        self._last_velocity[...] = velocity
        self._velocity += self.alpha * (velocity - self._velocity)

    def accel_w_m_s2(self, row: int) -> np.ndarray:
        """Agent ``row``'s disturbance estimate (3,) [m/s^2; world] (zero before any step)."""
        if not self._started:
            return np.zeros(3)
        accel = self._gain * (self._last_velocity[row] - self._velocity[row])
        out = accel - self._force[row]
        out[2] += self.gravity_m_s2
        return out
