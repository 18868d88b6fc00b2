"""The post-fault scores of the streaming summary and the survival section of a report."""

import numpy as np

from quav_sim.run.metrics import RECOVERY_AFTER_S, StreamingSummary
from quav_sim.study.survival_report import survival_groups


def _chunk(t, err):
    n = err.shape[1]
    pos = np.zeros((len(t), n, 3))
    pos[:, :, 0] = err
    zeros = np.zeros((len(t), n, 3))
    return {'t_s': t, 'pos_w_m': pos, 'pos_ref_w_m': zeros, 'euler_rad': zeros,
            'euler_ref_rad': zeros, 'alarm': np.zeros((len(t), n), bool),
            'exceeded': np.zeros((len(t), n), bool)}


def test_post_fault_scores_in_any_chunking():
    t = np.arange(0, 10.0, 0.01)
    rng = np.random.default_rng(1)
    err = np.abs(rng.normal(0.0, 0.1, (len(t), 2)))
    onset = 4.0
    expect_rms = np.sqrt(np.mean(err[t >= onset - 1e-9, 0] ** 2))
    expect_max = err[t >= onset + RECOVERY_AFTER_S - 1e-9, 0].max()
    for size in (len(t), 7, 1):
        s = StreamingSummary(('a', 'b'), [onset, None], ((0.0, 10.0),))
        for k in range(0, len(t), size):
            s.add(_chunk(t[k:k + size], err[k:k + size]))
        a, b = s.post_fault()
        assert np.isclose(a['post_fault_rms_m'], expect_rms, rtol=1e-12)
        assert a['post_fault_max_m'] == expect_max
        assert b == {'post_fault_rms_m': None, 'post_fault_max_m': None}


def _table(rows):
    keys = rows[0].keys()
    return {k: np.array([r[k] for r in rows], dtype=object) for k in keys}


def _row(run, agent, controller, faulty, completed, recovered, delay=0.01, profile='step'):
    return {'run': run, 'agent': agent, 'scenario': 'realistic', 'controller': controller,
            'faulty': faulty, 'completed': completed, 'recovered': recovered,
            'detection_delay_s': delay if faulty else None, 'false_alarms': 0,
            'fault_free_s': 30.0, 'post_fault_rms_m': 0.05 if faulty else None,
            'param.rotor_faults.0.profile': profile, 'param.controller.type': controller}


def test_survival_counts_recovered_runs_and_divergence_before_the_fault():
    rows = [_row(0, 'quav1', 'nussbaum_sat', True, True, True),
            _row(0, 'quav2', 'nussbaum_sat', False, True, False),
            _row(1, 'quav1', 'nussbaum_sat', True, True, False),      # not back within 0.2 m
            _row(2, 'quav1', 'nussbaum', False, False, False),        # diverged before onset
            _row(3, 'quav1', 'nussbaum', False, True, False)]         # no fault: not counted
    groups = {g['controller']: g for g in survival_groups(
        _table(rows), ['rotor_faults.0.profile', 'controller.type'])}
    sat = groups['nussbaum_sat']
    assert (sat['survived_runs'], sat['faulty_runs']) == (1, 2)
    assert sat['group'] == 'realistic, profile=step'
    lo, hi = sat['survival_ci95']
    assert lo < 0.5 < hi
    paper = groups['nussbaum']
    assert (paper['survived_runs'], paper['faulty_runs']) == (0, 1)
    assert paper['detection_delay_p50_s'] is None
