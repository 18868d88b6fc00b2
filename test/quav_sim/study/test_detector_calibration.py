"""quav_sim.study.detector_calibration: the statistic on synthetic numbers, the trace sinks
against the whole trace and against the detector's own alarm.

The real runs are config/realistic.yaml (sensor noise, turbulence, rotor limits) with the PID
controller, which flies it (the Nussbaum controller's rotors saturate and it diverges at
t = 0.034 s), runs of 2 s.
"""

import math
import os

import numpy as np
import pytest
import yaml

from conftest import ROOT
from quav_core.config import load_scenario
from quav_sim.study import detector_calibration as dc

REALISTIC = os.path.join(ROOT, 'config', 'realistic_unallocated.yaml')
FAULT_FREE = ['controller.type=pid', 'faults=[]', 'rotor_faults=[]']


def realistic_run(path: str, seed: int, duration_s: float, overrides=()):
    """(ExcessTracker, RunResult) of a fault-free PID run of the scenario at ``path``."""
    from quav_sim.run.engine import InProcessEngine
    sc = load_scenario(path, FAULT_FREE + [f'seed={seed}'] + list(overrides))
    tracker = dc.ExcessTracker(sc.n_agents, sc.detector.floor)
    result = InProcessEngine(sc).run(duration_s, keep_trace=False, trace_sinks=[tracker])
    assert result.diverged is None, result.diverged
    return tracker, result


# -- the statistic, on synthetic numbers ---------------------------------------------------


def test_order_quantile_is_the_smallest_value_that_the_fraction_of_runs_stay_below():
    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 5, 7, 19, 20, 21, 40):
        values = rng.lognormal(size=n)
        for fraction in (0.05, 1 / 3, 0.5, 0.8, 0.9, 0.95, 0.99, 1.0):
            q, k = dc.order_quantile(values, fraction)
            assert q in values
            below = np.sum(values <= q)
            assert below == k and below >= fraction * n - 1e-9        # the claim holds
            assert np.sum(values < q) < fraction * n - 1e-9           # and q is the least such
            assert q == np.quantile(values, fraction, method='inverted_cdf')
    values = np.arange(1.0, 21.0)[::-1]                               # 20 runs: 1 .. 20
    assert dc.order_quantile(values, 0.95) == (19.0, 19)              # not the max ('higher')
    assert dc.order_quantile(values, 1.0) == (20.0, 20)
    assert dc.order_quantile(values, 0.5) == (10.0, 10)
    assert dc.order_quantile([3.0, 1.0, 2.0, 5.0, 4.0], 0.8) == (4.0, 4)
    with pytest.raises(ValueError):
        dc.order_quantile([], 0.5)
    with pytest.raises(ValueError):
        dc.order_quantile([1.0], 1.5)


def test_calibrated_floor_is_the_margin_times_the_quantile_rounded_up():
    run_maxima = [0.51, 0.40, 0.93, 0.47, 0.62, 0.58, 0.45, 0.71, 0.55, 0.49]
    cal = dc.calibrated_floor(run_maxima, 0.8, 1.1)
    assert (cal.quantile, cal.rank, cal.runs) == (0.62, 8, 10)
    assert cal.floor == 0.6820 and cal.floor >= 1.1 * 0.62
    # At margin 1 the claim is exact on the runs themselves: at most 1 - P of them alarm.
    exact = dc.calibrated_floor(run_maxima, 0.8, 1.0)
    assert np.sum(dc.false_alarms(run_maxima, exact.floor)) == 2          # 2 of 10: 1 - P
    assert np.sum(dc.false_alarms(run_maxima, 0.999 * exact.floor)) == 3
    assert dc.calibrated_floor(run_maxima, 1.0, 1.0).floor == 0.93
    with pytest.raises(ValueError, match='never rose above chi'):
        dc.calibrated_floor([-0.1, -0.2], 1.0, 1.1)
    with pytest.raises(ValueError):
        dc.calibrated_floor(run_maxima, 0.9, 0.0)
    for value, rounded in ((0.87769, 0.8777), (0.8777, 0.8777), (0.87771, 0.8778),
                           (1234567.0, 1235000.0), (1.23456e-7, 1.235e-7), (0.1, 0.1),
                           (2.0, 2.0)):
        assert dc.round_up(value) == rounded and dc.round_up(value) >= value
        text = dc.format_floor(dc.round_up(value))
        assert 'e' not in text and yaml.safe_load(text) == rounded     # YAML reads a number


def synthetic_trace(rng, steps=2000, n=3, period=0.001, floor=0.02):
    t = np.arange(steps) * period
    chi = 0.3 * np.exp(-5.0 * t)[:, None] * np.array([1.0, 0.5, 0.0])
    residual = np.abs(rng.normal(0.0, 0.01, (steps, n))) + chi * rng.uniform(0, 1.2, (steps, n))
    residual[1500:, 0] += np.linspace(0.0, 0.5, steps - 1500)      # agent 0 faults at 1.5 s
    return {'t_s': t, 'residual_norm': residual, 'threshold': chi + floor}, chi


def test_excess_tracker_agrees_with_the_whole_trace_whatever_the_chunks():
    rng = np.random.default_rng(11)
    trace, chi = synthetic_trace(rng)
    excess = trace['residual_norm'] - chi
    t = trace['t_s']
    grid = [0.01, 0.05, 0.1, 0.3, 0.45, 10.0]
    onsets = [1.5, None, 0.7]
    for chunk_rows in (1, 7, 1000, 5000):
        tr = dc.ExcessTracker(3, 0.02, onsets, grid, settle_s=1.0)
        for start in range(0, len(t), chunk_rows):
            stop = min(len(t), start + chunk_rows)
            chunk = {k: v[start:stop] for k, v in trace.items()}
            tr(chunk, start, stop - start)
        np.testing.assert_allclose(tr.max, excess.max(axis=0), rtol=0, atol=1e-15)
        np.testing.assert_array_equal(tr.max_t_s, t[excess.argmax(axis=0)])
        np.testing.assert_allclose(tr.settled_max, excess[t >= 1.0].max(axis=0), atol=1e-15)
        for a, onset in enumerate(onsets):
            before = t < onset - 1e-9 if onset is not None else np.ones_like(t, bool)
            assert tr.pre_onset_max[a] == pytest.approx(excess[before, a].max(), abs=1e-15)
            for g, floor in enumerate(grid):
                if onset is None:
                    assert np.isnan(tr.crossing_s[a, g])
                    continue
                hits = np.nonzero(~before & (excess[:, a] > floor))[0]
                expected = t[hits[0]] if hits.size else np.nan
                np.testing.assert_equal(tr.crossing_s[a, g], expected)
        assert tr.steps == len(t) and tr.t_end_s == t[-1]


def test_tradeoff_counts_false_alarms_and_misses():
    free = np.array([[0.1, 0.3], [0.2, 0.25], [0.05, 0.4]])            # 3 runs x 2 agents
    tr = dc.ExcessTracker(2, 0.01, [1.0, None], [0.15, 0.35, 1.0])
    tr.pre_onset_max = np.array([0.2, 0.3])
    tr.crossing_s = np.array([[1.002, 1.5, np.nan], [np.nan] * 3])
    out = dc.tradeoff([0.15, 0.35, 1.0], free, [tr, tr])
    assert out['false_alarm_pairs'] == [4, 1, 0]
    assert out['faulty_false_alarm_pairs'] == [4, 0, 0]
    assert out['delays_s'][0] == pytest.approx([0.002, 0.002])
    assert out['missed'] == [0, 0, 2] and out['median_s'][2] == math.inf
    assert out['min_s'][1] == pytest.approx(0.5) and out['max_s'][2] == math.inf


def test_edit_floor_line_changes_the_floor_and_adds_one_comment():
    text = ('# head\nother:\n  floor: 7   # not this one\ndetector:\n  # comment\n'
            '  q1: [1, 2, 3]\n  nested:\n    floor: 8\n  floor: 0.01        # epsilon\n'
            '\n# tail\nfaults: []\n')
    once = dc.edit_floor_line(text, '0.8777', 'note A')
    assert once == text.replace('  floor: 0.01        # epsilon\n',
                                '  floor: 0.8777      # epsilon\n'
                                f'  {dc.CALIBRATION_MARK} note A\n')
    assert yaml.safe_load(once)['detector']['floor'] == 0.8777
    twice = dc.edit_floor_line(once, '12.5', 'note B')                # replaces its comment
    assert twice == text.replace('  floor: 0.01        # epsilon\n',
                                 '  floor: 12.5        # epsilon\n'
                                 f'  {dc.CALIBRATION_MARK} note B\n')
    crlf = text.replace('\n', '\r\n')
    assert dc.edit_floor_line(crlf, '0.8777', 'note A') == once.replace('\n', '\r\n')
    last = 'detector:\n  p: 0.01\n  floor: 0.01'                      # no final line break
    assert dc.edit_floor_line(last, '2', 'n') == \
        f'detector:\n  p: 0.01\n  floor: 2\n  {dc.CALIBRATION_MARK} n'
    for bad in ('detector: {p: 0.01, floor: 0.01}\n', 'other:\n  floor: 1\n',
                'detector:\n  p: 0.01\n  nested:\n    floor: 1\n',
                'detector:\n  floor:\n    - 1\n', 'detector:\n  floor: 1\n  floor: 2\n'):
        with pytest.raises(dc.FloorLineError):
            dc.edit_floor_line(bad, '1', 'n')


def test_tracker_maximum_is_the_floor_where_the_detector_starts_to_alarm():
    """The detector does not act on the loop, so a run's residual is the same whatever the
    floor: the engine's own latched alarm at a floor just above the tracked maximum is
    silent, and just below it fires on the agent of the maximum."""
    tracker, _ = realistic_run(REALISTIC, 7, 2.0)      # armed from 1 s (detector.arm_after_s)
    agent = int(np.argmax(tracker.max))
    m = float(tracker.max[agent])
    _, above = realistic_run(REALISTIC, 7, 2.0, [f'detector.floor={m * (1 + 1e-9)!r}'])
    assert all(a['false_alarms'] == 0 for a in above.agents.values())
    again, below = realistic_run(REALISTIC, 7, 2.0, [f'detector.floor={m * (1 - 1e-9)!r}'])
    names = list(below.agents)
    assert below.agents[names[agent]]['false_alarms'] == 1
    np.testing.assert_allclose(again.max, tracker.max, rtol=0, atol=1e-12)




def test_excess_records_give_the_tracker_crossing_of_any_floor_whatever_the_chunks():
    """ExcessRecords keeps no grid: its first record above a floor is the tracker's crossing
    of that floor, for floors it never saw."""
    rng = np.random.default_rng(5)
    trace, chi = synthetic_trace(rng)
    t = trace['t_s']
    grid = list(np.geomspace(0.005, 0.6, 40))
    onsets = [1.5, None, 0.7]
    tracker = dc.ExcessTracker(3, 0.02, onsets, grid)
    tracker(trace, 0, len(t))
    for chunk_rows in (1, 13, 5000):
        rec = dc.ExcessRecords(3, 0.02, onsets)
        for start in range(0, len(t), chunk_rows):
            stop = min(len(t), start + chunk_rows)
            rec({k: v[start:stop] for k, v in trace.items()}, start, stop - start)
        np.testing.assert_allclose(rec.max, tracker.max, rtol=0, atol=0)
        np.testing.assert_allclose(rec.pre_onset_max, tracker.pre_onset_max, rtol=0, atol=0)
        for a in range(3):
            for g, floor in enumerate(grid):
                np.testing.assert_equal(rec.first_crossing_s(a, floor), tracker.crossing_s[a, g])
        assert rec.records[1] == []                                  # a healthy agent
        values = [v for _, v in rec.records[0]]
        assert values == sorted(values) and len(set(values)) == len(values)
