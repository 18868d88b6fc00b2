"""The attainable set's linear programs, against the worked numbers of docs/vehicles.md, closed forms and
random rotor thrusts."""

import numpy as np
import pytest

from quav_core.attainable import (hover_authority_nm, max_hover_torque_nm, max_level_thrust_n,
                                  survivability, UNSURVIVABLE, YAW_GIVEN_UP, YAW_HELD)
from quav_core.rotor_geometry import allocation_matrix

B = allocation_matrix('x', 0.225, 0.016)
F_MAX_N, WEIGHT_N = 9.0, 1.4 * 9.8
D = 0.225 / np.sqrt(2.0)


def test_design_examples():
    # Healthy: the largest yaw torque at hover with roll and pitch 0 is 2 c_tau m g / 2.
    assert max_hover_torque_nm(B, F_MAX_N, WEIGHT_N, axis=2) == pytest.approx(0.016 * WEIGHT_N)
    # QUAV1's rotor faults of the old realistic.yaml: f1 = f2 <= 3.6 N, f3 = f4 <= 2.7 N.
    assert max_level_thrust_n(B, F_MAX_N, (0.4, 0.6, 0.5, 0.3)) == pytest.approx(12.6)
    assert survivability(B, F_MAX_N, WEIGHT_N, (0.4, 0.6, 0.5, 0.3), 0.0) == UNSURVIVABLE


def test_healthy_roll_authority_closed_form():
    """X layout at hover, pitch and yaw 0: f1 = f4, f2 = f3, roll = 2 d (f2 - f1) with
    f1 + f2 = m g / 2, so the largest roll is 2 d min(m g / 2, f_max) = d m g here."""
    assert hover_authority_nm(B, F_MAX_N, WEIGHT_N) == pytest.approx(D * WEIGHT_N)


def test_no_random_thrust_beats_the_linear_program():
    rng = np.random.default_rng(6)
    lam = np.array([1.0, 0.6, 1.0, 1.0])
    best = max_level_thrust_n(B, F_MAX_N, lam)
    f = rng.uniform(0.0, 1.0, (200000, 4)) * lam * F_MAX_N
    w = f @ B.T
    level = (np.abs(w[:, 1]) < 0.01) & (np.abs(w[:, 2]) < 0.01)
    assert level.any() and w[level, 0].max() <= best + 0.2


def test_survivability_verdicts():
    assert survivability(B, F_MAX_N, WEIGHT_N, (1, 1, 1, 1), 0.5) == YAW_HELD
    assert survivability(B, F_MAX_N, WEIGHT_N, (1, 0.6, 1, 1), 0.2) == YAW_HELD
    # A failed rotor: hover needs the yaw given up.
    assert survivability(B, F_MAX_N, WEIGHT_N, (0, 1, 1, 1), 0.0) == YAW_GIVEN_UP
    # Too little thrust left at all.
    assert survivability(B, F_MAX_N, WEIGHT_N, (0.2, 0.2, 0.2, 0.2), 0.0) == UNSURVIVABLE
    # A margin the healthy vehicle cannot give.
    assert survivability(B, F_MAX_N, WEIGHT_N, (1, 1, 1, 1), 5.0) == UNSURVIVABLE


def test_bad_arguments():
    with pytest.raises(ValueError):
        max_level_thrust_n(B, F_MAX_N, (1.2, 1, 1, 1))
    with pytest.raises(ValueError):
        max_hover_torque_nm(B, F_MAX_N, WEIGHT_N, axis=3)
    with pytest.raises(ValueError):
        survivability(B, F_MAX_N, WEIGHT_N, (1, 1, 1, 1), -1.0)


def test_unsurvivable_scheduled_faults_are_named():
    import os
    from quav_core.attainable import agent_survivability, survivability_warnings
    from quav_core.config import load_scenario
    from conftest import REALISTIC_YAML, ROOT
    old = load_scenario(os.path.join(ROOT, 'config', 'realistic_unallocated.yaml'))
    lines = survivability_warnings(old)
    assert [line.split()[1] for line in lines] == ['quav1', 'quav2', 'quav3']
    new = load_scenario(REALISTIC_YAML)
    assert survivability_warnings(new) == []
    assert {k: v[0] for k, v in agent_survivability(new).items()} == {
        'quav1': YAW_HELD, 'quav2': YAW_HELD, 'quav3': YAW_HELD}


def test_run_formation_warns_of_an_unsurvivable_fault():
    import os
    from conftest import run_cli, ROOT
    done = run_cli('--in-process', '--config',
                   os.path.join(ROOT, 'config', 'realistic_unallocated.yaml'), '--duration',
                   '0.01', '--controller', 'pid')
    assert done.returncode == 0, done.stderr
    assert 'run_formation.py: warning: rotor_faults: quav1 cannot survive' in done.stderr
