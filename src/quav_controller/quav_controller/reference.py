"""Desired trajectories of Table 2 with analytic derivatives, vectorised over agents."""

from dataclasses import dataclass
import math

import numpy as np

from quav_core.jit import kernel


@dataclass(frozen=True)
class CircleReference:
    """``x = cx + r cos(wx t + p)``, ``y = cy + r sin(wy t + p)``, ``z = cz + vz t``, yaw const.

    Every attribute has one entry per agent: ``center_w_m`` is ``(m, 3)``, the rest ``(m,)``.
    """

    center_w_m: np.ndarray
    radius_m: np.ndarray
    rate_x_rad_s: np.ndarray
    rate_y_rad_s: np.ndarray
    phase_rad: np.ndarray
    climb_rate_m_s: np.ndarray
    yaw_rad: np.ndarray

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
        _circle_at(float(t_s), self.center_w_m, self.radius_m, self.rate_x_rad_s,
                   self.rate_y_rad_s, self.phase_rad, self.climb_rate_m_s, pos, vel, acc)
        return pos, vel, acc


@kernel
def _circle_at(t_s, center, radius, rate_x, rate_y, phase, climb, pos, vel, acc):
    for i in range(radius.shape[0]):
        r = radius[i]
        ax = rate_x[i] * t_s + phase[i]
        ay = rate_y[i] * t_s + phase[i]
        cx, sy = math.cos(ax), math.sin(ay)
        pos[i, 0] = r * cx + center[i, 0]
        pos[i, 1] = r * sy + center[i, 1]
        pos[i, 2] = climb[i] * t_s + center[i, 2]
        vel[i, 0] = -r * rate_x[i] * math.sin(ax)
        vel[i, 1] = r * rate_y[i] * math.cos(ay)
        vel[i, 2] = climb[i]
        acc[i, 0] = -r * rate_x[i] ** 2 * cx
        acc[i, 1] = -r * rate_y[i] ** 2 * sy
