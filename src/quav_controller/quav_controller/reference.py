"""Desired trajectories of Table 2 with analytic derivatives, vectorised over agents.

``CircleReference`` is the paper's: every agent's reference starts on its circle, so the first
steps ask a step from the initial state (0.4 m of position and up to 0.3 rad of yaw in the paper
scenario: with its gains, 13.8 N m of yaw torque, 60 times what the rotors of a 1.4 kg vehicle
can give). ``BlendedReference`` (``controller.reference_shaping.blend_s`` > 0) starts at each
agent's initial position and yaw and blends into the circle with the quintic smoothstep
``s(u) = 10 u^3 - 15 u^4 + 6 u^5``, ``u = t / blend_s`` (zero velocity and acceleration of the
blend at both ends)::

    p(t) = p0 + s (p_c(t) - p0)
    p'(t) = s p_c' + s' (p_c - p0)
    p''(t) = s p_c'' + 2 s' p_c' + s'' (p_c - p0)
    yaw(t) = yaw0 + s (yaw_c - yaw0)

and equals the circle from ``blend_s`` on.
"""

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

    def yaw_at(self, t_s: float) -> np.ndarray:
        """Yaw reference [rad] at ``t_s``, ``(m,)`` (constant: ``yaw_rad``)."""
        return self.yaw_rad

    @property
    def initial_yaw_rad(self) -> np.ndarray:
        """Yaw reference at t = 0, ``(m,)`` [rad]."""
        return self.yaw_rad


def smoothstep5(u: float) -> tuple[float, float, float]:
    """``s(u) = 10 u^3 - 15 u^4 + 6 u^5`` and its first two derivatives in u, u clipped to
    [0, 1] (s = 1, s' = s'' = 0 beyond)."""
    if u >= 1.0:
        return 1.0, 0.0, 0.0
    u = max(u, 0.0)
    return (u ** 3 * (10.0 - 15.0 * u + 6.0 * u * u), 30.0 * u * u * (1.0 - u) ** 2,
            60.0 * u * (1.0 - u) * (1.0 - 2.0 * u))


class BlendedReference:
    """The circle ``circle`` entered from the initial positions ``(m, 3)`` [m] and yaws
    ``(m,)`` [rad] over ``blend_s`` [s] > 0 (module docstring)."""

    def __init__(self, circle: CircleReference, initial_position_w_m: np.ndarray,
                 initial_yaw_rad: np.ndarray, blend_s: float):
        if not blend_s > 0.0:
            raise ValueError(f'blend_s must be > 0, got {blend_s!r}')
        self.circle = circle
        self.blend_s = float(blend_s)
        self.start_w_m = np.array(initial_position_w_m, dtype=float)
        self.start_yaw_rad = np.array(initial_yaw_rad, dtype=float)
        self.yaw_rad = circle.yaw_rad

    def at(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position [m], velocity [m/s] and acceleration [m/s^2] at ``t_s``; each ``(m, 3)``."""
        pos, vel, acc = self.circle.at(t_s)
        if t_s >= self.blend_s:
            return pos, vel, acc
        s, ds, dds = smoothstep5(t_s / self.blend_s)
        ds, dds = ds / self.blend_s, dds / self.blend_s ** 2
        gap = pos - self.start_w_m
        return (self.start_w_m + s * gap, s * vel + ds * gap,
                s * acc + 2.0 * ds * vel + dds * gap)

    def yaw_at(self, t_s: float) -> np.ndarray:
        """Yaw reference [rad] at ``t_s``, ``(m,)``."""
        if t_s >= self.blend_s:
            return self.yaw_rad
        s = smoothstep5(t_s / self.blend_s)[0]
        return self.start_yaw_rad + s * (self.yaw_rad - self.start_yaw_rad)

    @property
    def initial_yaw_rad(self) -> np.ndarray:
        """Yaw reference at t = 0, ``(m,)`` [rad]."""
        return self.start_yaw_rad


def make_reference(scenario, indices=None):
    """The reference of the agents ``indices`` (default all) of ``scenario``: the circles, or
    blended into from the initial states with ``controller.reference_shaping.blend_s`` > 0."""
    agents = list(scenario.agents) if indices is None else [scenario.agents[i] for i in indices]
    circle = CircleReference.from_agents(agents)
    blend_s = scenario.controller.reference_shaping.blend_s
    if blend_s <= 0.0:
        return circle
    return BlendedReference(circle, np.array([a.initial.position_w_m for a in agents]),
                            np.array([a.initial.euler_rad[2] for a in agents]), blend_s)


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
