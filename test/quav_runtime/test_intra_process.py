"""The intra-process hand-off with real rclpy nodes in this process (two DDS participants: this
process's nodes and an 'outside' one), on an isolated domain."""

import time

import pytest
import rclpy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from quav_msgs_py.qos import CONTROL_QOS
from quav_runtime.intra_process import IntraProcess
from ros.conftest import free_domain

pytestmark = pytest.mark.ros


def sample(step: int, value: float = 0.0) -> bytes:
    msg = JointState()
    msg.header.stamp.nanosec = step * 1_000_000
    msg.position = [value]
    return serialize_message(msg)


def wait_until(condition, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, 'timed out'
        time.sleep(0.02)


def take_all(subscription) -> list:
    taken = []
    while (got := subscription.handle.take_message(JointState, True)) is not None:
        taken.append(got)
    return taken


@pytest.fixture
def contexts():
    domain = free_domain()
    inside, outside = rclpy.Context(), rclpy.Context()
    rclpy.init(context=inside, domain_id=domain)
    rclpy.init(context=outside, domain_id=domain)
    yield inside, outside
    rclpy.shutdown(context=inside)
    rclpy.shutdown(context=outside)


def test_local_samples_skip_dds_until_an_outside_reader_matches(contexts):
    inside, outside = contexts
    writer_node = rclpy.create_node('writer', context=inside)
    reader_node = rclpy.create_node('reader', context=inside)
    bus = IntraProcess()
    got = []
    publisher = bus.publisher(writer_node, writer_node.create_publisher(
        JointState, '/t', CONTROL_QOS), '/t')
    subscription = reader_node.create_subscription(
        JointState, '/t', lambda data, info: got.append((data, info)), CONTROL_QOS, raw=True)
    bus.subscription(reader_node, subscription, '/t')
    readers = bus.link([writer_node, reader_node])
    assert readers[id(subscription)].mode == 'local'
    wait_until(lambda: publisher.get_subscription_count() == 1)   # the local reader itself

    for k in range(3):
        publisher.publish(sample(k))
    assert bus.run_urgent(10**9) == 3
    assert [info['publication_sequence_number'] for _, info in got] == [1, 2, 3]
    assert [data for data, _ in got] == [sample(k) for k in range(3)]
    assert bus.counts['dds_skipped'] == 3 and publisher.dds_published == 0
    time.sleep(0.2)
    assert take_all(subscription) == []                    # nothing went on DDS

    # An outside reader matches: the next samples go on DDS, which carries them to the local
    # reader too, renumbered to the node's count (DDS numbered them 1 and 2).
    outside_node = rclpy.create_node('outside', context=outside)
    outside_sub = outside_node.create_subscription(JointState, '/t', lambda data: None,
                                                   CONTROL_QOS, raw=True)
    wait_until(lambda: publisher.get_subscription_count() == 2)
    for k in range(3, 5):
        publisher.publish(sample(k))
    assert bus.run_urgent(10**9) == 0 and len(got) == 3
    assert bus.counts['dds_skipped'] == 3 and publisher.dds_published == 2
    heard = []
    wait_until(lambda: heard.extend(take_all(outside_sub)) or len(heard) == 2)
    assert [data for data, _ in heard] == [sample(3), sample(4)]
    reader = readers[id(subscription)]
    local = []
    wait_until(lambda: local.extend(take_all(subscription)) or len(local) == 2)
    assert [data for data, _ in local] == [sample(3), sample(4)]
    assert [info['publication_sequence_number'] for _, info in local] == [1, 2]
    assert [reader.renumber(data, info)['publication_sequence_number']
            for data, info in local] == [4, 5]
    assert reader.renumbered == {}

    # Another writer on the topic, outside: its samples keep their numbers (the checks see
    # them), even one under the DDS number of a local sample.
    foreign = outside_node.create_publisher(JointState, '/t', CONTROL_QOS)
    wait_until(lambda: foreign.get_subscription_count() == 2)
    publisher.publish(sample(5))          # DDS number 3, the node's 6
    for k in range(3, 6):
        foreign.publish(sample(k, value=1.0))
    seen = []
    wait_until(lambda: seen.extend(take_all(subscription)) or len(seen) == 4)
    numbers = sorted((info['publication_sequence_number'],
                      reader.renumber(data, info)['publication_sequence_number'])
                     for data, info in seen)
    assert numbers == [(1, 1), (2, 2), (3, 3), (3, 6)]


def test_a_remote_topic_read_by_two_nodes_is_taken_once_for_both(contexts):
    inside, outside = contexts
    controller = rclpy.create_node('controller', context=inside)
    detector = rclpy.create_node('detector', context=inside)
    detector.off_critical_path = True
    bus = IntraProcess()
    subs = {}
    for node in (detector, controller):               # the order they are built in
        subs[node.get_name()] = node.create_subscription(JointState, '/s', lambda data: None,
                                                         CONTROL_QOS, raw=True)
        bus.subscription(node, subs[node.get_name()], '/s')
    readers = bus.link([controller, detector])
    primary, secondary = readers[id(subs['controller'])], readers[id(subs['detector'])]
    # The node on the critical path takes; the detector's deliveries are deferred.
    assert (primary.mode, secondary.mode) == ('primary', 'secondary')
    assert primary.secondaries == [secondary] and secondary.deferred and not primary.deferred
    bus.enqueue(secondary, b'x', {})
    bus.enqueue(primary, b'y', {})
    assert len(bus.urgent) == 1 and len(bus.deferred) == 1
    bus.forget([controller, detector])
    assert bus.readers == [] and not bus.urgent and not bus.deferred
