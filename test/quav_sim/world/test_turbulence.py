"""Dryden turbulence: MIL-F-8785C parameters, exact discretisation, statistics, seeding, frames."""

import math

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import quad_vec

from quav_sim.world.turbulence import (TURBULENCE_STREAM, U, V, W, DrydenTurbulence, discretise,
                                 dryden_channel, gust_to_world, low_altitude_parameters)

KNOT_M_S = 1852.0 / 3600.0
SIGMA_M_S = np.array([1.5, 1.2, 0.8])
SCALE_LENGTH_M = np.array([1.0, 0.8, 0.6])
AIRSPEED_M_S = 2.0
PERIOD_S = 1e-3


def sample(turbulence: DrydenTurbulence, steps: int) -> np.ndarray:
    """Steps 0 .. steps-1 of ``turbulence``, shape (steps, n, 3) [m/s]."""
    out = np.empty((steps, turbulence.n_agents, 3))
    for k in range(steps):
        out[k] = turbulence.velocity(k)
    return out


def test_low_altitude_parameters_match_hand_computation():
    # h = 10 m = 32.8084 ft; W20 = 15 kt (light) = 7.71667 m/s.
    # 0.177 + 0.000823 * 32.8084 = 0.204001;  0.204001^1.2 = 0.148443;  0.204001^0.4 = 0.529484
    # L_u = L_v = 32.8084 / 0.148443 = 221.02 ft = 67.366 m;  L_w = h = 10 m
    # sigma_w = 0.1 * 7.71667 = 0.771667 m/s;  sigma_u = sigma_v = 0.771667 / 0.529484 = 1.45739
    sigma, length = low_altitude_parameters(10.0, 15.0 * KNOT_M_S)
    np.testing.assert_allclose(sigma, [1.45739, 1.45739, 0.771667], rtol=2e-5)
    np.testing.assert_allclose(length, [67.366, 67.366, 10.0], rtol=2e-5)
    # Below 10 ft the altitude is clamped to 10 ft (3.048 m).
    for low_m in (1.0, 0.0, -5.0):
        clamped = low_altitude_parameters(low_m, 10.0)
        reference = low_altitude_parameters(10.0 * 0.3048, 10.0)
        np.testing.assert_array_equal(clamped[0], reference[0])
        np.testing.assert_array_equal(clamped[1], reference[1])
    # At 1000 ft the factor is 1: L_u = L_w = h and sigma_u = sigma_w.
    sigma, length = low_altitude_parameters(304.8, 10.0)
    np.testing.assert_allclose(sigma, [1.0, 1.0, 1.0], rtol=1e-12)
    np.testing.assert_allclose(length, [304.8, 304.8, 304.8], rtol=1e-12)
    for bad in ((305.0, 10.0), (10.0, -1.0), (math.nan, 10.0), (10.0, math.inf)):
        with pytest.raises(ValueError):
            low_altitude_parameters(*bad)


def test_first_order_channel_discretises_to_the_analytic_ou_step():
    # Unit-sigma OU with T = L / V: Ad = exp(-h / T), Qd = 1 - exp(-2 h / T).
    for period_s in (1e-3, 0.05, 2.0):
        turbulence = DrydenTurbulence(1, SIGMA_M_S, SCALE_LENGTH_M, AIRSPEED_M_S, period_s, 0)
        channel = turbulence.channels[U]
        decay = math.exp(-AIRSPEED_M_S * period_s / SCALE_LENGTH_M[U])
        assert channel.ad[0, 0] == pytest.approx(decay, rel=1e-13)
        assert channel.qd[0, 0] == pytest.approx(1.0 - decay ** 2, rel=1e-11)
        assert channel.covariance[0, 0] == pytest.approx(1.0, rel=1e-11)


def test_second_order_channel_matches_closed_form_transition_and_quadrature_noise():
    length_m, airspeed_m_s = 0.8, 2.0
    a, b, _ = dryden_channel(length_m, airspeed_m_s, second_order=True)
    t_s = length_m / airspeed_m_s
    for period_s in (1e-3, 0.1, 1.0):
        ad, qd = discretise(a, b, period_s)
        x = period_s / t_s
        np.testing.assert_allclose(ad, math.exp(-x) * np.array([[1.0, x], [0.0, 1.0]]),
                                   rtol=1e-13, atol=1e-300)
        # Brute force: Qd = integral_0^h expm(A s) B B^T expm(A s)^T ds by adaptive quadrature.
        reference, _ = quad_vec(lambda s: scipy.linalg.expm(a * s) @ b @ b.T
                                @ scipy.linalg.expm(a * s).T, 0.0, period_s, epsrel=1e-12)
        np.testing.assert_allclose(qd, reference, rtol=1e-9)
        assert np.all(np.linalg.eigvalsh(qd) > 0.0)
    # Periods far beyond the correlation time (where plain Van Loan cancels): Qd = P - Ad P Ad^T
    # with P the continuous stationary covariance.
    stationary = scipy.linalg.solve_continuous_lyapunov(a, -b @ b.T)
    for period_s in (3.0, 40.0):
        ad, qd = discretise(a, b, period_s)
        np.testing.assert_allclose(qd, stationary - ad @ stationary @ ad.T, rtol=1e-12)


def test_model_autocovariance_is_the_dryden_correlation_and_normalisation_a_no_op():
    turbulence = DrydenTurbulence(1, SIGMA_M_S, SCALE_LENGTH_M, AIRSPEED_M_S, PERIOD_S, 0)
    np.testing.assert_allclose(turbulence.normalisation, 1.0, atol=1e-9)
    for lag in (0, 1, 137, 1000, 3000):
        xi = AIRSPEED_M_S * lag * PERIOD_S / SCALE_LENGTH_M        # distance / L per channel
        expected = SIGMA_M_S ** 2 * np.array([np.exp(-xi[U]),
                                              (1 - xi[V] / 2) * np.exp(-xi[V]),
                                              (1 - xi[W] / 2) * np.exp(-xi[W])])
        np.testing.assert_allclose(turbulence.autocovariance(lag), expected, rtol=1e-9,
                                   atol=1e-12)


def test_chunked_generation_is_the_literal_state_recursion():
    # Rebuild agent 1 by hand: x(0) = chol(P) n0, x(k+1) = Ad x(k) + chol(Qd) n(k+1), y = C x.
    turbulence = DrydenTurbulence(2, SIGMA_M_S, SCALE_LENGTH_M, AIRSPEED_M_S, PERIOD_S, 9,
                                  chunk_steps=250)
    got = sample(turbulence, 1000)[:, 1]
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(
        9, spawn_key=(TURBULENCE_STREAM, 1))))
    ad = scipy.linalg.block_diag(*(ch.ad for ch in turbulence.channels))
    noise = scipy.linalg.block_diag(*(ch.noise_factor for ch in turbulence.channels))
    c = scipy.linalg.block_diag(*(s * ch.normalisation * ch.c for s, ch
                                  in zip(SIGMA_M_S, turbulence.channels)))
    x = scipy.linalg.block_diag(*(ch.stationary_factor for ch in turbulence.channels)) \
        @ rng.standard_normal(5)
    for k in range(1000):
        np.testing.assert_allclose(got[k], c @ x, rtol=1e-12, atol=1e-14)
        x = ad @ x + noise @ rng.standard_normal(5)


def test_stationary_standard_deviation_and_u_autocorrelation():
    # 8 agents x 200 s at 1 ms. For a channel with correlation time T_c = L / V the sample
    # variance over a record of T s has relative standard error sqrt(2 T_c / T) (the effective
    # number of independent samples is T / T_c = T V / L), so the sample standard deviation's
    # is sqrt(T_c / (2 T)) per agent, sqrt(T_c / (2 T n)) pooled over n independent agents
    # (for v and w, integral rho^2 is 5/8 of the exponential's, so this bounds them too). The
    # test allows 4 standard errors: 5.0, 4.5 and 3.9 % for u, v and w here.
    n, steps = 8, 200_000
    duration_s = steps * PERIOD_S
    gusts = sample(DrydenTurbulence(n, SIGMA_M_S, SCALE_LENGTH_M, AIRSPEED_M_S, PERIOD_S, 3),
                   steps)
    std = np.sqrt(np.mean(gusts ** 2, axis=(0, 1)))
    rel_error = 4.0 * np.sqrt(SCALE_LENGTH_M / AIRSPEED_M_S / (2.0 * duration_s * n))
    np.testing.assert_array_less(np.abs(std / SIGMA_M_S - 1.0), rel_error)
    # The mean: standard error sigma sqrt(2 T_c / (T n)) (integral of rho is 2 T_c, or less).
    mean_error = 4.0 * SIGMA_M_S * np.sqrt(2.0 * SCALE_LENGTH_M / AIRSPEED_M_S / (duration_s * n))
    np.testing.assert_array_less(np.abs(np.mean(gusts, axis=(0, 1))), mean_error)

    # Autocorrelation of u: rho(tau) = exp(-V tau / L_u). Bartlett's standard error of the
    # sample autocorrelation of an AR(1) / OU record, in the continuous limit:
    # var = (T_c (1 - e^(-2 tau / T_c)) - 2 tau e^(-2 tau / T_c)) / (T n).
    u = gusts[:, :, U]
    t_c = SCALE_LENGTH_M[U] / AIRSPEED_M_S
    for tau_s in (0.1, 0.25, 0.5, 1.0):
        lag = round(tau_s / PERIOD_S)
        rho = np.mean(u[lag:] * u[:-lag]) / np.mean(u ** 2)
        decay = math.exp(-2.0 * tau_s / t_c)
        standard_error = math.sqrt((t_c * (1 - decay) - 2 * tau_s * decay) / (duration_s * n))
        assert rho == pytest.approx(math.exp(-tau_s / t_c), abs=4.0 * standard_error)


def test_process_is_stationary_from_step_zero():
    # Across 4000 independent agents the step-0 gusts already have the stationary spread
    # (relative standard error of a standard deviation from N samples: 1 / sqrt(2 N)).
    n = 4000
    gusts = DrydenTurbulence(n, SIGMA_M_S, [50.0, 50.0, 10.0], 5.0, PERIOD_S, 11,
                             chunk_steps=2).velocity(0)
    np.testing.assert_allclose(gusts.std(axis=0), SIGMA_M_S, rtol=4.0 / math.sqrt(2 * n))


def test_agent_realisation_depends_only_on_seed_agent_and_step():
    steps = 2500
    args = (SIGMA_M_S, SCALE_LENGTH_M, AIRSPEED_M_S, PERIOD_S, 5)
    one = sample(DrydenTurbulence(1, *args), steps)
    three_small_chunks = sample(DrydenTurbulence(3, *args, chunk_steps=7), steps)
    three_big_chunks = sample(DrydenTurbulence(3, *args, chunk_steps=1000), steps)
    np.testing.assert_array_equal(one[:, 0], three_small_chunks[:, 0])
    np.testing.assert_array_equal(three_small_chunks, three_big_chunks)
    again = sample(DrydenTurbulence(3, *args, chunk_steps=1), 50)
    np.testing.assert_array_equal(again, three_big_chunks[:50])
    # Agents are distinct realisations; another seed gives another realisation.
    assert not np.any(three_big_chunks[:, 0] == three_big_chunks[:, 1])
    other = sample(DrydenTurbulence(3, SIGMA_M_S, SCALE_LENGTH_M, AIRSPEED_M_S, PERIOD_S, 6),
                   steps)
    assert not np.any(other == three_big_chunks)


def test_zero_sigma_gives_zero_gusts():
    turbulence = DrydenTurbulence(2, [0.0, 0.7, 0.0], SCALE_LENGTH_M, AIRSPEED_M_S, PERIOD_S,
                                  1, chunk_steps=64)
    gusts = sample(turbulence, 300)
    np.testing.assert_array_equal(gusts[:, :, [U, W]], 0.0)
    assert np.all(gusts[:, :, V] != 0.0)
    np.testing.assert_array_equal(
        sample(DrydenTurbulence(2, np.zeros(3), SCALE_LENGTH_M, AIRSPEED_M_S, PERIOD_S, 1),
               10), 0.0)


def test_steps_must_come_in_order():
    turbulence = DrydenTurbulence(2, SIGMA_M_S, SCALE_LENGTH_M, AIRSPEED_M_S, PERIOD_S, 0,
                                  chunk_steps=3)
    for bad in (1, -1, 0.0):
        with pytest.raises(ValueError):
            turbulence.velocity(bad)
    first = turbulence.velocity(0).copy()
    np.testing.assert_array_equal(turbulence.velocity(np.int64(0)), first)
    for k in range(1, 7):
        turbulence.velocity(k)
    repeated = turbulence.velocity(6)
    assert repeated is turbulence.velocity(6)
    assert not repeated.flags.writeable
    for bad in (5, 8, 0, 7.0):
        with pytest.raises(ValueError):
            turbulence.velocity(bad)
    turbulence.velocity(7)


@pytest.mark.parametrize('change', [
    {'airspeed_m_s': 0.0}, {'airspeed_m_s': -1.0}, {'airspeed_m_s': math.nan},
    {'sigma_m_s': [1.0, -0.1, 1.0]}, {'sigma_m_s': [1.0, 1.0]},
    {'sigma_m_s': [1.0, math.inf, 1.0]},
    {'scale_length_m': [1.0, 0.0, 1.0]}, {'scale_length_m': [-1.0, 1.0, 1.0]},
    {'n_agents': 0}, {'n_agents': 1.5}, {'period_s': 0.0}, {'chunk_steps': 0},
    {'seed': -1}, {'seed': 1.0},
])
def test_bad_inputs_raise(change):
    kwargs = dict(n_agents=2, sigma_m_s=SIGMA_M_S, scale_length_m=SCALE_LENGTH_M,
                  airspeed_m_s=AIRSPEED_M_S, period_s=PERIOD_S, seed=0)
    kwargs.update(change)
    with pytest.raises(ValueError):
        DrydenTurbulence(**kwargs)


def test_gust_to_world_rotates_about_z_with_the_mean_wind():
    gust = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.3, -0.4, 0.5]])
    # Wind towards +y: u -> +y, v (left of u) -> -x, w -> +z; vertical wind is ignored.
    np.testing.assert_allclose(gust_to_world(gust, np.array([0.0, 3.0, 2.0])),
                               [[0, 1, 0], [-1, 0, 0], [0, 0, 1], [0.4, 0.3, 0.5]], atol=1e-15)
    # Calm (horizontal part below 1e-6 m/s): u along world x.
    np.testing.assert_allclose(gust_to_world(gust, np.array([1e-7, 0.0, 5.0])), gust)
    # Per-agent winds, heading 45 degrees for the first agent, -x for the second.
    winds = np.array([[2.0, 2.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, -4.0, 0.0]])
    world = gust_to_world(gust, winds)
    r = math.sqrt(0.5)
    np.testing.assert_allclose(world, [[r, r, 0], [0, -1, 0], [0, 0, 1], [-0.4, -0.3, 0.5]],
                               atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(world, axis=1), np.linalg.norm(gust, axis=1))
    with pytest.raises(ValueError):
        gust_to_world(gust, np.zeros((2, 3)))
