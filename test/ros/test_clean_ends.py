"""Clean ends with real processes: completion, Ctrl-C, SIGTERM, a dying or hanging node."""

import json
import os
import signal
import time

import pytest

from ros.conftest import free_domain, launcher, node_processes, wait_for_running


def test_completion_leaves_no_process(tmp_path):
    domain = free_domain()
    proc = launcher('--duration', '0.3', '--domain-id', str(domain), '--layout', 'per-agent',
                    '--summary', str(tmp_path / 's.json'))
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert node_processes(domain) == []
    summary = json.loads((tmp_path / 's.json').read_text())
    assert summary['domain_id'] == domain and summary['completed'] is True


@pytest.mark.parametrize('sig,code', [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_stops_everything_within_5_s(tmp_path, sig, code):
    domain = free_domain()
    run_dir = tmp_path / 'run'
    summary = tmp_path / 's.json'
    proc = launcher('--duration', '30', '--domain-id', str(domain), '--run-dir', str(run_dir),
                    '--summary', str(summary))
    wait_for_running(str(run_dir))
    assert len(node_processes(domain)) == 9
    sent = time.monotonic()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    assert time.monotonic() - sent < 5.0
    assert proc.returncode == code, err
    assert node_processes(domain) == []
    assert f'stopped by {sig.name}' in err
    data = json.loads(summary.read_text())
    assert 0 < data['duration_s'] < 30 and data['interrupted'] == sig.name


def test_a_dying_node_is_named_and_the_rest_stopped(tmp_path):
    domain = free_domain()
    run_dir = tmp_path / 'run'
    proc = launcher('--duration', '30', '--domain-id', str(domain), '--run-dir', str(run_dir))
    wait_for_running(str(run_dir))
    victims = [pid for pid in node_processes(domain)
               if b'quav2/controller' in open(f'/proc/{pid}/cmdline', 'rb').read()]
    assert len(victims) == 1
    os.kill(victims[0], signal.SIGKILL)
    killed = time.monotonic()
    _, err = proc.communicate(timeout=30)
    assert time.monotonic() - killed < 5.0
    assert proc.returncode == 1
    assert 'quav2/controller' in err and 'SIGKILL' in err
    assert node_processes(domain) == []


def test_a_hanging_node_is_reported_by_the_lockstep_timeout(tmp_path):
    domain = free_domain()
    run_dir = tmp_path / 'run'
    proc = launcher('--duration', '30', '--domain-id', str(domain), '--run-dir', str(run_dir),
                    '--layout', 'per-agent', '--set', 'distributed.lockstep_timeout_s=2.0')
    wait_for_running(str(run_dir))
    victims = [pid for pid in node_processes(domain)
               if b'quav3/controller' in open(f'/proc/{pid}/cmdline', 'rb').read()]
    os.kill(victims[0], signal.SIGSTOP)
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        try:
            os.kill(victims[0], signal.SIGCONT)
        except ProcessLookupError:
            pass
    assert proc.returncode == 1
    assert 'waited more than 2 s for: /quav3/controller' in err
    time.sleep(0.5)
    assert node_processes(domain) == []
