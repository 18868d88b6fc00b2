"""Motor-lag compensation on the Crazyflie: a step loss of one rotor the vehicle has the
authority for (0.72; it hovers with a quarter of its roll/pitch authority down to 0.69) is lost
behind the 72 ms motors and held with them overdriven to 20 ms."""

import os

import numpy as np

from quav_core.config import read_yaml
from quav_sim import api

from conftest import ROOT

CRAZYFLIE_YAML = os.path.join(ROOT, 'config', 'crazyflie.yaml')
STEP = ('rotor_faults=[{agent: quav1, rotor: 1, kind: loss, factor: 0.72, time_s: 6.0}]',
        'timing.duration_s=11.0')


def _bare_motors():
    """crazyflie.yaml as it was before the compensation: the preset's gains (designed for the
    bare 72 ms motors) and its integral action then."""
    raw = read_yaml(CRAZYFLIE_YAML)
    raw['allocation']['motor_lag_compensation_s'] = 0.0
    del raw['controller']['gains'], raw['controller']['auxiliary']
    raw['controller']['integral']['velocity_gain'] = [0.5, 0.5, 0.5]
    return raw


def _after_fault(source):
    """(diverged, the faulty agent's largest position error from 3 s after the onset [m], its
    largest roll or pitch over the run [rad])."""
    result = api.run(api.load_scenario(source, STEP), trace_every=10)
    trace = result.trace
    error = np.linalg.norm(trace['pos_w_m'][:, 0] - trace['pos_ref_w_m'][:, 0], axis=1)
    late = trace['t_s'] >= 9.0
    tilt = np.abs(trace['euler_rad'][:, 0, :2]).max()
    return result.diverged, (error[late].max() if late.any() else np.inf), tilt


def test_a_rotor_step_behind_the_bare_motors_is_lost_and_held_with_compensation():
    """The torque the loss takes away (46 rad/s^2 of roll and pitch acceleration) comes at once;
    the correction comes through the motors. Behind 72 ms the agent tips over (roll or pitch
    past 1.4 rad within half a second, or metres off); with the motors overdriven to 20 ms and
    gains for them it stays within 0.1 m from 3 s after the step (measured: 55 mm)."""
    diverged, error, tilt = _after_fault(_bare_motors())
    assert diverged is not None or error > 1.0, (diverged, error, tilt)
    diverged, error, tilt = _after_fault(CRAZYFLIE_YAML)
    assert diverged is None, diverged
    assert error < 0.1 and tilt < 0.5, (error, tilt)
