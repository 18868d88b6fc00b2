"""Divergence guard: stop a run whose state or command left the meaningful region.

The checks run in the order listed; the first check any agent fails is reported for the
first agent that fails it.
"""

import functools
import math

import numpy as np

from quav_core.errors import DivergenceError
from quav_core.jit import float_array, kernel
from quav_core.state_layout import P, PITCH, PX, PY, PZ, Q, R, ROLL, STATE_SIZE, VX, VY, VZ

STATE_CHECKS = ('state is not finite', 'roll or pitch beyond {max_tilt_rad} rad',
                'speed above {max_speed_m_s} m/s', 'position error above {max_position_error_m} m',
                'body rate above {max_body_rate_rad_s} rad/s')
COMMAND_CHECKS = ('command is not finite', 'thrust above {max_thrust_n} N',
                  'torque above {max_torque_nm} N m')

# The bounds vector of the kernels (_bounds): the fields of quav_core.config.Guard, in this order.
BOUND_FIELDS = ('max_tilt_rad', 'max_speed_m_s', 'max_position_error_m', 'max_body_rate_rad_s',
                'max_thrust_n', 'max_torque_nm')
MAX_TILT, MAX_SPEED, MAX_POSITION_ERROR, MAX_BODY_RATE, MAX_THRUST, MAX_TORQUE = range(6)


@kernel
def state_violation(state, pos_ref_w_m, bounds):
    """(check index, agent index) of the first violation, or (-1, -1)."""
    n = state.shape[0]
    for check in range(5):
        for i in range(n):
            if check == 0:
                bad = False
                for j in range(STATE_SIZE):
                    if not math.isfinite(state[i, j]):
                        bad = True
            elif check == 1:
                bad = max(abs(state[i, ROLL]), abs(state[i, PITCH])) >= bounds[MAX_TILT]
            elif check == 2:
                bad = math.sqrt(state[i, VX] ** 2 + state[i, VY] ** 2
                                + state[i, VZ] ** 2) > bounds[MAX_SPEED]
            elif check == 3:
                bad = math.sqrt((state[i, PX] - pos_ref_w_m[i, 0]) ** 2
                                + (state[i, PY] - pos_ref_w_m[i, 1]) ** 2
                                + (state[i, PZ] - pos_ref_w_m[i, 2]) ** 2
                                ) > bounds[MAX_POSITION_ERROR]
            else:
                bad = math.sqrt(state[i, P] ** 2 + state[i, Q] ** 2
                                + state[i, R] ** 2) > bounds[MAX_BODY_RATE]
            if bad:
                return check, i
    return -1, -1


@kernel
def command_violation(thrust_n, torque_b_nm, bounds):
    """(check index, agent index) of the first violation, or (-1, -1)."""
    n = thrust_n.shape[0]
    for check in range(3):
        for i in range(n):
            if check == 0:
                bad = not (math.isfinite(thrust_n[i]) and math.isfinite(torque_b_nm[i, 0])
                           and math.isfinite(torque_b_nm[i, 1])
                           and math.isfinite(torque_b_nm[i, 2]))
            elif check == 1:
                bad = abs(thrust_n[i]) > bounds[MAX_THRUST]
            else:
                bad = max(abs(torque_b_nm[i, 0]), abs(torque_b_nm[i, 1]),
                          abs(torque_b_nm[i, 2])) > bounds[MAX_TORQUE]
            if bad:
                return check, i
    return -1, -1


def check_state(names: tuple[str, ...], t_s: float, state, pos_ref_w_m, guard) -> None:
    """Raise DivergenceError for the first agent whose state ``(n, 12)`` is non-finite or out
    of bounds (``pos_ref_w_m`` ``(n, 3)``); any array layout or dtype."""
    n = len(names)
    check_state_arrays(names, t_s, float_array(state, (n, STATE_SIZE), 'state'),
                       float_array(pos_ref_w_m, (n, 3), 'pos_ref_w_m'), guard)


def check_state_arrays(names: tuple[str, ...], t_s: float, state: np.ndarray,
                       pos_ref_w_m: np.ndarray, guard) -> None:
    """``check_state`` for C-contiguous float64 arrays of the right shapes."""
    check, i = state_violation(state, pos_ref_w_m, _bounds(guard))
    if check >= 0:
        raise DivergenceError(names[i], t_s, STATE_CHECKS[check].format(**_fields(guard)))


def check_command(names: tuple[str, ...], t_s: float, thrust_n, torque_b_nm, guard
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Raise DivergenceError for the first agent whose command (thrust ``(n,)``, torque
    ``(n, 3)``, any array layout or dtype) is non-finite or absurd; returns the command as
    C-contiguous float64 arrays."""
    n = len(names)
    thrust_n = float_array(thrust_n, (n,), 'thrust_n')
    torque_b_nm = float_array(torque_b_nm, (n, 3), 'torque_b_nm')
    check_command_arrays(names, t_s, thrust_n, torque_b_nm, guard)
    return thrust_n, torque_b_nm


def check_command_arrays(names: tuple[str, ...], t_s: float, thrust_n: np.ndarray,
                         torque_b_nm: np.ndarray, guard) -> None:
    """``check_command`` for C-contiguous float64 arrays of the right shapes."""
    check, i = command_violation(thrust_n, torque_b_nm, _bounds(guard))
    if check >= 0:
        raise DivergenceError(names[i], t_s, COMMAND_CHECKS[check].format(**_fields(guard)))


@functools.lru_cache(maxsize=16)
def _bounds(guard) -> np.ndarray:
    """The bounds vector of the kernels (BOUND_FIELDS of ``guard``), made once per guard."""
    return np.array([float(getattr(guard, name)) for name in BOUND_FIELDS])


def _fields(guard) -> dict:
    return {name: getattr(guard, name) for name in guard.__dataclass_fields__}


class DivergenceCollector:
    """The guard of a batch of independent runs stepped as one fleet (quav_sim.study.batch): a
    divergence stops its own run only.

    ``groups[i]`` is the run of agent i. The checks (``state``, ``command`` and the controllers'
    ``report``) record a DivergenceError per run in ``found`` instead of raising, and leave the
    agents of a run that diverged out of every later check (``active``). Each run's error is
    the one the same run alone raises: the first check any of its agents fails, for the first
    agent failing it (the kernels' order restricted to the run).
    """

    def __init__(self, groups):
        self.groups = np.asarray(groups, dtype=np.int64)
        self.active = np.ones(len(self.groups), dtype=bool)
        self.all_active = True
        self.found: list[tuple[int, DivergenceError]] = []    # (agent index, error), in order

    def report(self, agent: int, error: DivergenceError) -> None:
        """Record ``error`` of agent ``agent`` and leave its run out from now on."""
        self.found.append((int(agent), error))
        self.active[self.groups == self.groups[agent]] = False
        self.all_active = False

    def take(self) -> list[tuple[int, DivergenceError]]:
        """The divergences recorded since the last call."""
        found, self.found = self.found, []
        return found

    def _collect(self, violation, arrays, messages, names, t_s, guard) -> None:
        while True:
            idx = None if self.all_active else np.flatnonzero(self.active)
            if idx is not None and idx.size == 0:
                return
            args = arrays if idx is None else [np.ascontiguousarray(a[idx]) for a in arrays]
            check, i = violation(*args, _bounds(guard))
            if check < 0:
                return
            agent = i if idx is None else int(idx[i])
            self.report(agent, DivergenceError(names[agent], t_s,
                                               messages[check].format(**_fields(guard))))

    def state(self, names, t_s: float, state: np.ndarray, pos_ref_w_m: np.ndarray,
              guard) -> None:
        """``check_state_arrays`` of the active agents, collecting instead of raising."""
        self._collect(state_violation, [state, pos_ref_w_m], STATE_CHECKS, names, t_s, guard)

    def command(self, names, t_s: float, thrust_n: np.ndarray, torque_b_nm: np.ndarray,
                guard) -> None:
        """``check_command_arrays`` of the active agents, collecting instead of raising."""
        self._collect(command_violation, [thrust_n, torque_b_nm], COMMAND_CHECKS, names, t_s,
                      guard)
