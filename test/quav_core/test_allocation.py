"""The priority allocation (PX4's sequential desaturation) and the achieved-wrench model."""

import numpy as np
import pytest

from quav_core.allocation import AchievedWrench, MotorLagCompensation, PriorityAllocator
from quav_core.attainable import max_hover_torque_nm
from quav_sim.world.rotors import RotorModel

GEOMETRY = ('x', 0.225, 0.016)          # the 1.4 kg vehicle of config/realistic.yaml
F_MAX_N = 9.0
WEIGHT_N = 1.4 * 9.8


def _wrench(allocator, f):
    thrust, torque = allocator.wrench(f)
    return np.column_stack((thrust, torque))


@pytest.mark.parametrize('layout', ['x', '+'])
@pytest.mark.parametrize('airmode', [False, True])
def test_a_feasible_demand_is_allocated_exactly(layout, airmode):
    alloc = PriorityAllocator(layout, 0.225, 0.016, F_MAX_N, airmode=airmode)
    rng = np.random.default_rng(3)
    f = rng.uniform(0.5, F_MAX_N - 0.5, (200, 4))        # strictly inside the box
    demand = f @ alloc.allocation.T
    got = alloc.allocate(demand[:, 0], demand[:, 1:])
    np.testing.assert_allclose(got, f, rtol=0, atol=1e-12)


@pytest.mark.parametrize('airmode', [False, True])
def test_every_allocation_is_inside_the_box(airmode):
    alloc = PriorityAllocator(*GEOMETRY, F_MAX_N, airmode=airmode)
    rng = np.random.default_rng(4)
    thrust = rng.uniform(-10.0, 60.0, 2000)
    torque = rng.normal(0.0, [2.0, 2.0, 1.0], (2000, 3))
    f = alloc.allocate(thrust, torque)
    assert f.min() >= 0.0 and f.max() <= F_MAX_N


def test_yaw_is_given_up_first_and_gets_what_fits():
    """The paper's start asks 13.8 N m of yaw at hover: thrust and roll/pitch are kept, and
    the yaw torque is the largest the rotors can give there (the linear program's 0.22 N m)."""
    alloc = PriorityAllocator(*GEOMETRY, F_MAX_N)
    got = _wrench(alloc, alloc.allocate(np.array([WEIGHT_N]), np.array([[0.0, 0.0, 13.8]])))[0]
    best = max_hover_torque_nm(alloc.allocation, F_MAX_N, WEIGHT_N, axis=2)
    np.testing.assert_allclose(got[:3], [WEIGHT_N, 0.0, 0.0], atol=1e-12)
    assert got[3] == pytest.approx(best, rel=1e-9)
    assert best == pytest.approx(0.21952, rel=1e-9)      # 2 c_tau (m g / 2)


def test_too_much_thrust_is_lowered_and_roll_pitch_kept():
    alloc = PriorityAllocator(*GEOMETRY, F_MAX_N)
    got = _wrench(alloc, alloc.allocate(np.array([40.0]), np.array([[0.2, 0.1, 0.0]])))[0]
    np.testing.assert_allclose(got[1:], [0.2, 0.1, 0.0], atol=1e-12)
    assert got[0] < 4 * F_MAX_N


def test_airmode_raises_the_thrust_to_keep_roll():
    """At 2 N of thrust a roll of 0.5 N m needs a rotor below 0: without airmode (PX4's
    default) the roll is scaled down at that thrust, with airmode the thrust rises instead."""
    demand_t, demand_m = np.array([2.0]), np.array([[0.5, 0.0, 0.0]])
    plain = _wrench(PriorityAllocator(*GEOMETRY, F_MAX_N), PriorityAllocator(
        *GEOMETRY, F_MAX_N).allocate(demand_t, demand_m))[0]
    air_alloc = PriorityAllocator(*GEOMETRY, F_MAX_N, airmode=True)
    air = _wrench(air_alloc, air_alloc.allocate(demand_t, demand_m))[0]
    assert plain[0] == pytest.approx(2.0) and plain[1] < 0.5
    assert air[1] == pytest.approx(0.5) and air[0] > 2.0


def test_ideal_rotors_allocate_every_demand_exactly():
    """max_thrust_n None: the rotor model's ideal rotors (no limit, not even at 0)."""
    alloc = PriorityAllocator(*GEOMETRY, None)
    f = alloc.allocate(np.array([400.0, 13.72]), np.array([[0.0, 0.0, 0.5], [0.0, 0.0, 13.8]]))
    assert f.min() < 0.0
    np.testing.assert_allclose(_wrench(alloc, f), [[400.0, 0.0, 0.0, 0.5],
                                                    [13.72, 0.0, 0.0, 13.8]], atol=1e-9)


def test_ideal_achieved_wrench_is_the_ideal_rotor_model():
    model = AchievedWrench(1, *GEOMETRY, None, 0.0, 0.001)
    rotors = RotorModel(1, *GEOMETRY, None, 0.0, 0.001)
    torque = np.array([[0.0, 0.0, 13.8]])
    np.testing.assert_allclose(np.concatenate(model.step(np.array([13.72]), torque), axis=None),
                               np.concatenate(rotors.step(0.0, np.array([13.72]), torque),
                                              axis=None), atol=1e-12)


def test_achieved_wrench_equals_the_healthy_rotor_model():
    """The flight controller's model of its rotors (clip, lag) is the simulator's rotor model
    without faults: the same wrench at every step of a random command sequence."""
    h, tau = 0.001, 0.02
    model = AchievedWrench(3, *GEOMETRY, F_MAX_N, tau, h)
    rotors = RotorModel(3, *GEOMETRY, F_MAX_N, tau, h)
    rng = np.random.default_rng(5)
    for k in range(300):
        thrust = rng.uniform(0.0, 45.0, 3)
        torque = rng.normal(0.0, 1.0, (3, 3))
        a_t, a_m = model.step(thrust, torque)
        r_t, r_m = rotors.step(k * h, thrust, torque)
        np.testing.assert_allclose(a_t, r_t, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a_m, r_m, rtol=0, atol=1e-12)


def test_achieved_wrench_lags_a_step_by_the_motor_time_constant():
    h, tau = 0.001, 0.02
    model = AchievedWrench(1, *GEOMETRY, F_MAX_N, tau, h)
    model.step(np.array([10.0]), np.zeros((1, 3)))
    thrusts = [model.step(np.array([20.0]), np.zeros((1, 3)))[0][0] for _ in range(20)]
    expected = 20.0 - 10.0 * np.exp(-np.arange(1, 21) * h / tau)
    np.testing.assert_allclose(thrusts, expected, rtol=1e-12)


def test_lag_compensation_makes_the_rotors_follow_with_its_own_time_constant():
    """Through the simulator's own rotor model (not the compensator's): a step of the
    allocated thrusts inside the limits is reached as exp(-t / tau_c), not exp(-t / tau)."""
    h, tau, tau_c = 0.001, 0.072, 0.02
    allocator = PriorityAllocator(*GEOMETRY, F_MAX_N)
    compensation = MotorLagCompensation(1, F_MAX_N, tau, tau_c, h)
    rotors = RotorModel(1, *GEOMETRY, F_MAX_N, tau, h)
    start, target = np.full((1, 4), 3.0), np.array([[3.0, 3.6, 3.3, 3.0]])
    command, reached = compensation.step(start)
    rotors.step(0.0, *allocator.wrench(command))
    got = []
    for k in range(1, 101):
        command, reached = compensation.step(target)
        thrust, torque = rotors.step(k * h, *allocator.wrench(command))
        np.testing.assert_allclose(np.column_stack((thrust, torque)),
                                   _wrench(allocator, reached), atol=1e-12)
        got.append(reached[0])
    expected = target - (target - start) * np.exp(-np.arange(1, 101)[:, None] * h / tau_c)
    np.testing.assert_allclose(np.array(got), expected, rtol=0, atol=1e-12)
    # without it, the same rotors are 3.6 times slower: after tau_c, 63 % against 24 %
    assert 1.0 - np.exp(-tau_c / tau) < 0.25


def test_lag_compensation_is_bounded_by_the_rotor_limits():
    h, tau, tau_c = 0.001, 0.072, 0.02
    compensation = MotorLagCompensation(2, F_MAX_N, tau, tau_c, h)
    compensation.step(np.full((2, 4), 4.0))
    rng = np.random.default_rng(3)
    for _ in range(200):
        command, reached = compensation.step(rng.uniform(0.0, F_MAX_N, (2, 4)))
        assert (command >= 0.0).all() and (command <= F_MAX_N).all()
        assert (reached >= 0.0).all() and (reached <= F_MAX_N).all()
    # an allocation at the limit is reached as fast as the saturated motor allows, no faster
    compensation = MotorLagCompensation(1, F_MAX_N, tau, tau_c, h)
    compensation.step(np.zeros((1, 4)))
    command, reached = compensation.step(np.full((1, 4), F_MAX_N))
    np.testing.assert_allclose(command, F_MAX_N)
    np.testing.assert_allclose(reached, F_MAX_N * (1.0 - np.exp(-h / tau)), rtol=1e-12)


@pytest.mark.parametrize('tau, tau_c', [(0.02, 0.02), (0.02, 0.03), (0.02, 0.0)])
def test_lag_compensation_that_does_not_speed_the_motors_up_is_refused(tau, tau_c):
    with pytest.raises(ValueError, match='compensation_s'):
        MotorLagCompensation(1, F_MAX_N, tau, tau_c, 0.001)


def test_bad_limit_is_refused():
    with pytest.raises(ValueError):
        PriorityAllocator(*GEOMETRY, 0.0)
