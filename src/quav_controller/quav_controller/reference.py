"""Desired trajectories of Table 2 with analytic derivatives, vectorised over agents."""

from dataclasses import dataclass
import math

import numpy as np

from quav_core.jit import kernel

# Columns of CircleReference.params ``(m, 8)``, the per-agent constants of the kernel.
CENTER_X, CENTER_Y, CENTER_Z, RADIUS, RATE_X, RATE_Y, PHASE, CLIMB_RATE = range(8)
REFERENCE_PARAMS = 8


@dataclass(frozen=True)
class CircleReference:
    """``x = cx + r cos(wx t + p)``, ``y = cy + r sin(wy t + p)``, ``z = cz + vz t``, yaw const.

    Every attribute has one entry per agent: ``center_w_m`` is ``(m, 3)``, the rest ``(m,)``;
    ``params`` ``(m, 8)`` (made from them at construction) holds them all for the kernel, in the
    columns CENTER_X .. CLIMB_RATE.
    """

    center_w_m: np.ndarray
    radius_m: np.ndarray
    rate_x_rad_s: np.ndarray
    rate_y_rad_s: np.ndarray
    phase_rad: np.ndarray
    climb_rate_m_s: np.ndarray
    yaw_rad: np.ndarray

    def __post_init__(self):
        params = np.empty((np.shape(self.radius_m)[0], REFERENCE_PARAMS))
        params[:, CENTER_X:CENTER_Z + 1] = self.center_w_m
        params[:, RADIUS], params[:, PHASE] = self.radius_m, self.phase_rad
        params[:, RATE_X], params[:, RATE_Y] = self.rate_x_rad_s, self.rate_y_rad_s
        params[:, CLIMB_RATE] = self.climb_rate_m_s
        object.__setattr__(self, 'params', params)   # made once (the dataclass is frozen)

    @classmethod
    def from_agents(cls, agents) -> 'CircleReference':
        """Build from a sequence of :class:`quav_core.config.Agent`."""
        refs = [a.reference for a in agents]
        return cls(center_w_m=np.array([r.center_w_m for r in refs], dtype=float),
                   radius_m=np.array([r.radius_m for r in refs]),
                   rate_x_rad_s=np.array([r.rate_x_rad_s for r in refs]),
                   rate_y_rad_s=np.array([r.rate_y_rad_s for r in refs]),
                   phase_rad=np.array([r.phase_rad for r in refs]),
                   climb_rate_m_s=np.array([r.climb_rate_m_s for r in refs]),
                   yaw_rad=np.array([r.yaw_rad for r in refs]))

    def at(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position [m], velocity [m/s] and acceleration [m/s^2] at ``t_s``; each ``(m, 3)``."""
        m = self.radius_m.shape[0]
        pos, vel, acc = np.empty((m, 3)), np.empty((m, 3)), np.zeros((m, 3))
        _circle_at(float(t_s), self.params, pos, vel, acc)
        return pos, vel, acc


@kernel
def _circle_at(t_s, params, pos, vel, acc):
    """Position, velocity and acceleration of each agent's circle (rows of ``params``, the
    CircleReference's) at ``t_s`` into ``pos``, ``vel`` and the x, y columns of ``acc``."""
    for i in range(params.shape[0]):
        r = params[i, RADIUS]
        rate_x, rate_y, climb = params[i, RATE_X], params[i, RATE_Y], params[i, CLIMB_RATE]
        ax = rate_x * t_s + params[i, PHASE]
        ay = rate_y * t_s + params[i, PHASE]
        cx, sy = math.cos(ax), math.sin(ay)
        pos[i, 0] = r * cx + params[i, CENTER_X]
        pos[i, 1] = r * sy + params[i, CENTER_Y]
        pos[i, 2] = climb * t_s + params[i, CENTER_Z]
        vel[i, 0] = -r * rate_x * math.sin(ax)
        vel[i, 1] = r * rate_y * math.cos(ay)
        vel[i, 2] = climb
        acc[i, 0] = -r * rate_x ** 2 * cx
        acc[i, 1] = -r * rate_y ** 2 * sy
