"""A node process started gated (processes.START_GATE) imports its nodes, then waits: the end
of its input (a run refused) ends it with exit 0 before it touches ROS; it starts nothing
else. The launcher's use of it (go after the domain check) runs in every ROS test."""

import os
import subprocess
import sys

import pytest

from quav_sim.ros.processes import START_GATE

NODES = ['simulator', 'quav1/controller', 'quav1/fault_detector', 'recorder']


@pytest.mark.parametrize('answer', [b'', b'no\n'])
def test_a_gated_process_refused_ends_before_ros(tmp_path, answer):
    params = tmp_path / 'params.yaml'
    params.write_text("/**:\n  ros__parameters:\n    scenario_file: absent.yaml\n")
    # rcl would log under ROS_HOME/log once initialised: nothing may be written there.
    home = tmp_path / 'ros_home'
    home.mkdir()
    env = dict(os.environ, **{START_GATE: '1'}, ROS_HOME=str(home), ROS_DOMAIN_ID='231')
    done = subprocess.run([sys.executable, '-m', 'quav_sim.ros.node_host_node', *NODES,
                           '--ros-args', '--params-file', str(params)],
                          input=answer, capture_output=True, timeout=120, env=env)
    assert done.returncode == 0, done.stderr.decode()[-2000:]
    assert done.stdout == b'' and done.stderr == b''
    assert os.listdir(home) == []
