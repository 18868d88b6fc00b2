"""A failed rotor on the realistic 1.4 kg vehicle (noise, wind, model mismatch), with the fault
diagnosis and flight on three rotors (rotor_loss): the agent is no longer lost."""

import os

import numpy as np
import pytest

from quav_core.config import load_scenario
from quav_sim.run.engine import InProcessEngine
from quav_sim.run.run_output import summary_dict

from conftest import REALISTIC_YAML, ROOT

pytestmark = pytest.mark.scenario

FAILURE_S = 2.5
THREE_ROTORS = ['detector.diagnosis.enabled=true', 'allocation.use_diagnosis=true',
                'rotor_loss.enabled=true', 'vehicle.rotational_drag_nm_s_rad=[0.0, 0.0, 0.0135]',
                'timing.duration_s=7.5',
                f'rotor_faults=[{{agent: quav1, rotor: 1, kind: failed, time_s: {FAILURE_S}}}]']


# The formation shape error is taken from just after the switch (the fixture's run is short).
SHAPE_AFTER_S = FAILURE_S + 0.1


@pytest.fixture(scope='module')
def flown():
    return InProcessEngine(load_scenario(REALISTIC_YAML, THREE_ROTORS)).run(
        shape_after_s=SHAPE_AFTER_S)


def test_without_it_the_agent_is_lost():
    off = [s for s in THREE_ROTORS if not s.startswith('rotor_loss')]
    result = InProcessEngine(load_scenario(REALISTIC_YAML, off)).run()
    assert result.diverged is not None and result.diverged.agent == 'quav1'
    assert result.diverged.t_s < FAILURE_S + 1.0


def test_the_agent_flies_on_three_rotors(flown):
    assert flown.diverged is None
    trace = flown.trace
    t = trace['t_s']
    mode = trace['flight_mode'][:, 0]
    switched = t[np.flatnonzero(mode)[0]]
    assert FAILURE_S < switched < FAILURE_S + 0.1          # isolated and switched in 100 ms
    assert (mode[t >= switched] == 1).all() and (trace['flight_mode'][:, 1:] == 0).all()
    assert trace['isolated'][-1, 0] == 0b0001              # rotor 1
    # It gave up yaw: it spins (the relaxed hover's 13 rad/s builds with J_z / gamma = 2.7 s).
    assert abs(trace['omega_b_rad_s'][-1, 0, 2]) > 8.0
    assert (trace['rotor_thrust_n'][t > FAILURE_S, 0, 0] == 0.0).all()
    # The others keep the formation.
    others = np.linalg.norm(trace['pos_w_m'][:, 1:] - trace['pos_ref_w_m'][:, 1:], axis=-1)
    assert others[t > FAILURE_S].max() < 0.15


def test_the_summary_says_when_and_how_far(flown):
    agents = summary_dict(flown)['agents']
    three = agents['quav1']['three_rotors']
    trace = flown.trace
    switched = trace['t_s'][np.flatnonzero(trace['flight_mode'][:, 0])[0]]
    assert three['switched_s'] == pytest.approx(switched)
    assert three['hold_after_s'] == 2.0
    late = trace['t_s'] >= FAILURE_S + 2.0 - 1e-9
    off = trace['pos_w_m'][late, 0] - np.array(three['hold_w_m'])
    assert three['horizontal_max_m'] == pytest.approx(np.hypot(off[:, 0], off[:, 1]).max())
    assert three['vertical_max_m'] == pytest.approx(np.abs(off[:, 2]).max())
    assert all(agents[name]['three_rotors'] is None for name in ('quav2', 'quav3', 'quav4'))


def test_it_leaves_the_formation_and_the_others_close_up(flown):
    """rotor_loss.leave_consensus (the default): the summary says QUAV1 was lost when it
    switched, the others stay one connected part, and the shape error over their edges is
    within twice that of the same run without the failure (the issue's target, here on the
    fixture's 7.5 s)."""
    form = summary_dict(flown)['formation']
    switched = flown.trace['t_s'][np.flatnonzero(flown.trace['flight_mode'][:, 0])[0]]
    assert switched < SHAPE_AFTER_S
    assert [e['agent'] for e in form['lost']] == ['quav1']
    assert form['lost'][0]['t_s'] == pytest.approx(switched)
    assert 'three rotors' in form['lost'][0]['why']
    assert form['parts'] == [['quav2', 'quav3', 'quav4']]
    healthy = [s for s in THREE_ROTORS if not s.startswith('rotor_faults')]
    free = InProcessEngine(load_scenario(REALISTIC_YAML, healthy)).run(
        shape_after_s=SHAPE_AFTER_S, keep_trace=False)
    free_form = summary_dict(free)['formation']
    assert free_form['lost'] == []
    assert form['shape_rms_m'] < 2.0 * free_form['shape_rms_m'], (form, free_form)


def test_it_leaves_for_the_point_it_is_told():
    """rotor_loss.action leave (config/rotor_failure.yaml, its failure at 1 s): QUAV1 flies on
    three rotors to leave_to_w_m at the transit speed and is within 0.5 m horizontally and
    0.3 m vertically of it from 2 s after it should be there (the summary's scoring)."""
    sc = load_scenario(os.path.join(ROOT, 'config', 'rotor_failure.yaml'),
                       ['rotor_faults.0.time_s=1.0', 'timing.duration_s=9.0',
                        'rotor_loss.action=leave', 'rotor_loss.leave_to_w_m=[1.0, 1.0, 0.5]'])
    result = InProcessEngine(sc).run(keep_trace=False)
    assert result.diverged is None
    three = summary_dict(result)['agents']['quav1']['three_rotors']
    assert three['goal_w_m'] == [1.0, 1.0, 0.5]
    way = np.linalg.norm(np.subtract(three['goal_w_m'], three['hold_w_m']))
    assert three['scored_from_s'] == pytest.approx(three['switched_s'] + way / 0.3 + 2.0)
    assert three['scored_from_s'] < 9.0
    assert three['horizontal_max_m'] < 0.5 and three['vertical_max_m'] < 0.3


def test_when_the_graph_falls_apart_the_parts_hold():
    """Rotors of QUAV1 and QUAV3 fail at 1 s (config/rotor_failure.yaml): both fly on three
    rotors and leave; the ring falls apart into QUAV2 and QUAV4, each with no neighbour left
    (X1 = omega1), and each tracks its reference as in the run without the failures (the
    start's transient still decaying: 60 mm at 1 s, 1 mm at 5 s)."""
    sc = load_scenario(os.path.join(ROOT, 'config', 'rotor_failure.yaml'),
                       ['timing.duration_s=5.0',
                        'rotor_faults=[{agent: quav1, rotor: 1, kind: failed, time_s: 1.0}, '
                        '{agent: quav3, rotor: 2, kind: failed, time_s: 1.0}]'])
    result = InProcessEngine(sc).run(shape_after_s=1.5)
    assert result.diverged is None
    summary = summary_dict(result)
    assert sorted(e['agent'] for e in summary['formation']['lost']) == ['quav1', 'quav3']
    assert summary['formation']['parts'] == [['quav2'], ['quav4']]
    free = InProcessEngine(load_scenario(os.path.join(ROOT, 'config', 'rotor_failure.yaml'),
                                         ['timing.duration_s=5.0', 'rotor_faults=[]'])).run()

    def errors(trace):
        err = np.linalg.norm(trace['pos_w_m'] - trace['pos_ref_w_m'], axis=-1)
        return err[trace['t_s'] > 1.0][:, [1, 3]]
    np.testing.assert_allclose(errors(result.trace), errors(free.trace), rtol=0.1, atol=2e-4)


def test_the_wind_and_the_mass_error_are_handed_over():
    """What the three-rotor controller starts from (quav_controller.disturbance_estimate),
    in realistic.yaml's steady wind (turbulence off): the 2 m/s wind's drag 0.35 N s/m (2 - v_x)
    and the climb's 0.5 N s/m (-0.1 m/s), over the believed mass (5 % light), and the thrust
    the 5 % heavier plant needs: -0.05 / 0.95 g vertically; within 0.02 m/s^2 (the body
    drag couples the tilt into it, the filter lags the circle's acceleration)."""
    engine = InProcessEngine(load_scenario(
        REALISTIC_YAML, THREE_ROTORS[:4] + ['timing.duration_s=6.0',
                                            'wind.turbulence.enabled=false']))
    result = engine.run()
    scenario = engine.scenario
    believed_kg = scenario.vehicle.mass_kg * scenario.model_mismatch.mass_factor
    velocity = result.trace['vel_w_m_s'][-1]
    g = scenario.vehicle.gravity_m_s2
    for i in range(4):
        expected = np.array([0.35 * (2.0 - velocity[i, 0]), -0.35 * velocity[i, 1],
                             -0.5 * velocity[i, 2]]) / believed_kg
        expected[2] -= (1.0 / 0.95 - 1.0) * g
        np.testing.assert_allclose(engine.controllers.disturbance.accel_w_m_s2(i), expected,
                                   atol=0.02)
