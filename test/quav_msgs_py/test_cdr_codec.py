"""The direct CDR codecs against rclpy's own serialization of the same standard messages."""

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from quav_msgs_py import cdr_codec as cdr
from quav_msgs_py.converters import (CommandWire, command_to_wrench, CONTROLLER_FIELDS,
                                     decode_command, decode_errors, decode_state, ErrorsWire,
                                     errors_to_joint_state, NamedValuesWire, odometry_fields,
                                     odometry_to_state, PoseWire, reference_to_pose,
                                     stamp_of_step, StateWire, state_to_odometry, time_of_ns)

RNG = np.random.default_rng(7)
FRAMES = ['', 'a', 'ab', 'abc', 'world', 'quav12/base_link', 'x' * 13]


def random_state() -> np.ndarray:
    x = RNG.normal(size=12)
    x[6:9] = RNG.uniform(-1.0, 1.0, 3)
    return x


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('child', FRAMES)
def test_odometry_encoder_is_read_back_by_rclpy(frame, child):
    enc = cdr.OdometryEncoder(frame, child)
    enc.values[:] = RNG.normal(size=cdr.ODOMETRY_DOUBLES)
    msg = deserialize_message(enc.encode(12_345_678_901), Odometry)
    assert (msg.header.frame_id, msg.child_frame_id) == (frame, child)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 345_678_901)
    back = serialize_message(msg)
    stamp, values = cdr.decode_odometry(back)
    assert stamp == 12_345_678_901
    np.testing.assert_array_equal(values, enc.values)
    assert list(msg.pose.covariance) == list(enc.values[7:43])


def test_state_wire_equals_the_message_converters():
    for agent in ('quav1', 'q', 'quav123'):
        x = random_state()
        quat, vel = odometry_fields(x[None])
        wire = StateWire(agent).encode(7_000_000, x, quat[0], vel[0])
        via_msg = state_to_odometry(agent, time_of_ns(7_000_000), x)
        assert deserialize_message(wire, Odometry) == via_msg
        stamp, state = decode_state(serialize_message(via_msg))
        assert stamp == 7_000_000
        np.testing.assert_allclose(state, odometry_to_state(via_msg), rtol=0, atol=1e-15)
        np.testing.assert_allclose(state, x, atol=1e-12)


def test_fleet_odometry_fields_match_the_single_state_form():
    states = np.array([random_state() for _ in range(6)])
    quat, vel = odometry_fields(states)
    for i, x in enumerate(states):
        q1, v1 = odometry_fields(x)
        np.testing.assert_allclose(quat[i], q1, rtol=0, atol=1e-15)
        np.testing.assert_allclose(vel[i], v1, rtol=0, atol=1e-14)


def test_command_wire_equals_the_message_converter():
    torque = RNG.normal(size=3)
    wire = CommandWire('quav2').encode(3_001_000_000, 13.5, torque)
    msg = command_to_wrench('quav2', stamp_of_step(3001, 0.001), 13.5, torque)
    assert deserialize_message(wire, WrenchStamped) == msg
    stamp, thrust, back = decode_command(serialize_message(msg))
    assert (stamp, thrust) == (3_001_000_000, 13.5)
    np.testing.assert_array_equal(back, torque)


def test_errors_wire_equals_the_message_converter():
    errors = RNG.normal(size=(5, 3))
    wire = ErrorsWire().encode(5_000_000, errors)
    msg = errors_to_joint_state(stamp_of_step(5, 0.001), errors)
    assert deserialize_message(wire, JointState) == msg
    stamp, back, left = decode_errors(serialize_message(msg))
    assert (stamp, left) == (5_000_000, False)
    np.testing.assert_array_equal(back, errors)


def test_errors_wire_carries_the_left_flag():
    """The roll joint's effort says the agent has left the formation, in both encoders."""
    errors = RNG.normal(size=(5, 3))
    wire = ErrorsWire().encode(7_000_000, errors, left=True)
    msg = errors_to_joint_state(stamp_of_step(7, 0.001), errors, left=True)
    assert deserialize_message(wire, JointState) == msg
    assert list(msg.effort[3:]) == [1.0, 0.0, 0.0]
    stamp, back, left = decode_errors(wire)
    assert (stamp, left) == (7_000_000, True)
    np.testing.assert_array_equal(back, errors)
    assert decode_errors(ErrorsWire().encode(7_000_000, errors))[2] is False


def test_named_values_and_pose_wires():
    values = RNG.normal(size=len(CONTROLLER_FIELDS))
    msg = deserialize_message(NamedValuesWire(CONTROLLER_FIELDS).encode(10, values), JointState)
    assert msg.name == CONTROLLER_FIELDS and list(msg.position) == list(values)
    assert len(msg.velocity) == 0 and len(msg.effort) == 0
    for _ in range(20):
        pos, euler = RNG.normal(size=3), RNG.uniform(-3, 3, 3)
        got = deserialize_message(PoseWire().encode(10, pos, euler), PoseStamped)
        want = reference_to_pose(time_of_ns(10), pos, euler)
        assert got.header == want.header and got.pose.position == want.pose.position
        q, w = got.pose.orientation, want.pose.orientation
        np.testing.assert_allclose([q.x, q.y, q.z, q.w], [w.x, w.y, w.z, w.w], rtol=0,
                                   atol=1e-15)
    for stamp_ns in (0, 1, 999_999_999, 1_000_000_000, 61_234_567_890):
        clock = Clock(clock=time_of_ns(stamp_ns))
        assert cdr.encode_clock(stamp_ns) == bytes(serialize_message(clock))


@pytest.mark.parametrize('names', [[], ['a'], ['ab', 'abcd', 'abcdefg']])
@pytest.mark.parametrize('lengths', [(0, 0, 0), (3, 0, 2), (1, 1, 1)])
def test_joint_state_decoder_reads_any_layout(names, lengths):
    msg = JointState()
    msg.header.frame_id = 'f' * len(names)
    msg.name = names
    fields = [list(RNG.normal(size=n)) for n in lengths]
    msg.position, msg.velocity, msg.effort = fields
    _, *decoded = cdr.decode_joint_state(serialize_message(msg))
    for got, want in zip(decoded, fields):
        assert list(got) == want


@pytest.mark.parametrize('data', [b'', b'\x00\x01\x00\x00', b'\x00\x01\x00\x00' + bytes(9),
                                  b'\x00\x01\x00\x00' + bytes(8) + b'\xff\xff\x00\x00'])
def test_malformed_samples_raise_cdr_error(data):
    for decode in (cdr.decode_odometry, cdr.decode_wrench, cdr.decode_joint_state):
        with pytest.raises(cdr.CdrError):
            decode(data)


def test_a_short_formation_error_is_refused():
    msg = errors_to_joint_state(stamp_of_step(1, 0.001), np.zeros((5, 3)))
    msg.position = [0.0]
    with pytest.raises(cdr.CdrError):
        decode_errors(serialize_message(msg))


def test_remembered_layouts_never_misread_a_sample():
    """The decoders remember the offsets of each sample length's layout: samples of one
    length but other strings, names or field counts (memo misses) and of the same layout
    with new values (memo hits), in random order, all decode as rclpy reads them."""
    layouts = [('ab', ['x', 'yyy'], (2, 1, 0)), ('ab', ['x', 'yyy'], (1, 2, 0)),
               ('ba', ['xxx', 'y'], (2, 1, 0)), ('abcd', ['x'], (2, 1, 0)),
               ('', [], (3, 0, 0)), ('', [], (0, 3, 0)), ('', [], (0, 0, 3))]
    for _ in range(300):
        frame, names, lengths = layouts[RNG.integers(len(layouts))]
        msg = JointState()
        msg.header.frame_id, msg.name = frame, names
        msg.header.stamp.sec = int(RNG.integers(1000))
        fields = [list(RNG.normal(size=n)) for n in lengths]
        msg.position, msg.velocity, msg.effort = fields
        stamp, *decoded = cdr.decode_joint_state(serialize_message(msg))
        assert stamp == msg.header.stamp.sec * 1_000_000_000
        assert [list(d) for d in decoded] == fields
        odom = state_to_odometry(FRAMES[RNG.integers(len(FRAMES))], time_of_ns(5),
                                 random_state())
        odom.header.frame_id = FRAMES[RNG.integers(len(FRAMES))]
        _, values = cdr.decode_odometry(serialize_message(odom))
        assert values[0] == odom.pose.pose.position.x
        assert values[46] == odom.twist.twist.angular.x
        wrench = command_to_wrench(FRAMES[RNG.integers(len(FRAMES))], time_of_ns(5),
                                   float(RNG.normal()), RNG.normal(size=3))
        wrench.header.frame_id = FRAMES[RNG.integers(len(FRAMES))]
        _, thrust, torque = decode_command(serialize_message(wrench))
        assert thrust == wrench.wrench.force.z and torque[2] == wrench.wrench.torque.z
