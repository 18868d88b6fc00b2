"""Auxiliary state observer of the velocity and body rates (eqs 7-8, DESIGN 1.2).

``x2_hat' = k1 (T/m) o + G + Q1 (x2 - x2_hat)``, ``x4_hat' = f + ka J^-1 M + Q2 (x4 - x4_hat)``
with the commanded T, M and the measured state; k = 1 for the detector (nominal model), the
AFO controller passes its estimates. It is discretised by forward Euler with the state and the
command held over the period. That is exact for the plant's velocity whenever the acceleration
is constant over the step, so the fault-free residual stays at the level of the within-step
change of the model terms (attitude and body rates moving during the step).
"""

import numpy as np

from quav_msgs_py.errors import ConfigError
from quav_msgs_py.rigid_body import gyroscopic_accel, thrust_direction
from quav_msgs_py.state_layout import EULER, OMEGA, VEL


class AuxiliaryStateObserver:
    """Observer of ``m`` agents' velocity [m/s; world] and body rates [rad/s; body].

    Parameters
    ----------
    mass_kg, gravity_m_s2 : float
    inertia_kg_m2 : (3,) array
    q1, q2 : (3,) arrays
        Observer gains [1/s]; ``q * period_s`` must stay below 1.
    period_s : float
        Sampling period [s].
    """

    def __init__(self, mass_kg: float, gravity_m_s2: float, inertia_kg_m2: np.ndarray,
                 q1: np.ndarray, q2: np.ndarray, period_s: float):
        for name, q in (('detector.q1', q1), ('detector.q2', q2)):
            if np.any(np.asarray(q) * period_s >= 1.0):
                raise ConfigError(name, tuple(np.asarray(q).tolist()),
                                  f'gains below 1 / control period ({1.0 / period_s:.4g} 1/s) '
                                  'for a stable discrete observer')
        self.mass_kg = mass_kg
        self.gravity_w_m_s2 = np.array([0.0, 0.0, -gravity_m_s2])
        self.inertia_kg_m2 = np.asarray(inertia_kg_m2, dtype=float)
        self.q1 = np.asarray(q1, dtype=float)
        self.q2 = np.asarray(q2, dtype=float)
        self.period_s = period_s
        self.vel_hat_w_m_s: np.ndarray | None = None
        self.omega_hat_b_rad_s: np.ndarray | None = None

    def reset(self, state: np.ndarray, initial_error: np.ndarray | None = None) -> None:
        """Start the estimates at ``state`` (m, 12) plus ``initial_error`` (6,) or (m, 6)."""
        err = np.zeros(6) if initial_error is None else np.asarray(initial_error, dtype=float)
        err = np.broadcast_to(err, (state.shape[0], 6))
        self.vel_hat_w_m_s = state[:, VEL] + err[:, :3]
        self.omega_hat_b_rad_s = state[:, OMEGA] + err[:, 3:]

    def residual(self, state: np.ndarray) -> np.ndarray:
        """r = [x2 - x2_hat, x4 - x4_hat], ``(m, 6)``."""
        return np.concatenate((state[:, VEL] - self.vel_hat_w_m_s,
                               state[:, OMEGA] - self.omega_hat_b_rad_s), axis=1)

    def propagate(self, state: np.ndarray, thrust_n: np.ndarray, torque_b_nm: np.ndarray,
                  thrust_factor: np.ndarray | float = 1.0,
                  torque_factor: np.ndarray | float = 1.0) -> None:
        """Advance the estimates one period with ``state`` and the command held."""
        h = self.period_s
        vel, omega = state[:, VEL], state[:, OMEGA]
        accel = ((np.asarray(thrust_factor) * thrust_n / self.mass_kg)[..., None]
                 * thrust_direction(state[:, EULER]) + self.gravity_w_m_s2)
        ang_accel = (gyroscopic_accel(omega, self.inertia_kg_m2)
                     + torque_factor * torque_b_nm / self.inertia_kg_m2)
        self.vel_hat_w_m_s = self.vel_hat_w_m_s + h * (
            accel + self.q1 * (vel - self.vel_hat_w_m_s))
        self.omega_hat_b_rad_s = self.omega_hat_b_rad_s + h * (
            ang_accel + self.q2 * (omega - self.omega_hat_b_rad_s))
