"""A separate process that publishes malformed and foreign messages into a running system.

    ROS_DOMAIN_ID=N python hostile_publisher.py SECONDS

It follows /clock to learn the current step and, once the run is past step 1200 and every
target reader has acknowledged a first burst (has matched its writer), publishes for a few
steps around it: NaN and absurd commands on /quav1/command, NaN and plausible-looking
states on /quav2/state, NaN errors on /quav3/formation_error, and commands stamped far in the
future on /quav4/command. It sends at most 300 samples per writer: the nodes recognise the
genuine writer by its DDS sequence number (k + 1 for the sample of step k), which a foreign
writer only matches if it has sent exactly k samples by then (the documented limit).
"""

import math
import os
import sys
import time

import numpy as np
import rclpy
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from quav_msgs_py.converters import (command_to_wrench, errors_to_joint_state, stamp_of_step,
                                     state_to_odometry, step_of_stamp)
from quav_msgs_py.qos import CONTROL_QOS
from quav_sim.ros.processes import set_dds_profile

PERIOD = 0.001
# /clock as the run sends it (reliable, volatile), only the newest kept: after a wait the next
# step read is the current one.
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)


def main() -> int:
    seconds = float(sys.argv[1])
    # The run's heartbeat period (50 ms): a reader acknowledges only when a heartbeat asks,
    # every 3 s at Fast DDS's default, longer than the wait for the first burst can be.
    set_dds_profile(os.environ, None)
    rclpy.init()
    node = rclpy.create_node('hostile')
    now = {'step': None}
    node.create_subscription(Clock, '/clock', lambda m: now.update(
        step=step_of_stamp(m.clock, PERIOD)), CLOCK_QOS)
    cmd1 = node.create_publisher(WrenchStamped, '/quav1/command', CONTROL_QOS)
    cmd4 = node.create_publisher(WrenchStamped, '/quav4/command', CONTROL_QOS)
    state2 = node.create_publisher(Odometry, '/quav2/state', CONTROL_QOS)
    err3 = node.create_publisher(JointState, '/quav3/formation_error', CONTROL_QOS)
    deadline = time.monotonic() + seconds
    # Every target must have matched its writer first (two readers each: the simulator and
    # quav1's detector, quav4's; quav2's controller and detector; quav2's and quav4's
    # controllers): volatile samples sent before that reach nobody (seen: quav4's controller
    # matched the formation_error writer only after the samples were gone).
    writers = (cmd1, cmd4, state2, err3)

    def burst(k: int) -> int:
        stamp = stamp_of_step(k, PERIOD)
        cmd1.publish(command_to_wrench('quav1', stamp, math.nan, np.zeros(3)))
        cmd1.publish(command_to_wrench('quav1', stamp, 1e6, np.full(3, 1e3)))
        cmd1.publish(command_to_wrench('quav1', stamp, 13.72, np.zeros(3)))
        cmd4.publish(command_to_wrench('quav4', stamp_of_step(k + 10**6, PERIOD), 13.72,
                                       np.zeros(3)))
        bad = np.zeros(12)
        bad[0] = math.nan
        state2.publish(state_to_odometry('quav2', stamp, bad))
        state2.publish(state_to_odometry('quav2', stamp, np.zeros(12)))
        err3.publish(errors_to_joint_state(stamp, np.full((5, 3), math.nan)))
        return 7

    sent, acked = 0, False
    while time.monotonic() < deadline and sent < 300 * 7:
        rclpy.spin_once(node, timeout_sec=0.02)
        if now['step'] is None or now['step'] < 1200:
            continue
        if any(w.get_subscription_count() < 2 for w in writers):
            continue
        if not acked:
            # A writer that has matched its readers is not yet known to them (discovery is not
            # symmetric): what it sends before they match it reaches nobody (seen: the whole
            # attack, sent at once, missed the simulator). One burst, then wait until
            # every reader has acknowledged it, i.e. has matched its writer.
            sent += burst(now['step'])
            start = time.monotonic()
            acked = all(w.wait_for_all_acked(Duration(
                seconds=max(0.0, deadline - time.monotonic()))) for w in writers)
            print(f'acknowledged after {1e3 * (time.monotonic() - start):.1f} ms', flush=True)
            continue
        for j in range(0, 40, 4):
            sent += burst(now['step'] + j)
    print(f'sent {sent}', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    if not acked:
        print(f'hostile_publisher: no burst acknowledged by every reader in {seconds:g} s',
              file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
