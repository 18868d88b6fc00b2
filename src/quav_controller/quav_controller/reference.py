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
        zero = np.zeros_like(r)
        pos = self.center_w_m + np.stack((r * cx, r * sy, self.climb_rate_m_s * t_s), axis=-1)
        vel = np.stack((-r * self.rate_x_rad_s * np.sin(ax),
                        r * self.rate_y_rad_s * np.cos(ay), self.climb_rate_m_s), axis=-1)
        acc = np.stack((-r * self.rate_x_rad_s ** 2 * cx,
                        -r * self.rate_y_rad_s ** 2 * sy, zero), axis=-1)
        return pos, vel, acc
