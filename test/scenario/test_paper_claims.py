"""The paper's Section 4 claims on the in-process engine, with the Nussbaum controller.

Each run is the full 60 s paper scenario, with ideal neighbour exchange (d = 0, as in the
paper) and one step late (d = 1, as the distributed system has it).
"""

import numpy as np
import pytest

from quav_sim.run.metrics import attitude_error_rad, position_error_m

pytestmark = pytest.mark.scenario

FAULT_ONSETS_S = {'quav1': 10.0, 'quav2': 30.0, 'quav3': 40.0}


def test_run_completes(nussbaum_run):
    result, summary = nussbaum_run
    assert result.diverged is None
    assert summary['duration_s'] == pytest.approx(60.0)


def test_faults_detected_within_20_ms(nussbaum_run):
    _, summary = nussbaum_run
    for name, onset in FAULT_ONSETS_S.items():
        agent = summary['agents'][name]
        assert agent['fault_onset_s'] == onset
        assert agent['detected_s'] is not None, name
        assert 0.0 <= agent['detection_delay_s'] <= 0.020, (name, agent['detection_delay_s'])
    assert summary['agents']['quav4']['detected_s'] is None


def test_no_false_alarm_on_any_agent(nussbaum_run):
    _, summary = nussbaum_run
    assert {n: a['false_alarms'] for n, a in summary['agents'].items()} == dict.fromkeys(
        ('quav1', 'quav2', 'quav3', 'quav4'), 0)


def test_formation_converges_by_5_s(nussbaum_run):
    _, summary = nussbaum_run
    for name, agent in summary['agents'].items():
        assert agent['windows']['5-10']['pos_rms_m'] < 5e-3, name


def test_faulty_agents_stay_within_bounds_after_their_fault(nussbaum_run):
    result, _ = nussbaum_run
    t = result.trace['t_s']
    pos_err = position_error_m(result.trace)
    att_err = attitude_error_rad(result.trace)
    for i, (name, onset) in enumerate(FAULT_ONSETS_S.items()):
        after = t >= onset
        assert pos_err[after, i].max() < 0.05, name
        assert att_err[after, i].max() < 0.010, name


def test_healthy_quav4_stays_within_5_mm_from_5_s(nussbaum_run):
    result, _ = nussbaum_run
    t = result.trace['t_s']
    assert position_error_m(result.trace)[t >= 5.0, 3].max() < 5e-3


def test_fault_residual_persists_and_nussbaum_gains_adapt(nussbaum_run):
    """After QUAV1's thrust fault its vertical Nussbaum gain settles near 1 / k1 = 2.5."""
    from quav_controller.nussbaum import nussbaum
    result, _ = nussbaum_run
    t = result.trace['t_s']
    late = (t > 25.0) & (t < 30.0)
    gain_z = nussbaum(result.trace['nussbaum_xi'][late, 0, 2])
    assert np.median(gain_z) == pytest.approx(2.5, rel=0.1)
    assert np.all(result.trace['residual_norm'][t > 10.5, 0] > result.trace['threshold'][
        t > 10.5, 0])
