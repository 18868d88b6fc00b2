"""scripts/run_formation.py --in-process: files, exit codes and one-line errors."""

import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT, RUN_FORMATION, run_cli

TRACE_KEYS = {
    't_s': (), 'pos_w_m': (4, 3), 'vel_w_m_s': (4, 3), 'euler_rad': (4, 3),
    'omega_b_rad_s': (4, 3), 'pos_ref_w_m': (4, 3), 'thrust_n': (4,), 'torque_b_nm': (4, 3),
    'residual_norm': (4,), 'threshold': (4,), 'alarm': (4,), 'fault_k': (4, 4),
    'nussbaum_xi': (4, 3), 'nussbaum_zeta': (4, 3),
}


def test_summary_and_trace(tmp_path):
    summary_path, trace_path = tmp_path / 's.json', tmp_path / 't.npz'
    proc = run_cli('--in-process', '--duration', '0.5', '--no-progress', '--summary',
                   str(summary_path), '--trace', str(trace_path), '--windows', '0-0.25,0.25-0.5')
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(summary_path.read_text())
    assert summary['controller'] == 'nussbaum' and summary['mode'] == 'in-process'
    assert summary['duration_s'] == pytest.approx(0.5)
    assert summary['control_period_s'] == 0.001
    assert summary['wall_s'] > 0 and summary['real_time_factor'] > 0
    assert set(summary['agents']) == {'quav1', 'quav2', 'quav3', 'quav4'}
    agent = summary['agents']['quav1']
    assert set(agent) == {'fault_onset_s', 'detected_s', 'detection_delay_s', 'false_alarms',
                          'windows'}
    assert set(agent['windows']) == {'0-0.25', '0.25-0.5'}
    assert set(agent['windows']['0-0.25']) == {'pos_rms_m', 'pos_max_m', 'att_rms_rad',
                                               'att_max_rad'}
    trace = np.load(trace_path)
    for key, shape in TRACE_KEYS.items():
        assert trace[key].shape == (500,) + shape, key
    assert trace['alarm'].dtype == bool
    np.testing.assert_allclose(trace['t_s'][:3], [0.0, 0.001, 0.002])
    assert 'quav1' in proc.stdout and 'pos rms mm' in proc.stdout


@pytest.mark.parametrize('args,field', [
    (['--set', 'timing.nope=1'], '--set timing.nope'),
    (['--set', 'detector.p=1.0'], 'detector.p'),
    (['--duration', '0'], 'timing.duration_s'),
    (['--duration', '-3'], 'timing.duration_s'),
    (['--duration', 'nan'], 'timing.duration_s'),
    (['--controller', 'lqr'], 'controller.type'),
    (['--config', '/nonexistent.yaml'], '--config'),
    (['--windows', '5-1'], '--windows'),
    (['--set', 'faults.0.factors=[0, 1, 1, 1]'], 'faults[0].factors'),
    (['--bogus'], 'unrecognized arguments'),
    # Real time is the distributed system's; an unknown mode is refused.
    (['--timing', 'realtime'], '--timing'),
    (['--timing', 'fast'], '--timing'),
    (['--set', 'distributed.timing=realtime'], 'distributed.timing'),
    (['--realtime-figure', 'rt.png'], '--realtime-figure'),
])
def test_bad_input_exits_2_with_one_line(args, field):
    proc = run_cli('--in-process', '--no-progress', *args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert field in lines[0]
    assert 'Traceback' not in proc.stderr and proc.stdout == ''


@pytest.mark.scenario
@pytest.mark.parametrize('setting', ['controller.nussbaum.update=forward_euler',
                                     'controller.nussbaum.xi0=[0, 0, 0]'])
def test_open_choices_that_do_not_fly_are_reported_as_diverged(tmp_path, setting):
    summary_path, trace_path = tmp_path / 's.json', tmp_path / 't.npz'
    proc = run_cli('--in-process', '--no-progress', '--duration', '5', '--set', setting,
                   '--summary', str(summary_path), '--trace', str(trace_path))
    assert proc.returncode == 3, proc.stderr
    assert 'Traceback' not in proc.stderr
    assert 'diverged at t =' in proc.stderr
    summary = json.loads(summary_path.read_text())
    assert summary['completed'] is False
    diverged = summary['diverged']
    assert diverged['agent'].startswith('quav') and 0.0 < diverged['t_s'] < 5.0
    trace = np.load(trace_path)
    assert trace['t_s'].shape[0] == round(diverged['t_s'] / 0.001)
    assert np.all(np.isfinite(trace['pos_w_m']))


def test_progress_off_a_terminal_is_a_line_every_10_s(tmp_path):
    """stderr to a file: no bar redraws, a plain line per 10 s of wall time and one at the
    end (sim time, RTF, ETA); none with --no-progress."""
    log = tmp_path / 'run.log'
    with open(log, 'w') as stream:
        proc = subprocess.run([sys.executable, RUN_FORMATION, '--in-process', '--duration', '20'],
                              stdout=subprocess.DEVNULL, stderr=stream, cwd=ROOT, timeout=300)
    assert proc.returncode == 0
    text = log.read_text()
    assert '\r' not in text and len(text) < 2000, text
    last = text.strip().splitlines()[-1]
    assert last.startswith('run_formation.py: 20.0/20.0 sim s, RTF ') and 'ETA 0 s' in last
