"""rosbag2 (MCAP storage) writing of raw serialized messages, with rosbags.

Takes the offered QoS of each topic's publishers as rclpy reports them (duck-typed, no rclpy
import) and stores them in metadata.yaml the way rosbag2 does.
"""

import os

from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
_INFINITE = QosTime(sec=2147483647, nsec=4294967295)


def _duration(d) -> QosTime:
    ns = d.nanoseconds
    if ns <= 0 or ns >= 9223372036854775807:
        return _INFINITE if ns != 0 else QosTime(0, 0)
    return QosTime(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def qos_of(profile) -> Qos:
    """rosbags Qos of an rclpy QoSProfile."""
    return Qos(history=QosHistory(int(profile.history)), depth=int(profile.depth),
               reliability=QosReliability(int(profile.reliability)),
               durability=QosDurability(int(profile.durability)),
               deadline=_duration(profile.deadline), lifespan=_duration(profile.lifespan),
               liveliness=QosLiveliness(int(profile.liveliness)),
               liveliness_lease_duration=_duration(profile.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


class BagWriter:
    """One bag directory; write(topic index, log time [ns], CDR bytes)."""

    def __init__(self, bag_dir: str):
        if os.path.exists(bag_dir):
            raise FileExistsError(f'{bag_dir} exists already: a bag is never overwritten')
        parent = os.path.dirname(os.path.abspath(bag_dir))
        os.makedirs(parent, exist_ok=True)
        self.bag_dir = bag_dir
        self.writer = Writer(bag_dir, version=Writer.VERSION_LATEST,
                             storage_plugin=StoragePlugin.MCAP)
        self.connections = []
        self.closed = False

    def open(self, topics, offered: dict, custom_data: dict[str, str] | None = None) -> None:
        """Create the bag with one connection per topic spec and ``custom_data`` metadata."""
        self.writer.open()
        for key, value in (custom_data or {}).items():
            self.writer.set_custom_data(key, value)
        for spec in topics:
            profiles = [qos_of(info.qos_profile) for info in offered.get(spec.name, [])]
            self.connections.append(self.writer.add_connection(
                spec.name, spec.type_name, typestore=TYPESTORE,
                offered_qos_profiles=profiles or [qos_of(spec.qos)]))

    def write(self, k: int, log_time_ns: int, data: bytes) -> None:
        """Write one serialized message to connection ``k``."""
        self.writer.write(self.connections[k], log_time_ns, data)

    def flush(self) -> None:
        """Close the pending MCAP chunk and push it to disk (a complete chunk survives a kill)."""
        storage = self.writer.storage
        if storage is not None and storage.chunk.bio.tell():
            storage.close_chunk()
            storage.bio.flush()
            os.fsync(storage.bio.fileno())

    def close(self) -> None:
        """Write the MCAP summary and metadata.yaml."""
        if not self.closed and self.writer.storage is not None:
            self.writer.close()
        self.closed = True
