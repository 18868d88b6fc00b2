"""Divergence guard: stop a run whose state or command left the meaningful region."""

import numpy as np

from quav_msgs_py.errors import DivergenceError
from quav_msgs_py.state_layout import EULER, OMEGA, POS, VEL


def check_state(names: tuple[str, ...], t_s: float, state: np.ndarray, pos_ref_w_m: np.ndarray,
                guard) -> None:
    """Raise DivergenceError for the first agent whose state is non-finite or out of bounds."""
    checks = (
        (~np.all(np.isfinite(state), axis=1), 'state is not finite'),
        (np.max(np.abs(state[:, EULER][:, :2]), axis=1) >= guard.max_tilt_rad,
         f'roll or pitch beyond {guard.max_tilt_rad} rad'),
        (np.linalg.norm(state[:, VEL], axis=1) > guard.max_speed_m_s,
         f'speed above {guard.max_speed_m_s} m/s'),
        (np.linalg.norm(state[:, POS] - pos_ref_w_m, axis=1) > guard.max_position_error_m,
         f'position error above {guard.max_position_error_m} m'),
        (np.linalg.norm(state[:, OMEGA], axis=1) > guard.max_body_rate_rad_s,
         f'body rate above {guard.max_body_rate_rad_s} rad/s'),
    )
    _raise_first(names, t_s, checks)


def check_command(names: tuple[str, ...], t_s: float, thrust_n: np.ndarray,
                  torque_b_nm: np.ndarray, guard) -> None:
    """Raise DivergenceError for the first agent whose command is non-finite or absurd."""
    checks = (
        (~(np.isfinite(thrust_n) & np.all(np.isfinite(torque_b_nm), axis=1)),
         'command is not finite'),
        (np.abs(thrust_n) > guard.max_thrust_n, f'thrust above {guard.max_thrust_n} N'),
        (np.max(np.abs(torque_b_nm), axis=1) > guard.max_torque_nm,
         f'torque above {guard.max_torque_nm} N m'),
    )
    _raise_first(names, t_s, checks)


def _raise_first(names: tuple[str, ...], t_s: float, checks) -> None:
    for bad, what in checks:
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise DivergenceError(names[k], t_s, what)
