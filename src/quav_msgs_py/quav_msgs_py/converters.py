"""Converters between the core's arrays and standard ROS 2 messages.

Every stamped message carries the sim time of its control step; ``stamp_of_step`` and
``step_of_stamp`` convert exactly through integer nanoseconds so that every node agrees on the
step index, and nodes then use ``t = k * period`` as the engine does.

Field meanings (also in the README's topic table):

- ``nav_msgs/Odometry`` state: pose in ``world`` (ENU), orientation ``quat_xyzw`` of the ZYX
  Euler angles; twist in the body frame ``<agent>/base_link`` (FLU), as nav_msgs specifies:
  linear = R^T v_world [m/s], angular = body rates [rad/s].
- ``geometry_msgs/WrenchStamped`` command: force = [0, 0, T] [N; body], torque = M [N m; body].
- ``sensor_msgs/JointState`` formation error: one "joint" per degree of freedom
  ``x y z roll pitch yaw``; position = e1 [m] and e3 [rad], velocity = e1' [m/s] and e3'
  [rad/s], effort = e1'' [m/s^2] for x y z; the roll joint's effort is 1 once the agent has
  left the formation (lost: it flies on three rotors) and 0 before, pitch and yaw efforts 0.

The nodes publish and take the control-loop and telemetry messages serialized: the ``*Wire``
encoders and ``decode_*`` functions below give the same messages through
``quav_msgs_py.cdr_codec`` without building message objects; the message-object converters
above say what each field holds and serve tests and tools.
"""

import math
import struct

import numpy as np

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from quav_msgs_py import cdr_codec as cdr
from quav_msgs_py.names import body_frame, WORLD_FRAME
from quav_core.rigid_body import (euler_to_quat_xyzw, odometry_fields, quat_xyzw_to_euler,
                                  rotation_matrix)
from quav_core.state_layout import EULER, OMEGA, POS, STATE_SIZE, VEL

ERROR_JOINTS = ['x', 'y', 'z', 'roll', 'pitch', 'yaw']
RESIDUAL_FIELDS = ['r_vx', 'r_vy', 'r_vz', 'r_wx', 'r_wy', 'r_wz', 'norm', 'threshold',
                   'exceeded']
CONTROLLER_FIELDS = ['xi_x', 'xi_y', 'xi_z', 'zeta_x', 'zeta_y', 'zeta_z', 'roll_ref',
                     'pitch_ref', 'yaw_ref', 'e1_x', 'e1_y', 'e1_z', 'e3_roll', 'e3_pitch',
                     'e3_yaw', 'thrust', 'torque_x', 'torque_y', 'torque_z']


def network_fields(neighbours: list[str]) -> list[str]:
    """The controller telemetry's network values after CONTROLLER_FIELDS, per neighbour in
    order: ``age_<nbr>`` [steps; NaN when none used], ``missed_<nbr>`` (samples lost so far),
    ``stale_<nbr>`` (steps without fresh data so far)."""
    return [f'{kind}_{nbr}' for nbr in neighbours for kind in ('age', 'missed', 'stale')]


FAULT_FIELDS = ['k1_thrust', 'k2_roll_torque', 'k3_pitch_torque', 'k4_yaw_torque']


def period_ns(period_s: float) -> int:
    """Control period in whole nanoseconds."""
    return int(round(period_s * 1e9))


def stamp_of_step(step: int, period_s: float) -> Time:
    """Sim time of control step ``step``, exact in nanoseconds."""
    ns = step * period_ns(period_s)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def time_of_ns(stamp_ns: int) -> Time:
    """``builtin_interfaces/Time`` of ``stamp_ns`` [ns]."""
    return Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)


def step_of_stamp(stamp: Time, period_s: float) -> int:
    """Control step whose sim time is ``stamp``."""
    return step_of_ns(stamp.sec * 1_000_000_000 + stamp.nanosec, period_s)


def step_of_ns(stamp_ns: int, period_s: float) -> int:
    """Control step whose sim time is ``stamp_ns`` [ns]."""
    return int(round(stamp_ns / period_ns(period_s)))


def ns_of_step(step: int, period_s: float) -> int:
    """Sim time of control step ``step`` [ns]."""
    return step * period_ns(period_s)


def _set_xyz(vec, values) -> None:
    vec.x, vec.y, vec.z = float(values[0]), float(values[1]), float(values[2])


def state_from_odometry_fields(position: np.ndarray, quat_xyzw: np.ndarray,
                               body_vel: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """The state vector (12,) from Odometry's position, orientation, body twist."""
    state = np.empty(STATE_SIZE)
    state[POS] = position
    euler = quat_xyzw_to_euler(quat_xyzw)
    state[EULER] = euler
    state[VEL] = rotation_matrix(euler) @ body_vel
    state[OMEGA] = omega
    return state


def state_to_odometry(agent: str, stamp: Time, state: np.ndarray) -> Odometry:
    """One agent's state (12,) as Odometry."""
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = WORLD_FRAME
    msg.child_frame_id = body_frame(agent)
    q, body_vel = odometry_fields(state)
    _set_xyz(msg.pose.pose.position, state[POS])
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = float(q[0]), float(q[1]), float(q[2]), float(q[3])
    _set_xyz(msg.twist.twist.linear, body_vel)
    _set_xyz(msg.twist.twist.angular, state[OMEGA])
    return msg


def odometry_to_state(msg: Odometry) -> np.ndarray:
    """Odometry as the state vector (12,) [world position, world velocity, euler, body rates]."""
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    return state_from_odometry_fields(np.array([p.x, p.y, p.z]), np.array([o.x, o.y, o.z, o.w]),
                                      np.array([lin.x, lin.y, lin.z]),
                                      np.array([ang.x, ang.y, ang.z]))


def command_to_wrench(agent: str, stamp: Time, thrust_n: float,
                      torque_b_nm: np.ndarray) -> WrenchStamped:
    """Thrust [N] and torque (3,) [N m] in the body frame as WrenchStamped."""
    msg = WrenchStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = body_frame(agent)
    msg.wrench.force.z = float(thrust_n)
    _set_xyz(msg.wrench.torque, torque_b_nm)
    return msg


def wrench_to_command(msg: WrenchStamped) -> tuple[float, np.ndarray]:
    """(thrust [N], torque (3,) [N m])."""
    t = msg.wrench.torque
    return msg.wrench.force.z, np.array([t.x, t.y, t.z])


def errors_to_joint_state(stamp: Time, errors: np.ndarray, left: bool = False) -> JointState:
    """Shared errors (5, 3) [e1, e1', e1'', e3, e3'] as JointState; ``left``: the agent has
    left the formation (see module docstring)."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = ERROR_JOINTS
    msg.position = [float(v) for v in np.concatenate((errors[0], errors[3]))]
    msg.velocity = [float(v) for v in np.concatenate((errors[1], errors[4]))]
    msg.effort = [float(v) for v in errors[2]] + [1.0 if left else 0.0, 0.0, 0.0]
    return msg


def joint_state_to_errors(msg: JointState) -> np.ndarray:
    """JointState formation error back to (5, 3)."""
    pos, vel, eff = msg.position, msg.velocity, msg.effort
    return np.array([pos[0:3], vel[0:3], eff[0:3], pos[3:6], vel[3:6]], dtype=float)


def named_values(stamp: Time, names: list[str], values) -> JointState:
    """A stamped, named vector of scalars: JointState with only ``position`` filled."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = names
    msg.position = [float(v) for v in values]
    return msg


def reference_to_pose(stamp: Time, pos_w_m: np.ndarray, euler_rad: np.ndarray) -> PoseStamped:
    """Reference position [m; world] and attitude reference [rad] as PoseStamped."""
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = WORLD_FRAME
    _set_xyz(msg.pose.position, pos_w_m)
    q = euler_to_quat_xyzw(euler_rad)
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = float(q[0]), float(q[1]), float(q[2]), float(q[3])
    return msg


def status(name: str, level: int, message: str, hardware_id: str,
           values: dict[str, object]) -> DiagnosticStatus:
    """A DiagnosticStatus with ``values`` as key-value strings (floats with full precision)."""
    msg = DiagnosticStatus()
    msg.level = bytes([level]) if isinstance(level, int) else level
    msg.name = name
    msg.message = message
    msg.hardware_id = hardware_id
    msg.values = [KeyValue(key=k, value=repr(v) if isinstance(v, float) else str(v))
                  for k, v in values.items()]
    return msg


def status_values(msg: DiagnosticStatus) -> dict[str, str]:
    """The key-value pairs of a DiagnosticStatus."""
    return {kv.key: kv.value for kv in msg.values}


def lost_agents_array(stamp: Time, lost: list[dict]) -> DiagnosticArray:
    """``/formation/lost``: one ERROR status per agent lost so far (``lost``: dicts of
    ``agent``, ``step``, ``t_s``, ``why``), name ``<agent>: lost``, message the reason,
    hardware_id the agent, values step and t_s."""
    array = DiagnosticArray()
    array.header.stamp = stamp
    array.status = [status(f'{e["agent"]}: lost', DiagnosticStatus.ERROR, e['why'], e['agent'],
                           {'step': int(e['step']), 't_s': float(e['t_s'])}) for e in lost]
    return array


def lost_agents_of(msg) -> list[dict]:
    """The entries of a ``/formation/lost`` DiagnosticArray (``lost_agents_array``)."""
    out = []
    for st in msg.status:
        values = status_values(st)
        out.append({'agent': st.hardware_id, 'step': int(values['step']),
                    't_s': float(values['t_s']), 'why': st.message})
    return out


# -- the control loop's serialized form (quav_msgs_py.cdr_codec): same messages, no objects ----

class StateWire:
    """Encodes states (12,) as serialized Odometry samples of ``agent``."""

    def __init__(self, agent: str):
        self._enc = cdr.OdometryEncoder(WORLD_FRAME, body_frame(agent))

    def encode(self, stamp_ns: int, state: np.ndarray, quat_xyzw: np.ndarray,
               body_vel: np.ndarray) -> bytes:
        """The sample of ``state`` with its ``odometry_fields`` already computed."""
        v = self._enc.values
        v[cdr.ODOM_POSITION] = state[POS]
        v[cdr.ODOM_ORIENTATION] = quat_xyzw
        v[cdr.ODOM_LINEAR] = body_vel
        v[cdr.ODOM_ANGULAR] = state[OMEGA]
        return self._enc.encode(stamp_ns)


_POSE = struct.Struct('<7d')            # position xyz, orientation xyzw
_TWIST = struct.Struct('<6d')           # linear xyz, angular xyz
_TWIST_AT = 8 * cdr.ODOM_LINEAR.start   # bytes from the pose to the twist
_WRENCH = struct.Struct('<6d')
_SIX, _THREE, _ONE = struct.Struct('<6d'), struct.Struct('<3d'), struct.Struct('<d')


def decode_state(data: bytes) -> tuple[int, np.ndarray]:
    """(stamp [ns], state (12,)) of a serialized Odometry sample.

    The same conversion as ``odometry_to_state`` written with ``math`` on scalars (numpy's
    per-call cost dominates on one 4-vector): quaternion to ZYX Euler angles as
    ``rigid_body.quat_xyzw_to_euler``, world velocity ``R(euler) v_body`` as
    ``rigid_body.rotation_matrix``; test_cdr_codec checks the two agree.
    """
    stamp_ns, start = cdr.odometry_doubles_at(data)
    px, py, pz, x, y, z, w = _POSE.unpack_from(data, start)
    u, vv, ww, p, q, r = _TWIST.unpack_from(data, start + _TWIST_AT)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(min(1.0, max(-1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return stamp_ns, np.array((
        px, py, pz,
        cy * cp * u + (cy * sp * sr - sy * cr) * vv + (cy * sp * cr + sy * sr) * ww,
        sy * cp * u + (sy * sp * sr + cy * cr) * vv + (sy * sp * cr - cy * sr) * ww,
        -sp * u + cp * sr * vv + cp * cr * ww,
        roll, pitch, yaw, p, q, r))


class CommandWire:
    """Encodes thrust and torque as serialized WrenchStamped samples of ``agent``."""

    def __init__(self, agent: str):
        self._enc = cdr.WrenchEncoder(body_frame(agent))

    def encode(self, stamp_ns: int, thrust_n: float, torque_b_nm: np.ndarray) -> bytes:
        """The sample of force [0, 0, T] and torque M."""
        v = self._enc.values
        v[2] = thrust_n
        v[3:6] = torque_b_nm
        return self._enc.encode(stamp_ns)


def decode_command(data: bytes) -> tuple[int, float, np.ndarray]:
    """(stamp [ns], thrust [N], torque (3,) [N m]) of a serialized WrenchStamped sample."""
    stamp_ns, start = cdr.wrench_doubles_at(data)
    _, _, thrust, mx, my, mz = _WRENCH.unpack_from(data, start)
    return stamp_ns, thrust, np.array((mx, my, mz))


class ErrorsWire:
    """Encodes shared errors (5, 3) as serialized JointState samples (see module docstring)."""

    def __init__(self):
        self._enc = cdr.JointStateEncoder('', ERROR_JOINTS, (6, 6, 6))

    def encode(self, stamp_ns: int, errors: np.ndarray, left: bool = False) -> bytes:
        """The sample of ``errors`` [e1, e1', e1'', e3, e3'] (``left``: the agent has left the
        formation)."""
        enc = self._enc
        enc.position[:3], enc.position[3:] = errors[0], errors[3]
        enc.velocity[:3], enc.velocity[3:] = errors[1], errors[4]
        enc.effort[:3] = errors[2]
        enc.effort[3] = 1.0 if left else 0.0
        return enc.encode(stamp_ns)


def decode_errors(data: bytes) -> tuple[int, np.ndarray, bool]:
    """(stamp [ns], errors (5, 3), left the formation) of a serialized formation-error
    JointState sample (a sample with three efforts only: not left)."""
    stamp_ns, ((pos_at, n_pos), (vel_at, n_vel), (eff_at, n_eff)) = \
        cdr.joint_state_doubles_at(data)
    if n_pos < 6 or n_vel < 6 or n_eff < 3:
        raise cdr.CdrError('formation error needs 6 positions, 6 velocities, 3 efforts')
    p, v = _SIX.unpack_from(data, pos_at), _SIX.unpack_from(data, vel_at)
    left = n_eff >= 4 and _ONE.unpack_from(data, eff_at + 24)[0] != 0.0
    return stamp_ns, np.array((p[0:3], v[0:3], _THREE.unpack_from(data, eff_at), p[3:6],
                               v[3:6])), left


class NamedValuesWire:
    """Encodes ``named_values`` samples (JointState, position only) with fixed names."""

    def __init__(self, names: list[str]):
        self._enc = cdr.JointStateEncoder('', names, (len(names), 0, 0))

    def encode(self, stamp_ns: int, values) -> bytes:
        """The sample of ``values`` (one per name)."""
        self._enc.position[:] = values
        return self._enc.encode(stamp_ns)


class PoseWire:
    """Encodes a position [m; world] and attitude [rad] as serialized PoseStamped samples."""

    def __init__(self):
        self._enc = cdr.PoseEncoder(WORLD_FRAME)

    def encode(self, stamp_ns: int, pos_w_m: np.ndarray, euler_rad: np.ndarray) -> bytes:
        """The sample of the pose (the quaternion as ``rigid_body.euler_to_quat_xyzw``, in
        scalar ``math``: test_cdr_codec checks the two agree)."""
        v = self._enc.values
        v[0:3] = pos_w_m
        roll, pitch, yaw = euler_rad
        cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
        cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
        cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
        v[3:7] = (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                  cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)
        return self._enc.encode(stamp_ns)
