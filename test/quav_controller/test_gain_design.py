"""The attitude loop's phase margin with the motor lag (quav_controller.gain_design), checked
against the closed form without lag and against the closed loop's poles with it."""

import math

import numpy as np
import pytest

from quav_controller.gain_design import attitude_phase_margin


def test_without_lag_or_integral_the_margin_is_the_closed_form():
    """L = (K22 s + c) / s^2, c = K21 K22 + 1: the crossover solves w^4 = K22^2 w^2 + c^2 and
    the margin is atan(K22 w / c)."""
    for k21, k22 in [(10.0, 15.0), (5.944, 7.944), (0.5, 2.0)]:
        c = k21 * k22 + 1.0
        w = math.sqrt((k22 ** 2 + math.sqrt(k22 ** 4 + 4.0 * c ** 2)) / 2.0)
        margin, crossover = attitude_phase_margin(k21, k22, 0.0, 0.0)
        assert crossover == pytest.approx(w, rel=1e-9)
        assert margin == pytest.approx(math.degrees(math.atan(k22 * w / c)), abs=1e-6)


def test_the_margin_is_positive_exactly_when_the_closed_loop_is_stable():
    """tau s^4 + s^3 + K22 s^2 + (K21 K22 + 1 + K_ir) s + K_ir K21 (the loop closed), for
    random gains and lags: a negative margin for every unstable loop, a positive one for
    every stable loop."""
    rng = np.random.default_rng(7)
    seen = {True: 0, False: 0}
    for _ in range(300):
        k21, k22 = rng.uniform(0.5, 30.0, 2)
        k_ir, tau = rng.uniform(0.0, 40.0), rng.uniform(0.005, 0.1)
        poles = np.roots([tau, 1.0, k22, k21 * k22 + 1.0 + k_ir, k_ir * k21])
        stable = bool(poles.real.max() < 0.0)
        margin, _ = attitude_phase_margin(k21, k22, k_ir, tau)
        if abs(margin) > 0.5:
            assert (margin > 0.0) == stable, (k21, k22, k_ir, tau, margin, poles)
            seen[stable] += 1
    assert seen[True] > 20 and seen[False] > 20, seen


def test_the_crazyflie_preset_loop_has_little_margin_behind_its_motors():
    """docs/vehicles.md: the preset's gains on the 72 ms motors leave 23 deg, 7 deg with the
    integral action of K_ir = 20; crazyflie.yaml's gains on the compensated 20 ms, 37 deg."""
    assert attitude_phase_margin(5.944, 7.944, 0.0, 0.072)[0] == pytest.approx(23.0, abs=0.5)
    assert attitude_phase_margin(5.944, 7.944, 20.0, 0.072)[0] == pytest.approx(6.9, abs=0.5)
    assert attitude_phase_margin(10.0, 16.0, 20.0, 0.02)[0] == pytest.approx(36.7, abs=0.5)
