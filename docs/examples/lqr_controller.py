"""A formation controller the paper does not have: LQR on the synchronised errors.

A worked example of a controller plugin (docs/plugins.md). Run it with

    PYTHONPATH=docs/examples scripts/run_formation.py --in-process \\
        --set controller.type=lqr_controller:LqrController

It keeps the paper's structure (the synchronised errors E1 = X1 e1 + omega2 sum_j L_ij e1_j
and E3 of eqs 22 and 35, the thrust and attitude extraction of eq 31, the command filter)
and replaces the backstepping laws by a linear-quadratic regulator of each axis: the
synchronised error of an axis is treated as a double integrator driven by the commanded
acceleration, ``z = (E, E')``, ``z' = A z + B v`` with ``A = [[0, 1], [0, 0]]``,
``B = [0, 1]^T``, and ``v = -K z`` minimises ``int (q_p E^2 + q_v E'^2 + r v^2) dt``
(Anderson and Moore, *Optimal Control: Linear Quadratic Methods*, 1990, ch. 2-3). For the
double integrator the Riccati equation ``A^T P + P A - P B r^-1 B^T P + Q = 0`` has the
closed-form solution ``K = [sqrt(q_p / r), sqrt(q_v / r + 2 sqrt(q_p / r))]``
(``lqr_double_integrator_gains``; the tests check it against scipy's Riccati solver).

Position: ``R U = x1d'' - K_p E1 - K_d E1' + G`` (then eq 31 gives T and x3d).
Attitude: ``J^-1 M = -K_pa E3 - K_da E3'``.
Parameters (``controller.params``, all optional, per axis or one number for all three):
``q_position`` (default 4), ``q_velocity`` (1), ``r_position`` (1), ``q_attitude`` (100),
``q_rate`` (1), ``r_attitude`` (1).

Being a FormationControllerBase it batches in campaigns (``divergence``; its gains come from
``controller.params``, so ``controller.gains`` does not act) and runs with the network model
(``sync_weights``).
"""

import numpy as np

from quav_controller.formation_base import FormationControllerBase
from quav_controller.interface import Command, E1, E1_DOT, E3, E3_DOT
from quav_core.errors import ConfigError

DEFAULTS = {'q_position': 4.0, 'q_velocity': 1.0, 'r_position': 1.0,
            'q_attitude': 100.0, 'q_rate': 1.0, 'r_attitude': 1.0}


def lqr_double_integrator_gains(q_p, q_v, r):
    """(K_p, K_d) of the LQR of ``z'' = v`` with weights ``q_p``, ``q_v`` on ``z``, ``z'``
    and ``r`` on ``v`` (arrays broadcast per axis)."""
    k_p = np.sqrt(np.asarray(q_p, dtype=float) / r)
    k_d = np.sqrt(np.asarray(q_v, dtype=float) / r + 2.0 * k_p)
    return k_p, k_d


def _weights(params: dict, name: str) -> np.ndarray:
    """``controller.params.<name>`` as three positive numbers (one number: all three)."""
    raw = params.get(name, DEFAULTS[name])
    try:
        value = np.broadcast_to(np.asarray(raw, dtype=float), (3,)).copy()
    except (TypeError, ValueError):
        raise ConfigError(f'controller.params.{name}', raw, 'a number or 3 numbers') from None
    if not np.all(np.isfinite(value)) or np.any(value <= 0.0):
        raise ConfigError(f'controller.params.{name}', raw, 'positive numbers')
    return value


class LqrController(FormationControllerBase):
    """LQR formation controller for the agents ``indices`` of ``scenario``."""

    def __init__(self, scenario, indices):
        super().__init__(scenario, indices)
        params = scenario.controller.params
        unknown = sorted(set(params) - set(DEFAULTS))
        if unknown:
            raise ConfigError(f'controller.params.{unknown[0]}', params[unknown[0]],
                              'nothing: known keys are ' + ', '.join(DEFAULTS))
        w = {name: _weights(params, name) for name in DEFAULTS}
        self.kp, self.kd = lqr_double_integrator_gains(w['q_position'], w['q_velocity'],
                                                       w['r_position'])
        self.kpa, self.kda = lqr_double_integrator_gains(w['q_attitude'], w['q_rate'],
                                                         w['r_attitude'])

    def step_arrays(self, t_s, state, own_errors, neighbour_sum):
        """The LQR command of this step; advances the command filters."""
        _, _, acc_ref = self.reference_at(t_s)
        x1, x2 = self.position_sync_weight, self.attitude_sync_weight
        e1 = x1 * own_errors[:, E1] + self.omega2 * neighbour_sum[:, E1]
        e1_dot = x1 * own_errors[:, E1_DOT] + self.omega2 * neighbour_sum[:, E1_DOT]
        accel = acc_ref - self.kp * e1 - self.kd * e1_dot
        accel[:, 2] += self.gravity_m_s2
        thrust, attitude_des = self._thrust_and_attitude(t_s, accel)
        e3 = x2 * own_errors[:, E3] + self.omega4 * neighbour_sum[:, E3]
        e3_dot = x2 * own_errors[:, E3_DOT] + self.omega4 * neighbour_sum[:, E3_DOT]
        ang_accel = -self.kpa * e3 - self.kda * e3_dot
        self._commit(own_errors, attitude_des, None)
        return self._command(thrust, ang_accel)


__all__ = ['Command', 'LqrController', 'lqr_double_integrator_gains']
