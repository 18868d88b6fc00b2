"""Frame conventions and rigid-body kinematics shared by the plant, the controllers and the observer.

Conventions (REP 103): SI units, world frame ENU with z up, body frame FLU with thrust along
body +z. Euler angles are ZYX (yaw psi, then pitch theta, then roll phi) and are stored as
``euler_rad = [roll, pitch, yaw]``. Quaternions are spelt ``quat_xyzw``.

Every function broadcasts over leading dimensions: ``euler_rad`` may be ``(3,)`` or ``(n, 3)``.
"""

import math

import numpy as np

from quav_core.jit import kernel
from quav_core.state_layout import EULER, PITCH, ROLL, VEL, VX, VY, VZ, YAW


def thrust_direction(euler_rad: np.ndarray) -> np.ndarray:
    """Body +z axis in the world frame, ``o`` of docs/design.md 1.1 (third column of Rz Ry Rx).

    Parameters
    ----------
    euler_rad : (..., 3) array
        Roll, pitch, yaw [rad].

    Returns
    -------
    (..., 3) array
        Unit vector [-; world frame].
    """
    euler = np.asarray(euler_rad, dtype=float)
    c, s = np.cos(euler), np.sin(euler)
    cphi, sphi = c[..., 0], s[..., 0]
    cphi_sth = cphi * s[..., 1]
    out = np.empty(euler.shape)
    out[..., 0] = cphi_sth * c[..., 2] + sphi * s[..., 2]
    out[..., 1] = cphi_sth * s[..., 2] - sphi * c[..., 2]
    out[..., 2] = cphi * c[..., 1]
    return out


@kernel
def thrust_axis(roll_rad, pitch_rad, yaw_rad):
    """``thrust_direction`` of one attitude, as three floats (for the per-agent kernels)."""
    cphi, sphi = math.cos(roll_rad), math.sin(roll_rad)
    cth, sth = math.cos(pitch_rad), math.sin(pitch_rad)
    cpsi, spsi = math.cos(yaw_rad), math.sin(yaw_rad)
    cphi_sth = cphi * sth
    return cphi_sth * cpsi + sphi * spsi, cphi_sth * spsi - sphi * cpsi, cphi * cth


@kernel
def gyroscopic_terms(p, q, r, inertia_kg_m2):
    """``gyroscopic_accel`` of one body rate (p, q, r), as three floats."""
    jx, jy, jz = inertia_kg_m2[0], inertia_kg_m2[1], inertia_kg_m2[2]
    return (jy - jz) / jx * q * r, (jz - jx) / jy * r * p, (jx - jy) / jz * p * q


def euler_rate_matrix(euler_rad: np.ndarray) -> np.ndarray:
    """H(phi, theta): maps body rates to Euler angle rates, ``d(euler)/dt = H omega_b``.

    Returns a ``(..., 3, 3)`` array; singular at pitch = +-pi/2 (Assumption A1 excludes it).
    """
    euler = np.asarray(euler_rad, dtype=float)
    sphi, cphi = np.sin(euler[..., 0]), np.cos(euler[..., 0])
    tth, cth = np.tan(euler[..., 1]), np.cos(euler[..., 1])
    out = np.zeros(euler.shape + (3,))
    out[..., 0, 0] = 1.0
    out[..., 0, 1] = sphi * tth
    out[..., 0, 2] = cphi * tth
    out[..., 1, 1] = cphi
    out[..., 1, 2] = -sphi
    out[..., 2, 1] = sphi / cth
    out[..., 2, 2] = cphi / cth
    return out


def euler_rate_matrix_inv(euler_rad: np.ndarray) -> np.ndarray:
    """H^-1(phi, theta): maps Euler angle rates to body rates. Returns ``(..., 3, 3)``."""
    euler = np.asarray(euler_rad, dtype=float)
    sphi, cphi = np.sin(euler[..., 0]), np.cos(euler[..., 0])
    sth, cth = np.sin(euler[..., 1]), np.cos(euler[..., 1])
    out = np.zeros(euler.shape + (3,))
    out[..., 0, 0] = 1.0
    out[..., 0, 2] = -sth
    out[..., 1, 1] = cphi
    out[..., 1, 2] = sphi * cth
    out[..., 2, 1] = -sphi
    out[..., 2, 2] = cphi * cth
    return out


def euler_rates(euler_rad: np.ndarray, omega_b_rad_s: np.ndarray) -> np.ndarray:
    """``H(euler) omega_b`` [rad/s] without forming H; both inputs ``(..., 3)``."""
    euler = np.asarray(euler_rad, dtype=float)
    omega = np.asarray(omega_b_rad_s, dtype=float)
    sphi, cphi = np.sin(euler[..., 0]), np.cos(euler[..., 0])
    q, r = omega[..., 1], omega[..., 2]
    q_s_r_c = q * sphi + r * cphi
    out = np.empty(np.broadcast_shapes(euler.shape, omega.shape))
    out[..., 0] = omega[..., 0] + q_s_r_c * np.tan(euler[..., 1])
    out[..., 1] = q * cphi - r * sphi
    out[..., 2] = q_s_r_c / np.cos(euler[..., 1])
    return out


def gyroscopic_accel(omega_b_rad_s: np.ndarray, inertia_kg_m2: np.ndarray) -> np.ndarray:
    """f(omega) = -J^-1 (omega x J omega) [rad/s^2; body frame], for a diagonal inertia.

    Parameters
    ----------
    omega_b_rad_s : (..., 3) array
        Body rates [rad/s; body frame].
    inertia_kg_m2 : (3,) array
        Principal moments of inertia [kg m^2].
    """
    omega = np.asarray(omega_b_rad_s, dtype=float)
    jx, jy, jz = np.asarray(inertia_kg_m2, dtype=float)
    p, q, r = omega[..., 0], omega[..., 1], omega[..., 2]
    out = np.empty(omega.shape)
    out[..., 0] = (jy - jz) / jx * q * r
    out[..., 1] = (jz - jx) / jy * r * p
    out[..., 2] = (jx - jy) / jz * p * q
    return out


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


def rotation_matrix(euler_rad: np.ndarray) -> np.ndarray:
    """Body-to-world rotation ``Rz(yaw) Ry(pitch) Rx(roll)``, ``(..., 3, 3)``."""
    euler = np.asarray(euler_rad, dtype=float)
    c, s = np.cos(euler), np.sin(euler)
    cr, sr, cp, sp, cy, sy = c[..., 0], s[..., 0], c[..., 1], s[..., 1], c[..., 2], s[..., 2]
    out = np.empty(euler.shape + (3,))
    out[..., 0, 0] = cy * cp
    out[..., 0, 1] = cy * sp * sr - sy * cr
    out[..., 0, 2] = cy * sp * cr + sy * sr
    out[..., 1, 0] = sy * cp
    out[..., 1, 1] = sy * sp * sr + cy * cr
    out[..., 1, 2] = sy * sp * cr - cy * sr
    out[..., 2, 0] = -sp
    out[..., 2, 1] = cp * sr
    out[..., 2, 2] = cp * cr
    return out


def odometry_fields(states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orientation ``quat_xyzw`` and body-frame linear velocity of states ``(..., 12)``."""
    if states.ndim == 2:
        n = states.shape[0]
        quat, body_vel = np.empty((n, 4)), np.empty((n, 3))
        _odometry_fields(np.ascontiguousarray(states, dtype=float), quat, body_vel)
        return quat, body_vel
    euler = states[..., EULER]
    body_vel = np.einsum('...ji,...j->...i', rotation_matrix(euler), states[..., VEL])
    return euler_to_quat_xyzw(euler), body_vel


@kernel
def _odometry_fields(states, quat, body_vel):
    """``euler_to_quat_xyzw`` and ``rotation_matrix(euler)^T v`` per agent (a kernel for the
    simulator, which converts the whole fleet every step; test_cdr_codec compares)."""
    for i in range(states.shape[0]):
        hr, hp, hy = 0.5 * states[i, ROLL], 0.5 * states[i, PITCH], 0.5 * states[i, YAW]
        cr, sr = math.cos(hr), math.sin(hr)
        cp, sp = math.cos(hp), math.sin(hp)
        cy, sy = math.cos(hy), math.sin(hy)
        quat[i, 0] = sr * cp * cy - cr * sp * sy
        quat[i, 1] = cr * sp * cy + sr * cp * sy
        quat[i, 2] = cr * cp * sy - sr * sp * cy
        quat[i, 3] = cr * cp * cy + sr * sp * sy
        r, p, y = states[i, ROLL], states[i, PITCH], states[i, YAW]
        cr, sr, cp, sp = math.cos(r), math.sin(r), math.cos(p), math.sin(p)
        cy, sy = math.cos(y), math.sin(y)
        vx, vy, vz = states[i, VX], states[i, VY], states[i, VZ]
        body_vel[i, 0] = cy * cp * vx + sy * cp * vy - sp * vz
        body_vel[i, 1] = (cy * sp * sr - sy * cr) * vx + (sy * sp * sr + cy * cr) * vy + cp * sr * vz
        body_vel[i, 2] = (cy * sp * cr + sy * sr) * vx + (sy * sp * cr - cy * sr) * vy + cp * cr * vz
