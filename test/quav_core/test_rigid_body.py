"""Frame conventions against scipy's rotations and finite differences."""

import numpy as np
from scipy.spatial.transform import Rotation

from quav_core.rigid_body import (euler_rate_matrix, euler_rate_matrix_inv, euler_rates,
                                     euler_to_quat_xyzw, gyroscopic_accel, quat_xyzw_to_euler,
                                     thrust_direction, wrap_angle)

RNG = np.random.default_rng(7)


def random_euler(n):
    return np.column_stack((RNG.uniform(-1.2, 1.2, n), RNG.uniform(-1.2, 1.2, n),
                            RNG.uniform(-np.pi, np.pi, n)))


def test_thrust_direction_is_third_column_of_zyx_rotation():
    euler = random_euler(50)
    rot = Rotation.from_euler('ZYX', euler[:, ::-1])  # intrinsic yaw, pitch, roll
    np.testing.assert_allclose(thrust_direction(euler), rot.as_matrix()[:, :, 2], atol=1e-14)


def test_h_and_h_inverse_are_inverses():
    euler = random_euler(50)
    prod = euler_rate_matrix(euler) @ euler_rate_matrix_inv(euler)
    np.testing.assert_allclose(prod, np.broadcast_to(np.eye(3), prod.shape), atol=1e-12)


def test_h_maps_body_rates_to_euler_rates():
    """Integrate R' = R [omega]x for a short time and read the Euler angles back."""
    euler = random_euler(20)
    omega = RNG.normal(size=(20, 3))
    dt = 1e-6
    rot = Rotation.from_euler('ZYX', euler[:, ::-1])
    rot_next = rot * Rotation.from_rotvec(omega * dt)  # body-frame rates act on the right
    euler_next = rot_next.as_euler('ZYX')[:, ::-1]
    numeric = wrap_angle(euler_next - euler) / dt
    analytic = np.einsum('nij,nj->ni', euler_rate_matrix(euler), omega)
    np.testing.assert_allclose(numeric, analytic, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(euler_rates(euler, omega), analytic, atol=1e-12)


def test_gyroscopic_term_matches_cross_product():
    inertia = np.array([0.0211, 0.0219, 0.0366])
    omega = RNG.normal(size=(30, 3))
    expected = -np.cross(omega, inertia * omega) / inertia
    np.testing.assert_allclose(gyroscopic_accel(omega, inertia), expected, atol=1e-12)
    # Rotation about one principal axis has no gyroscopic torque.
    np.testing.assert_allclose(gyroscopic_accel(np.array([0.0, 0.0, 3.0]), inertia), 0.0)


def test_quaternion_round_trip_and_scipy_agreement():
    euler = random_euler(50)
    quat = euler_to_quat_xyzw(euler)
    ref = Rotation.from_euler('ZYX', euler[:, ::-1]).as_quat()  # scipy is xyzw
    np.testing.assert_allclose(np.abs(np.sum(quat * ref, axis=1)), 1.0, atol=1e-12)
    np.testing.assert_allclose(quat_xyzw_to_euler(quat), euler, atol=1e-10)
