"""Auxiliary state observer of the velocity and body rates (eqs 7-8, DESIGN 1.2).

``x2_hat' = k1 (T/m) o + G + Q1 (x2 - x2_hat)``, ``x4_hat' = f + ka J^-1 M + Q2 (x4 - x4_hat)``
with the commanded T, M and the measured state; k = 1 for the detector (nominal model), the
AFO controller passes its estimates. It is discretised by forward Euler with the state and the
command held over the period. That is exact for the plant's velocity whenever the acceleration
is constant over the step, so the fault-free residual stays at the level of the within-step
change of the model terms (attitude and body rates moving during the step). o and f are those
of quav_core.rigid_body written out per agent (a kernel, see quav_core.jit).
"""

import numpy as np

from quav_core.errors import ConfigError
from quav_core.jit import kernel
from quav_core.rigid_body import gyroscopic_terms, thrust_axis
from quav_core.state_layout import OMEGA, VEL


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
        self.mass_kg = float(mass_kg)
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
        self.vel_hat_w_m_s = np.ascontiguousarray(state[:, VEL] + err[:, :3])
        self.omega_hat_b_rad_s = np.ascontiguousarray(state[:, OMEGA] + err[:, 3:])

    def residual(self, state: np.ndarray) -> np.ndarray:
        """r = [x2 - x2_hat, x4 - x4_hat], ``(m, 6)``."""
        out = np.empty((state.shape[0], 6))
        _residual(np.ascontiguousarray(state, dtype=float), self.vel_hat_w_m_s,
                  self.omega_hat_b_rad_s, out)
        return out

    def propagate(self, state: np.ndarray, thrust_n: np.ndarray, torque_b_nm: np.ndarray,
                  thrust_factor: np.ndarray | float = 1.0,
                  torque_factor: np.ndarray | float = 1.0) -> None:
        """Advance the estimates one period with ``state`` and the command held."""
        m = state.shape[0]
        if not isinstance(thrust_factor, np.ndarray):
            thrust_factor = np.full(m, float(thrust_factor))
        if not isinstance(torque_factor, np.ndarray) or torque_factor.ndim != 2:
            torque_factor = np.ascontiguousarray(np.broadcast_to(torque_factor, (m, 3)),
                                                 dtype=float)
        new_vel, new_omega = np.empty((m, 3)), np.empty((m, 3))
        _propagate(
            np.ascontiguousarray(state, dtype=float), np.ascontiguousarray(thrust_n, dtype=float),
            np.ascontiguousarray(torque_b_nm, dtype=float),
            np.ascontiguousarray(thrust_factor, dtype=float),
            np.ascontiguousarray(torque_factor, dtype=float),
            self.vel_hat_w_m_s, self.omega_hat_b_rad_s, float(self.mass_kg),
            float(self.gravity_w_m_s2[2]), self.inertia_kg_m2, self.q1, self.q2,
            float(self.period_s), new_vel, new_omega)
        self.vel_hat_w_m_s, self.omega_hat_b_rad_s = new_vel, new_omega


@kernel
def _residual(state, vel_hat, omega_hat, out):
    for i in range(state.shape[0]):
        for c in range(3):
            out[i, c] = state[i, 3 + c] - vel_hat[i, c]
            out[i, 3 + c] = state[i, 9 + c] - omega_hat[i, c]


@kernel
def _propagate(state, thrust_n, torque_b_nm, thrust_factor, torque_factor, vel_hat, omega_hat,
               mass_kg, gravity_z, inertia_kg_m2, q1, q2, h, new_vel, new_omega):
    """New estimates into ``new_vel``, ``new_omega``: forward Euler of the observer, o and f
    of rigid_body."""
    m = state.shape[0]
    accel, ang_accel = np.empty(3), np.empty(3)
    for i in range(m):
        a = thrust_factor[i] * thrust_n[i] / mass_kg
        ox, oy, oz = thrust_axis(state[i, 6], state[i, 7], state[i, 8])
        accel[0] = a * ox
        accel[1] = a * oy
        accel[2] = a * oz + gravity_z
        fx, fy, fz = gyroscopic_terms(state[i, 9], state[i, 10], state[i, 11], inertia_kg_m2)
        ang_accel[0] = fx + torque_factor[i, 0] * torque_b_nm[i, 0] / inertia_kg_m2[0]
        ang_accel[1] = fy + torque_factor[i, 1] * torque_b_nm[i, 1] / inertia_kg_m2[1]
        ang_accel[2] = fz + torque_factor[i, 2] * torque_b_nm[i, 2] / inertia_kg_m2[2]
        for c in range(3):
            new_vel[i, c] = vel_hat[i, c] + h * (
                accel[c] + q1[c] * (state[i, 3 + c] - vel_hat[i, c]))
            new_omega[i, c] = omega_hat[i, c] + h * (
                ang_accel[c] + q2[c] * (state[i, 9 + c] - omega_hat[i, c]))
