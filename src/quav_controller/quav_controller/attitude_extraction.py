"""Desired roll, pitch and total thrust from a desired acceleration vector (eq 31)."""

import numpy as np


def extract_attitude(accel_cmd: np.ndarray, yaw_des_rad: np.ndarray, mass_kg: float
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Solve ``(T/m) o(phi_d, theta_d, psi_d) = [Ux, Uy, Uz]`` for phi_d, theta_d and T.

    Parameters
    ----------
    accel_cmd : (m, 3) array
        ``R U`` [m/s^2; world frame]; ``Uz`` must be positive.
    yaw_des_rad : (m,) array
        Desired yaw psi_d [rad].

    Returns
    -------
    roll_des_rad, pitch_des_rad, thrust_n : (m,) arrays
    """
    ux, uy, uz = accel_cmd[:, 0], accel_cmd[:, 1], accel_cmd[:, 2]
    cpsi, spsi = np.cos(yaw_des_rad), np.sin(yaw_des_rad)
    pitch = np.arctan((ux * cpsi + uy * spsi) / uz)
    roll = np.arctan(np.cos(pitch) * (ux * spsi - uy * cpsi) / uz)
    thrust = mass_kg * uz / (np.cos(roll) * np.cos(pitch))
    return roll, pitch, thrust
