"""Layout of an agent's state vector, shared by the plant, controllers and detector.

``state`` is ``(..., 12)``: position [m; world], velocity [m/s; world], Euler angles
[rad; ZYX, stored roll, pitch, yaw], body rates [rad/s; body].

The slices select a block (``state[:, VEL]``); the integer constants index one element in the
compiled kernels (``state[i, VEL0 + c]``, ``state[i, PITCH]``), where numba reads module-level
integers as compile-time constants.
"""

import numpy as np

POS = slice(0, 3)
VEL = slice(3, 6)
EULER = slice(6, 9)
OMEGA = slice(9, 12)
STATE_SIZE = 12

# First index of each block: x1 position, x2 velocity, x3 Euler angles, x4 body rates.
POS0, VEL0, EULER0, OMEGA0 = POS.start, VEL.start, EULER.start, OMEGA.start
# One element each: position and velocity per world axis, the Euler angles, the body rates.
PX, PY, PZ = POS0, POS0 + 1, POS0 + 2
VX, VY, VZ = VEL0, VEL0 + 1, VEL0 + 2
ROLL, PITCH, YAW = EULER0, EULER0 + 1, EULER0 + 2
P, Q, R = OMEGA0, OMEGA0 + 1, OMEGA0 + 2          # body rates about body x, y, z

# Fault factors ``(..., 4)`` (quav_sim.world.faults, the plant): k1 on the thrust, k2 k3 k4 on the
# torques about body x, y, z.
K_THRUST, K_TORQUE_X, K_TORQUE_Y, K_TORQUE_Z = 0, 1, 2, 3
FACTOR_SIZE = 4


def initial_states(agents):
    """``(n, 12)`` float64 states of ``agents`` (quav_core.config.Agent) at their initial
    conditions, in this layout."""
    return np.array([np.concatenate((a.initial.position_w_m, a.initial.velocity_w_m_s,
                                     a.initial.euler_rad, a.initial.omega_b_rad_s))
                     for a in agents], dtype=float)
