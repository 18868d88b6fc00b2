"""Frame conventions and rigid-body kinematics shared by the plant, the controllers and the observer.

Conventions (REP 103): SI units, world frame ENU with z up, body frame FLU with thrust along
body +z. Euler angles are ZYX (yaw psi, then pitch theta, then roll phi) and are stored as
``euler_rad = [roll, pitch, yaw]``. Quaternions are spelt ``quat_xyzw``.

Every function broadcasts over leading dimensions: ``euler_rad`` may be ``(3,)`` or ``(n, 3)``.
"""

import numpy as np


def thrust_direction(euler_rad: np.ndarray) -> np.ndarray:
    """Body +z axis in the world frame, ``o`` of DESIGN 1.1 (third column of Rz Ry Rx).

    Parameters
    ----------
    euler_rad : (..., 3) array
        Roll, pitch, yaw [rad].

    Returns
    -------
    (..., 3) array
        Unit vector [-; world frame].
    """
    phi, theta, psi = np.moveaxis(np.asarray(euler_rad, dtype=float), -1, 0)
    cphi, sphi = np.cos(phi), np.sin(phi)
    cth, sth = np.cos(theta), np.sin(theta)
    cpsi, spsi = np.cos(psi), np.sin(psi)
    return np.stack((cphi * sth * cpsi + sphi * spsi,
                     cphi * sth * spsi - sphi * cpsi,
                     cphi * cth), axis=-1)


def euler_rate_matrix(euler_rad: np.ndarray) -> np.ndarray:
    """H(phi, theta): maps body rates to Euler angle rates, ``d(euler)/dt = H omega_b``.

    Returns a ``(..., 3, 3)`` array; singular at pitch = +-pi/2 (Assumption A1 excludes it).
    """
    euler = np.asarray(euler_rad, dtype=float)
    phi, theta = euler[..., 0], euler[..., 1]
    sphi, cphi = np.sin(phi), np.cos(phi)
    tth, cth = np.tan(theta), np.cos(theta)
    one, zero = np.ones_like(phi), np.zeros_like(phi)
    return np.stack((np.stack((one, sphi * tth, cphi * tth), axis=-1),
                     np.stack((zero, cphi, -sphi), axis=-1),
                     np.stack((zero, sphi / cth, cphi / cth), axis=-1)), axis=-2)


def euler_rate_matrix_inv(euler_rad: np.ndarray) -> np.ndarray:
    """H^-1(phi, theta): maps Euler angle rates to body rates. Returns ``(..., 3, 3)``."""
    euler = np.asarray(euler_rad, dtype=float)
    phi, theta = euler[..., 0], euler[..., 1]
    sphi, cphi = np.sin(phi), np.cos(phi)
    sth, cth = np.sin(theta), np.cos(theta)
    one, zero = np.ones_like(phi), np.zeros_like(phi)
    return np.stack((np.stack((one, zero, -sth), axis=-1),
                     np.stack((zero, cphi, sphi * cth), axis=-1),
                     np.stack((zero, -sphi, cphi * cth), axis=-1)), axis=-2)


def gyroscopic_accel(omega_b_rad_s: np.ndarray, inertia_kg_m2: np.ndarray) -> np.ndarray:
    """f(omega) = -J^-1 (omega x J omega) [rad/s^2; body frame], for a diagonal inertia.

    Parameters
    ----------
    omega_b_rad_s : (..., 3) array
        Body rates [rad/s; body frame].
    inertia_kg_m2 : (3,) or (..., 3) array
        Principal moments of inertia [kg m^2].
    """
    omega = np.asarray(omega_b_rad_s, dtype=float)
    inertia = np.asarray(inertia_kg_m2, dtype=float)
    return -np.cross(omega, inertia * omega) / inertia


def wrap_angle(angle_rad: np.ndarray) -> np.ndarray:
    """Wrap angles to [-pi, pi)."""
    return (np.asarray(angle_rad) + np.pi) % (2.0 * np.pi) - np.pi


def euler_to_quat_xyzw(euler_rad: np.ndarray) -> np.ndarray:
    """ZYX Euler angles to a unit quaternion ``[x, y, z, w]`` (body to world)."""
    phi, theta, psi = np.moveaxis(np.asarray(euler_rad, dtype=float) / 2.0, -1, 0)
    cr, sr = np.cos(phi), np.sin(phi)
    cp, sp = np.cos(theta), np.sin(theta)
    cy, sy = np.cos(psi), np.sin(psi)
    return np.stack((sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy,
                     cr * cp * cy + sr * sp * sy), axis=-1)


def quat_xyzw_to_euler(quat_xyzw: np.ndarray) -> np.ndarray:
    """Unit quaternion ``[x, y, z, w]`` to ZYX Euler angles ``[roll, pitch, yaw]`` [rad]."""
    x, y, z, w = np.moveaxis(np.asarray(quat_xyzw, dtype=float), -1, 0)
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack((roll, pitch, yaw), axis=-1)
