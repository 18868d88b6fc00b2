"""Two distributed runs at once on one machine never see each other."""

import os
import re

import numpy as np

from conftest import run_cli
from ros.conftest import assert_traces_agree, free_domain, launcher, wait_for_running


def test_two_runs_at_once_each_equal_a_solo_run(tmp_path):
    common = ['--duration', '1.0', '--layout', 'single']
    solo = tmp_path / 'solo.npz'
    proc = run_cli('--in-process', '--no-progress', '--set', 'timing.neighbour_delay_steps=1',
                   '--trace', str(solo), *common[:2])
    assert proc.returncode == 0, proc.stderr
    runs = [launcher(*common, '--trace', str(tmp_path / f'run{k}.npz')) for k in range(2)]
    for proc in runs:
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
    reference = np.load(solo)
    for k in range(2):
        assert_traces_agree(reference, np.load(tmp_path / f'run{k}.npz'))


def test_a_run_on_a_busy_domain_is_refused_and_the_first_run_is_unchanged(tmp_path):
    """Two runs given one --domain-id: the second finds the first's nodes before any of its
    own joins the domain (its processes import meanwhile, then end), refuses in one line
    naming the domain and a free one (exit 2), and the first run's numbers are those of the
    run in process."""
    domain = str(free_domain())
    run_dir, trace = tmp_path / 'first', tmp_path / 'first.npz'
    first = launcher('--layout', 'per-agent', '--duration', '5', '--domain-id', domain,
                     '--run-dir', str(run_dir), '--trace', str(trace),
                     '--set', 'timing.neighbour_delay_steps=1')
    try:
        wait_for_running(str(run_dir))
        second = run_cli('--layout', 'per-agent', '--duration', '2', '--domain-id', domain,
                         '--no-progress')
        out, err = first.communicate(timeout=180)
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
    assert second.returncode == 2, second.stderr
    lines = second.stderr.strip().splitlines()
    assert len(lines) == 1 and f'ROS_DOMAIN_ID={domain} already has nodes' in lines[0]
    # It names what it found (the graph fills in within about 2 s: at least one node).
    assert re.search(r'\((/simulator|/quav\d/(controller|fault_detector))', lines[0])
    assert 'choose a free domain, e.g. --domain-id' in lines[0]
    assert first.returncode == 0, err
    solo = tmp_path / 'solo.npz'
    proc = run_cli('--in-process', '--no-progress', '--duration', '5', '--trace', str(solo),
                   '--set', 'timing.neighbour_delay_steps=1')
    assert proc.returncode == 0, proc.stderr
    assert_traces_agree(np.load(solo), np.load(trace))


def test_a_run_that_meets_another_run_keeps_stepping_unchanged(tmp_path):
    """A second run on the same names and domain (started with the domain check off, as two
    runs starting at the same moment would): the first rejects its status, readiness, states,
    commands and errors, counts them per node (summary and /diagnostics) and its numbers are
    those of the run in process."""
    import json
    import subprocess
    import sys
    from conftest import ROOT
    domain = str(free_domain())
    run_dir, trace, summary = tmp_path / 'first', tmp_path / 'first.npz', tmp_path / 'first.json'
    first = launcher('--layout', 'per-agent', '--duration', '6', '--domain-id', domain,
                     '--run-dir', str(run_dir), '--trace', str(trace), '--summary',
                     str(summary), '--set', 'timing.neighbour_delay_steps=1')
    try:
        wait_for_running(str(run_dir))
        intruder = subprocess.run(
            [sys.executable, os.path.join(ROOT, 'test', 'ros', 'intruding_run.py'),
             '--layout', 'per-agent', '--duration', '1', '--domain-id', domain,
             '--no-progress'], capture_output=True, text=True, timeout=120, cwd=ROOT)
        out, err = first.communicate(timeout=180)
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
    assert first.returncode == 0, err
    # The newcomer either fails or, its own samples told apart by run id and DDS sequence
    # numbers just as the first run tells its own, completes: both happen here.
    assert intruder.returncode in (0, 1), intruder.stderr
    s = json.loads(summary.read_text())
    rejected = s['rejected_messages']
    kinds = {kind for counts in rejected.values() for kind in counts}
    assert 'intruder_run_status' in kinds and 'intruder_ready' in rejected['simulator'], rejected
    solo = tmp_path / 'solo.npz'
    proc = run_cli('--in-process', '--no-progress', '--duration', '6', '--trace', str(solo),
                   '--set', 'timing.neighbour_delay_steps=1')
    assert proc.returncode == 0, proc.stderr
    assert_traces_agree(np.load(solo), np.load(trace))
