"""Plant integration, fault schedule and divergence guard."""

import numpy as np
import pytest

from quav_core.errors import DivergenceError
from quav_sim.world.faults import FaultSchedule
from quav_sim.world.guard import check_command, check_state
from quav_sim.world.plant import QuadrotorFleet

MASS, G = 1.4, 9.8
INERTIA = np.array([0.0211, 0.0219, 0.0366])


def test_hover_is_an_equilibrium_and_free_fall_is_exact():
    plant = QuadrotorFleet(MASS, G, INERTIA)
    x = np.zeros((2, 12))
    thrust = np.array([MASS * G, 0.0])
    for _ in range(1000):
        x = plant.step(x, thrust, np.zeros((2, 3)), np.ones((2, 4)), 1e-3)
    np.testing.assert_allclose(x[0], 0.0, atol=1e-12)
    assert x[1, 2] == pytest.approx(-0.5 * G * 1.0 ** 2, rel=1e-12)
    assert x[1, 5] == pytest.approx(-G * 1.0, rel=1e-12)


def test_rk4_is_fourth_order():
    plant = QuadrotorFleet(MASS, G, INERTIA)
    x0 = np.zeros((1, 12))
    x0[0, 6:9] = [0.2, -0.1, 0.3]
    x0[0, 9:12] = [1.0, -2.0, 0.5]
    thrust, torque = np.array([15.0]), np.array([[0.01, -0.02, 0.005]])

    def integrate(steps):
        x = x0
        for _ in range(steps):
            x = plant.step(x, thrust, torque, np.ones((1, 4)), 0.5 / steps)
        return x
    ref = integrate(4096)
    err1 = np.abs(integrate(64) - ref).max()
    err2 = np.abs(integrate(128) - ref).max()
    assert 12.0 < err1 / err2 < 20.0          # 2^4 = 16


def test_fault_factors_scale_the_actuators():
    plant = QuadrotorFleet(MASS, G, INERTIA)
    x = np.zeros((1, 12))
    factors = np.array([[0.4, 0.6, 0.5, 0.3]])
    d = plant.derivative(x, np.array([MASS * G]), np.array([[0.1, 0.1, 0.1]]), factors)
    assert d[0, 5] == pytest.approx(0.4 * G - G)
    np.testing.assert_allclose(d[0, 9:12], np.array([0.6, 0.5, 0.3]) * 0.1 / INERTIA)


def test_fault_schedule(paper):
    sched = FaultSchedule(paper)
    np.testing.assert_array_equal(sched.factors(9.999), np.ones((4, 4)))
    k = sched.factors(10000 * 0.001)
    np.testing.assert_array_equal(k[0], [0.4, 0.6, 0.5, 0.3])
    np.testing.assert_array_equal(k[1:], np.ones((3, 4)))
    assert sched.factors(45.0)[2].tolist() == [0.4, 0.5, 0.3, 0.6]
    assert [sched.onset_s(i) for i in range(4)] == [10.0, 30.0, 40.0, None]


def test_guard_names_agent_and_time(paper):
    names = paper.agent_names
    x = np.zeros((4, 12))
    x[2, 7] = 1.5
    with pytest.raises(DivergenceError) as info:
        check_state(names, 3.25, x, np.zeros((4, 3)), paper.guard)
    assert info.value.agent == 'quav3' and info.value.t_s == 3.25
    assert 'roll or pitch' in str(info.value)
    thrust = np.array([10.0, np.nan, 10.0, 10.0])
    with pytest.raises(DivergenceError, match='quav2 diverged at t = 1.000 s: command'):
        check_command(names, 1.0, thrust, np.zeros((4, 3)), paper.guard)
