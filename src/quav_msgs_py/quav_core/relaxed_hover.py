r"""Relaxed hover of a quadrotor with one failed rotor, and the reduced-attitude model about it.

Mueller and D'Andrea, "Stability and control of a quadrocopter despite the complete loss of
one, two, or three propellers", ICRA 2014 (doi:10.1109/ICRA.2014.6906588), and "Relaxed hover
solutions for multicopters", IJRR 35(8), 2016 (doi:10.1177/0278364915596233): with one rotor
failed no rotor thrusts give T = m g with zero torque, but the vehicle can hover in a relaxed
sense: it spins at a constant body rate ``omega_b = omega n`` about a *primary axis* ``n`` fixed
in the body and parallel to gravity, the remaining rotors' drag torque balanced by the body's
aerodynamic rotational drag ``-D omega_b`` and their roll/pitch torque by the gyroscopic torque
``omega_b x J omega_b``. In the body frame (FLU), with ``n`` the unit vector of world up and
``f`` the rotor thrusts (f_failed = 0):

    (1)  (sum_j f_j) n_z = m g                       thrust along n carries the weight
    (2)  M(f) = omega_b x (J omega_b) + D omega_b    torque balance, M = rows 1-3 of B f

As in the ICRA paper the designer fixes the ratio ``rho`` of the rotor opposite the failed one
to its two neighbours (their thrusts equal): ``f_opp = rho f_s``, ``f_a = f_b = f_s``; (1)-(2)
are then four equations in ``f_s``, the spin rate ``omega`` and the two free components of
``n``. ``quasi_hover`` drops the yaw row of (2) and takes the yaw rate as given: the attitude
equilibrium the roll/pitch loop is linearised about while the spin builds up.

The reduced attitude (as in the ICRA 2014 paper) is ``s = (p, q, n_x, n_y)``: the body rates about
the axes normal to the rotor axis and the primary axis in the body frame, whose kinematics for a
world-fixed direction are ``n' = n x omega_b``; the yaw rate ``r`` is left to itself (its own
stable dynamics through the damping). ``reduced_attitude_model`` linearises
``(p, q, n_x, n_y)' `` about an equilibrium with the torques ``(M_x, M_y)`` as inputs.

Units SI: N, N m, rad/s; body frame FLU, rotor indices 0..3 (quav_core.rotor_geometry).
"""

from dataclasses import dataclass

import numpy as np

# scipy is imported where it is needed: every controller process imports this module, most
# never fly on three rotors, and scipy.optimize costs a process ~0.5 s to import.


@dataclass(frozen=True)
class RelaxedHover:
    """An equilibrium: body rate ``omega_b_rad_s`` (3,), primary axis ``n_b`` (3, unit, world up
    in the body frame), rotor thrusts ``rotor_thrust_n`` (4,), their wrench ``torque_b_nm``
    (3,) and the thrust ratio ``rho``."""

    omega_b_rad_s: np.ndarray
    n_b: np.ndarray
    rotor_thrust_n: np.ndarray
    torque_b_nm: np.ndarray
    rho: float

    @property
    def tilt_rad(self) -> float:
        """Angle between the rotor axis (body z) and the primary axis."""
        return float(np.arccos(np.clip(self.n_b[2], -1.0, 1.0)))


def opposite_rotor(allocation: np.ndarray, failed: int) -> int:
    """The rotor diagonally opposite ``failed``: the one whose torque arm points most nearly the
    other way (rows Mx, My of the allocation ``B`` (4, 4))."""
    arms = allocation[1:3]
    dots = arms[:, failed] @ arms
    dots[failed] = np.inf
    return int(np.argmin(dots))


def rotor_pattern(allocation: np.ndarray, failed: int, rho: float) -> np.ndarray:
    """Rotor thrusts per newton of ``f_s``: 0 for ``failed``, ``rho`` for its opposite, 1 for
    the two others."""
    pattern = np.ones(4)
    pattern[failed] = 0.0
    pattern[opposite_rotor(allocation, failed)] = rho
    return pattern


def _unit_n(nx: float, ny: float) -> np.ndarray:
    return np.array([nx, ny, np.sqrt(max(1.0 - nx * nx - ny * ny, 1e-12))])


def _torque_balance(omega_b, inertia, damping):
    """``omega_b x J omega_b + D omega_b``: the torque a constant body rate needs."""
    j = np.asarray(inertia) * omega_b
    return np.cross(omega_b, j) + np.asarray(damping) * omega_b


def relaxed_hover(allocation, failed: int, mass_kg: float, gravity_m_s2: float, inertia_kg_m2,
                  damping_nm_s_rad, rho: float) -> RelaxedHover:
    """Solve (1)-(2) of the module docstring for the failed rotor index ``failed``.

    ``allocation`` is ``B`` (4, 4) (quav_core.rotor_geometry), ``inertia_kg_m2`` the principal
    moments (3,), ``damping_nm_s_rad`` the rotational drag diagonal ``D`` (3,) [N m s/rad]; its
    yaw entry must be > 0 (without damping the spin has no equilibrium). Raises ValueError when
    no solution is found.
    """
    allocation = np.asarray(allocation, dtype=float)
    damping = np.asarray(damping_nm_s_rad, dtype=float)
    if not damping[2] > 0.0:
        raise ValueError('a relaxed hover needs yaw damping > 0 (vehicle.rotational_drag_nm_s_rad)')
    pattern = rotor_pattern(allocation, failed, rho)
    weight = mass_kg * gravity_m_s2

    def residual(u):
        f_s, omega, nx, ny = u
        n = _unit_n(nx, ny)
        wrench = allocation @ (pattern * f_s)
        res = np.empty(4)
        res[0] = (wrench[0] * n[2] - weight) / weight
        res[1:] = wrench[1:] - _torque_balance(omega * n, inertia_kg_m2, damping)
        return res

    f0 = weight / pattern.sum()
    mz0 = (allocation @ (pattern * f0))[3]
    u0 = np.array([f0, mz0 / damping[2], 0.0, 0.0])
    from scipy.optimize import fsolve
    u, info, ok, msg = fsolve(residual, u0, full_output=True, xtol=1e-13)
    if ok != 1 or np.max(np.abs(residual(u))) > 1e-9 or u[0] <= 0.0:
        raise ValueError(f'no relaxed hover for rotor {failed + 1} at rho = {rho}: {msg}')
    return _hover(allocation, pattern * u[0], u[1] * _unit_n(u[2], u[3]), rho)


def quasi_hover(allocation, failed: int, mass_kg: float, gravity_m_s2: float, inertia_kg_m2,
                damping_nm_s_rad, rho: float, yaw_rate_rad_s: float,
                guess: RelaxedHover | None = None) -> RelaxedHover:
    """(1) and the roll/pitch rows of (2) at a given yaw rate ``r = omega n_z``: the attitude
    equilibrium while the spin is not yet the relaxed hover's; ``guess``: a nearby one to start
    from (a continuation along the rate). Raises ValueError when the torque of ``rho`` cannot
    be balanced at this rate."""
    allocation = np.asarray(allocation, dtype=float)
    damping = np.asarray(damping_nm_s_rad, dtype=float)
    pattern = rotor_pattern(allocation, failed, rho)
    weight = mass_kg * gravity_m_s2

    def residual(u):
        f_s, nx, ny = u
        n = _unit_n(nx, ny)
        wrench = allocation @ (pattern * f_s)
        omega_b = yaw_rate_rad_s / n[2] * n
        res = np.empty(3)
        res[0] = (wrench[0] * n[2] - weight) / weight
        res[1:] = wrench[1:3] - _torque_balance(omega_b, inertia_kg_m2, damping)[:2]
        return res

    if guess is None:
        u0 = np.array([weight / pattern.sum(), 0.0, 0.0])
    else:
        u0 = np.array([guess.rotor_thrust_n.max(), *guess.n_b[:2]])
    from scipy.optimize import fsolve
    u, info, ok, msg = fsolve(residual, u0, full_output=True, xtol=1e-13)
    n = _unit_n(u[1], u[2])
    if (ok != 1 or np.max(np.abs(residual(u))) > 1e-9 or u[0] <= 0.0
            or u[1] ** 2 + u[2] ** 2 >= 1.0):
        raise ValueError(f'no attitude equilibrium for rotor {failed + 1} at rho = {rho}, '
                         f'r = {yaw_rate_rad_s} rad/s: {msg}')
    return _hover(allocation, pattern * u[0], yaw_rate_rad_s / n[2] * n, rho)


def _hover(allocation, rotor_thrust_n, omega_b, rho) -> RelaxedHover:
    omega = np.linalg.norm(omega_b)
    n = omega_b / omega if omega > 0.0 else np.array([0.0, 0.0, 1.0])
    if n[2] < 0.0:
        n = -n
    return RelaxedHover(omega_b_rad_s=np.asarray(omega_b, dtype=float), n_b=n,
                        rotor_thrust_n=np.asarray(rotor_thrust_n, dtype=float),
                        torque_b_nm=(allocation @ rotor_thrust_n)[1:], rho=float(rho))


def reduced_attitude_derivative(s, torque_xy_nm, yaw_rate_rad_s, inertia_kg_m2,
                                damping_nm_s_rad) -> np.ndarray:
    """``(p, q, n_x, n_y)'`` of the reduced attitude ``s`` with the yaw rate held: Euler's
    equations for p and q with the rotational drag, and ``n' = n x omega_b``."""
    p, q, nx, ny = s
    r = yaw_rate_rad_s
    jx, jy, jz = inertia_kg_m2
    dx, dy, _ = damping_nm_s_rad
    nz = np.sqrt(max(1.0 - nx * nx - ny * ny, 1e-12))
    return np.array([(torque_xy_nm[0] - (jz - jy) * q * r - dx * p) / jx,
                     (torque_xy_nm[1] - (jx - jz) * p * r - dy * q) / jy,
                     ny * r - nz * q,
                     nz * p - nx * r])


def reduced_attitude_model(hover: RelaxedHover, inertia_kg_m2, damping_nm_s_rad
                           ) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)``: the reduced attitude's linearisation about ``hover`` (4x4, 4x2), inputs
    the torque deviations (M_x, M_y) [N m] (central differences of
    reduced_attitude_derivative)."""
    s0 = np.array([*hover.omega_b_rad_s[:2], *hover.n_b[:2]])
    u0 = hover.torque_b_nm[:2]
    r = hover.omega_b_rad_s[2]
    args = (inertia_kg_m2, damping_nm_s_rad)
    a, b = np.empty((4, 4)), np.empty((4, 2))
    for k in range(4):
        h = np.zeros(4)
        h[k] = 1e-6
        a[:, k] = (reduced_attitude_derivative(s0 + h, u0, r, *args)
                   - reduced_attitude_derivative(s0 - h, u0, r, *args)) / 2e-6
    for k in range(2):
        h = np.zeros(2)
        h[k] = 1e-6
        b[:, k] = (reduced_attitude_derivative(s0, u0 + h, r, *args)
                   - reduced_attitude_derivative(s0, u0 - h, r, *args)) / 2e-6
    return a, b


def lqr_gain(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The continuous LQR gain ``K = R^-1 B^T P`` (u = -K x)."""
    from scipy.linalg import solve_continuous_are
    p = solve_continuous_are(a, b, q, r)
    return np.linalg.solve(r, b.T @ p)
