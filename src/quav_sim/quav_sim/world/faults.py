"""Actuator fault schedule: steps in each agent's effectiveness factors (1 = healthy)."""

import numpy as np

from quav_core.config import Scenario

# Sim times are k * period; a fault at 10.0 s takes effect at the step whose time rounds to it.
_TIME_TOLERANCE_S = 1e-9


class FaultSchedule:
    """Piecewise-constant factors [k1 thrust, k2 k3 k4 torques] per agent, ``(n, 4)``."""

    def __init__(self, scenario: Scenario):
        self.n = scenario.n_agents
        self.events = sorted(((f.time_s, scenario.agent_index(f.agent), np.array(f.factors))
                              for f in scenario.faults), key=lambda e: e[0])
        self._cache: tuple[int, np.ndarray] | None = None

    def factors(self, t_s: float) -> np.ndarray:
        """Factors in force at ``t_s`` [s], ``(n, 4)`` (the same array while none changes:
        do not modify it)."""
        in_force = sum(1 for time_s, _, _ in self.events if time_s <= t_s + _TIME_TOLERANCE_S)
        if self._cache is not None and self._cache[0] == in_force:
            return self._cache[1]
        k = np.ones((self.n, 4))
        for time_s, agent, factors in self.events[:in_force]:
            k[agent] = factors
        self._cache = (in_force, k)
        return k

    def onset_s(self, agent: int) -> float | None:
        """Time of the first event that makes ``agent`` faulty (some factor < 1), or None."""
        for time_s, who, factors in self.events:
            if who == agent and np.any(factors < 1.0):
                return float(time_s)
        return None
