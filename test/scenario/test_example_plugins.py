"""The worked plugin examples (docs/examples) against their published relations: the LQR
gains solve the Riccati equation, the closed loop under a thrust loss settles where the final
value theorem puts it, and the prediction residual detects the paper's faults."""

import os

import numpy as np
import pytest
import scipy.linalg

from conftest import PAPER_YAML, ROOT
from quav_core.graph import laplacian
from quav_sim import api

EXAMPLES = os.path.join(ROOT, 'docs', 'examples')


@pytest.fixture(autouse=True)
def examples_on_path(monkeypatch):
    monkeypatch.syspath_prepend(EXAMPLES)


@pytest.mark.parametrize('q_p, q_v, r', [(4.0, 1.0, 1.0), (100.0, 1.0, 1.0),
                                          (0.3, 7.0, 0.05)])
def test_lqr_gains_solve_the_riccati_equation(q_p, q_v, r):
    from lqr_controller import lqr_double_integrator_gains
    a = np.array([[0.0, 1.0], [0.0, 0.0]])
    b = np.array([[0.0], [1.0]])
    p = scipy.linalg.solve_continuous_are(a, b, np.diag([q_p, q_v]), np.array([[r]]))
    k = (b.T @ p / r)[0]
    k_p, k_d = lqr_double_integrator_gains(q_p, q_v, r)
    np.testing.assert_allclose([k_p, k_d], k, rtol=1e-9)


def test_lqr_under_a_thrust_loss_settles_at_the_final_value():
    """A thrust factor k1 on QUAV1: at rest in z the commanded Uz = g - K_p E1z (the
    reference's z acceleration is 0) must make k1 Uz = g, so E1z -> -g (1 - k1) / (k1 K_p):
    the LQR, without the paper's adaptation, keeps an offset (here E1z, the synchronised error
    X1 e1 + omega2 sum_j L_ij e1_j, about -3.3 m; 2 % for the tilt of the circle)."""
    k1 = 0.6
    sc = api.load_scenario(PAPER_YAML, {
        'timing.duration_s': 25.0, 'controller.type': 'lqr_controller:LqrController',
        'faults': [{'agent': 'quav1', 'time_s': 2.0, 'factors': [k1, 1.0, 1.0, 1.0]}]})
    result = api.run(sc)
    assert result.completed
    trace = result.trace
    e1 = trace['pos_w_m'] - trace['pos_ref_w_m']
    lap = laplacian(np.asarray(sc.graph.adjacency))
    w = sc.controller.formation
    x1 = w.omega1 + w.omega2 * np.diag(lap)
    off = lap - np.diag(np.diag(lap))
    sync = x1[None, :, None] * e1 + w.omega2 * np.einsum('ij,tjc->tic', off, e1)
    last = sync[-2000:, 0, 2].mean()           # the last 2 s of QUAV1's E1z
    from lqr_controller import DEFAULTS, lqr_double_integrator_gains
    k_p, _ = lqr_double_integrator_gains(DEFAULTS['q_position'], DEFAULTS['q_velocity'],
                                         DEFAULTS['r_position'])
    expected = -sc.vehicle.gravity_m_s2 * (1 - k1) / (k1 * k_p)
    assert last == pytest.approx(expected, rel=0.02)
    # Before the fault it is still settling from the start but far from the offset: the
    # offset is the fault's.
    assert abs(sync[1500:2000, 0, 2]).max() < 0.01 * abs(expected)


def test_the_prediction_residual_detects_the_paper_faults():
    sc = api.load_scenario(PAPER_YAML, {
        'detector.type': 'residual_detector:PredictionResidualDetector'})
    result = api.run(sc, keep_trace=False)
    agents = result.summary['agents']
    for name in ('quav1', 'quav2', 'quav3'):
        a = agents[name]
        assert a['false_alarms'] == 0
        assert 0 < a['detection_delay_s'] <= 0.02, (name, a)
    assert agents['quav4']['detected_s'] is None
