"""Bag analysis on hand-made arrays (no ROS, no bag file)."""

import numpy as np
import pytest

from quav_msgs_py.converters import CONTROLLER_FIELDS, RESIDUAL_FIELDS
from quav_sim.record.bag_analysis import (fault_onset_s, formation_shape_error_m, summary_from_run,
                                   trace_from_run)
from quav_sim.record.bag_reader import AgentData, RunData


def synthetic_run(n=2, steps=200, period=0.01):
    agents = {}
    for i in range(n):
        a = AgentData()
        for k in range(steps):
            t = k * period
            tel = dict.fromkeys(CONTROLLER_FIELDS, 0.0)
            tel['e1_x'] = 0.002 * (i + 1)
            tel['thrust'] = 13.72
            a.telemetry.t_s.append(t)
            a.telemetry.rows.append([tel[f] for f in CONTROLLER_FIELDS])
            res = dict.fromkeys(RESIDUAL_FIELDS, 0.0)
            res['norm'] = 0.05 if (i == 0 and t >= 1.0) else 1e-5
            res['threshold'] = 0.01
            res['exceeded'] = float(res['norm'] > 0.01)
            a.residual.t_s.append(t)
            a.residual.rows.append([res[f] for f in RESIDUAL_FIELDS])
            a.reference.t_s.append(t)
            a.reference.rows.append([float(i), 0.0, 0.1 * t])
        a.fault_truth.t_s += [0.0] + ([1.0] if i == 0 else [])
        a.fault_truth.rows += [[1.0] * 4] + ([[0.4, 1, 1, 1]] if i == 0 else [])
        if i == 0:
            a.alarm = {'alarm': 'True', 'detected_s': '1.0', 'agent': 'quav1'}
        agents[f'quav{i + 1}'] = a
    return RunData(agents=agents, run_status={'message': 'complete', 'steps_done': '2000',
                                              'wall_s': '4.0'},
                   clock_s=np.zeros(0), counts={},
                   custom={'controller': 'nussbaum', 'control_period_s': '0.001',
                           'neighbour_delay_steps': '1'})


def test_trace_and_summary_from_arrays():
    data = synthetic_run()
    trace = trace_from_run(data)
    assert trace['pos_w_m'].shape == (200, 2, 3)
    np.testing.assert_allclose(trace['pos_w_m'][:, 1, 0] - trace['pos_ref_w_m'][:, 1, 0], 0.004)
    assert fault_onset_s(data, 'quav1') == 1.0 and fault_onset_s(data, 'quav2') is None
    summary = summary_from_run(data, windows=((0.0, 2.0),))
    q1, q2 = summary['agents']['quav1'], summary['agents']['quav2']
    assert q1['detected_s'] == 1.0 and q1['detection_delay_s'] == 0.0
    assert q1['false_alarms'] == 0 and q2['detected_s'] is None
    assert q2['windows']['0-2']['pos_rms_m'] == pytest.approx(0.004)
    assert summary['duration_s'] == pytest.approx(2.0)
    assert summary['real_time_factor'] == pytest.approx(0.5)
    assert summary['completed'] is True


def test_formation_shape_error_is_zero_for_a_rigid_shift():
    t = 5
    ref = np.random.default_rng(0).normal(size=(t, 3, 3))
    trace = {'pos_ref_w_m': ref, 'pos_w_m': ref + np.array([0.1, -0.2, 0.3])}
    adj = np.array([[0, 1, 1], [1, 0, 1], [1, 1, 0]])
    np.testing.assert_allclose(formation_shape_error_m(trace, adj), 0.0, atol=1e-15)
    trace['pos_w_m'] = ref.copy()
    trace['pos_w_m'][:, 0, 0] += 0.03
    assert formation_shape_error_m(trace, adj)[0] == pytest.approx(np.sqrt(2 * 0.03 ** 2 / 3))
