"""Converters between the core's arrays and standard ROS 2 messages (STYLE 13).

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
  [rad/s], effort = e1'' [m/s^2] for x y z (0 for the angles).
"""

import numpy as np

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from quav_msgs_py.names import body_frame, WORLD_FRAME
from quav_msgs_py.rigid_body import euler_to_quat_xyzw, quat_xyzw_to_euler, rotation_matrix
from quav_msgs_py.state_layout import EULER, OMEGA, POS, STATE_SIZE, VEL

ERROR_JOINTS = ['x', 'y', 'z', 'roll', 'pitch', 'yaw']
RESIDUAL_FIELDS = ['r_vx', 'r_vy', 'r_vz', 'r_wx', 'r_wy', 'r_wz', 'norm', 'threshold',
                   'exceeded']
CONTROLLER_FIELDS = ['xi_x', 'xi_y', 'xi_z', 'zeta_x', 'zeta_y', 'zeta_z', 'roll_ref',
                     'pitch_ref', 'yaw_ref', 'e1_x', 'e1_y', 'e1_z', 'e3_roll', 'e3_pitch',
                     'e3_yaw', 'thrust', 'torque_x', 'torque_y', 'torque_z']
FAULT_FIELDS = ['k1_thrust', 'k2_roll_torque', 'k3_pitch_torque', 'k4_yaw_torque']


def period_ns(period_s: float) -> int:
    """Control period in whole nanoseconds."""
    return int(round(period_s * 1e9))


def stamp_of_step(step: int, period_s: float) -> Time:
    """Sim time of control step ``step``, exact in nanoseconds."""
    ns = step * period_ns(period_s)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def step_of_stamp(stamp: Time, period_s: float) -> int:
    """Control step whose sim time is ``stamp``."""
    ns = stamp.sec * 1_000_000_000 + stamp.nanosec
    return int(round(ns / period_ns(period_s)))


def _set_xyz(vec, values) -> None:
    vec.x, vec.y, vec.z = float(values[0]), float(values[1]), float(values[2])


def state_to_odometry(agent: str, stamp: Time, state: np.ndarray) -> Odometry:
    """One agent's state (12,) as Odometry."""
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = WORLD_FRAME
    msg.child_frame_id = body_frame(agent)
    euler = state[EULER]
    _set_xyz(msg.pose.pose.position, state[POS])
    q = euler_to_quat_xyzw(euler)
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = float(q[0]), float(q[1]), float(q[2]), float(q[3])
    _set_xyz(msg.twist.twist.linear, rotation_matrix(euler).T @ state[VEL])
    _set_xyz(msg.twist.twist.angular, state[OMEGA])
    return msg


def odometry_to_state(msg: Odometry) -> np.ndarray:
    """Odometry as the state vector (12,) [world position, world velocity, euler, body rates]."""
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    state = np.empty(STATE_SIZE)
    state[POS] = (p.x, p.y, p.z)
    euler = quat_xyzw_to_euler(np.array([o.x, o.y, o.z, o.w]))
    state[EULER] = euler
    state[VEL] = rotation_matrix(euler) @ np.array([lin.x, lin.y, lin.z])
    state[OMEGA] = (ang.x, ang.y, ang.z)
    return state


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


def errors_to_joint_state(stamp: Time, errors: np.ndarray) -> JointState:
    """Shared errors (5, 3) [e1, e1', e1'', e3, e3'] as JointState (see module docstring)."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = ERROR_JOINTS
    msg.position = [float(v) for v in np.concatenate((errors[0], errors[3]))]
    msg.velocity = [float(v) for v in np.concatenate((errors[1], errors[4]))]
    msg.effort = [float(v) for v in errors[2]] + [0.0, 0.0, 0.0]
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
