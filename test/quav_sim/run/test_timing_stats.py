"""The statistics of a run on the wall clock (quav_sim.run.timing_stats) against hand counts."""

import numpy as np
import pytest

from quav_sim.run.timing_stats import age_histogram, agent_timing, deadline_misses, spread


def test_a_deadline_miss_is_a_step_integrated_with_an_older_command():
    """Agent 0 always on time; agent 1's command of state 2 came late (step 2 integrated with
    that of state 1) and none had come for step 0; agent 2 heard nothing after state 1."""
    applied = np.array([[0, -1, 0],
                        [1, 1, 1],
                        [2, 1, 1],
                        [3, 3, 1]])
    assert list(deadline_misses(applied)) == [0, 2, 2]
    block = agent_timing(np.zeros(4), applied, np.full((4, 3), np.nan), ['a', 'b', 'c'])
    assert block['agents']['b']['deadline_misses'] == 2
    assert block['agents']['b']['deadline_miss_fraction'] == 0.5
    assert block['agents']['a']['latency'] == {'count': 0, 'p50_ms': None, 'p99_ms': None,
                                               'p99.9_ms': None, 'max_ms': None}


def test_the_spread_is_in_milliseconds_of_the_finite_values():
    values = np.concatenate((np.linspace(0.0, 0.010, 1001), [np.nan]))
    out = spread(values)
    assert out['count'] == 1001
    assert out['p50_ms'] == pytest.approx(5.0)
    assert out['p99_ms'] == pytest.approx(9.9)
    assert out['p99.9_ms'] == pytest.approx(9.99)
    assert out['max_ms'] == pytest.approx(10.0)


def test_the_age_histogram_counts_whole_steps_and_the_steps_without_data():
    ages = [1, 1, 2, np.nan, 1, 5, np.nan]
    out = age_histogram(ages, 0.005)
    assert out['steps'] == [1, 2, 5] and out['count'] == [3, 1, 1]
    assert out['ms'] == pytest.approx([5.0, 10.0, 25.0])
    assert out['unused'] == 2 and out['max_steps'] == 5 and out['p50_steps'] == 1.0
