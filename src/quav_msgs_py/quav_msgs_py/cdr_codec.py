"""Direct CDR encoding and decoding of the control-loop messages, between bytes and numpy.

rclpy turns a received sample into a tree of Python message objects (``Odometry`` and its six
nested messages, two numpy covariance arrays) and back again when publishing: about 100 us a
message here, ten times the cost of the DDS write itself. The control loop publishes and takes
its samples serialized (``publish(bytes)``, ``raw=True`` subscriptions) and these codecs read
and write the few fields it uses at their CDR offsets. The samples are the very same standard
messages on the wire: ``ros2 topic echo`` and the recorder see no difference, and
test_cdr_codec checks every encoder byte for byte against ``rclpy.serialization``.

CDR here is XCDR1 little endian as rmw_fastrtps writes it: a 4-byte encapsulation header
(``00 01 00 00``), then every primitive aligned to its own size from the end of that header;
a string is a uint32 length (with the NUL) and its bytes; a sequence a uint32 count and its
elements.
"""

import struct

import numpy as np

ENCAPSULATION_LE = b'\x00\x01\x00\x00'
HEADER_SIZE = 4
_STAMP = struct.Struct('<iI')
_UINT32 = struct.Struct('<I')

ODOMETRY_DOUBLES = 85      # pose (7) + covariance (36) + twist (6) + covariance (36)
ODOM_POSITION = slice(0, 3)
ODOM_ORIENTATION = slice(3, 7)
ODOM_LINEAR = slice(43, 46)
ODOM_ANGULAR = slice(46, 49)
WRENCH_DOUBLES = 6         # force (3), torque (3)


class CdrError(ValueError):
    """A sample that is not a well-formed little-endian CDR message of the expected type."""


def _align(offset: int, size: int) -> int:
    """``offset`` (from the end of the encapsulation header) rounded up to ``size``."""
    return (offset + size - 1) // size * size


def _string(text: str) -> bytes:
    raw = text.encode('utf-8') + b'\x00'
    return _UINT32.pack(len(raw)) + raw


def stamp_ns_of(data: bytes) -> int:
    """The ``header.stamp`` of a serialized stamped message, in nanoseconds."""
    if len(data) < HEADER_SIZE + 8 or data[:2] != ENCAPSULATION_LE[:2]:
        raise CdrError('not a little-endian CDR sample with a header')
    sec, nanosec = _STAMP.unpack_from(data, HEADER_SIZE)
    return sec * 1_000_000_000 + nanosec


def _skip_string(data: bytes, offset: int) -> int:
    """Offset (from the payload start) just past the string at ``offset``."""
    offset = _align(offset, 4)
    if HEADER_SIZE + offset + 4 > len(data):
        raise CdrError('truncated string')
    (length,) = _UINT32.unpack_from(data, HEADER_SIZE + offset)
    end = offset + 4 + length
    if HEADER_SIZE + end > len(data):
        raise CdrError('truncated string')
    return end


class _Encoder:
    """A fixed-layout sample: a prefix (header with strings) and a block of doubles.

    ``encode`` writes the stamp and the doubles into one reused buffer and returns its bytes.
    """

    def __init__(self, prefix: bytes, doubles: int, suffix: bytes = b''):
        self._start = _align(len(prefix) - HEADER_SIZE, 8) + HEADER_SIZE
        self._buf = bytearray(prefix + bytes(self._start - len(prefix)) + bytes(8 * doubles)
                              + suffix)
        self.values = np.frombuffer(self._buf, dtype='<f8', count=doubles, offset=self._start)

    def encode(self, stamp_ns: int) -> bytes:
        """The sample with ``stamp_ns`` and the current ``values``."""
        _STAMP.pack_into(self._buf, HEADER_SIZE, *divmod(stamp_ns, 1_000_000_000))
        return bytes(self._buf)


def _header_prefix(frame_id: str) -> bytes:
    return ENCAPSULATION_LE + _STAMP.pack(0, 0) + _string(frame_id)


class OdometryEncoder(_Encoder):
    """``nav_msgs/Odometry`` with fixed frame ids; set the slices of ``values``
    (ODOM_POSITION, ODOM_ORIENTATION, ODOM_LINEAR, ODOM_ANGULAR), then ``encode``."""

    def __init__(self, frame_id: str, child_frame_id: str):
        prefix = _header_prefix(frame_id)
        prefix += bytes(_align(len(prefix) - HEADER_SIZE, 4) + HEADER_SIZE - len(prefix))
        super().__init__(prefix + _string(child_frame_id), ODOMETRY_DOUBLES)


class _LayoutMemo:
    """The offsets of the sample layouts seen, by sample length.

    A layout is fixed by the bytes before the first block of doubles (the frame ids, joint
    names and the first sequence count: everything but the stamp) and by the later count
    fields; a sample of the same length whose bytes there are equal has its doubles at the
    same offsets, so the strings need not be walked again.
    """

    def __init__(self, per_length: int = 16):
        self._by_length: dict[int, list[tuple]] = {}
        self._per_length = per_length

    def find(self, data: bytes):
        """The remembered offsets of ``data``'s layout, or None."""
        for head_end, head, counts, offsets in self._by_length.get(len(data), ()):
            if data[12:head_end] == head and all(data[at:at + 4] == count_bytes
                                                 for at, count_bytes in counts):
                return offsets
        return None

    def remember(self, data: bytes, head_end: int, count_at: tuple, offsets) -> None:
        """Remember the layout of a sample just parsed in full."""
        if len(self._by_length) > 64:       # a stream of ever-new layouts: start afresh
            self._by_length.clear()
        same_length = self._by_length.setdefault(len(data), [])
        if len(same_length) >= self._per_length:
            same_length.clear()
        same_length.append((head_end, data[12:head_end],
                            tuple((at, data[at:at + 4]) for at in count_at), offsets))


_ODOMETRY_LAYOUTS = _LayoutMemo()
_WRENCH_LAYOUTS = _LayoutMemo()
_JOINT_STATE_LAYOUTS = _LayoutMemo()


def odometry_doubles_at(data: bytes) -> tuple[int, int]:
    """(stamp [ns], byte offset in ``data`` of the 85 doubles) of a serialized Odometry."""
    stamp_ns = stamp_ns_of(data)
    start = _ODOMETRY_LAYOUTS.find(data)
    if start is None:
        offset = _skip_string(data, 8)          # header.frame_id
        offset = _skip_string(data, offset)     # child_frame_id
        start = HEADER_SIZE + _align(offset, 8)
        if start + 8 * ODOMETRY_DOUBLES > len(data):
            raise CdrError(f'truncated sample: {ODOMETRY_DOUBLES} doubles expected')
        _ODOMETRY_LAYOUTS.remember(data, start, (), start)
    return stamp_ns, start


def decode_odometry(data: bytes) -> tuple[int, np.ndarray]:
    """(stamp [ns], the 85 doubles of pose, covariance, twist, covariance) of an Odometry."""
    stamp_ns, start = odometry_doubles_at(data)
    return stamp_ns, np.frombuffer(data, dtype='<f8', count=ODOMETRY_DOUBLES, offset=start)


class WrenchEncoder(_Encoder):
    """``geometry_msgs/WrenchStamped``: ``values`` = [force xyz, torque xyz]."""

    def __init__(self, frame_id: str):
        super().__init__(_header_prefix(frame_id), WRENCH_DOUBLES)


def wrench_doubles_at(data: bytes) -> tuple[int, int]:
    """(stamp [ns], byte offset in ``data`` of force and torque) of a serialized WrenchStamped."""
    stamp_ns = stamp_ns_of(data)
    start = _WRENCH_LAYOUTS.find(data)
    if start is None:
        start = HEADER_SIZE + _align(_skip_string(data, 8), 8)
        if start + 8 * WRENCH_DOUBLES > len(data):
            raise CdrError(f'truncated sample: {WRENCH_DOUBLES} doubles expected')
        _WRENCH_LAYOUTS.remember(data, start, (), start)
    return stamp_ns, start


def decode_wrench(data: bytes) -> tuple[int, np.ndarray]:
    """(stamp [ns], [force xyz, torque xyz]) of a WrenchStamped."""
    stamp_ns, start = wrench_doubles_at(data)
    return stamp_ns, np.frombuffer(data, dtype='<f8', count=WRENCH_DOUBLES, offset=start)


def encode_clock(stamp_ns: int) -> bytes:
    """A serialized ``rosgraph_msgs/Clock`` of ``stamp_ns``."""
    return ENCAPSULATION_LE + _STAMP.pack(*divmod(stamp_ns, 1_000_000_000))


class PoseEncoder(_Encoder):
    """``geometry_msgs/PoseStamped``: ``values`` = [position xyz, orientation xyzw]."""

    def __init__(self, frame_id: str):
        super().__init__(_header_prefix(frame_id), 7)


class JointStateEncoder:
    """``sensor_msgs/JointState`` with fixed joint names and fixed lengths of position,
    velocity and effort (0 leaves a field empty); ``values`` holds them one after another."""

    def __init__(self, frame_id: str, joint_names: list[str], lengths: tuple[int, int, int]):
        buf = bytearray(_header_prefix(frame_id))
        buf += bytes(_align(len(buf) - HEADER_SIZE, 4) + HEADER_SIZE - len(buf))
        buf += _UINT32.pack(len(joint_names))
        for name in joint_names:
            buf += bytes(_align(len(buf) - HEADER_SIZE, 4) + HEADER_SIZE - len(buf))
            buf += _string(name)
        self._slices = []
        for count in lengths:
            buf += bytes(_align(len(buf) - HEADER_SIZE, 4) + HEADER_SIZE - len(buf))
            buf += _UINT32.pack(count)
            if count:
                buf += bytes(_align(len(buf) - HEADER_SIZE, 8) + HEADER_SIZE - len(buf))
            self._slices.append((len(buf), count))
            buf += bytes(8 * count)
        self._buf = buf
        self._views = [np.frombuffer(buf, dtype='<f8', count=n, offset=o) for o, n in self._slices]

    @property
    def position(self) -> np.ndarray:
        """Writable view of the position field."""
        return self._views[0]

    @property
    def velocity(self) -> np.ndarray:
        """Writable view of the velocity field."""
        return self._views[1]

    @property
    def effort(self) -> np.ndarray:
        """Writable view of the effort field."""
        return self._views[2]

    def encode(self, stamp_ns: int) -> bytes:
        """The sample with ``stamp_ns`` and the current field values."""
        _STAMP.pack_into(self._buf, HEADER_SIZE, *divmod(stamp_ns, 1_000_000_000))
        return bytes(self._buf)


def joint_state_doubles_at(data: bytes) -> tuple[int, tuple]:
    """(stamp [ns], ((offset, count) of position, velocity, effort)) of a serialized
    JointState: byte offsets in ``data`` (names skipped)."""
    stamp_ns = stamp_ns_of(data)
    fields = _JOINT_STATE_LAYOUTS.find(data)
    if fields is not None:
        return stamp_ns, fields
    offset = _align(_skip_string(data, 8), 4)
    if HEADER_SIZE + offset + 4 > len(data):
        raise CdrError('truncated JointState')
    (count,) = _UINT32.unpack_from(data, HEADER_SIZE + offset)
    offset += 4
    for _ in range(count):
        offset = _skip_string(data, offset)
    fields, count_at = [], []
    for _ in range(3):
        offset = _align(offset, 4)
        if HEADER_SIZE + offset + 4 > len(data):
            raise CdrError('truncated JointState')
        count_at.append(HEADER_SIZE + offset)
        (count,) = _UINT32.unpack_from(data, HEADER_SIZE + offset)
        offset += 4
        if count:
            offset = _align(offset, 8)
            if HEADER_SIZE + offset + 8 * count > len(data):
                raise CdrError(f'truncated sample: {count} doubles expected')
        fields.append((HEADER_SIZE + offset, count))
        offset += 8 * count
    fields = tuple(fields)
    # The head runs to the end of the position count; the later counts are checked apart.
    _JOINT_STATE_LAYOUTS.remember(data, count_at[0] + 4, tuple(count_at[1:]), fields)
    return stamp_ns, fields


def decode_joint_state(data: bytes) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """(stamp [ns], position, velocity, effort) of a JointState (names skipped)."""
    stamp_ns, fields = joint_state_doubles_at(data)
    return (stamp_ns, *(np.frombuffer(data, dtype='<f8', count=n, offset=at) if n
                        else np.empty(0) for at, n in fields))
