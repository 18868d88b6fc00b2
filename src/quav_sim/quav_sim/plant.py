"""Quadrotor fleet with actuator faults (eqs 1-2, DESIGN 1.1), RK4 with zero-order hold.

``x1' = x2``, ``x2' = k1 (T/m) o(x3) + G``, ``x3' = H(x3) x4``, ``x4' = f(x4) + ka J^-1 M``.
"""

import numpy as np

from quav_msgs_py.rigid_body import euler_rates, gyroscopic_accel, thrust_direction
from quav_msgs_py.state_layout import EULER, OMEGA, VEL


class QuadrotorFleet:
    """``n`` identical rigid bodies; the state is ``(n, 12)`` (see quav_msgs_py.state_layout).

    Parameters
    ----------
    mass_kg, gravity_m_s2 : float
    inertia_kg_m2 : (3,) array
        Principal moments of inertia [kg m^2].
    """

    def __init__(self, mass_kg: float, gravity_m_s2: float, inertia_kg_m2: np.ndarray):
        self.mass_kg = mass_kg
        self.gravity_w_m_s2 = np.array([0.0, 0.0, -gravity_m_s2])
        self.inertia_kg_m2 = np.asarray(inertia_kg_m2, dtype=float)

    def derivative(self, state: np.ndarray, thrust_n: np.ndarray, torque_b_nm: np.ndarray,
                   factors: np.ndarray) -> np.ndarray:
        """State derivative ``(n, 12)`` with fault factors ``(n, 4)`` = [k1, k2, k3, k4]."""
        euler, omega = state[:, EULER], state[:, OMEGA]
        accel = ((factors[:, 0] * thrust_n / self.mass_kg)[:, None] * thrust_direction(euler)
                 + self.gravity_w_m_s2)
        euler_rate = euler_rates(euler, omega)
        ang_accel = (gyroscopic_accel(omega, self.inertia_kg_m2)
                     + factors[:, 1:] * torque_b_nm / self.inertia_kg_m2)
        return np.concatenate((state[:, VEL], accel, euler_rate, ang_accel), axis=1)

    def step(self, state: np.ndarray, thrust_n: np.ndarray, torque_b_nm: np.ndarray,
             factors: np.ndarray, dt_s: float, substeps: int = 1) -> np.ndarray:
        """Integrate ``substeps`` RK4 steps of ``dt_s / substeps`` with the inputs held."""
        h = dt_s / substeps
        x = state
        for _ in range(substeps):
            k1 = self.derivative(x, thrust_n, torque_b_nm, factors)
            k2 = self.derivative(x + 0.5 * h * k1, thrust_n, torque_b_nm, factors)
            k3 = self.derivative(x + 0.5 * h * k2, thrust_n, torque_b_nm, factors)
            k4 = self.derivative(x + h * k3, thrust_n, torque_b_nm, factors)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return x


def initial_state(agents) -> np.ndarray:
    """``(n, 12)`` initial state from a sequence of quav_msgs_py.config.Agent."""
    return np.array([np.concatenate((a.initial.position_w_m, a.initial.velocity_w_m_s,
                                     a.initial.euler_rad, a.initial.omega_b_rad_s))
                     for a in agents], dtype=float)


def advance(plant: QuadrotorFleet, state: np.ndarray, thrust_n: np.ndarray,
            torque_b_nm: np.ndarray, factors: np.ndarray, limits, dt_s: float,
            substeps: int) -> np.ndarray:
    """One control period of the plant as both hosts run it: actuator limits, then RK4."""
    thrust, torque = saturate(thrust_n, torque_b_nm, limits)
    return plant.step(state, thrust, torque, factors, dt_s, substeps)


def saturate(thrust_n: np.ndarray, torque_b_nm: np.ndarray, limits
             ) -> tuple[np.ndarray, np.ndarray]:
    """Apply quav_msgs_py.config.Limits (thrust in [0, max], torque in [-max, max])."""
    if not limits.enabled:
        return thrust_n, torque_b_nm
    max_torque = np.asarray(limits.max_torque_nm)
    return (np.clip(thrust_n, 0.0, limits.max_thrust_n),
            np.clip(torque_b_nm, -max_torque, max_torque))
