"""Recorder node: writes a rosbag2 bag in MCAP storage that stock ROS 2 tools read.

It subscribes to the raw serialized messages and writes them as they are (no decode and
re-encode), with each topic's offered QoS (read from its publishers) in ``metadata.yaml``.
Log times follow sim time: the header stamp of stamped messages, the latest sim time seen for
the unstamped status topics. Complete MCAP chunks reach the disk at least once a second, so a
killed recorder loses at most the last second; ``scripts/reindex_bag.py`` rebuilds the metadata.
"""

import struct
import sys
import time

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
import yaml

from quav_msgs_py import names
from quav_core.config import scenario_to_dict
from quav_runtime.interrupts import signals_deferred
from quav_runtime.lockstep_node import LockstepNode, run_nodes
from quav_msgs_py.topics import recorded_topics
from quav_sim.bag_writer import BagWriter

FLUSH_PERIOD_S = 1.0
QUIET_AFTER_END_S = 0.5


class RecorderNode(LockstepNode):
    """Records the run's topics into ``bag_dir``."""

    def __init__(self, namespace: str | None = None, **kwargs):
        super().__init__(names.RECORDER_NODE, namespace=namespace, **kwargs)
        self.declare_parameter('bag_dir', '', ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING,
            description='directory of the new bag (must not exist)'))
        self.declare_parameter('record_all', False, ParameterDescriptor(
            type=ParameterType.PARAMETER_BOOL,
            description='also record the full-rate control-loop topics'))
        sc = self.load_scenario()
        self.busy_wait_s = 0.0          # off the lockstep's critical path: batches instead
        self.batch_period_s = sc.distributed.off_path_batch_s
        self.off_critical_path = True
        bag_dir = self.get_parameter('bag_dir').value
        if not bag_dir:
            raise ValueError('parameter bag_dir is not set')
        self.topics = recorded_topics(sc.agent_names, self.get_parameter('record_all').value)
        self.writer = BagWriter(bag_dir)
        self.custom_data = {
            'scenario': yaml.safe_dump(scenario_to_dict(sc), sort_keys=False),
            'controller': sc.controller.type,
            'control_period_s': repr(sc.timing.control_period_s),
            'neighbour_delay_steps': str(sc.timing.neighbour_delay_steps),
            'recorder': 'quav-ftc recorder_node (rosbags)'}
        self.pending: list[tuple[int, bytes]] = []
        self.last_stamp_ns = 0
        self.opened = False
        self.subs = []
        for k, spec in enumerate(self.topics):
            sub = self.create_handoff_subscription(spec.msg_class, spec.name,
                                                   lambda data, k=k: self._on_message(k, data),
                                                   spec.qos)
            self.subs.append(sub)
            self.expect_peers(sub, 1, f'{spec.name} publisher')
        self.follow_run_status()
        self.ended_at: float | None = None
        self.flush_timer = self.create_timer(FLUSH_PERIOD_S, self._flush)
        self.end_timer = self.create_timer(0.1, self._check_end)

    def _open(self) -> None:
        """Open the bag once every publisher is known, with their offered QoS."""
        try:
            offered = {spec.name: self.get_publishers_info_by_topic(spec.name)
                       for spec in self.topics}
        except Exception:  # noqa: BLE001 - the context is gone (Ctrl-C before the bag opened)
            offered = {}   # the bag gets each topic's own QoS and is complete all the same
        # A Ctrl-C in the middle would leave a half-open bag that on_shutdown cannot close:
        # it is delivered once the bag is open.
        with signals_deferred():
            self.writer.open(self.topics, offered, self.custom_data)
            self.opened = True

    def _check_ready(self) -> None:
        if not self.opened and not self.missing_peers():
            self._open()
        super()._check_ready()

    def _on_message(self, k: int, data: bytes) -> None:
        # Kept until the next flush (the MCAP chunk is in memory until then anyway), then
        # written in one go with signals held back once, not once per message.
        self.pending.append((k, data))

    def _write(self, k: int, data: bytes) -> None:
        if self.topics[k].stamped:
            sec, nanosec = struct.unpack_from('<iI', data, 4)
            stamp_ns = sec * 1_000_000_000 + nanosec
            self.last_stamp_ns = max(self.last_stamp_ns, stamp_ns)
        else:
            stamp_ns = self.last_stamp_ns
        self.writer.write(k, stamp_ns, data)

    def _flush(self) -> None:
        if self.opened:
            with signals_deferred():    # never a half-written record
                self._write_pending()
                self.writer.flush()

    def _write_pending(self) -> None:
        for k, data in self.pending:
            self._write(k, data)
        self.pending.clear()

    def _check_end(self) -> None:
        if self.steps_in_run() is None:
            return
        now = time.monotonic()
        if self.ended_at is None:
            self.ended_at = now
        elif now - self.ended_at > QUIET_AFTER_END_S:
            self.finished = True

    def on_shutdown(self) -> None:
        if not self.opened:
            self._open()
        with signals_deferred():
            self._write_pending()
            self.writer.close()


def main(args=None) -> None:
    """Console entry point ``recorder_node``."""
    sys.exit(run_nodes([RecorderNode], args=args))


if __name__ == '__main__':
    main()
