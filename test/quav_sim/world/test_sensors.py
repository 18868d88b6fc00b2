"""Sensor noise model: statistics, the bias walk, reproducibility and input checks.

The statistical tests use a fixed seed, so they are deterministic; their tolerances are 5
standard errors of the estimate per checked quantity, so that for an arbitrary seed a correct
model would fail one of them with a probability below about 1e-4 (a normal tail beyond 5 sigma
is 5.7e-7, times at most a few hundred checked quantities).
"""

import math

import numpy as np
import pytest

from quav_core.state_layout import EULER, OMEGA, POS, STATE_SIZE, VEL
from quav_sim.world.sensors import (SENSOR_STREAM, SensorNoise, turn_on_bias,
                                    white_std_from_density)

PERIOD_S = 1e-3
N_SIGMA = 5.0


def _columns(pos: float, vel: float, euler: float, omega: float) -> np.ndarray:
    """A (12,) row with one value per state block."""
    row = np.empty(STATE_SIZE)
    row[POS], row[VEL], row[EULER], row[OMEGA] = pos, vel, euler, omega
    return row


def _model(n=3, seed=7, white=0.0, bias=0.0, walk=0.0, chunk_steps=1000):
    """A SensorNoise with the arrays broadcast from scalars or rows to (n, 12)."""
    def full(value):
        return np.broadcast_to(np.asarray(value, dtype=float), (n, STATE_SIZE)).copy()
    return SensorNoise(n, PERIOD_S, seed, full(white), full(bias), full(walk),
                       chunk_steps=chunk_steps)


def _noise_sequence(model: SensorNoise, steps: int) -> np.ndarray:
    """noise(k) for k = 0 .. steps - 1, (steps, n, 12)."""
    return np.stack([model.noise(k) for k in range(steps)])


def test_mean_is_the_bias_and_std_is_the_white_std():
    n, steps = 3, 20000
    white = np.array([_columns(0.02, 0.05, 0.003, 0.0107),
                      _columns(0.5, 0.0, 0.01, 0.2),
                      _columns(0.0, 0.1, 0.0, 0.001)])
    bias = np.array([_columns(0.1, -0.03, 0.002, -0.004),
                     _columns(-1.0, 0.2, 0.0, 0.05),
                     _columns(0.3, 0.0, -0.01, 0.0)])
    model = SensorNoise(n, PERIOD_S, 11, white, bias, np.zeros((n, STATE_SIZE)))
    rng = np.random.default_rng(0)
    true_state = rng.uniform(-2.0, 2.0, (n, STATE_SIZE))
    errors = np.empty((steps, n, STATE_SIZE))
    for k in range(steps):
        errors[k] = model.measure(k, true_state) - true_state
    # The sample mean has standard error sigma / sqrt(N); the sample std of normal samples has
    # standard error ~ sigma / sqrt(2 (N - 1)). measured - true differs from the noise by a
    # rounding of order 1e-16 |true|, far below both.
    mean, std = errors.mean(axis=0), errors.std(axis=0, ddof=1)
    np.testing.assert_array_less(np.abs(mean - bias), N_SIGMA * white / math.sqrt(steps) + 1e-12)
    np.testing.assert_array_less(np.abs(std - white),
                                 N_SIGMA * white / math.sqrt(2 * (steps - 1)) + 1e-12)
    # A column with zero std and zero walk carries exactly its bias.
    exact = white == 0.0
    assert exact.any()
    np.testing.assert_array_equal(model.noise(steps - 1)[exact], bias[exact])


def test_bias_walk_variance_grows_as_sigma_squared_k_h():
    n, steps = 2000, 400
    walk = _columns(0.01, 0.02, 0.001, 0.005)             # sigma_b [unit/sqrt(s)]
    bias = _columns(0.5, -0.1, 0.0, 0.02)
    model = _model(n=n, seed=3, bias=bias, walk=walk, chunk_steps=steps)
    drift = _noise_sequence(model, steps) - bias          # b(k) - b(0), (steps, n, 12)
    np.testing.assert_array_equal(drift[0], 0.0)          # b(0) is exactly the bias
    m = n * STATE_SIZE                                    # samples per checked step
    for k in (25, 100, 399):
        # Normalised by its predicted std, the drift is N(0, 1) over all agents and columns.
        z = drift[k] / (walk * math.sqrt(k * PERIOD_S))
        assert abs(z.mean()) < N_SIGMA / math.sqrt(m)
        # The variance of m N(0, 1) samples has standard error sqrt(2 / m) (~0.009 here).
        assert abs(z.var() - 1.0) < N_SIGMA * math.sqrt(2.0 / m)
    # Increments over disjoint intervals are independent: their correlation is ~N(0, 1/m).
    first, second = drift[100], drift[399] - drift[100]
    corr = np.mean(first / walk * second / walk) / (
        math.sqrt(100 * PERIOD_S) * math.sqrt(299 * PERIOD_S))
    assert abs(corr) < N_SIGMA / math.sqrt(m)


def test_documented_draw_order_and_recursion():
    n, steps = 2, 30
    rng = np.random.default_rng(1)
    white = rng.uniform(0.0, 0.1, (n, STATE_SIZE))
    bias = rng.uniform(-0.1, 0.1, (n, STATE_SIZE))
    walk = rng.uniform(0.0, 0.5, (n, STATE_SIZE))
    seed = 42
    got = _noise_sequence(SensorNoise(n, PERIOD_S, seed, white, bias, walk, chunk_steps=8), steps)
    for i in range(n):
        gen = np.random.Generator(np.random.PCG64(
            np.random.SeedSequence(seed, spawn_key=(SENSOR_STREAM, i))))
        b = bias[i].copy()
        for k in range(steps):
            w_white = gen.standard_normal(STATE_SIZE)     # per step: white, then walk
            w_walk = gen.standard_normal(STATE_SIZE)
            np.testing.assert_array_equal(got[k, i], b + white[i] * w_white)
            b = b + walk[i] * math.sqrt(PERIOD_S) * w_walk


def test_same_seed_same_noise_other_seed_differs():
    kwargs = dict(n=3, white=0.01, bias=0.1, walk=0.05)
    a = _noise_sequence(_model(seed=5, **kwargs), 50)
    b = _noise_sequence(_model(seed=5, **kwargs), 50)
    c = _noise_sequence(_model(seed=6, **kwargs), 50)
    np.testing.assert_array_equal(a, b)
    assert not np.any(a[1:] == c[1:])    # b(0) is the bias for both seeds, nothing else agrees


def test_agent_noise_is_independent_of_fleet_size_and_chunk_size():
    row = dict(white=_columns(0.01, 0.02, 0.003, 0.01), bias=_columns(0.1, 0.0, -0.01, 0.002),
               walk=_columns(0.05, 0.01, 0.0, 0.02))
    steps = 50
    alone = _noise_sequence(_model(n=1, **row), steps)
    in_fleet = _noise_sequence(_model(n=3, **row), steps)
    np.testing.assert_array_equal(alone[:, 0], in_fleet[:, 0])
    assert not np.array_equal(in_fleet[:, 0], in_fleet[:, 1])   # agents draw their own streams
    by_7 = _noise_sequence(_model(n=3, chunk_steps=7, **row), steps)
    by_1 = _noise_sequence(_model(n=3, chunk_steps=1, **row), steps)
    np.testing.assert_array_equal(by_7, in_fleet)
    np.testing.assert_array_equal(by_1, in_fleet)


def test_other_agents_parameters_do_not_change_an_agents_noise():
    white = np.full((2, STATE_SIZE), 0.01)
    walk = np.full((2, STATE_SIZE), 0.02)
    a = SensorNoise(2, PERIOD_S, 9, white, np.zeros((2, STATE_SIZE)), walk)
    white_b, walk_b = white.copy(), walk.copy()
    white_b[1], walk_b[1] = 0.0, 0.0
    b = SensorNoise(2, PERIOD_S, 9, white_b, np.zeros((2, STATE_SIZE)), walk_b)
    na, nb = _noise_sequence(a, 20), _noise_sequence(b, 20)
    np.testing.assert_array_equal(na[:, 0], nb[:, 0])
    np.testing.assert_array_equal(nb[:, 1], 0.0)


def test_all_zero_returns_the_true_state_itself():
    model = _model(n=4)
    assert model.is_noiseless
    x = np.arange(4.0 * STATE_SIZE).reshape(4, STATE_SIZE)
    for k in range(3):
        assert model.measure(k, x) is x
    np.testing.assert_array_equal(model.noise(2), 0.0)
    with pytest.raises(ValueError, match='in order'):
        model.measure(5, x)


def test_measure_returns_a_new_array_and_leaves_the_true_state():
    model = _model(n=2, white=0.1)
    x = np.ones((2, STATE_SIZE))
    before = x.copy()
    y = model.measure(0, x)
    assert y is not x and not np.shares_memory(y, x)
    np.testing.assert_array_equal(x, before)
    y[:] = 0.0                                            # the caller owns the result
    np.testing.assert_array_equal(model.measure(0, x), x + model.noise(0))
    with pytest.raises(ValueError):
        model.noise(0)[0, 0] = 1.0                        # read-only


def test_repeated_step_gives_the_same_noise_and_skipping_or_going_back_raises():
    model = _model(n=2, white=0.1, walk=0.1, chunk_steps=3)
    x = np.zeros((2, STATE_SIZE))
    with pytest.raises(ValueError, match='in order'):
        model.measure(1, x)                               # the first step is 0
    for k in range(5):                                    # across a chunk boundary
        first = model.measure(k, x)
        np.testing.assert_array_equal(model.measure(k, x), first)
        np.testing.assert_array_equal(model.noise(k), first)
    with pytest.raises(ValueError, match='in order'):
        model.measure(6, x)
    with pytest.raises(ValueError, match='in order'):
        model.measure(3, x)
    with pytest.raises(ValueError, match='in order'):
        model.noise(2)
    with pytest.raises(ValueError, match='shape'):
        model.measure(5, np.zeros((3, STATE_SIZE)))
    model.measure(5, x)                                   # the failed calls left no trace


def test_white_std_from_density():
    assert white_std_from_density(3.39e-4, 1e-3) == pytest.approx(0.0107, abs=5e-5)
    assert white_std_from_density(0.0, 0.01) == 0.0
    np.testing.assert_allclose(white_std_from_density(np.array([1.0, 2.0]), 0.25), [2.0, 4.0])
    for density, period in ((1.0, 0.0), (1.0, -1e-3), (1.0, math.nan), (-1.0, 1e-3),
                            (math.inf, 1e-3)):
        with pytest.raises(ValueError):
            white_std_from_density(density, period)


@pytest.mark.parametrize('change, message', [
    (dict(white_std=np.zeros((2, 11))), 'white_std must have shape'),
    (dict(bias=np.zeros((3, STATE_SIZE))), 'bias must have shape'),
    (dict(bias_walk_std=np.zeros(STATE_SIZE)), 'bias_walk_std must have shape'),
    (dict(white_std=np.full((2, STATE_SIZE), -0.1)), 'white_std must be >= 0'),
    (dict(bias_walk_std=np.full((2, STATE_SIZE), -0.1)), 'bias_walk_std must be >= 0'),
    (dict(bias=np.full((2, STATE_SIZE), math.nan)), 'bias must be finite'),
    (dict(white_std=np.full((2, STATE_SIZE), math.inf)), 'white_std must be finite'),
    (dict(period_s=0.0), 'period_s'),
    (dict(period_s=-1e-3), 'period_s'),
    (dict(period_s=math.nan), 'period_s'),
    (dict(n_agents=0), 'n_agents'),
    (dict(chunk_steps=0), 'chunk_steps'),
    (dict(seed=-1), 'seed'),
])
def test_bad_inputs_raise(change, message):
    kwargs = dict(n_agents=2, period_s=PERIOD_S, seed=0, white_std=np.zeros((2, STATE_SIZE)),
                  bias=np.zeros((2, STATE_SIZE)), bias_walk_std=np.zeros((2, STATE_SIZE)))
    kwargs.update(change)
    with pytest.raises(ValueError, match=message):
        SensorNoise(**kwargs)


def test_inputs_are_copied():
    white = np.full((1, STATE_SIZE), 0.1)
    model = SensorNoise(1, PERIOD_S, 0, white, np.zeros((1, STATE_SIZE)),
                        np.zeros((1, STATE_SIZE)))
    reference = _noise_sequence(_model(n=1, seed=0, white=0.1), 5)
    white[:] = 100.0
    np.testing.assert_array_equal(_noise_sequence(model, 5), reference)


def test_turn_on_bias_has_its_std_and_depends_on_seed_and_agent_only():
    """2000 agent draws per column: mean 0 and std bias_std within 5 standard errors; an
    agent's draw is the same alone, in a larger fleet and with other agents' std changed,
    and differs from seed to seed."""
    std = _columns(0.01, 0.02, 0.003, 0.004)
    keys = [(seed, i) for seed in range(500) for i in range(4)]
    draws = turn_on_bias(np.tile(std, (len(keys), 1)), keys)
    n = len(keys)
    assert np.all(np.abs(draws.mean(axis=0)) < N_SIGMA * std / math.sqrt(n))
    assert np.all(np.abs(draws.std(axis=0) / std - 1.0) < N_SIGMA / math.sqrt(2.0 * n))
    alone = turn_on_bias(std[None, :], [(7, 2)])
    other = np.tile(std, (5, 1))
    other[0] *= 3.0
    in_fleet = turn_on_bias(other, [(7, i) for i in range(5)])
    np.testing.assert_array_equal(alone[0], in_fleet[2])
    assert not np.any(turn_on_bias(std[None, :], [(8, 2)])[0] == alone[0])


def test_turn_on_bias_zero_is_zero_and_bad_std_is_refused():
    keys = [(1, 0), (1, 1)]
    np.testing.assert_array_equal(turn_on_bias(np.zeros((2, STATE_SIZE)), keys), 0.0)
    with pytest.raises(ValueError, match='bias_std'):
        turn_on_bias(-np.ones((2, STATE_SIZE)), keys)
    with pytest.raises(ValueError, match='bias_std'):
        turn_on_bias(np.ones((3, STATE_SIZE)), keys)
