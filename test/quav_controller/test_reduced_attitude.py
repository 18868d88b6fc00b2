"""The three-rotor controller (quav_controller.reduced_attitude) on the plant with one rotor
failed: it holds the relaxed hover, catches a vehicle that does not spin yet, and its rotor
thrusts stay inside the rotors' limits."""

import numpy as np
import pytest

from quav_controller.reduced_attitude import ReducedAttitudeController, spin_schedule
from quav_core.config import RotorLoss
from quav_core.rotor_geometry import allocation_matrix
from quav_core.state_layout import P, PITCH, PX, PY, PZ, R, ROLL, STATE_SIZE
from quav_sim.world.plant import AIR_SIZE, QuadrotorFleet, WIND0

MASS_KG, G = 1.4, 9.8
INERTIA = np.array([0.0211, 0.0219, 0.0366])
DAMPING = np.array([0.0, 0.0, 0.0135])
MAX_THRUST_N = 9.0
MOTOR_TIME_CONSTANT_S = 0.02
BODY_DRAG = np.array([0.35, 0.35, 0.5])      # [N s/m] config/vehicles/quav_1p4kg.yaml
DT_S = 0.001
ALLOCATION = allocation_matrix('x', 0.225, 0.016)


def fly(ctrl, state, rotor_n, duration_s, failed=0, wind_w_m_s=None):
    """Close the loop: the controller's thrusts through a first-order motor lag, rotor
    ``failed`` at 0, on the plant with rotational drag (and, with ``wind_w_m_s`` [m/s; world],
    that wind through the body drag BODY_DRAG). Returns the states (steps, 12) and the
    commanded thrusts (steps, 4)."""
    plant = QuadrotorFleet(MASS_KG, G, INERTIA,
                           (0.0, 0.0, 0.0) if wind_w_m_s is None else BODY_DRAG, DAMPING)
    decay = 1.0 - np.exp(-DT_S / MOTOR_TIME_CONSTANT_S)
    x = state.reshape(1, STATE_SIZE).copy()
    f = rotor_n.astype(float).copy()
    air = None
    if wind_w_m_s is not None:
        air = np.zeros((1, AIR_SIZE))
        air[0, WIND0:WIND0 + 3] = wind_w_m_s
    states, commands = [], []
    for _ in range(int(round(duration_s / DT_S))):
        cmd = ctrl.rotor_thrust_n(x[0], DT_S)
        commands.append(cmd)
        f += (cmd - f) * decay
        f[failed] = 0.0
        wrench = ALLOCATION @ f
        x = plant.step_arrays(x, wrench[:1], np.ascontiguousarray(wrench[None, 1:]),
                              np.ones((1, 4)), DT_S, air=air)
        states.append(x[0].copy())
    return np.array(states), np.array(commands)


def controller(failed=0, hold=(0.0, 0.0, 0.0), disturbance=None, **gains):
    return ReducedAttitudeController(ALLOCATION, failed, MASS_KG, G, INERTIA, DAMPING,
                                     MAX_THRUST_N, RotorLoss(**gains), hold, disturbance)


def test_it_holds_the_relaxed_hover():
    ctrl = controller()
    hover = ctrl.schedule.hover
    state = np.zeros(STATE_SIZE)
    n = hover.n_b                       # world up in the body frame: roll, pitch from it
    state[ROLL], state[PITCH] = np.arctan2(n[1], n[2]), -np.arcsin(n[0])
    state[P:R + 1] = hover.omega_b_rad_s
    states, _ = fly(ctrl, state, hover.rotor_thrust_n, 10.0)
    assert np.abs(states[:, PX:PZ + 1]).max() < 0.05
    assert states[-1, R] == pytest.approx(hover.omega_b_rad_s[2], rel=0.02)


def test_it_catches_a_vehicle_that_does_not_spin_yet():
    """From hover at rest with the opposite rotor already at 0: the spin builds up (its time
    constant J_z / gamma is 2.7 s) and the vehicle holds within 0.15 m from 2 s on."""
    ctrl = controller()
    states, commands = fly(ctrl, np.zeros(STATE_SIZE),
                           np.array([0.0, 0.0, MASS_KG * G / 2, MASS_KG * G / 2]), 12.0)
    after = slice(int(2.0 / DT_S), None)
    assert np.hypot(states[after, PX], states[after, PY]).max() < 0.15
    assert np.abs(states[after, PZ]).max() < 0.15
    assert states[-1, R] == pytest.approx(ctrl.schedule.hover.omega_b_rad_s[2], rel=0.05)
    assert commands.min() >= 0.0 and commands.max() <= MAX_THRUST_N
    assert (commands[:, 0] == 0.0).all()


def test_the_loop_scheduled_on_the_spin_takes_back_the_tip():
    """A rotor failed in hover, switched at once, the opposite rotor through the 20 ms lag:
    the vehicle tips towards the failed rotor before it spins and drifts. The ICRA 2014
    cascade at its gentle gains (1.2 rad/s, 0.25 rad) is still 0.9 m away 2 s after; a loop
    slow at rest and fast once spinning (1.2 -> 4 rad/s, 0.5 rad) within 0.3 m."""
    def drift(**gains):
        ctrl = controller(**gains)
        states, _ = fly(ctrl, np.zeros(STATE_SIZE), np.full(4, MASS_KG * G / 4), 6.0)
        after = slice(int(2.0 / DT_S), None)
        return np.hypot(states[after, PX], states[after, PY]).max(), \
            np.abs(states[after, PZ]).max()
    gentle = drift()
    scheduled = drift(position_freq_rad_s=4.0, position_freq_at_rest_rad_s=1.2,
                      max_tilt_rad=0.5, rho=0.3)
    assert gentle[0] > 0.8
    assert scheduled[0] < 0.3 and scheduled[1] < 0.1


def test_the_wind_handed_over_at_the_switch_keeps_the_worst_direction_closer():
    """A 2 m/s wind from each of 4 directions, the vehicle in hover tilted into it (its thrust
    against the 0.7 N of drag), rotor 3 failing at once: with the wind's force per unit mass
    handed over (what quav_controller.disturbance_estimate estimates before the switch) the
    worst direction's drift from 2 s on is 0.23 m; with the integral starting from zero
    0.32 m, the wanted axis swinging upright first and the wind then pushing the vehicle."""
    fast = dict(position_freq_rad_s=4.0, position_freq_at_rest_rad_s=1.2, max_tilt_rad=0.5,
                rho=0.3)
    worst = {False: 0.0, True: 0.0}
    for angle in np.radians(np.arange(0, 360, 90)):
        wind = 2.0 * np.array([np.cos(angle), np.sin(angle), 0.0])
        force = BODY_DRAG * wind                           # at rest, level: R = I
        state = np.zeros(STATE_SIZE)
        state[PITCH] = -np.arctan(force[0] / (MASS_KG * G))
        state[ROLL] = np.arctan(force[1] / (MASS_KG * G))
        rest = np.full(4, np.hypot(MASS_KG * G, np.hypot(force[0], force[1])) / 4)
        for handed in worst:
            ctrl = controller(failed=2, disturbance=force / MASS_KG if handed else None,
                              **fast)
            states, _ = fly(ctrl, state, rest, 5.0, 2, wind)
            after = slice(int(2.0 / DT_S), None)
            worst[handed] = max(worst[handed],
                                np.hypot(states[after, PX], states[after, PY]).max())
            assert np.abs(states[after, PZ]).max() < 0.05
    assert worst[True] < 0.25 and worst[False] > 0.3


def test_the_position_loop_frequency_follows_the_spin():
    ctrl = controller(position_freq_rad_s=4.0, position_freq_at_rest_rad_s=1.2)
    r_hover = ctrl.schedule.hover.omega_b_rad_s[2]
    assert ctrl.position_freq_rad_s(0.0) == 1.2
    assert ctrl.position_freq_rad_s(0.5 * r_hover) == pytest.approx(2.6)
    assert ctrl.position_freq_rad_s(-r_hover) == pytest.approx(4.0)
    assert ctrl.position_freq_rad_s(3.0 * r_hover) == 4.0
    assert controller().position_freq_rad_s(0.3 * r_hover) == 1.2     # not scheduled


@pytest.mark.parametrize('failed', range(4))
def test_every_rotor_can_fail(failed):
    ctrl = controller(failed=failed)
    rest = np.full(4, MASS_KG * G / 2)
    rest[[failed, int(np.argmin(ALLOCATION[1:3, failed] @ ALLOCATION[1:3]))]] = 0.0
    states, _ = fly(ctrl, np.zeros(STATE_SIZE), rest, 4.0, failed)
    assert np.hypot(states[-1000:, PX], states[-1000:, PY]).max() < 0.15
    # The spin goes the way of the failed rotor's own spin (quav_core.relaxed_hover).
    assert np.sign(states[-1, R]) == np.sign(ctrl.schedule.hover.omega_b_rad_s[2])


def test_allocation_is_exact_when_it_fits_and_bounded_when_not():
    ctrl = controller()
    f = ctrl.allocate(13.0, (0.05, -0.02))
    assert f[0] == 0.0
    assert np.allclose((ALLOCATION @ f)[:3], [13.0, 0.05, -0.02])
    # Far too much roll torque: every rotor inside [0, max], the thrust kept before the torque.
    f = ctrl.allocate(13.0, (3.0, 3.0))
    assert f.min() >= 0.0 and f.max() <= MAX_THRUST_N
    assert (ALLOCATION @ f)[0] == pytest.approx(13.0, rel=0.15)


def test_the_schedule_keeps_the_hover_tilt_as_the_spin_builds():
    schedule = spin_schedule(ALLOCATION, 0, MASS_KG, G, INERTIA, DAMPING, 0.2,
                             (1.0, 1000.0, 1.0))
    tilt = np.arccos(schedule.n_z)
    assert tilt[0] == 0.0
    assert tilt[1:].max() < 1.3 * schedule.hover.tilt_rad
    assert np.isfinite(schedule.gains).all()
    rate_xy, n_xy, n_z, torque_xy, _ = schedule.at(schedule.hover.omega_b_rad_s[2])
    assert np.allclose(torque_xy, schedule.hover.torque_b_nm[:2], atol=1e-9)
    assert np.allclose(n_xy, schedule.hover.n_b[:2], atol=1e-9)


def test_the_goal_of_each_action():
    from quav_controller.reduced_attitude import goal_point
    hold = np.array([0.4, 0.1, 1.2])
    np.testing.assert_array_equal(goal_point(RotorLoss(), hold), hold)
    np.testing.assert_array_equal(goal_point(RotorLoss(action='land', land_altitude_m=0.2),
                                             hold), [0.4, 0.1, 0.2])
    np.testing.assert_array_equal(goal_point(RotorLoss(action='leave',
                                                       leave_to_w_m=(3.0, -1.0, 2.0)), hold),
                                  [3.0, -1.0, 2.0])


def test_the_reference_goes_to_the_goal_at_the_transit_speed():
    """land from 1.2 m to 0.2 m at 0.25 m/s: 4 s on the way (the reference 0.25 m/s down),
    then the goal; the vehicle, from the relaxed hover at the hold point, follows it to
    within 0.15 m vertically (the position loop, 1.2 rad/s, meets the ramp's start and end as
    steps of 0.25 m/s in velocity: without the velocity feed-forward the lag would be
    v / w = 0.21 m) and ends within 0.1 m of the goal."""
    ctrl = controller(hold=(0.0, 0.0, 1.2), action='land', land_altitude_m=0.2,
                      transit_speed_m_s=0.25)
    ref, vel = ctrl.reference_w_m()
    np.testing.assert_array_equal(ref, [0.0, 0.0, 1.2])
    np.testing.assert_array_equal(vel, [0.0, 0.0, -0.25])
    hover = ctrl.schedule.hover
    state = np.zeros(STATE_SIZE)
    state[PZ] = 1.2
    n = hover.n_b
    state[ROLL], state[PITCH] = np.arctan2(n[1], n[2]), -np.arcsin(n[0])
    state[P:R + 1] = hover.omega_b_rad_s
    states, _ = fly(ctrl, state, hover.rotor_thrust_n, 8.0)
    t = np.arange(1, states.shape[0] + 1) * DT_S
    z_ref = np.maximum(1.2 - 0.25 * (t - DT_S), 0.2)
    assert np.abs(states[:, PZ] - z_ref).max() < 0.15
    assert np.abs(states[-1, PX:PZ + 1] - [0.0, 0.0, 0.2]).max() < 0.1
    ref, vel = ctrl.reference_w_m()
    np.testing.assert_array_equal(ref, [0.0, 0.0, 0.2])
    np.testing.assert_array_equal(vel, 0.0)


def test_hold_is_the_point_of_the_switch_throughout():
    ctrl = controller(hold=(0.3, 0.2, 1.0))
    for _ in range(3):
        ctrl.rotor_thrust_n(np.zeros(STATE_SIZE), DT_S)
        ref, vel = ctrl.reference_w_m()
        np.testing.assert_array_equal(ref, [0.3, 0.2, 1.0])
        np.testing.assert_array_equal(vel, 0.0)
