"""Every controller honours the FormationController contract."""

import numpy as np
import pytest

from quav_controller.factory import CONTROLLERS, make_controller
from quav_controller.interface import ERROR_ROWS, FormationController
from quav_controller.neighbour_inbox import NeighbourInbox
from quav_sim.world.plant import initial_state


def near_hover_state(paper, rng):
    x = initial_state(paper.agents)
    x[:, 3:] += rng.normal(scale=0.05, size=(paper.n_agents, 9))
    return x


@pytest.mark.parametrize('kind', sorted(CONTROLLERS))
def test_contract(paper, kind):
    rng = np.random.default_rng(11)
    ctrl = make_controller(paper, tuple(range(4)), kind)
    assert isinstance(ctrl, FormationController)
    assert ctrl.agent_names == ('quav1', 'quav2', 'quav3', 'quav4')
    inbox = NeighbourInbox(paper.graph.adjacency, tuple(range(4)), 0)
    x = near_hover_state(paper, rng)
    for k in range(5):
        t = k * paper.timing.control_period_s
        own = ctrl.local_errors(t, x)
        assert own.shape == (4, ERROR_ROWS, 3)
        inbox.put_all(k, own)
        cmd = ctrl.step(t, x, own, inbox.sums(k))
        assert cmd.thrust_n.shape == (4,) and cmd.torque_b_nm.shape == (4, 3)
        assert np.all(np.isfinite(cmd.thrust_n)) and np.all(np.isfinite(cmd.torque_b_nm))
        assert np.all(cmd.thrust_n > 0)
        assert ctrl.attitude_ref_rad.shape == (4, 3)
        assert ctrl.nussbaum_xi.shape == (4, 3) and ctrl.nussbaum_zeta.shape == (4, 3)
    pos, vel, acc = ctrl.reference_at(0.0)
    assert pos.shape == vel.shape == acc.shape == (4, 3)


@pytest.mark.parametrize('kind', sorted(CONTROLLERS))
def test_one_agent_instance_equals_fleet_instance(paper, kind):
    """What a controller node computes equals the in-process fleet, row for row."""
    rng = np.random.default_rng(5)
    fleet = make_controller(paper, tuple(range(4)), kind)
    singles = [make_controller(paper, (i,), kind) for i in range(4)]
    fleet_inbox = NeighbourInbox(paper.graph.adjacency, tuple(range(4)), 0)
    inboxes = [NeighbourInbox(paper.graph.adjacency, (i,), 0) for i in range(4)]
    x = near_hover_state(paper, rng)
    for k in range(20):
        t = k * paper.timing.control_period_s
        own = fleet.local_errors(t, x)
        fleet_inbox.put_all(k, own)
        cmd = fleet.step(t, x, own, fleet_inbox.sums(k))
        for i, single in enumerate(singles):
            own_i = single.local_errors(t, x[i:i + 1])
            np.testing.assert_array_equal(own_i[0], own[i])
            for j in inboxes[i].senders:       # one message per neighbour, as a node gets them
                inboxes[i].put(j, k, own[j])
            cmd_i = single.step(t, x[i:i + 1], own_i, inboxes[i].sums(k))
            np.testing.assert_allclose(cmd_i.thrust_n[0], cmd.thrust_n[i], rtol=1e-14)
            np.testing.assert_allclose(cmd_i.torque_b_nm[0], cmd.torque_b_nm[i], rtol=1e-13,
                                       atol=1e-15)
        x = x + rng.normal(scale=1e-4, size=x.shape)


def test_hover_on_reference_needs_hover_thrust(paper, paper_raw):
    """At rest on a resting reference with Y = 1 the thrust is m g and the torque zero."""
    from conftest import scenario_with
    for agent in paper_raw['agents']:
        agent['reference'].update(radius_m=0.0, climb_rate_m_s=0.0, yaw_rad=0.0)
        agent['initial'].update(position_w_m=[0.0, 0.0, 0.0], euler_rad=[0.0, 0.0, 0.0])
    scenario = scenario_with(paper_raw)
    for kind in sorted(CONTROLLERS):
        ctrl = make_controller(scenario, tuple(range(4)), kind)
        x = initial_state(scenario.agents)
        own = ctrl.local_errors(0.0, x)
        cmd = ctrl.step(0.0, x, own, np.zeros_like(own))
        np.testing.assert_allclose(cmd.thrust_n, 1.4 * 9.8, rtol=1e-9)
        np.testing.assert_allclose(cmd.torque_b_nm, 0.0, atol=1e-12)


def test_unknown_kind_is_a_config_error(paper):
    from quav_core.errors import ConfigError
    with pytest.raises(ConfigError, match='controller.type'):
        make_controller(paper, (0,), 'lqr')
