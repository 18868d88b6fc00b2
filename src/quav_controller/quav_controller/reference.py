"""Desired trajectories of Table 2 with analytic derivatives, vectorised over agents."""

from dataclasses import dataclass

import numpy as np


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
        """Build from a sequence of :class:`quav_msgs_py.config.Agent`."""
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
        r = self.radius_m
        ax = self.rate_x_rad_s * t_s + self.phase_rad
        ay = self.rate_y_rad_s * t_s + self.phase_rad
        cx, sy = np.cos(ax), np.sin(ay)
        m = r.shape[0]
        pos, vel, acc = np.empty((m, 3)), np.empty((m, 3)), np.zeros((m, 3))
        pos[:, 0] = r * cx
        pos[:, 1] = r * sy
        pos[:, 2] = self.climb_rate_m_s * t_s
        pos += self.center_w_m
        vel[:, 0] = -r * self.rate_x_rad_s * np.sin(ax)
        vel[:, 1] = r * self.rate_y_rad_s * np.cos(ay)
        vel[:, 2] = self.climb_rate_m_s
        acc[:, 0] = -r * self.rate_x_rad_s ** 2 * cx
        acc[:, 1] = -r * self.rate_y_rad_s ** 2 * sy
        return pos, vel, acc
