"""The two Lyapunov identities of docs/design.md 1.4 (eq 30) and 1.5 (eq 43) at random states.

They hold exactly when the controller's virtual laws and inputs have the signs docs/design.md
restores; a sign error anywhere in eqs 24, 27, 37 or 40 breaks them.
"""

import numpy as np

from quav_controller.interface import E1, E1_DDOT, E1_DOT, E3, E3_DOT
from quav_controller.nussbaum import nussbaum
from quav_controller.nussbaum_controller import NussbaumController
from quav_core.rigid_body import euler_rates, gyroscopic_accel
from quav_core.state_layout import EULER, OMEGA

RNG = np.random.default_rng(2025)


def random_state(n):
    x = np.zeros((n, 12))
    x[:, 0:3] = RNG.normal(scale=0.5, size=(n, 3))
    x[:, 3:6] = RNG.normal(scale=0.5, size=(n, 3))
    x[:, 6:8] = RNG.uniform(-0.5, 0.5, size=(n, 2))
    x[:, 8] = RNG.uniform(-np.pi, np.pi, size=n)
    x[:, 9:12] = RNG.normal(scale=1.0, size=(n, 3))
    return x


def test_position_loop_identity(paper):
    ctrl = NussbaumController(paper, (0, 1, 2, 3))
    k11, k12 = ctrl.k11, ctrl.k12
    for trial in range(20):
        t = RNG.uniform(0, 60)
        x = random_state(4)
        own = ctrl.local_errors(t, x)
        own[:, E1_DDOT] = RNG.normal(size=(4, 3))
        nsum = RNG.normal(size=own.shape)
        u, e2 = ctrl._position_law(t, x, own, nsum)
        _, _, acc_ref = ctrl.reference_at(t)
        x1 = ctrl.position_sync_weight
        e_sync = x1 * own[:, E1] + ctrl.omega2 * nsum[:, E1]
        e_sync_dot = x1 * own[:, E1_DOT] + ctrl.omega2 * nsum[:, E1_DOT]
        vel_des_dot = acc_ref - (k11 * e_sync_dot + ctrl.omega2 * nsum[:, E1_DDOT]) / x1
        k1 = RNG.uniform(0.1, 1.0, size=(4, 1))
        xi = RNG.uniform(-8, 8, size=(4, 3))
        accel = k1 * nussbaum(xi) * u + ctrl.gravity_w_m_s2   # x2' = k1 R U + G, R U = Y u
        v_dot = np.sum(e_sync * e_sync_dot, axis=1) + np.sum(e2 * (accel - vel_des_dot), axis=1)
        xi_dot = e2 * u
        expected = (-np.sum(k11 * e_sync ** 2, axis=1) - np.sum(k12 * e2 ** 2, axis=1)
                    + np.sum((k1 * nussbaum(xi) - 1.0) * xi_dot, axis=1))
        np.testing.assert_allclose(v_dot, expected, rtol=1e-9, atol=1e-9)


def test_attitude_loop_identity(paper):
    ctrl = NussbaumController(paper, (0, 1, 2, 3))
    k21, k22 = ctrl.k21, ctrl.k22
    for trial in range(20):
        x = random_state(4)
        ctrl._attitude_filter.value = RNG.uniform(-0.5, 0.5, size=(4, 3))
        ctrl._attitude_filter.rate = RNG.normal(size=(4, 3))
        own = ctrl.local_errors(0.0, x)
        nsum = RNG.normal(size=own.shape)
        ctrl._attitude_law(x, own, nsum)                    # creates the rate filter
        ctrl._rate_filter.rate = RNG.normal(size=(4, 3))     # an arbitrary x4d'
        ua, e4, _ = ctrl._attitude_law(x, own, nsum)
        rate_des_dot = ctrl._rate_filter.rate
        x2 = ctrl.attitude_sync_weight
        e_sync = x2 * own[:, E3] + ctrl.omega4 * nsum[:, E3]
        euler_rate_err = euler_rates(x[:, EULER], x[:, OMEGA]) - ctrl._attitude_filter.rate
        np.testing.assert_allclose(own[:, E3_DOT], euler_rate_err, atol=1e-12)
        e_sync_dot = x2 * own[:, E3_DOT] + ctrl.omega4 * nsum[:, E3_DOT]
        ka = RNG.uniform(0.1, 1.0, size=(4, 3))
        zeta = RNG.uniform(-8, 8, size=(4, 3))
        ang_accel = gyroscopic_accel(x[:, OMEGA], ctrl.inertia_kg_m2) + ka * nussbaum(zeta) * ua
        v_dot = (np.sum(e_sync * e_sync_dot, axis=1)
                 + np.sum(e4 * (ang_accel - rate_des_dot), axis=1))
        expected = (-np.sum(k21 * e_sync ** 2, axis=1) - np.sum(k22 * e4 ** 2, axis=1)
                    + np.sum((ka * nussbaum(zeta) - 1.0) * e4 * ua, axis=1))
        np.testing.assert_allclose(v_dot, expected, rtol=1e-9, atol=1e-9)
