"""Intra-process hand-off: the single layout's control loop stays in process, and a topic is
back on DDS, every sample, as soon as a subscriber outside the process matches."""

import glob
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import run_cli
from ros.conftest import assert_traces_agree, free_domain, launcher, wait_for_running

pytestmark = pytest.mark.ros

SUBSCRIBER = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'outside_subscriber.py')
TOPICS = ('/quav1/command', '/quav2/state', '/quav3/formation_error')


def test_outside_subscriber_started_mid_run_gets_every_sample_from_then_on(tmp_path):
    domain, duration = free_domain(), 8.0
    steps = int(round(duration / 1e-3))
    run_dir, trace_ds, out = tmp_path / 'run', tmp_path / 'ds.npz', tmp_path / 'steps.json'
    proc = launcher('--duration', str(duration), '--domain-id', str(domain), '--run-dir',
                    str(run_dir), '--layout', 'single', '--trace', str(trace_ds),
                    '--set', 'timing.neighbour_delay_steps=1')
    wait_for_running(str(run_dir))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    subscriber = subprocess.run([sys.executable, SUBSCRIBER, str(out), str(steps - 1), '60',
                                 *TOPICS], capture_output=True, text=True, env=env, timeout=90)
    assert subscriber.returncode == 0, subscriber.stderr
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err

    received = json.loads(out.read_text())
    for topic in TOPICS:
        got = received[topic]
        # It joined mid-run, and from its first sample on it has every one, in order, to the
        # last step of the run.
        assert 0 < got[0] < steps - 500, (topic, got[:3])
        assert got == list(range(got[0], steps)), topic

    # Before it joined the control loop was handed over in process, off DDS.
    stats = [json.loads(open(p).read()) for p in glob.glob(str(run_dir / '**' / 'process-*.json'),
                                                           recursive=True)]
    assert len(stats) == 1
    assert stats[0]['dds_skipped'] > 0 and stats[0]['handed_off'] > 10 * steps
    # Once it joined, those topics reached the process's own readers through DDS, their
    # sequence numbers renumbered to the nodes' count (the nodes' checks accepted them: the
    # trace below is the in-process one).
    assert stats[0]['dds_renumbered'] > 0

    solo = run_cli('--in-process', '--no-progress', '--duration', str(duration), '--set',
                   'timing.neighbour_delay_steps=1', '--trace', str(tmp_path / 'in.npz'))
    assert solo.returncode == 0, solo.stderr
    assert_traces_agree(np.load(tmp_path / 'in.npz'), np.load(trace_ds))
