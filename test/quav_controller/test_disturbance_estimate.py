"""The force disturbance estimate handed over to the three-rotor controller
(quav_controller.disturbance_estimate): the filtered velocity is the low pass of the
acceleration, and on the plant the estimate is the external force per unit mass through a
first-order low pass (the momentum-based estimator's relation), whether the vehicle is held
still against it or accelerates under its own thrust."""

import numpy as np
import pytest

from quav_controller.disturbance_estimate import DisturbanceEstimate
from quav_core.rigid_body import rotation_matrix
from quav_core.state_layout import ROLL, STATE_SIZE, VX, VZ
from quav_sim.world.plant import AIR_SIZE, FORCE0, QuadrotorFleet

MASS_KG, G = 1.4, 9.8
INERTIA = np.array([0.0211, 0.0219, 0.0366])
DT_S = 0.001


def test_the_filtered_velocity_is_the_low_pass_of_the_acceleration():
    """alpha / (h (1 - alpha)) (v - H v) equals the low pass of (v_k - v_{k-1}) / h run from
    rest, step for step, for any velocity sequence."""
    rng = np.random.default_rng(3)
    velocity = np.cumsum(rng.normal(size=(2000, 3)), axis=0) * 0.01
    est = DisturbanceEstimate([1.0], 0.0, DT_S, 0.2)
    state = np.zeros((1, STATE_SIZE))
    low_pass, previous = np.zeros(3), velocity[0]
    for v in velocity:
        state[0, VX:VZ + 1] = v
        est.step(state, np.zeros(1))           # no thrust, no gravity: d_hat is the acceleration
        low_pass += est.alpha * ((v - previous) / DT_S - low_pass)
        previous = v
        np.testing.assert_allclose(est.accel_w_m_s2(0), low_pass, rtol=1e-9, atol=1e-9)


def fly(roll_rad, force_w_n, seconds, believed_mass_kg=MASS_KG):
    """The plant held at a constant roll with the thrust that keeps its height, under the
    external force ``force_w_n``; the estimate of it on the measured (true) states."""
    plant = QuadrotorFleet(MASS_KG, G, INERTIA)
    state = np.zeros((1, STATE_SIZE))
    state[0, ROLL] = roll_rad
    thrust = np.array([MASS_KG * G / np.cos(roll_rad)])
    air = np.zeros((1, AIR_SIZE))
    air[0, FORCE0:FORCE0 + 3] = force_w_n
    est = DisturbanceEstimate([believed_mass_kg], G, DT_S, 1.0)
    for _ in range(int(round(seconds / DT_S))):
        est.step(state, thrust)
        state = plant.step_arrays(state, thrust, np.zeros((1, 3)), np.ones((1, 4)), DT_S,
                                  air=air)
    return est.accel_w_m_s2(0), state[0]


def test_a_vehicle_held_still_against_a_force_estimates_it():
    """Tilted so that its thrust balances a 0.7 N side force (a 2 m/s wind on 0.35 N s/m):
    the vehicle does not move and the estimate is that force over the mass after 8 time
    constants."""
    roll = 0.05
    tilt_force = MASS_KG * G / np.cos(roll) * rotation_matrix(np.array([roll, 0.0, 0.0]))[:, 2]
    force = np.array([0.0, -tilt_force[1], 0.0])       # m g tan(roll) against the thrust's
    d_hat, state = fly(roll, force, 8.0)
    assert np.abs(state[VX:VZ + 1]).max() < 1e-9              # held still
    np.testing.assert_allclose(d_hat, force / MASS_KG, atol=2e-3)


def test_the_estimate_of_a_force_step_is_its_first_order_low_pass():
    """The momentum-based estimator of Ruggiero, Cacace, Sadeghian and Lippiello (ICRA 2014),
    ``dF_hat/dt = K_I (F - F_hat)``: the estimate of a force that steps on at t = 0 is
    ``(1 - exp(-K_I t)) F``, K_I = 1 / tau; here after tau and 3 tau."""
    roll = 0.05
    tilt_force = MASS_KG * G / np.cos(roll) * rotation_matrix(np.array([roll, 0.0, 0.0]))[:, 2]
    force = np.array([0.0, -tilt_force[1], 0.0])
    for seconds in (1.0, 3.0):
        d_hat, _ = fly(roll, force, seconds)
        np.testing.assert_allclose(d_hat, (1.0 - np.exp(-seconds)) * force / MASS_KG,
                                   atol=2e-3)


def test_an_accelerating_vehicle_without_a_force_estimates_none():
    """Tilted without a side force it accelerates sideways (0.49 m/s^2): its own thrust
    explains it, the estimate is ~0, not the acceleration."""
    d_hat, state = fly(0.05, np.zeros(3), 8.0)
    assert abs(state[VX + 1]) > 3.0
    np.testing.assert_allclose(d_hat, 0.0, atol=2e-3)


def test_a_heavier_vehicle_than_believed_is_a_downward_force():
    """The controller believes the vehicle 5 % lighter than it is: its hover thrust over the
    believed mass is 1.05 g with no acceleration, so the estimate is a downward 0.05 g."""
    d_hat, _ = fly(0.0, np.zeros(3), 8.0, believed_mass_kg=MASS_KG / 1.05)
    assert d_hat[2] == pytest.approx(-0.05 * G, abs=2e-3)
    np.testing.assert_allclose(d_hat[:2], 0.0, atol=1e-9)


def test_zero_before_the_first_step_and_a_bad_time_constant_refused():
    assert (DisturbanceEstimate([1.0], G, DT_S, 1.0).accel_w_m_s2(0) == 0.0).all()
    with pytest.raises(ValueError, match='time_constant_s'):
        DisturbanceEstimate([1.0], G, DT_S, 0.0)
