"""Second-order command filter: exact discretisation, step response, derivative."""

import numpy as np
from scipy.linalg import expm as scipy_expm

from quav_controller.command_filter import CommandFilter, expm


def test_expm_matches_scipy():
    rng = np.random.default_rng(3)
    for scale in (1e-3, 0.1, 1.0, 30.0):
        mat = rng.normal(size=(3, 3)) * scale
        np.testing.assert_allclose(expm(mat), scipy_expm(mat), rtol=1e-11, atol=1e-12)


def test_step_response_settles_and_rate_is_derivative():
    period = 1e-3
    filt = CommandFilter(40.0, 1.0, period, initial=np.zeros((1, 3)))
    values, rates = [], []
    for _ in range(1000):
        values.append(filt.value.copy())
        rates.append(filt.rate.copy())
        filt.update(np.ones((1, 3)))
    values, rates = np.array(values)[:, 0, 0], np.array(rates)[:, 0, 0]
    np.testing.assert_allclose(values[-1], 1.0, atol=1e-9)
    assert values.max() <= 1.0 + 1e-12           # critically damped: no overshoot
    # Closed form of a critically damped step: 1 - (1 + wn t) exp(-wn t).
    t = np.arange(1000) * period
    np.testing.assert_allclose(values, 1 - (1 + 40 * t) * np.exp(-40 * t), atol=1e-12)
    np.testing.assert_allclose(rates, 40 ** 2 * t * np.exp(-40 * t), atol=1e-9)
