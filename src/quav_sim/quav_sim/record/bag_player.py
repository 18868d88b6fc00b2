"""Republish a recorded bag on its topics, paced by its log times (sim time), with ``/clock``.

Each topic gets a publisher with the QoS it was recorded with (reliability and durability from
the bag's offered profiles: the latched alarms stay latched for late subscribers), and the
serialized messages go out as they are in the bag (no decode). ``/clock`` is replayed as
recorded, or, for a bag without it, published at each message's log time.
"""

import importlib
import time
from pathlib import Path

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# A transient-local topic keeps its last sample per writer for late subscribers; the others
# a queue as deep as the telemetry topics'.
LATCHED_DEPTH, QUEUE_DEPTH = 1, 100


def message_class(type_name: str):
    """The rclpy message class of 'pkg/msg/Name' (ImportError for an unknown type)."""
    package, _, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def _code(value) -> int:
    """The number of a rosbags QoS enum member (or of a plain number)."""
    return int(getattr(value, 'value', value))


def qos_of_recorded(profiles) -> QoSProfile:
    """An rclpy QoSProfile of a topic's recorded (offered) profiles (rosbags Qos)."""
    reliable = (any(_code(p.reliability) == ReliabilityPolicy.RELIABLE for p in profiles)
                if profiles else True)
    latched = any(_code(p.durability) == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    depth = max([int(p.depth) for p in profiles
                 if _code(p.history) == HistoryPolicy.KEEP_LAST]
                + [LATCHED_DEPTH if latched else QUEUE_DEPTH])
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class BagPlayer:
    """Plays the bag ``bag_dir`` through ``node`` (an rclpy Node) at ``rate`` x sim time."""

    def __init__(self, node, bag_dir: str, rate: float = 1.0):
        from rosbags.highlevel import AnyReader
        from quav_sim.record.bag_reader import TYPESTORE
        if not rate > 0.0:
            raise ValueError(f'--rate: got {rate!r}, expected a number > 0')
        self.node, self.rate = node, float(rate)
        self.reader = AnyReader([Path(bag_dir)], default_typestore=TYPESTORE)
        self.reader.open()
        self.publishers = {}
        self.qos = {}
        for conn in self.reader.connections:
            if conn.topic in self.publishers:
                continue
            profiles = getattr(conn.ext, 'offered_qos_profiles', []) or []
            self.qos[conn.topic] = qos_of_recorded(profiles)
            self.publishers[conn.topic] = node.create_publisher(
                message_class(conn.msgtype), conn.topic, self.qos[conn.topic])
        self.has_clock = '/clock' in self.publishers
        if not self.has_clock:
            from rosgraph_msgs.msg import Clock
            self.clock_pub = node.create_publisher(Clock, '/clock', 10)

    @property
    def topics(self) -> list[str]:
        return sorted(self.publishers)

    def play_once(self, stop=lambda: False, on_message=None) -> int:
        """Publish every message once, paced; returns how many (fewer when ``stop()``)."""
        from rosgraph_msgs.msg import Clock
        from builtin_interfaces.msg import Time
        start_wall = time.monotonic()
        first_log = None
        sent = 0
        for conn, log_ns, raw in self.reader.messages():
            if stop():
                break
            if first_log is None:
                first_log = log_ns
            due = start_wall + (log_ns - first_log) * 1e-9 / self.rate
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            if not self.has_clock:
                self.clock_pub.publish(Clock(clock=Time(sec=log_ns // 10**9,
                                                        nanosec=log_ns % 10**9)))
            self.publishers[conn.topic].publish(bytes(raw))
            sent += 1
            if on_message is not None:
                on_message(conn.topic, log_ns)
        return sent

    def close(self) -> None:
        self.reader.close()
