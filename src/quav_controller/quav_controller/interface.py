"""The contract every formation controller honours (Nussbaum, PID, AFO).

A controller instance drives ``m`` agents (one in a ROS controller node, the whole fleet in the
in-process engine). Each control step is two calls:

1. ``own = local_errors(t_s, state)`` -> ``(m, 5, 3)``: the errors this agent shares with its
   neighbours, rows :data:`E1`, :data:`E1_DOT`, :data:`E1_DDOT`, :data:`E3`, :data:`E3_DOT`
   (position [m], velocity [m/s], acceleration [m/s^2], attitude [rad], Euler rate [rad/s]
   errors). They depend on the state and the controller's state at the start of the step only.
2. ``cmd = step(t_s, state, own, neighbour_sum)`` where ``neighbour_sum[i] = sum_j L_ij own_j``
   over agent i's neighbours j (delayed as configured): returns the thrust and torque and
   advances the controller's internal states by one control period.
"""

from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

E1, E1_DOT, E1_DDOT, E3, E3_DOT = range(5)
ERROR_ROWS = 5


class Command(NamedTuple):
    """Actuator command of ``m`` agents (a NamedTuple: immutable and cheap to make).

    Attributes
    ----------
    thrust_n : (m,) array
        Total thrust T [N; along body +z].
    torque_b_nm : (m, 3) array
        Torque M [N m; body frame FLU].
    """

    thrust_n: np.ndarray
    torque_b_nm: np.ndarray


@runtime_checkable
class FormationController(Protocol):
    """What the engine and the controller node need from a controller."""

    agent_names: tuple[str, ...]

    def reference_at(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference position [m], velocity [m/s], acceleration [m/s^2] at ``t_s``, ``(m, 3)``."""
        ...

    def local_errors(self, t_s: float, state: np.ndarray) -> np.ndarray:
        """Errors to share, ``(m, 5, 3)``, from ``state`` ``(m, 12)`` at ``t_s`` [s]."""
        ...

    def step(self, t_s: float, state: np.ndarray, own_errors: np.ndarray,
             neighbour_sum: np.ndarray) -> Command:
        """Command for this step; advances the internal states by one period."""
        ...

    @property
    def attitude_ref_rad(self) -> np.ndarray:
        """Attitude reference [rad; roll, pitch, yaw] tracked at the last step, ``(m, 3)``."""
        ...

    @property
    def nussbaum_xi(self) -> np.ndarray:
        """Position-loop Nussbaum variables ``(m, 3)``; NaN for controllers without them."""
        ...

    @property
    def nussbaum_zeta(self) -> np.ndarray:
        """Attitude-loop Nussbaum variables ``(m, 3)``; NaN for controllers without them."""
        ...
