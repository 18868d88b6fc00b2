"""An outside subscriber of control-loop topics, started while a run goes.

    ROS_DOMAIN_ID=N python outside_subscriber.py OUT.json LAST_STEP TIMEOUT_S TOPIC...

Takes every sample of each topic (the control loop's QoS) and writes the control step of
each, in arrival order, to OUT.json once it has the sample of LAST_STEP on every topic (or
after TIMEOUT_S).
"""

import json
import sys
import time

from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import rclpy
from sensor_msgs.msg import JointState

from quav_msgs_py import cdr_codec
from quav_msgs_py.qos import CONTROL_QOS

TYPES = {'state': Odometry, 'command': WrenchStamped, 'formation_error': JointState}
PERIOD_NS = 1_000_000


def main() -> None:
    out, last, timeout_s, topics = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), sys.argv[4:]
    rclpy.init()
    node = rclpy.create_node('outside_subscriber')
    steps: dict[str, list[int]] = {t: [] for t in topics}
    for topic in topics:
        node.create_subscription(
            TYPES[topic.rsplit('/', 1)[1]], topic,
            lambda data, topic=topic: steps[topic].append(
                round(cdr_codec.stamp_ns_of(data) / PERIOD_NS)), CONTROL_QOS, raw=True)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not all(s and s[-1] >= last for s in steps.values()):
        rclpy.spin_once(node, timeout_sec=0.05)
    with open(out, 'w', encoding='utf-8') as stream:
        json.dump(steps, stream)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
