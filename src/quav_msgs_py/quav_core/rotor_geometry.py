r"""Rotor geometry of a quadrotor: rotor positions, spin directions and the allocation matrix.

Shared by the simulated rotors (quav_sim.world.rotors), the control allocation of the
controllers (quav_core.allocation) and the attainable-set checks (quav_core.attainable).

Geometry (PX4 rotor numbering and spin directions)
--------------------------------------------------
Seen from above, x forward (up the page), y left, z up out of the page (marked z); CCW / CW
is the spin seen from above::

            quad X (arms at 45 deg)              quad + (arms along x and y)

                      x                                       x
                      ^                                       ^
           3 CW       |      1 CCW                            |
               \      |      /                               3 CW
                 \    |    /                                  |
                   \  |  /                                    |
        y <---------- z                 y <-- 2 CCW ----------z---------- 1 CCW
                   /     \                                    |
                 /         \                                  |
               /             \                               4 CW
           2 CCW             4 CW

With ``L = arm_length_m`` and ``d = L / sqrt(2)`` the rotor positions (x_j, y_j) [m] are

    ========  ============  =========  ========
    rotor     quad X        quad +     spin
    ========  ============  =========  ========
    1         (+d, -d) FR   (0, -L) R  CCW
    2         (-d, +d) RL   (0, +L) L  CCW
    3         (+d, +d) FL   (+L, 0) F  CW
    4         (-d, -d) RR   (-L, 0) B  CW
    ========  ============  =========  ========

and the allocation ``[T, Mx, My, Mz] = B f`` for rotor thrusts ``f = [f1, f2, f3, f4]`` [N] is

    T  = sum f_j
    Mx = sum y_j f_j                   more thrust on the left rotors: Mx > 0 (left side up)
    My = -sum x_j f_j                  more thrust on the front rotors: My < 0 (nose up)
    Mz = -sum s_j c_tau f_j            more thrust on the CCW rotors: Mz < 0 (yaw clockwise)

with ``s_j = +1`` for a CCW rotor, ``-1`` for a CW one: a rotor spinning CCW (positive about
+z) drags the air along and the air pushes back on the body clockwise, negative about +z.
``c_tau = drag_torque_m`` [N m per N of thrust] is the ratio of a rotor's drag torque to its
thrust. (The right-hand rule about body +y turns z towards x, i.e. the nose down: nose up is
negative My.) For a quad X,

    B = [[  1,      1,      1,      1   ],
         [ -d,     +d,     +d,     -d   ],
         [ -d,     +d,     -d,     +d   ],
         [ -c_tau, -c_tau, +c_tau, +c_tau]].

For both layouts the rows of B are orthogonal, so B is invertible whenever ``L > 0`` and
``c_tau > 0``; ``inverse_allocation`` gives ``B^-1``.

Rotor numbers: configs and PX4 number rotors 1..4; this module indexes them 0..3 (rotor ``j``
of the table is index ``j - 1``, ``px4_rotor_index`` converts and checks).

"""

import math

import numpy as np

N_ROTORS = 4
LAYOUTS = ('x', '+')

# s_j of the module docstring, rotors 1..4: +1 spins CCW seen from above, -1 CW (PX4).
SPIN_CCW = np.array([1.0, 1.0, -1.0, -1.0])


def rotor_positions_b_m(layout: str, arm_length_m: float) -> np.ndarray:
    """Rotor positions in the body FLU plane.

    Parameters
    ----------
    layout : {'x', '+'}
        Quad X (arms at 45 degrees) or quad + (arms along the body axes), PX4 numbering.
    arm_length_m : float
        Distance from the centre of mass to each rotor axis [m], > 0.

    Returns
    -------
    (4, 2) ndarray
        Row ``j`` is ``(x_j, y_j)`` [m] of rotor index ``j`` (PX4 rotor ``j + 1``).
    """
    if layout not in LAYOUTS:
        raise ValueError(f'layout {layout!r} is not one of {LAYOUTS}')
    if not (math.isfinite(arm_length_m) and arm_length_m > 0.0):
        raise ValueError(f'arm_length_m must be finite and > 0, got {arm_length_m!r}')
    if layout == 'x':
        d = arm_length_m / math.sqrt(2.0)
        return np.array([[d, -d], [-d, d], [d, d], [-d, -d]])
    arm = float(arm_length_m)
    return np.array([[0.0, -arm], [0.0, arm], [arm, 0.0], [-arm, 0.0]])


def allocation_matrix(layout: str, arm_length_m: float, drag_torque_m: float) -> np.ndarray:
    """The allocation ``[T, Mx, My, Mz] = B f`` (module docstring for the signs).

    Parameters
    ----------
    layout : {'x', '+'}
        Rotor layout, PX4 numbering and spin directions.
    arm_length_m : float
        Centre of mass to rotor axis [m], > 0.
    drag_torque_m : float
        ``c_tau``: rotor drag torque per unit thrust [N m / N = m], > 0.

    Returns
    -------
    (4, 4) ndarray
        ``B``: rows T [N], Mx, My, Mz [N m] (body FLU); columns rotor indices 0..3 [N].
    """
    if not (math.isfinite(drag_torque_m) and drag_torque_m > 0.0):
        raise ValueError(f'drag_torque_m must be finite and > 0, got {drag_torque_m!r}')
    pos = rotor_positions_b_m(layout, arm_length_m)
    return np.vstack((np.ones(N_ROTORS), pos[:, 1], 0.0 - pos[:, 0], -SPIN_CCW * drag_torque_m))


def inverse_allocation(layout: str, arm_length_m: float, drag_torque_m: float) -> np.ndarray:
    """``B^-1`` of ``allocation_matrix``: ``f = B^-1 [T, Mx, My, Mz]``, ``(4, 4)`` [N per N, N m].

    Parameters are those of ``allocation_matrix``.
    """
    return np.linalg.inv(allocation_matrix(layout, arm_length_m, drag_torque_m))


def px4_rotor_index(number: int) -> int:
    """The 0-based rotor index of PX4 / config rotor number ``number`` (1..4)."""
    if isinstance(number, bool) or int(number) != number or not 1 <= number <= N_ROTORS:
        raise ValueError(f'rotor number {number!r} is not one of 1..{N_ROTORS} (PX4 numbering)')
    return int(number) - 1
