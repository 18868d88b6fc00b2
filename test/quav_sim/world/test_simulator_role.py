"""The simulator role's lost agent (distributed.on_agent_loss continue): taken out of the plant
and of the guard, the others integrated as before."""

import numpy as np
import pytest

from conftest import scenario_with
from quav_core.config import resolve_delay
from quav_core.errors import DivergenceError
from quav_sim.world.simulator_role import SimulatorRole


def test_a_lost_agent_stays_at_rest_where_it_was_and_the_guard_leaves_it_alone(paper_raw):
    sc = resolve_delay(scenario_with(paper_raw), distributed=True)
    both, alone = SimulatorRole(sc), SimulatorRole(sc)
    hover = np.full(4, 1.4 * 9.8)
    torque = np.zeros((4, 3))
    for k in range(5):
        for sim in (both, alone):
            sim.observe(k)
            sim.accept(k, hover, torque)
            sim.integrate()
    alone.lose(2)
    frozen = alone.state[2].copy()
    assert (frozen[3:6] == 0.0).all() and (frozen[9:12] == 0.0).all()
    bad = hover.copy()
    bad[2] = 1e9                     # the guard's thrust bound, for the lost agent only
    for k in range(5, 10):
        both.observe(k)
        alone.observe(k)
        both.accept(k, hover, torque)
        alone.accept(k, bad, torque)
        both.integrate()
        alone.integrate()
    np.testing.assert_array_equal(alone.state[2], frozen)
    live = [0, 1, 3]
    np.testing.assert_array_equal(alone.state[live], both.state[live])
    with pytest.raises(DivergenceError):
        both.accept(10, bad, torque)
