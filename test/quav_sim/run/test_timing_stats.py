"""The statistics of a run on the wall clock (quav_sim.run.timing_stats) against hand counts."""

import numpy as np
import pytest

from quav_sim.run.timing_stats import (age_histogram, agent_timing, column_ranks, deadline_misses,
                                       RealTimeRecord, realtime_summary, spread)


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


def test_the_column_ranks_are_the_nearest_rank_quantiles_of_each_column():
    rng = np.random.default_rng(3)
    v = rng.random((200, 3))
    v[5, 1] = np.nan
    v[:, 2] = np.nan
    ranks = column_ranks(v, (0.5, 0.99, 1.0))
    for c in (0, 1):
        finite = np.sort(v[:, c][np.isfinite(v[:, c])])
        n = finite.size
        expected = [finite[int(np.ceil(q * n)) - 1] * 1e3 for q in (0.5, 0.99, 1.0)]
        np.testing.assert_allclose(ranks[:, c], expected)
    assert np.isnan(ranks[:, 2]).all()


def record_of(lateness_s, applied, latency_s, period_s=0.005) -> RealTimeRecord:
    record = RealTimeRecord(len(applied), len(applied[0]), period_s)
    for k, (late, step) in enumerate(zip(lateness_s, applied)):
        record.applied(k, np.asarray(step), late)
        for i, lat in enumerate(latency_s[k]):
            if np.isfinite(lat):
                record.arrived(i, k, lat)
    return record


def test_a_record_saves_what_was_done_and_loads_the_same(tmp_path):
    record = record_of([0.0, 0.001, 0.0], [[0, -1], [1, 1], [2, 1]],
                       [[0.002, np.nan], [0.001, 0.004], [0.002, np.nan]])
    record.save(str(tmp_path))
    again = RealTimeRecord.load(str(tmp_path))
    assert again.steps_done == 3 and again.period_s == 0.005
    np.testing.assert_array_equal(again.applied_step, record.applied_step)
    np.testing.assert_array_equal(again.lateness_s, record.lateness_s)
    np.testing.assert_array_equal(again.latency_s, record.latency_s)
    assert list(again.misses(0, 3)) == [0, 2]
    assert RealTimeRecord.load(str(tmp_path / 'none')) is None


@pytest.mark.parametrize('late_s,misses,kept_up', [(0.001, 0, True), (0.006, 0, False),
                                                   (0.001, 1, False)])
def test_a_run_kept_up_when_lateness_and_misses_stayed_within_their_bounds(late_s, misses,
                                                                         kept_up):
    """2000 steps of 2 agents: kept up when the simulator's p99.9 lateness is under one period
    (5 ms) and at most 0.1 % of the commands missed (4 of 4000: not)."""
    steps = 2000
    lateness = np.full(steps, late_s)
    applied = np.tile(np.arange(steps)[:, None], (1, 2))
    applied[10:10 + 4 * misses, 1] -= 1
    latency = np.full((steps, 2), 0.002)
    record = record_of(lateness, applied, latency)
    edges = {'b->a': {'ages_steps': np.r_[np.ones(steps - 2), np.nan, 2.0], 'lost': 100,
                      'due': steps - 1}}
    block = realtime_summary(record, ['a', 'b'], edges)
    assert block['kept_up'] is kept_up
    assert block['agents']['b']['deadline_misses'] == 4 * misses
    assert block['edges']['b->a']['lost_fraction'] == pytest.approx(100 / 1999)
    assert block['edges']['b->a']['age']['count'] == [1998, 1]
    assert ('the host kept up' in block['line']) is kept_up
    assert 'did NOT keep up' in block['line'] or kept_up
