"""Quadrotor fleet with actuator faults (eqs 1-2, DESIGN 1.1), RK4 with zero-order hold.

``x1' = x2``, ``x2' = k1 (T/m) o(x3) + G``, ``x3' = H(x3) x4``, ``x4' = f(x4) + ka J^-1 M``,
with o, H and f those of quav_core.rigid_body written out per agent (a compiled kernel,
see quav_core.jit; test_plant_faults checks it against rigid_body).
"""

import math

import numpy as np

from quav_core.jit import kernel
from quav_core.rigid_body import gyroscopic_terms, thrust_axis


@kernel
def fleet_derivative(state, thrust_n, torque_b_nm, factors, mass_kg, gravity_m_s2,
                     inertia_kg_m2, out):
    """Write the state derivative of every agent into ``out`` (n, 12) (DESIGN 1.1)."""
    for i in range(state.shape[0]):
        phi, theta, psi = state[i, 6], state[i, 7], state[i, 8]
        p, q, r = state[i, 9], state[i, 10], state[i, 11]
        cphi, sphi = math.cos(phi), math.sin(phi)
        accel = factors[i, 0] * thrust_n[i] / mass_kg
        ox, oy, oz = thrust_axis(phi, theta, psi)
        out[i, 0] = state[i, 3]
        out[i, 1] = state[i, 4]
        out[i, 2] = state[i, 5]
        out[i, 3] = accel * ox
        out[i, 4] = accel * oy
        out[i, 5] = accel * oz - gravity_m_s2
        q_s_r_c = q * sphi + r * cphi
        out[i, 6] = p + q_s_r_c * math.tan(theta)
        out[i, 7] = q * cphi - r * sphi
        out[i, 8] = q_s_r_c / math.cos(theta)
        fx, fy, fz = gyroscopic_terms(p, q, r, inertia_kg_m2)
        out[i, 9] = fx + factors[i, 1] * torque_b_nm[i, 0] / inertia_kg_m2[0]
        out[i, 10] = fy + factors[i, 2] * torque_b_nm[i, 1] / inertia_kg_m2[1]
        out[i, 11] = fz + factors[i, 3] * torque_b_nm[i, 2] / inertia_kg_m2[2]


@kernel
def fleet_rk4(state, thrust_n, torque_b_nm, factors, mass_kg, gravity_m_s2, inertia_kg_m2,
              dt_s, substeps, x):
    """``substeps`` RK4 steps of ``dt_s / substeps`` with the inputs held, into ``x``.

    Kernels write their results into arrays the caller allocates: numpy arrays pass into the
    next kernel faster than arrays numba allocated.
    """
    h = dt_s / substeps
    n = state.shape[0]
    x[:, :] = state
    k1, k2 = np.empty((n, 12)), np.empty((n, 12))
    k3, k4 = np.empty((n, 12)), np.empty((n, 12))
    tmp = np.empty((n, 12))
    for _ in range(substeps):
        fleet_derivative(x, thrust_n, torque_b_nm, factors, mass_kg, gravity_m_s2,
                         inertia_kg_m2, k1)
        for i in range(n):
            for j in range(12):
                tmp[i, j] = x[i, j] + 0.5 * h * k1[i, j]
        fleet_derivative(tmp, thrust_n, torque_b_nm, factors, mass_kg, gravity_m_s2,
                         inertia_kg_m2, k2)
        for i in range(n):
            for j in range(12):
                tmp[i, j] = x[i, j] + 0.5 * h * k2[i, j]
        fleet_derivative(tmp, thrust_n, torque_b_nm, factors, mass_kg, gravity_m_s2,
                         inertia_kg_m2, k3)
        for i in range(n):
            for j in range(12):
                tmp[i, j] = x[i, j] + h * k3[i, j]
        fleet_derivative(tmp, thrust_n, torque_b_nm, factors, mass_kg, gravity_m_s2,
                         inertia_kg_m2, k4)
        for i in range(n):
            for j in range(12):
                x[i, j] = x[i, j] + (h / 6.0) * (k1[i, j] + 2.0 * k2[i, j] + 2.0 * k3[i, j]
                                                 + k4[i, j])


class QuadrotorFleet:
    """``n`` identical rigid bodies; the state is ``(n, 12)`` (see quav_core.state_layout).

    Parameters
    ----------
    mass_kg, gravity_m_s2 : float
    inertia_kg_m2 : (3,) array
        Principal moments of inertia [kg m^2].
    """

    def __init__(self, mass_kg: float, gravity_m_s2: float, inertia_kg_m2: np.ndarray):
        self.mass_kg = float(mass_kg)
        self.gravity_m_s2 = float(gravity_m_s2)
        self.inertia_kg_m2 = np.asarray(inertia_kg_m2, dtype=float)

    def derivative(self, state: np.ndarray, thrust_n: np.ndarray, torque_b_nm: np.ndarray,
                   factors: np.ndarray) -> np.ndarray:
        """State derivative ``(n, 12)`` with fault factors ``(n, 4)`` = [k1, k2, k3, k4]."""
        out = np.empty((state.shape[0], 12))
        fleet_derivative(*_floats(state, thrust_n, torque_b_nm, factors), self.mass_kg,
                         self.gravity_m_s2, self.inertia_kg_m2, out)
        return out

    def step(self, state: np.ndarray, thrust_n: np.ndarray, torque_b_nm: np.ndarray,
             factors: np.ndarray, dt_s: float, substeps: int = 1) -> np.ndarray:
        """Integrate ``substeps`` RK4 steps of ``dt_s / substeps`` with the inputs held."""
        out = np.empty((state.shape[0], 12))
        fleet_rk4(*_floats(state, thrust_n, torque_b_nm, factors), self.mass_kg,
                  self.gravity_m_s2, self.inertia_kg_m2, float(dt_s), int(substeps), out)
        return out


def _floats(*arrays):
    """C-contiguous float64 arrays (one compiled signature for every caller)."""
    return tuple(np.ascontiguousarray(a, dtype=float) for a in arrays)


def initial_state(agents) -> np.ndarray:
    """``(n, 12)`` initial state from a sequence of quav_core.config.Agent."""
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
    """Apply quav_core.config.Limits (thrust in [0, max], torque in [-max, max])."""
    if not limits.enabled:
        return thrust_n, torque_b_nm
    max_torque = np.asarray(limits.max_torque_nm)
    return (np.clip(thrust_n, 0.0, limits.max_thrust_n),
            np.clip(torque_b_nm, -max_torque, max_torque))
