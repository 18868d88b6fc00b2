"""The saturation-aware Nussbaum controller and the anti-windup of the built-ins."""

import numpy as np
import pytest

from quav_controller.factory import make_controller
from quav_controller.interface import Command
from quav_core.config import load_scenario
from quav_core.state_layout import initial_states

from conftest import REALISTIC_YAML

SETS = ['allocation.enabled=true', 'controller.reference_shaping.blend_s=1.0']


def _run(kind, steps, feedback, sets=()):
    """Commands of ``steps`` steps of controller ``kind`` from the initial state (held), with
    ``feedback(demanded) -> (allocated, achieved)`` told after each step."""
    sc = load_scenario(REALISTIC_YAML, SETS + list(sets))
    ctrl = make_controller(sc, tuple(range(sc.n_agents)), kind)
    x = initial_states(sc.agents)
    out = []
    for k in range(steps):
        t = k * sc.timing.control_period_s
        own = ctrl.local_errors(t, x)
        cmd = ctrl.step(t, x, own, np.zeros_like(own))
        if feedback is not None:
            ctrl.actuation(cmd, *feedback(cmd))
        out.append(np.concatenate((cmd.thrust_n, cmd.torque_b_nm.ravel())))
    return np.array(out), ctrl


def test_without_saturation_it_is_the_papers_law():
    """Every input delivered (achieved = demanded): the auxiliary systems stay 0 and the
    commands are the Nussbaum controller's, bit for bit."""
    plain = ['controller.anti_windup=false']
    paper, _ = _run('nussbaum', 200, None, plain)
    sat, ctrl = _run('nussbaum_sat', 200, lambda cmd: (cmd, cmd), plain)
    np.testing.assert_array_equal(sat, paper)
    assert not ctrl.aux_velocity.any() and not ctrl.aux_rate.any()


def test_the_auxiliary_system_follows_what_was_not_delivered():
    """A yaw torque delivered at half its demand: e_da' = -K e_da + J^-1 dM, so e_da moves
    the way of dM and settles near dM / K (a discrete exact first-order system)."""
    def half_yaw(cmd):
        torque = cmd.torque_b_nm.copy()
        torque[:, 2] *= 0.5
        got = Command(cmd.thrust_n, torque)
        return got, got
    _, ctrl = _run('nussbaum_sat', 50, half_yaw)
    assert np.all(ctrl.aux_rate[:, :2] == 0.0)
    assert np.any(ctrl.aux_rate[:, 2] != 0.0)


@pytest.mark.parametrize('kind', ['nussbaum', 'pid'])
def test_anti_windup_holds_the_states_of_saturated_axes(kind):
    """With the thrust never delivered as demanded, conditional integration keeps xi (or the
    position integrators) at their initial values; the torque axes, delivered, advance."""
    def no_thrust(cmd):
        got = Command(cmd.thrust_n * 0.5, cmd.torque_b_nm)
        return got, got
    _, ctrl = _run(kind, 50, no_thrust, ['controller.anti_windup=true'])
    if kind == 'nussbaum':
        sc = load_scenario(REALISTIC_YAML)
        np.testing.assert_array_equal(ctrl.nussbaum_xi,
                                      np.tile(sc.controller.nussbaum.xi0, (4, 1)))
        assert np.any(ctrl.nussbaum_zeta != np.tile(sc.controller.nussbaum.zeta0, (4, 1)))
    else:
        assert not ctrl._int_pos.any() and ctrl._int_att.any()


def test_leakage_pulls_the_nussbaum_variables_back_to_their_start():
    """sigma-modification: with no adaptation input (e u = 0) xi - xi0 shrinks by (1 - h sigma)
    a step; sigma 0 leaves it alone (the paper's law)."""
    from quav_controller.nussbaum_controller import _nussbaum_update, GAMMA, LEAKAGE, PERIOD
    h, sigma = 0.001, 0.5
    params = np.zeros((2, 4))
    params[:, GAMMA], params[:, PERIOD], params[:, LEAKAGE] = 1.0, h, sigma
    origin = np.full((2, 3), -4.7566)
    var = np.full((1, 3), -4.0)
    zero = np.zeros((1, 3))
    new, out = np.empty((1, 3)), np.empty((1, 3))
    _nussbaum_update(var, zero, zero, params, origin, 0, new, out)
    np.testing.assert_allclose(new - origin[0], (1 - h * sigma) * (var - origin[0]), rtol=1e-12)
    params[:, LEAKAGE] = 0.0
    _nussbaum_update(var, zero, zero, params, origin, 0, new, out)
    np.testing.assert_array_equal(new, var)


INTEGRAL = ['controller.integral.velocity_gain=[1.0, 1.0, 1.0]',
            'controller.integral.rate_gain=[30.0, 30.0, 30.0]']
NO_INTEGRAL = ['controller.integral.velocity_gain=[0, 0, 0]',
               'controller.integral.rate_gain=[0, 0, 0]']


def test_integral_action_adds_the_integrals_of_the_velocity_and_rate_errors():
    """u of eq 27 gets - K_iv int e2 and ua of eq 40 - K_ir int e4 (the integrals summed
    over the steps before, h e a step); the errors themselves are the law's without them."""
    sc = load_scenario(REALISTIC_YAML, SETS + INTEGRAL)
    indices = tuple(range(sc.n_agents))
    ctrl = make_controller(sc, indices, 'nussbaum')
    plain = make_controller(load_scenario(REALISTIC_YAML, SETS + NO_INTEGRAL), indices,
                            'nussbaum')
    x = initial_states(sc.agents)
    x[:, 9:12] = [0.1, -0.2, 0.05]             # body rates, so that e4 is not 0
    h = sc.timing.control_period_s
    vel_int, rate_int = np.zeros((sc.n_agents, 3)), np.zeros((sc.n_agents, 3))
    for k in range(3):
        own = ctrl.local_errors(k * h, x)
        nsum = np.zeros_like(own)
        u, e2 = ctrl._position_law(k * h, x, own, nsum)
        u0, e2_plain = plain._position_law(k * h, x, own, nsum)
        np.testing.assert_array_equal(e2, e2_plain)
        np.testing.assert_allclose(u - u0, -1.0 * vel_int, rtol=0, atol=1e-12)
        ua, e4, _ = ctrl._attitude_law(x, own, nsum)
        ua0, e4_plain, _ = plain._attitude_law(x, own, nsum)
        np.testing.assert_array_equal(e4, e4_plain)
        np.testing.assert_allclose(ua - ua0, -30.0 * rate_int, rtol=0, atol=1e-12)
        vel_int, rate_int = vel_int + h * e2, rate_int + h * e4
        np.testing.assert_allclose(ctrl.velocity_integral, vel_int, rtol=0, atol=1e-15)
        np.testing.assert_allclose(ctrl.rate_integral, rate_int, rtol=0, atol=1e-15)
    assert np.abs(vel_int).min() > 0.0 and np.abs(rate_int).min() > 0.0


@pytest.mark.parametrize('kind', ['nussbaum_sat', 'afo'])
def test_anti_windup_holds_the_integrals_of_the_saturated_axes(kind):
    """Thrust never delivered as demanded, the yaw torque 0.01 N m short: the velocity integral
    and the yaw-rate integral keep their initial 0, the roll and pitch ones advance."""
    def short(cmd):
        torque = cmd.torque_b_nm.copy()
        torque[:, 2] -= 0.01
        got = Command(cmd.thrust_n * 0.5, torque)
        return got, got
    _, held = _run(kind, 50, short, ['controller.anti_windup=true'] + INTEGRAL)
    assert not held.velocity_integral.any() and not held.rate_integral[:, 2].any()
    assert held.rate_integral[:, :2].all()
    _, free = _run(kind, 50, lambda cmd: (cmd, cmd), ['controller.anti_windup=true'] + INTEGRAL)
    assert free.velocity_integral.all() and free.rate_integral.all()
