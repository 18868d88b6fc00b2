"""The spin loop's wall clock (LockstepNode.wake_at_ns / on_wake: the real-time simulator's
pacing), with a real rclpy node in this process on an isolated domain: every wake-up comes at
or after the time asked for, once, and a message that arrives in between is taken before it."""

import time

import pytest
import rclpy
from std_msgs.msg import String

from quav_msgs_py.qos import CONTROL_QOS
from quav_runtime.lockstep_node import LockstepNode, spin_until_finished
from ros.conftest import free_domain

pytestmark = pytest.mark.ros

PERIOD_NS = 5_000_000
WAKES = 40


class Paced(LockstepNode):
    """Asks to be woken every 5 ms, WAKES times; publishes to itself at the 10th wake-up."""

    def __init__(self, context):
        super().__init__('paced', context=context)
        self.scenario_timing = 'realtime'
        self.t0_ns = time.monotonic_ns()
        self.woken: list[tuple[int, int]] = []
        self.heard_at_wake: list[int] = []
        self.heard = 0
        self.pub = self.create_publisher(String, '/paced', CONTROL_QOS)
        self.create_subscription(String, '/paced', self._on_message, CONTROL_QOS)

    def _on_message(self, msg) -> None:
        self.heard += 1

    def wake_at_ns(self):
        if self.finished:
            return None
        return self.t0_ns + (len(self.woken) + 1) * PERIOD_NS

    def on_wake(self, now_ns: int) -> None:
        self.woken.append((self.wake_at_ns(), now_ns))
        self.heard_at_wake.append(self.heard)
        if len(self.woken) == 10:
            self.pub.publish(String(data='x'))
        if len(self.woken) == WAKES:
            self.finished = True


def test_every_wake_up_is_at_or_after_its_time_once_and_in_order():
    domain = free_domain()
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        node = Paced(context)
        code = spin_until_finished([node], timeout_s=0.05)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    assert code == 0
    assert len(node.woken) == WAKES
    due = [d for d, _ in node.woken]
    assert due == [node.t0_ns + (i + 1) * PERIOD_NS for i in range(WAKES)]
    assert all(now >= d for d, now in node.woken)
    # The loop waits for the time (never polls through it): the run took the 40 periods.
    assert node.woken[-1][1] - node.t0_ns >= WAKES * PERIOD_NS
    # The sample published at the 10th wake-up was taken by the loop before a later one.
    assert node.heard == 1 and node.heard_at_wake[-1] == 1
