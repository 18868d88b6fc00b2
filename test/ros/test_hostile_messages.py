"""Malformed and foreign messages from another process change nothing and are reported."""

import os
import subprocess
import sys

import numpy as np

from conftest import run_cli
from quav_sim.record.bag_reader import read_messages
from ros.conftest import assert_traces_agree, free_domain, launcher, wait_for_running

HOSTILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'hostile_publisher.py')


def test_hostile_messages_are_rejected_and_reported(tmp_path):
    domain = free_domain()
    run_dir, bag = tmp_path / 'run', tmp_path / 'bag'
    trace_ds, trace_in = tmp_path / 'ds.npz', tmp_path / 'in.npz'
    proc = launcher('--duration', '4', '--domain-id', str(domain), '--run-dir', str(run_dir),
                    '--layout', 'per-agent', '--record', str(bag), '--trace', str(trace_ds))
    wait_for_running(str(run_dir))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    hostile = subprocess.run([sys.executable, HOSTILE, '30'], capture_output=True, text=True,
                             env=env, timeout=60)
    assert hostile.returncode == 0, hostile.stderr
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    solo = run_cli('--in-process', '--no-progress', '--duration', '4', '--set',
                   'timing.neighbour_delay_steps=1', '--trace', str(trace_in))
    assert solo.returncode == 0, solo.stderr
    assert_traces_agree(np.load(trace_in), np.load(trace_ds))

    reported: dict[str, dict[str, int]] = {}
    for topic, _t, msg in read_messages(str(bag)):
        if topic == '/diagnostics':
            for st in msg.status:
                if st.name.endswith('rejected messages'):
                    reported[st.hardware_id] = {kv.key: int(kv.value) for kv in st.values}
        if topic == '/quav_sim/run_status' and msg.message == 'complete':
            final = {kv.key: kv.value for kv in msg.values}
    assert int(final['rejected_command_other_publisher']) > 0
    assert int(final['rejected_command_wrong_step']) > 0
    sim = reported['/simulator']
    assert sim['command_other_publisher'] > 0 and sim['command_wrong_step'] > 0
    assert reported['/quav2/controller']['state_other_publisher'] > 0
    assert reported['/quav2/fault_detector']['state_other_publisher'] > 0
    nbrs = [reported[f'/{a}/controller'] for a in ('quav2', 'quav4')]  # quav3's neighbours
    assert all(n.get('error_other_publisher', 0) + n.get('error_out_of_order', 0) > 0
               for n in nbrs)
    sim_log = (run_dir / 'logs' / 'simulator.log').read_text()
    assert sim_log.count('rejected a message (command_other_publisher)') == 1  # once per kind
    assert sim['command_other_publisher'] > 1
