"""Ring fleets of the scaling benchmark."""

import numpy as np
import pytest

from conftest import PAPER_YAML
from quav_core.config import load_scenario
from quav_core.errors import ConfigError
from quav_sim.run.engine import InProcessEngine
from quav_sim.study.fleet_scaling import ring_fleet

PAPER = load_scenario(PAPER_YAML)


def test_four_agents_keep_the_paper_ring_and_faults():
    sc = ring_fleet(PAPER, 4)
    assert np.array_equal(np.array(sc.graph.adjacency), np.array(PAPER.graph.adjacency))
    assert sc.faults == PAPER.faults
    assert sc.agent_names == PAPER.agent_names


def test_large_ring_flies_and_detects():
    sc = ring_fleet(PAPER, 16)
    adj = np.array(sc.graph.adjacency)
    assert adj.sum(axis=1).tolist() == [2] * 16 and np.array_equal(adj, adj.T)
    result = InProcessEngine(sc).run(duration_s=0.5)
    assert result.diverged is None and result.steps_done == 500
    phases = [a.reference.phase_rad for a in sc.agents]
    assert np.allclose(np.diff(phases), 2 * np.pi / 16)


def test_too_small_a_ring_is_refused():
    with pytest.raises(ConfigError, match='agents'):
        ring_fleet(PAPER, 2)
