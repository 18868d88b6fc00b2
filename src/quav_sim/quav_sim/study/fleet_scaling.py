"""Larger fleets for the scaling benchmark: the paper scenario with ``n`` agents on a ring.

Agent i (0-based) flies the first agent's circle with phase ``2 pi i / n``, starts at 0.8 of
the circle's radius at that phase with the paper's small yaw offsets, and talks to agents
i - 1 and i + 1 (the paper's ring 1-2-3-4-1 for n = 4). The faults of the base scenario stay
on the agents they name.
"""

import copy
import math

from quav_core.config import scenario_from_dict, scenario_to_dict, Scenario
from quav_core.errors import ConfigError


def ring_fleet(base: Scenario, n: int) -> Scenario:
    """``base`` with ``n`` agents (n >= 3) on a ring graph."""
    if n < 3:
        raise ConfigError('agents', n, 'at least 3 agents for a ring')
    raw = scenario_to_dict(base)
    template = raw['agents'][0]
    radius = float(template['reference']['radius_m'])
    center = list(template['reference']['center_w_m'])
    agents = []
    for i in range(n):
        agent = copy.deepcopy(template)
        phase = 2.0 * math.pi * i / n
        agent['name'] = f'quav{i + 1}'
        agent['reference']['phase_rad'] = phase
        agent['initial']['position_w_m'] = [center[0] + 0.8 * radius * math.cos(phase),
                                            center[1] + 0.8 * radius * math.sin(phase),
                                            center[2]]
        agent['initial']['euler_rad'] = [0.0, 0.0, 0.05 * (i % 4)]
        agents.append(agent)
    raw['agents'] = agents
    raw['graph'] = {'adjacency': [[1 if (j - i) % n in (1, n - 1) else 0 for j in range(n)]
                                  for i in range(n)]}
    names = {a['name'] for a in agents}
    raw['faults'] = [f for f in raw.get('faults', []) if f['agent'] in names]
    raw['name'] = f"{raw['name']}-ring{n}"
    return scenario_from_dict(raw)
