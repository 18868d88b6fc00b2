"""Intra-process hand-off: the nodes of one process exchange messages without DDS.

As rclcpp's intra-process communication does, and on top of it what a process of several
subscribers of one remote topic needs:

- A *hand-off publisher* (``LockstepNode.create_handoff_publisher``) whose writer has no
  matched reader outside its process gives every sample to the subscriptions of the same topic
  in the process (``LockstepNode.create_handoff_subscription``) through the spin loop's queue,
  in order, with the sequence number its DDS writer would have given it, and leaves DDS out. As
  soon as a reader outside matches (the recorder, another process, ``ros2 topic echo``), the
  next sample goes on DDS, with the same message and QoS, and DDS carries it to the process's
  own readers too (their subscriptions stay on DDS: a second path for the same sample would
  only add work, and any other writer's samples on the topic still reach the nodes' checks).
  Samples on DDS after some that were not carry DDS sequence numbers behind the node's count:
  the process's own readers get them renumbered (recognised by number and bytes).
- A process whose nodes subscribe to a topic written elsewhere takes each sample for all of
  them once: the first subscription on the critical path (a controller's) takes it from DDS and
  the others (the detector beside it) get the same sample from the queue. Their own DDS readers
  stay (the graph, the matching the simulator waits for, ``ros2 node info``); rclpy has no way
  to stop DDS delivering to them, so their copies are taken off the critical path and dropped.

Deliveries to nodes off the critical path (``off_critical_path``: detectors, the recorder) are
*deferred*: the spin loop runs them only when nothing on the critical path is waiting.
"""

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
import time

from rclpy.qos import DurabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.subscription import Subscription

# Renumbered samples on DDS still expected per local reader (the oldest are forgotten).
MAX_RENUMBERED = 4000


def info_callback(subscription: Subscription) -> Callable[[object, dict], None]:
    """The subscription's callback as ``callback(msg, info)``, whether it takes the info or
    not."""
    callback = subscription.callback
    if subscription._callback_type == Subscription.CallbackType.WithMessageInfo:
        return callback
    return lambda msg, info: callback(msg)


@dataclass(eq=False)
class LocalReader:
    """A hand-off subscription: its rclpy subscription and how its callback takes samples."""

    node: object
    subscription: Subscription
    topic: str
    deferred: bool = False      # its node is off the critical path (set by IntraProcess.link)
    # 'plain' (DDS only), 'local' (a local writer: the queue while it skips DDS, else DDS),
    # 'primary' (takes from DDS for the process), 'secondary' (gets the primary's samples; its
    # DDS copies are dropped)
    mode: str = 'plain'
    secondaries: list['LocalReader'] = field(default_factory=list)
    # DDS sequence number -> (the node's sequence number, bytes) of a local writer's samples
    # that went on DDS after some that did not
    renumbered: dict[int, tuple[int, bytes]] = field(default_factory=dict)
    # call(msg, info): the subscription's callback, with the info if it takes one
    call: Callable[[object, dict], None] = field(init=False, repr=False)

    def __post_init__(self):
        self.call = info_callback(self.subscription)

    def adapt(self, data: bytes | None, msg) -> object:
        """The sample as this subscription takes it (serialized when raw)."""
        if self.subscription.raw:
            return data if data is not None else serialize_message(msg)
        return msg if msg is not None else deserialize_message(data, self.subscription.msg_type)

    def expect_renumbered(self, dds_sequence: int, sequence: int, data: bytes) -> None:
        if len(self.renumbered) >= MAX_RENUMBERED:
            del self.renumbered[next(iter(self.renumbered))]
        self.renumbered[dds_sequence] = (sequence, data)

    def renumber(self, data, info):
        """``info`` of a DDS sample, with the node's sequence number when it is a local
        writer's sample that DDS numbered differently (else unchanged)."""
        if not isinstance(info, dict):
            return info
        expected = self.renumbered.get(info.get('publication_sequence_number'))
        if expected is None:
            return info
        sequence, payload = expected
        if (data if isinstance(data, bytes) else serialize_message(data)) != payload:
            return info                   # another writer's sample under that number
        del self.renumbered[info['publication_sequence_number']]
        return dict(info, publication_sequence_number=sequence)


class HandOffPublisher:
    """An rclpy publisher whose samples reach the process's own subscriptions in process."""

    def __init__(self, bus: 'IntraProcess', publisher, topic: str):
        self.bus = bus
        self.publisher = publisher
        self.topic = topic
        self.readers: list[LocalReader] = []     # set by IntraProcess.link
        self.raw_readers = False                 # one of them takes serialized samples
        self.published = 0                       # samples (the sequence number a node sees)
        self.dds_published = 0                   # of them on DDS

    def publish(self, msg) -> None:
        """Publish ``msg`` (a message or its serialized bytes)."""
        self.published += 1
        # The process's own readers are matched with this writer too: DDS is needed only for
        # readers beyond them, and then carries the sample to them as well.
        if not self.readers or self.publisher.get_subscription_count() > len(self.readers):
            self.dds_published += 1
            if self.dds_published != self.published and self.readers:
                data = msg if isinstance(msg, bytes) else serialize_message(msg)
                for reader in self.readers:
                    reader.expect_renumbered(self.dds_published, self.published, data)
            self.publisher.publish(msg)
            return
        if isinstance(msg, bytes):
            data, obj = msg, None
        else:
            data = serialize_message(msg) if self.raw_readers else None   # once for all
            obj = msg
        info = {'publication_sequence_number': self.published}
        for reader in self.readers:
            self.bus.enqueue(reader, reader.adapt(data, obj), info)
        self.bus.counts['dds_skipped'] += 1

    def get_subscription_count(self) -> int:
        return self.publisher.get_subscription_count()


class IntraProcess:
    """The hand-off registry and queues of one process."""

    def __init__(self):
        self.publishers: list[tuple[object, HandOffPublisher]] = []
        self.readers: list[LocalReader] = []
        self.hosted: list = []            # the nodes spun in this process (set by link)
        self.urgent: deque = deque()
        self.deferred: deque = deque()
        self.counts = {'handed_off': 0, 'dds_skipped': 0, 'dds_renumbered': 0,
                       'dds_duplicates_dropped': 0}

    def publisher(self, node, publisher, topic: str) -> HandOffPublisher:
        wrapped = HandOffPublisher(self, publisher, topic)
        self.publishers.append((node, wrapped))
        return wrapped

    def subscription(self, node, subscription: Subscription, topic: str) -> None:
        self.readers.append(LocalReader(node, subscription, topic))

    def link(self, nodes) -> dict[int, LocalReader]:
        """Decide how each hand-off subscription of ``nodes`` gets its samples; return the
        readers by ``id`` of their subscription."""
        self.hosted = list(nodes)
        hosted = {id(n) for n in nodes}
        readers = [r for r in self.readers if id(r.node) in hosted]
        for r in readers:
            r.deferred = bool(getattr(r.node, 'off_critical_path', False))
        by_topic: dict[str, list[LocalReader]] = {}
        for r in readers:
            by_topic.setdefault(r.topic, []).append(r)
        for node, pub in self.publishers:
            if id(node) in hosted:
                pub.readers = list(by_topic.get(pub.topic, ()))
                pub.raw_readers = any(r.subscription.raw for r in pub.readers)
        local_topics = {pub.topic for node, pub in self.publishers if id(node) in hosted}
        for topic, group in by_topic.items():
            if topic in local_topics:
                for r in group:
                    r.mode = 'local'
                continue
            volatile = all(r.subscription.qos_profile.durability == DurabilityPolicy.VOLATILE
                           for r in group)
            if len(group) < 2 or not volatile:
                continue
            # The first subscription on the critical path takes for the process.
            primary = min(group, key=lambda r: r.deferred)
            primary.mode = 'primary'
            primary.secondaries = [r for r in group if r is not primary]
            for r in primary.secondaries:
                r.mode = 'secondary'
        return {id(r.subscription): r for r in readers}

    def forget(self, nodes) -> None:
        """Drop the registrations of ``nodes`` (they are being destroyed)."""
        hosted = {id(n) for n in nodes}
        self.hosted = [n for n in self.hosted if id(n) not in hosted]
        self.publishers = [(n, p) for n, p in self.publishers if id(n) not in hosted]
        self.readers = [r for r in self.readers if id(r.node) not in hosted]
        self.urgent.clear()
        self.deferred.clear()

    def enqueue(self, reader: LocalReader, msg, info) -> None:
        (self.deferred if reader.deferred else self.urgent).append((reader, msg, info))

    def run_urgent(self, budget_ns: int) -> int:
        """Deliver urgent samples (and those they cause) for up to ``budget_ns``; return how
        many."""
        return self._run(self.urgent, budget_ns, lambda: False)

    def run_deferred(self, budget_ns: int) -> int:
        """Deliver deferred samples until an urgent one waits or ``budget_ns`` is spent."""
        return self._run(self.deferred, budget_ns, lambda: bool(self.urgent))

    def _run(self, queue: deque, budget_ns: int, interrupted: Callable[[], bool]) -> int:
        done = 0
        deadline = time.perf_counter_ns() + budget_ns
        while queue and not interrupted():
            reader, msg, info = queue.popleft()
            reader.call(msg, info)
            done += 1
            if done % 16 == 0 and time.perf_counter_ns() > deadline:
                break
        self.counts['handed_off'] += done
        return done


_PROCESS = IntraProcess()


def process_bus() -> IntraProcess:
    """The hand-off registry of this process."""
    return _PROCESS
