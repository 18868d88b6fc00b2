"""Observer residual, Theorem 1 threshold terms and the latched detector."""

import numpy as np
import pytest

from quav_fault_detector.detector import FaultDetector
from quav_fault_detector.observer import AuxiliaryStateObserver
from quav_fault_detector.threshold import Threshold, upsilon
from quav_core.errors import ConfigError
from quav_sim.world.plant import QuadrotorFleet

MASS, G = 1.4, 9.8
INERTIA = np.array([0.0211, 0.0219, 0.0366])
Q1, Q2 = np.full(3, 40.0), np.full(3, 50.0)
H = 1e-3


def run_open_loop(state, thrust, torque, factors, steps=2000):
    plant = QuadrotorFleet(MASS, G, INERTIA)
    obs = AuxiliaryStateObserver(MASS, G, INERTIA, Q1, Q2, H)
    obs.reset(state)
    residuals = []
    for _ in range(steps):
        residuals.append(obs.residual(state))
        obs.propagate(state, thrust, torque)
        state = plant.step(state, thrust, torque, factors, H)
    return np.array(residuals)


def test_residual_stays_at_round_off_without_faults():
    """Where the held-input model is exact (no tilt change, rotation about one axis)."""
    state = np.zeros((2, 12))
    state[1, 11] = 2.0                             # spinning about body z
    thrust = np.array([MASS * G * 1.3, MASS * G * 0.7])
    torque = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.01]])
    res = run_open_loop(state, thrust, torque, np.ones((2, 4)))
    assert np.abs(res).max() < 1e-11


def test_residual_settles_at_fault_signature():
    """r -> A (k - I) U / Q: here the thrust fault seen in the vertical velocity residual."""
    state = np.zeros((1, 12))
    thrust = np.array([MASS * G])
    factors = np.array([[0.4, 1.0, 1.0, 1.0]])
    res = run_open_loop(state, thrust, np.zeros((1, 3)), factors)
    expected = (0.4 - 1.0) * G / 40.0
    assert res[-1, 0, 2] == pytest.approx(expected, rel=2e-2)


def test_upsilon_eigenvalues_for_scalar_p():
    p = 0.01
    ups = upsilon(p * np.eye(6), Q1, Q2, MASS, INERTIA)
    expected = np.concatenate((2 * p * Q1 - p ** 2 / MASS ** 2, 2 * p * Q2 - p ** 2 / INERTIA ** 2))
    np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(ups)), np.sort(expected))
    th = Threshold.from_parameters(p * np.eye(6), Q1, Q2, MASS, INERTIA, floor=0.01)
    assert th.gain == pytest.approx(1.0)
    assert th.decay_rate == pytest.approx(expected.min() / p)


def test_threshold_terms_for_general_p():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(6, 6))
    p = 0.002 * (a @ a.T + 6 * np.eye(6))
    eig_p = np.linalg.eigvalsh(p)
    th = Threshold.from_parameters(p, Q1, Q2, MASS, INERTIA, floor=0.0)
    assert th.gain == pytest.approx(np.sqrt(eig_p[-1] / eig_p[0]))
    lam_u = np.linalg.eigvalsh(upsilon(p, Q1, Q2, MASS, INERTIA))[0]
    assert th.decay_rate == pytest.approx(lam_u / eig_p[-1])
    r0 = 0.3
    assert th.at(2.0, r0) == pytest.approx(th.gain * r0 * np.exp(-th.decay_rate))


def test_identity_p_leaves_upsilon_indefinite():
    with pytest.raises(ConfigError, match='detector.p') as info:
        Threshold.from_parameters(np.eye(6), Q1, Q2, MASS, INERTIA, floor=0.01)
    assert 'p < 0.0445' in str(info.value)


def test_unstable_observer_gain_is_refused():
    with pytest.raises(ConfigError, match='detector.q2'):
        AuxiliaryStateObserver(MASS, G, INERTIA, Q1, np.full(3, 500.0), 5e-3)


def test_detector_latches_first_crossing(paper):
    det = FaultDetector(paper, (0,))
    state = np.zeros((1, 12))
    plant = QuadrotorFleet(MASS, G, INERTIA)
    thrust, torque = np.array([MASS * G]), np.zeros((1, 3))
    detected = None
    for k in range(200):
        t = k * H
        sample = det.step(t, state, thrust, torque)
        if k < 50:
            assert not sample.alarm[0]
        if sample.alarm[0] and detected is None:
            detected = t
        factors = np.array([[1.0 if t < 0.05 - 1e-9 else 0.4, 1, 1, 1]])
        state = plant.step(state, thrust, torque, factors, H)
    # The fault acts from 0.050 s; a 5.9 m/s^2 deficit crosses the 0.01 floor in two steps.
    assert detected == pytest.approx(0.052)
    assert det.detected_s[0] == pytest.approx(0.052)
    assert sample.alarm[0]
