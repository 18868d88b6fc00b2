"""Summary metrics on hand-made arrays."""

import numpy as np
import pytest

from quav_sim.run.metrics import count_false_alarms, parse_windows, summarize, window_stats


def test_window_stats():
    t = np.arange(0, 10, 0.5)
    err = np.stack((np.where(t >= 5, 2.0, 1.0), np.zeros_like(t)), axis=1)
    rms, mx = window_stats(t, err, (5.0, 10.0))
    np.testing.assert_allclose(rms, [2.0, 0.0])
    rms, mx = window_stats(t, err, (4.0, 6.0))
    np.testing.assert_allclose(rms, [np.sqrt((1 + 1 + 4 + 4) / 4), 0.0])
    assert window_stats(t, err, (20.0, 30.0)) is None


def test_false_alarms_count_rising_edges_before_onset():
    t = np.arange(10.0)
    exceeded = np.array([0, 1, 1, 0, 1, 0, 0, 1, 1, 1], dtype=bool)
    assert count_false_alarms(t, exceeded, None) == 3
    assert count_false_alarms(t, exceeded, 7.0) == 2
    assert count_false_alarms(t, exceeded, 1.0) == 0


def test_summarize_detection_fields():
    t = np.arange(0, 2, 0.001)
    n = 2
    trace = {'t_s': t, 'pos_w_m': np.zeros((t.size, n, 3)), 'pos_ref_w_m': np.zeros((t.size, n, 3)),
             'euler_rad': np.zeros((t.size, n, 3)), 'euler_ref_rad': np.zeros((t.size, n, 3))}
    alarm = np.zeros((t.size, n), dtype=bool)
    alarm[1002:, 0] = True
    trace['alarm'] = alarm
    trace['exceeded'] = alarm.copy()
    trace['pos_w_m'][:, 1, 0] = 0.003
    out = summarize(trace, ('a', 'b'), [1.0, None], windows=((0.0, 2.0),))
    assert out['a']['detected_s'] == pytest.approx(1.002)
    assert out['a']['detection_delay_s'] == pytest.approx(0.002)
    assert out['a']['false_alarms'] == 0
    assert out['b']['detected_s'] is None and out['b']['false_alarms'] == 0
    assert out['b']['windows']['0-2']['pos_rms_m'] == pytest.approx(0.003)


def test_parse_windows():
    assert parse_windows('0-10,5-10') == ((0.0, 10.0), (5.0, 10.0))
    for bad in ('10-5', 'x', '1-2-3', '-1-2'):
        with pytest.raises(ValueError):
            parse_windows(bad)


def _formation_trace(t, n=4):
    """Agents at their references, but agent 0 off by 1 m in x from t = 12 s on."""
    pos = np.zeros((t.size, n, 3))
    pos[t >= 12.0 - 1e-9, 0, 0] = 1.0
    return {'t_s': t, 'pos_w_m': pos, 'pos_ref_w_m': np.zeros((t.size, n, 3)),
            'euler_rad': np.zeros((t.size, n, 3)), 'euler_ref_rad': np.zeros((t.size, n, 3)),
            'exceeded': np.zeros((t.size, n), dtype=bool),
            'alarm': np.zeros((t.size, n), dtype=bool)}


def test_a_lost_agent_s_edges_leave_the_shape_error_and_the_parts_are_named():
    from quav_sim.run.metrics import StreamingSummary
    ring = np.array([[0, 1, 0, 1], [1, 0, 1, 0], [0, 1, 0, 1], [1, 0, 1, 0]])
    names = ('a', 'b', 'c', 'd')
    t = np.arange(0.0, 20.0, 0.5)
    kept = StreamingSummary(names, [None] * 4, adjacency=ring)
    kept.add(_formation_trace(t))
    assert kept.formation()['shape_max_m'] == pytest.approx(1.0)
    assert kept.formation()['lost'] == [] and 'parts' not in kept.formation()
    lost = StreamingSummary(names, [None] * 4, adjacency=ring)
    lost.mark_lost(0, 12.0, 'test')
    lost.add(_formation_trace(t))
    form = lost.formation()
    assert form['shape_max_m'] == 0.0              # its edges are out from 12 s on
    assert form['lost'] == [{'agent': 'a', 't_s': 12.0, 'why': 'test'}]
    assert form['parts'] == [['b', 'c', 'd']]
    # Its own errors still count (it was not taken out of the simulation) ...
    assert lost.result()['a']['windows']['10-30']['pos_max_m'] == 1.0
    # ... unless it was: then its rows from removed_s on are not scored.
    removed = StreamingSummary(names, [None] * 4, adjacency=ring)
    removed.mark_lost(0, 12.0, 'dead', removed_s=11.0)
    removed.mark_lost(2, 15.0, 'dead too', removed_s=15.0)
    removed.add(_formation_trace(t))
    out = removed.result()
    assert out['a']['windows']['10-30']['pos_max_m'] == 0.0
    assert out['a']['windows']['30-40']['pos_rms_m'] is None
    assert removed.formation()['parts'] == [['b'], ['d']]      # the ring fell apart
    assert [e['agent'] for e in removed.formation()['lost']] == ['a', 'c']

