"""Failing processes: a killed node, a killed launcher, Ctrl-C at random moments."""

import json
import os
import random
import signal
import subprocess
import sys
import time

import pytest

from quav_sim.record.bag_reader import read_run
from conftest import ROOT, RUN_FORMATION
from ros.conftest import (dump_and_kill, echo_alarms, free_domain, launcher, node_processes,
                          reap, wait_for_running)

REINDEX = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))), 'scripts', 'reindex_bag.py')


def pid_of(domain: int, needle: bytes) -> int:
    for pid in node_processes(domain):
        with open(f'/proc/{pid}/cmdline', 'rb') as f:
            if needle in f.read().replace(b'\0', b' ') + b' ':
                return pid
    raise AssertionError(f'no process with {needle!r}')


@pytest.mark.parametrize('victim', ['simulator', 'quav2/fault_detector', 'recorder'])
def test_killed_node_is_noticed_named_and_data_kept(tmp_path, victim):
    domain = free_domain()
    run_dir, bag, summary = tmp_path / 'run', tmp_path / 'bag', tmp_path / 's.json'
    proc = launcher('--duration', '30', '--domain-id', str(domain), '--run-dir', str(run_dir),
                    '--record', str(bag), '--summary', str(summary))
    wait_for_running(str(run_dir))
    time.sleep(2.0)
    os.kill(pid_of(domain, f' {victim} '.encode()), signal.SIGKILL)
    killed = time.monotonic()
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 1, err
    assert victim in err and 'SIGKILL' in err
    data = json.loads(summary.read_text())
    assert data['failure_noticed_monotonic_s'] - killed < 2.0
    assert data['duration_s'] > 0.0                 # what was reached is summarised
    assert node_processes(domain) == []
    if victim == 'quav2/fault_detector':
        # The launcher stops the run within about 50 ms: the dead detector's residual may lack
        # a sample or two (or none), another writer its last step or two; the recorder itself
        # loses nothing it had received (it takes what its readers hold before it closes).
        missing = data['bag']['missing']
        assert data['bag']['complete'] == (not missing)
        assert all(n <= 2 for t, n in missing.items() if not t.endswith('/residual')), missing
    if victim == 'recorder':
        assert data['bag']['closed'] is False
        assert not (bag / 'metadata.yaml').exists()
        fix = subprocess.run([sys.executable, REINDEX, str(bag)],
                             capture_output=True, text=True, timeout=120)
        assert fix.returncode == 0, fix.stderr
    run = read_run(str(bag))
    assert run.clock_s.size > 10


def test_a_killed_agent_is_lost_and_the_others_fly_on(tmp_path):
    """--on-agent-loss continue: QUAV3's process (its controller and detector, per-agent) is
    killed mid-run; the simulator loses it after the lockstep timeout, announces it on
    /formation/lost, its neighbours (QUAV2 and QUAV4, d = 1: they wait for its errors) stop
    waiting for it, and the run completes with exit 0. The summary, the bag and its analysis
    say who was lost, when and why."""
    from quav_sim import api
    domain = free_domain()
    run_dir, bag, summary = tmp_path / 'run', tmp_path / 'bag', tmp_path / 's.json'
    echo = echo_alarms(domain, '--agents', 'quav1', '--timeout', '120')
    proc = launcher('--duration', '8', '--layout', 'per-agent', '--domain-id', str(domain),
                    '--run-dir', str(run_dir), '--record', str(bag), '--summary', str(summary),
                    '--on-agent-loss', 'continue', '--set', 'distributed.lockstep_timeout_s=2.0')
    try:
        wait_for_running(str(run_dir))
        time.sleep(1.0)
        os.kill(pid_of(domain, b' quav3/controller '), signal.SIGKILL)
        out, err = proc.communicate(timeout=120)
        echo.send_signal(signal.SIGINT)
        echoed, _ = echo.communicate(timeout=30)
    finally:
        reap(proc, echo)
    assert proc.returncode == 0, err
    assert 'LOST: quav3 at t = ' in out and 'as one formation: quav1, quav2, quav4' in out
    assert '/formation/lost: agent=quav3 lost at t_s=' in echoed, echoed
    assert 'the run goes on without its agents' in err and 'SIGKILL' in err
    data = json.loads(summary.read_text())
    assert data['completed'] and data['duration_s'] == pytest.approx(8.0)
    (lost,) = data['formation']['lost']
    assert lost['agent'] == 'quav3' and '/quav3/controller silent for 2 s' in lost['why']
    assert 0.0 < lost['t_s'] < 8.0
    assert data['formation']['parts'] == [['quav1', 'quav2', 'quav4']]
    assert 'quav3' in data['lost_processes']
    for name in ('quav1', 'quav2', 'quav4'):        # the formation of the others holds
        assert data['agents'][name]['windows']['5-10']['pos_rms_m'] < 0.01
    assert data['agents']['quav3']['windows']['5-10']['pos_rms_m'] is None
    assert data['bag']['complete'], data['bag']
    run = read_run(str(bag))
    assert [e['agent'] for e in run.lost] == ['quav3']
    assert run.lost[0]['t_s'] == pytest.approx(lost['t_s'])
    analysed = api.analyze_bag(bag).summary
    assert analysed['formation']['lost'][0]['agent'] == 'quav3'
    assert analysed['formation']['parts'] == [['quav1', 'quav2', 'quav4']]
    assert analysed['duration_s'] == pytest.approx(8.0)
    assert node_processes(domain) == []


def test_a_stopped_detector_s_losses_are_named_in_the_summary(tmp_path):
    """A detector that stops (SIGSTOP) lets the run go on to its lag bound (500 steps), then
    the lockstep timeout fails it: the bag lacks the detector's residuals of those steps, and
    the summary says so; every other periodic topic is complete up to the failed step."""
    domain = free_domain()
    run_dir, bag, summary = tmp_path / 'run', tmp_path / 'bag', tmp_path / 's.json'
    proc = launcher('--duration', '30', '--domain-id', str(domain), '--run-dir', str(run_dir),
                    '--record', str(bag), '--summary', str(summary),
                    '--set', 'distributed.lockstep_timeout_s=2.0')
    wait_for_running(str(run_dir))
    time.sleep(1.0)
    victim = pid_of(domain, b' quav2/fault_detector ')
    os.kill(victim, signal.SIGSTOP)
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        try:
            os.kill(victim, signal.SIGCONT)
        except ProcessLookupError:
            pass
    assert proc.returncode == 1, err
    assert 'waited more than 2 s for: /quav2/fault_detector' in err
    missing = json.loads(summary.read_text())['bag']['missing']
    # 500 steps at the 10 ms telemetry: about 50 residual samples, a few more with its lag
    assert missing.get('/quav2/residual', 0) >= 45, missing
    assert set(missing) == {'/quav2/residual'}, missing
    assert 'INCOMPLETE' in err and '/quav2/residual' in err


def test_killed_launcher_leaves_no_node(tmp_path):
    domain = free_domain()
    run_dir = tmp_path / 'run'
    proc = launcher('--duration', '30', '--domain-id', str(domain), '--run-dir', str(run_dir))
    wait_for_running(str(run_dir))
    assert len(node_processes(domain)) == 9
    proc.kill()
    proc.communicate(timeout=10)
    deadline = time.monotonic() + 5.0
    while node_processes(domain) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert node_processes(domain) == []


def test_ctrl_c_before_the_handler_with_sigint_inherited_as_ignored(tmp_path):
    """Started with SIGINT ignored (as a background job of a shell without job control: the
    way the busy-core suite runs), a Ctrl-C during the imports, before the run's own handler,
    still stops the launcher at once (it was lost, and the run went on: the cause of the
    Ctrl-C test's hang)."""
    domain = free_domain()
    proc = subprocess.Popen(
        [sys.executable, RUN_FORMATION, '--no-progress', '--duration', '30', '--domain-id',
         str(domain), '--layout', 'single'], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, cwd=ROOT, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        err = dump_and_kill(proc)
        raise AssertionError(f'still running 30 s after SIGINT:\n{err}') from None
    assert proc.returncode == 130, err
    assert node_processes(domain) == []


def test_ctrl_c_at_random_moments(tmp_path):
    rng = random.Random(20261213)
    for attempt in range(6):
        domain = free_domain()
        bag = tmp_path / f'bag{attempt}'
        proc = launcher('--duration', '30', '--domain-id', str(domain), '--layout', 'single',
                        '--record', str(bag))
        time.sleep(rng.uniform(0.3, 5.0))
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            err = dump_and_kill(proc)
            raise AssertionError(f'attempt {attempt}: still running 30 s after SIGINT; its '
                                 f'stderr (with its stacks):\n{err}') from None
        assert time.monotonic() - sent < 5.0, (attempt, err)
        assert proc.returncode == 130, (attempt, err)
        assert 'while stopping' not in err and 'was killed' not in err, (attempt, err)
        assert node_processes(domain) == []
        if bag.exists():                             # the recorder had started
            assert (bag / 'metadata.yaml').exists(), (attempt, err)
            read_run(str(bag))
