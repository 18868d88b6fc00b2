"""Figure 11: QUAV1's position error under Nussbaum, PID and AFO (gains by documented rules)."""

import pytest

from scenario.conftest import paper_run

pytestmark = pytest.mark.scenario


def rms_10_30(controller):
    # The loop is causal: the 10-30 s window of the shared 60 s Nussbaum run is that of a 30 s run.
    _, summary = paper_run(controller, 0, 60.0 if controller == 'nussbaum' else 30.0)
    return summary['agents']['quav1']['windows']['10-30']['pos_rms_m']


def test_nussbaum_beats_pid_and_afo_over_10_to_30_s():
    nb = rms_10_30('nussbaum')
    pid = rms_10_30('pid')
    afo = rms_10_30('afo')
    assert nb < pid, (nb, pid)
    assert nb < afo, (nb, afo)


def test_all_three_hold_the_formation_before_the_fault():
    for controller in ('nussbaum', 'pid', 'afo'):
        _, summary = paper_run(controller, 0, 60.0 if controller == 'nussbaum' else 30.0)
        assert summary['agents']['quav1']['windows']['5-10']['pos_max_m'] < 0.02, controller
