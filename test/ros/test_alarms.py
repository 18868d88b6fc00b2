"""Fault alarms are latched: a listener started before or after the alarm gets the state; a run
started --paused waits for scripts/start_run.py."""

import os
import time

import pytest

from ros.conftest import (echo_alarms, free_domain, launcher, read_lines, reap, start_run,
                          wait_for_running)


def progress_s(run_dir) -> float:
    try:
        return float(open(os.path.join(run_dir, 'progress')).read().split()[0])
    except (OSError, ValueError, IndexError):
        return 0.0


def detected_s(line: str) -> float:
    return float(line.split('detected_s=')[1].split()[0])


def test_alarm_seen_before_and_after_it_is_raised(tmp_path):
    """The run starts paused: the early listener has the OK state before step 0, however long
    DDS took to match it (seconds on a loaded host), then the alarm; the late one, started
    after the alarm, gets every agent's state as it is."""
    domain = free_domain()
    run_dir = str(tmp_path / 'run')
    early = echo_alarms(domain, '--agents', 'quav1', '--count', '2', '--timeout', '240')
    proc = launcher('--duration', '8', '--domain-id', str(domain), '--run-dir', run_dir,
                    '--layout', 'per-agent', '--set', 'faults.0.time_s=3.0', '--paused')
    try:
        first = read_lines(early, 1)
        assert not os.path.exists(os.path.join(run_dir, 'progress'))     # not stepping
        started = start_run(domain)
        assert started.returncode == 0, started.stdout + started.stderr
        assert started.stdout.strip() == 'start_run.py: starting', started.stdout
        wait_for_running(run_dir)
        again = start_run(domain)        # a second start is refused: the run is under way
        assert again.returncode == 1 and 'start_run.py: the run is running (step ' in \
            again.stderr, again.stdout + again.stderr
        deadline = time.monotonic() + 60
        while progress_s(run_dir) < 3.5 and time.monotonic() < deadline:
            time.sleep(0.1)
        assert progress_s(run_dir) >= 3.5
        late = echo_alarms(domain, '--count', '4', '--timeout', '60')   # discovers all four agents
        late_out, late_err = late.communicate(timeout=90)
        early_out, _ = early.communicate(timeout=240)
        _, err = proc.communicate(timeout=60)
    finally:
        reap(proc, early)
    assert proc.returncode == 0, err
    assert 'paused: the first step waits until /simulator/start is called' in err
    lines = (first + early_out).strip().splitlines()
    assert len(lines) == 2, first + early_out       # the state before, then the alarm
    assert lines[0].startswith('/quav1/fault_alarm: level=OK') and 'no fault' in lines[0]
    assert 'level=ERROR' in lines[1] and 3.0 <= detected_s(lines[1]) <= 3.02
    assert late.returncode == 0, late_err
    late_lines = sorted(late_out.strip().splitlines())
    assert len(late_lines) == 4
    assert 'level=ERROR' in late_lines[0]
    assert detected_s(late_lines[0]) == detected_s(lines[1])
    assert all('level=OK' in ln for ln in late_lines[1:])


def test_start_run_without_a_run_says_so():
    domain = free_domain()
    done = start_run(domain, timeout_s=2.0)
    assert done.returncode == 1
    assert done.stderr.strip() == (f'start_run.py: no /simulator/start on ROS_DOMAIN_ID={domain} '
                                   'within 2 s (is the run started, on this domain?)'), done.stderr


def test_the_diagnosis_is_latched_and_echoed(tmp_path):
    """detector.diagnosis: each detector node publishes the latched fault_diagnosis, OK before
    the alarm (the bag, whose recorder every writer waits for, has it from the start), then the
    isolated virtual inputs with their effectiveness (the paper's QUAV1 fault at 1 s: T at 0.4
    of Table 4), and echo_alarms.py prints it beside the alarm. (Whether echo_alarms.py, started
    first, also prints the OK depends on how soon it discovers the detector: within the 1 s of
    sim time before the fault, or only the latched ERROR after it.)"""
    domain = free_domain()
    run_dir = str(tmp_path / 'run')
    early = echo_alarms(domain, '--agents', 'quav1', '--timeout', '60')
    bag, summary = tmp_path / 'bag', tmp_path / 'summary.json'
    proc = launcher('--duration', '3', '--domain-id', str(domain), '--run-dir', run_dir,
                    '--layout', 'per-agent', '--set', 'faults.0.time_s=1.0',
                    '--set', 'detector.diagnosis.enabled=true', '--record', str(bag),
                    '--summary', str(summary))
    try:
        _, err = proc.communicate(timeout=240)
        assert proc.returncode == 0, err
        early.send_signal(2)
        out, _ = early.communicate(timeout=30)
    finally:
        reap(proc, early)
    lines = out.strip().splitlines()
    diagnosis = [ln for ln in lines if ln.startswith('/quav1/fault_diagnosis:')]
    isolated = [ln for ln in diagnosis if 'level=ERROR' in ln]
    assert isolated, out
    last = isolated[-1]
    assert 'isolated: T' in last and 1.0 < float(last.split('isolated_s=')[1].split()[0]) < 1.03
    assert abs(float(last.split(' T=')[1].split('+-')[0]) - 0.4) < 0.01, last
    assert any(ln.startswith('/quav1/fault_alarm:') and 'level=ERROR' in ln for ln in lines)
    # The bag says it too: the bag analysis gives the run summary's diagnosis (isolated
    # inputs, their time), its estimates from the once-a-second messages.
    import json
    from quav_sim import api
    from quav_sim.record.bag_reader import read_messages
    in_bag = [msg for topic, _, msg in read_messages(str(bag))
              if topic == '/quav1/fault_diagnosis']
    level = [int.from_bytes(m.level, 'little') if isinstance(m.level, bytes) else int(m.level)
             for m in in_bag]
    assert level[0] == 0 and in_bag[0].message == 'no fault', in_bag[0]
    assert 2 in level and in_bag[level.index(2)].message.startswith('isolated: T')
    run = json.loads(summary.read_text())['agents']['quav1']['diagnosis']
    from_bag = api.analyze_bag(str(bag)).summary['agents']['quav1']['diagnosis']
    assert from_bag['isolated'] == run['isolated'] and 'T' in run['isolated']
    assert from_bag['isolated_s'] == pytest.approx(run['isolated_s'], abs=1e-9)
    assert abs(from_bag['effectiveness'][0] - 0.4) < 0.01
