"""Trace parts of the nodes of other hosts, carried to the host that owns the run, over DDS.

In a run spread over several machines (``run_formation.py --nodes``) each node writes its
part of the trace on its own host. When the run is over, the launcher of every other host
sends its parts, and the launcher of the simulator's host receives them before it merges the
trace and writes the summary, so that its files are those of a run on one host.

    python -m quav_sim.ros.part_transfer send RUN_ID SENDER DIR PATIENCE_S PART [PART ...]
    python -m quav_sim.ros.part_transfer receive RUN_ID DIR PATIENCE_S PART [PART ...]

Topic ``/quav_sim/trace_parts`` (``std_msgs/msg/UInt8MultiArray``, reliable, transient local:
a sender waits for the receiver, then sends in acknowledged batches): each message carries up to
CHUNK_BYTES of one file, described by the JSON label of
its one dimension (``{"run", "sender", "file", "offset", "size"}``), and each sender ends with
a manifest (``{"run", "sender", "done": {file: size}}``). The receiver acknowledges a complete
sender on ``/quav_sim/trace_parts_received`` (``std_msgs/msg/String`` 'RUN_ID SENDER',
latched); the sender exits on it, or gives up after PATIENCE_S without progress. The
receiver prints, as JSON, the parts it did not get; it gives up after PATIENCE_S without a
new message.

Either one that is stuck (one call of the middleware not back for PATIENCE_S + STUCK_S)
prints every thread's stack to stderr and exits with 1 (a watchdog thread of
``faulthandler``: it works while the main thread is inside a C call that ignores signals).
"""

import faulthandler
import json
import os
import sys
import time

PARTS = '/quav_sim/trace_parts'
RECEIVED = '/quav_sim/trace_parts_received'
# A message fits one Ethernet frame: a 60 kB message is some 40 IP fragments, all lost with
# any one of them (seen here: through a tc tbf cap they never all arrived).
CHUNK_BYTES = 1200
BATCH = 50        # messages (60 kB) sent before waiting for the receiver to have them: a
                  # window that fits the queue of a slow link (tc tbf drops beyond it)
SEND_ACK_WAIT_S = 30.0        # a sender gives up after this long without any progress [s]
STUCK_S = 30.0                # one call not back this long after the patience: stuck [s]


def watch(patience_s: float) -> None:
    """(Re)arm the watchdog: the process prints its stacks and exits with 1 unless it
    calls this again within ``patience_s + STUCK_S``."""
    faulthandler.dump_traceback_later(patience_s + STUCK_S, exit=True)


def _qos():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    # Transient local: a reader that matches the writer after the writer matched it (and
    # sent) still gets the samples of the batch in flight (volatile, it skipped them: seen).
    parts = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2 * BATCH,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
    # The receiver keeps all: a keep-last reader acknowledges a sample as it stores it and
    # overwrites it if the application is slower than the link (seen: 999 of 1221 taken).
    parts_in = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    ack = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return parts, parts_in, ack


def part_files(directory: str, parts: list[str]) -> list[str]:
    """The files (relative to ``directory``) of the trace parts ``parts`` that exist."""
    out = []
    for part in parts:
        root = os.path.join(directory, part)
        if os.path.isdir(root):
            out += [f'{part}/{name}' for name in sorted(os.listdir(root))
                    if not name.endswith('.partial')]
    return out


def chunk_message(header: dict, data: bytes):
    """A UInt8MultiArray carrying ``data`` under the JSON ``header``."""
    from std_msgs.msg import MultiArrayDimension, UInt8MultiArray
    msg = UInt8MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=json.dumps(header, separators=(',', ':')),
                                          size=len(data), stride=len(data))]
    msg.data = data
    return msg


def messages(run_id: str, sender: str, directory: str, parts: list[str]):
    """The (header, bytes) of every message that sends ``parts``, the manifest last."""
    sizes = {}
    for rel in part_files(directory, parts):
        with open(os.path.join(directory, rel), 'rb') as stream:
            data = stream.read()
        sizes[rel] = len(data)
        for offset in range(0, max(len(data), 1), CHUNK_BYTES):
            yield ({'run': run_id, 'sender': sender, 'file': rel, 'offset': offset,
                    'size': len(data)}, data[offset:offset + CHUNK_BYTES])
    yield {'run': run_id, 'sender': sender, 'done': sizes}, b''


def send(run_id: str, sender: str, directory: str, parts: list[str],
         ack_wait_s: float = SEND_ACK_WAIT_S) -> int:
    """Send the files of ``parts`` to the receiver, BATCH messages at a time, each batch
    acknowledged by DDS before the next; 0 once the receiver confirmed the whole, 1 when it
    did not appear or stopped taking messages for ``ack_wait_s``."""
    import rclpy
    from rclpy.duration import Duration
    from std_msgs.msg import String, UInt8MultiArray
    parts_qos, _, ack_qos = _qos()
    watch(ack_wait_s)
    rclpy.init()
    node = rclpy.create_node('trace_part_sender')
    acked = []

    def on_ack(msg) -> None:
        if msg.data == f'{run_id} {sender}':
            acked.append(True)

    def until(condition) -> bool:
        deadline = time.monotonic() + ack_wait_s
        while not condition():
            if time.monotonic() > deadline:
                return False
            watch(ack_wait_s)
            rclpy.spin_once(node, timeout_sec=0.02)
        return True
    try:
        pub = node.create_publisher(UInt8MultiArray, PARTS, parts_qos)
        node.create_subscription(String, RECEIVED, on_ack, ack_qos)
        if not until(lambda: pub.get_subscription_count() > 0):
            return 1
        for count, (header, data) in enumerate(messages(run_id, sender, directory, parts), 1):
            pub.publish(chunk_message(header, data))
            if count % BATCH == 0 and not until(
                    lambda: pub.wait_for_all_acked(Duration(seconds=0.1))):
                return 1
        return 0 if until(lambda: bool(acked)) else 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


class Receiver:
    """Writes the chunks of one run into ``directory``; knows when a sender is complete."""

    def __init__(self, run_id: str, directory: str):
        self.run_id = run_id
        self.directory = directory
        self.received: dict[str, int] = {}       # bytes written per file
        self.manifests: dict[str, dict[str, int]] = {}

    def take(self, header: dict, data: bytes) -> bool:
        """Store one message; False when it is not of this run or names a file outside."""
        if header.get('run') != self.run_id:
            return False
        if 'done' in header:
            self.manifests[header['sender']] = header['done']
            return True
        rel = os.path.normpath(header['file'])
        if rel.startswith('..') or os.path.isabs(rel):
            return False
        path = os.path.join(self.directory, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, 'r+b' if os.path.exists(path) else 'wb') as stream:
            stream.seek(int(header['offset']))
            stream.write(data)
        self.received[rel] = self.received.get(rel, 0) + len(data)
        return True

    def complete_senders(self) -> list[str]:
        """Senders whose every file arrived whole."""
        return [s for s, files in self.manifests.items()
                if all(self.received.get(os.path.normpath(f), 0) >= size
                       for f, size in files.items())]

    def parts_of(self, senders: list[str]) -> set[str]:
        """The trace parts (directories) those senders sent."""
        return {f.split('/')[0] for s in senders for f in self.manifests[s]}


def receive(run_id: str, directory: str, parts: list[str], patience_s: float) -> list[str]:
    """Receive ``parts`` into ``directory``; return those that did not arrive."""
    import rclpy
    from rclpy.duration import Duration
    from std_msgs.msg import String, UInt8MultiArray
    _, parts_qos, ack_qos = _qos()
    watch(patience_s)
    rclpy.init()
    node = rclpy.create_node('trace_part_receiver')
    receiver = Receiver(run_id, directory)
    heard = [time.monotonic()]

    def on_chunk(msg) -> None:
        try:
            header = json.loads(msg.layout.dim[0].label)
        except (IndexError, ValueError):
            return
        if not isinstance(header, dict):
            return
        if receiver.take(header, bytes(msg.data)):
            heard[0] = time.monotonic()
    try:
        node.create_subscription(UInt8MultiArray, PARTS, on_chunk, parts_qos)
        ack = node.create_publisher(String, RECEIVED, ack_qos)
        acked: set[str] = set()
        wanted = set(parts)
        while time.monotonic() - heard[0] < patience_s:
            watch(patience_s)
            rclpy.spin_once(node, timeout_sec=0.05)
            for sender in receiver.complete_senders():
                if sender not in acked:
                    ack.publish(String(data=f'{run_id} {sender}'))
                    acked.add(sender)
            if wanted <= receiver.parts_of(sorted(acked)):
                break
        watch(patience_s)       # also over the clean-up below
        ack.wait_for_all_acked(Duration(seconds=2.0))
        return sorted(wanted - receiver.parts_of(sorted(acked)))
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) >= 6 and argv[0] == 'send':
        return send(argv[1], argv[2], argv[3], argv[5:], float(argv[4]))
    if len(argv) >= 5 and argv[0] == 'receive':
        missing = receive(argv[1], argv[2], argv[4:], float(argv[3]))
        print(json.dumps(missing))
        return 0
    sys.stderr.write(__doc__.split('\n\n')[2] + '\n')
    return 2


if __name__ == '__main__':
    sys.exit(main())
