"""The distributed system computes what the in-process engine computes, to 1e-9."""

import json
import os

import numpy as np
import pytest

from conftest import run_cli
from ros.conftest import assert_traces_agree

pytestmark = pytest.mark.ros


def run_both(tmp_path, duration, *extra):
    files = {}
    for mode in ('in-process', 'distributed'):
        trace, summary = tmp_path / f'{mode}.npz', tmp_path / f'{mode}.json'
        flags = ['--in-process'] if mode == 'in-process' else []
        proc = run_cli(*flags, '--no-progress', '--duration', str(duration),
                       '--set', 'timing.neighbour_delay_steps=1', '--trace', str(trace),
                       '--summary', str(summary), *extra)
        assert proc.returncode == 0, proc.stderr
        files[mode] = (np.load(trace), json.loads(summary.read_text()))
    return files


def test_paper_scenario_12_s_per_node_equals_in_process(tmp_path):
    files = run_both(tmp_path, 12.0)
    (t_in, s_in), (t_ds, s_ds) = files['in-process'], files['distributed']
    assert_traces_agree(t_in, t_ds)
    assert s_ds['mode'] == 'distributed' and s_ds['layout'] == 'per-node'
    for name in ('quav1', 'quav2', 'quav3', 'quav4'):
        assert s_ds['agents'][name]['detected_s'] == s_in['agents'][name]['detected_s']
    assert s_ds['agents']['quav1']['detected_s'] == pytest.approx(10.002)


@pytest.mark.parametrize('layout', ['per-agent', 'single'])
def test_other_layouts_equal_in_process(tmp_path, layout):
    files = run_both(tmp_path, 1.5, '--layout', layout)
    assert_traces_agree(files['in-process'][0], files['distributed'][0])
    assert files['distributed'][1]['layout'] == layout


def test_d0_distributed_equals_in_process(tmp_path):
    """With d = 0 each controller needs its neighbours' errors of the same step."""
    files = {}
    for mode in ('in-process', 'distributed'):
        trace = tmp_path / f'{mode}.npz'
        flags = ['--in-process'] if mode == 'in-process' else ['--layout', 'per-agent']
        proc = run_cli(*flags, '--no-progress', '--duration', '1.5', '--set',
                       'timing.neighbour_delay_steps=0', '--trace', str(trace))
        assert proc.returncode == 0, proc.stderr
        files[mode] = np.load(trace)
    assert_traces_agree(files['in-process'], files['distributed'])


def test_realistic_conditions_distributed_equals_in_process(tmp_path):
    """Sensor noise, turbulence, drag, model mismatch and the rotor model are computed once, by
    the simulator role with the run's seed, and the allocation, the achieved wrench and the
    saturation-aware controller's auxiliary systems by the same roles in the nodes: the
    distributed system (per-agent layout) and the in-process engine agree to 1e-9 over 5 s of
    config/realistic.yaml (its nussbaum_sat), the measured and the true state included; and
    so does the unallocated scenario under PID (the paper's law diverges there at 0.03 s)."""
    for config, controller in (('config/realistic.yaml', []),
                               ('config/realistic_unallocated.yaml', ['--controller', 'pid'])):
        out = tmp_path / os.path.basename(config)
        out.mkdir()
        files = run_both(out, 5.0, '--config', config, *controller, '--layout', 'per-agent')
        (t_in, _), (t_ds, s_ds) = files['in-process'], files['distributed']
        for name in ('state_measured', 'wind_w_m_s', 'rotor_thrust_n'):
            assert name in t_ds.files and name in t_in.files, name
        assert not np.array_equal(t_in['state_measured'][:, :, :3], t_in['pos_w_m'])
        assert_traces_agree(t_in, t_ds)
        assert s_ds['completed'] and s_ds['duration_s'] == pytest.approx(5.0)


def test_a_mixed_fleet_with_diagnosis_per_node_equals_in_process(tmp_path):
    """Agents of their own vehicles (agents[k].vehicle): each controller and detector node holds
    the rows of its own agent, the simulator every agent's (quav_core.agent_vehicles); and each
    detector node diagnoses its agent (detector.diagnosis) as the in-process engine does."""
    files = run_both(tmp_path, 2.0, '--config', 'config/realistic.yaml',
                     '--set', 'agents.quav2.vehicle.preset=hummingbird',
                     '--set', 'agents.quav4.vehicle={mass_kg: 1.8, max_thrust_n: 10.0}',
                     '--set', 'detector.p=0.004',
                     '--set', 'allocation.motor_lag_compensation_s=0.01',
                     '--set', 'detector.diagnosis.enabled=true')
    (t_in, _), (t_ds, s_ds) = files['in-process'], files['distributed']
    assert s_ds['layout'] == 'per-node' and s_ds['completed']
    assert {'effectiveness', 'effectiveness_std', 'isolated'} <= set(t_ds.files)
    assert 'diagnosis' in s_ds['agents']['quav1']
    assert t_in['rotor_thrust_n'][:, 1].max() <= 6.003 + 1e-12      # the Hummingbird's limit
    assert_traces_agree(t_in, t_ds)


def test_the_allocation_with_the_diagnosis_per_node_equals_in_process(tmp_path):
    """allocation.use_diagnosis: each controller node diagnoses its agent itself (its own copy
    of the detector role, on the state and command it has) and allocates for what it isolated;
    QUAV1's rotor 2 at 0.6 from 1 s, isolated about 50 ms later, in both modes alike."""
    files = run_both(tmp_path, 2.0, '--config', 'config/realistic.yaml',
                     '--set', 'detector.diagnosis.enabled=true',
                     '--set', 'allocation.use_diagnosis=true',
                     '--set', 'rotor_faults=[{agent: quav1, rotor: 2, kind: loss, factor: 0.6, '
                              'time_s: 1.0}]')
    (t_in, s_in), (t_ds, s_ds) = files['in-process'], files['distributed']
    assert s_ds['layout'] == 'per-node' and s_ds['completed']
    assert s_in['agents']['quav1']['diagnosis']['isolated'] == ['rotor 2']
    assert_traces_agree(t_in, t_ds)


def test_lossy_network_distributed_equals_in_process(tmp_path):
    """The network model lives in the controllers' inboxes: with the same seed the distributed
    system (per-agent layout: each receiver's process holds the models of its incoming links,
    DDS delivers every sample) and the in-process engine decide alike: 25 s of
    config/lossy_network.yaml (5-step delays with jitter, bursty loss, the quav1-quav2 cut
    from 20 s) agree to 1e-9, the per-edge diagnostics included; the bag reports the per-edge
    counts and the formation shape error."""
    files = run_both(tmp_path, 25.0, '--config', 'config/lossy_network.yaml',
                     '--set', 'timing.neighbour_delay_steps=5', '--layout', 'per-agent')
    (t_in, s_in), (t_ds, s_ds) = files['in-process'], files['distributed']
    for name in ('neighbour_age_steps', 'neighbour_missed', 'neighbour_stale'):
        assert name in t_ds.files, name
    assert_traces_agree(t_in, t_ds)
    assert s_ds['network'] == s_in['network']
    cut = s_in['network']['edges']['quav2->quav1']
    assert cut['missed_samples'] > 4000 and cut['max_age_steps'] >= 4900   # the 5 s cut
    assert s_ds['formation']['shape_rms_m'] == pytest.approx(s_in['formation']['shape_rms_m'],
                                                            rel=1e-9)


def test_flight_on_three_rotors_distributed_equals_in_process(tmp_path):
    """config/rotor_failure.yaml with its failure at 1 s: each controller node's own copy of
    the diagnosis isolates the rotor and switches its agent to three rotors at the step the
    in-process engine does, its neighbours take it out of their consensus at the same step,
    and the spin that follows agrees to 1e-9 (per-agent layout)."""
    files = run_both(tmp_path, 3.0, '--config', 'config/rotor_failure.yaml', '--layout',
                     'per-agent', '--set', 'rotor_faults.0.time_s=1.0')
    (t_in, s_in), (t_ds, s_ds) = files['in-process'], files['distributed']
    assert 'flight_mode' in t_ds.files and t_in['flight_mode'][-1, 0] == 1
    assert_traces_agree(t_in, t_ds)
    three_in = s_in['agents']['quav1']['three_rotors']
    three_ds = s_ds['agents']['quav1']['three_rotors']
    assert three_ds['switched_s'] == three_in['switched_s'] < 1.1
    assert three_ds['hold_w_m'] == pytest.approx(three_in['hold_w_m'], abs=1e-9)
    # It left the formation (rotor_loss.leave_consensus): its neighbours' nodes took it out of
    # their consensus at the engine's step (their traces above agree), and both summaries say so.
    assert s_ds['formation']['lost'] == s_in['formation']['lost']
    assert [e['agent'] for e in s_in['formation']['lost']] == ['quav1']
    assert s_ds['formation']['parts'] == [['quav2', 'quav3', 'quav4']]
