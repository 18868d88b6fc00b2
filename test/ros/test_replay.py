"""scripts/play_bag.py: a recorded run replayed on its topics reaches another process, with
its latched alarms still latched for a subscriber that comes late."""

import json
import os
import re
import subprocess
import sys
import time

import pytest

from conftest import ROOT, run_cli
from ros.conftest import free_domain

pytestmark = pytest.mark.ros
PLAY = os.path.join(ROOT, 'scripts', 'play_bag.py')

# Waits (up to 30 s) for quav1's alarm raised (latched QoS) and one MarkerArray.
LISTENER = r'''
import json, sys, time
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from diagnostic_msgs.msg import DiagnosticStatus
from visualization_msgs.msg import MarkerArray
rclpy.init()
node = rclpy.create_node('replay_listener')
got = {'alarm': None, 'markers': 0, 'clock': 0}
def on_alarm(msg):
    values = {kv.key: kv.value for kv in msg.values}
    if values.get('alarm') == 'True':
        got['alarm'] = values
def on_markers(msg):
    got['markers'] += 1
    got['namespaces'] = sorted({m.ns for m in msg.markers})
latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
node.create_subscription(DiagnosticStatus, '/quav1/fault_alarm', on_alarm, latched)
node.create_subscription(MarkerArray, '/formation/markers', on_markers, 10)
deadline = time.monotonic() + 30
while time.monotonic() < deadline and not (got['alarm'] and got['markers']):
    rclpy.spin_once(node, timeout_sec=0.1)
print(json.dumps(got))
'''


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('replay')
    bag = tmp / 'bag'
    proc = run_cli('--no-progress', '--duration', '1.5', '--layout', 'single', '--record',
                   str(bag), '--set', 'faults.0.time_s=0.5')
    assert proc.returncode == 0, proc.stderr
    return bag


def test_replayed_alarms_and_markers_reach_a_late_subscriber(bag):
    domain = free_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    player = subprocess.Popen([sys.executable, PLAY, str(bag), '--rate', '2', '--loop'],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, cwd=ROOT)
    try:
        time.sleep(2.0)       # the alarm (at 0.5 s sim) went out before the listener exists
        listener = subprocess.run([sys.executable, '-c', LISTENER], env=env,
                                  capture_output=True, text=True, timeout=60)
    finally:
        player.send_signal(2)
        out, err = player.communicate(timeout=30)
    assert listener.returncode == 0, listener.stderr
    got = json.loads(listener.stdout)
    assert got['alarm'] is not None and got['alarm']['agent'] == 'quav1', got
    assert got['markers'] > 0 and {'body', 'edges', 'reference', 'trail'} <= set(
        got['namespaces'])
    assert player.returncode == 130, err
    assert 'topics from' in err and 'pass 1:' in err


def test_a_pass_stopped_midway_says_what_it_played(bag):
    """Slowed to a fifth, the first pass of the 1.5 s bag lasts 7.5 s: a subscriber has quav1's
    alarm (0.5 s into the bag) long before it ends. Ctrl-C then cuts pass 1 short, and the
    player's last line says so (before, a pass cut short printed nothing: the race behind a
    failure of the test above on a loaded machine, where the listener was done before the
    first pass was)."""
    domain = free_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    player = subprocess.Popen([sys.executable, PLAY, str(bag), '--rate', '0.2'],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, cwd=ROOT)
    try:
        listener = subprocess.run([sys.executable, '-c', LISTENER], env=env,
                                  capture_output=True, text=True, timeout=60)
    finally:
        player.send_signal(2)
        out, err = player.communicate(timeout=30)
    got = json.loads(listener.stdout)
    assert got['alarm'] is not None, got
    assert player.returncode == 130, err
    last = err.strip().splitlines()[-1]
    assert re.fullmatch(r'play_bag\.py: pass 1: \d+ messages \(stopped by SIGINT\)', last), err
    assert int(last.split()[3]) > 0


def test_bad_input_is_one_line(tmp_path):
    for args, needle in (([str(tmp_path)], 'metadata.yaml'),
                         ([str(tmp_path), '--rate', '0'], '--rate')):
        proc = subprocess.run([sys.executable, PLAY, *args], capture_output=True, text=True,
                              timeout=60, cwd=ROOT)
        assert proc.returncode == 2 and needle in proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1
