"""Integral action on the realistic vehicle: the mean wind leaves no steady error, and the
Nussbaum variables stop adapting to it."""

import numpy as np

from quav_core.config import load_scenario
from quav_sim import api

from conftest import REALISTIC_YAML

STEADY_WIND = ['rotor_faults=[]', 'wind.turbulence.enabled=false', 'timing.duration_s=20.0',
               'controller.nussbaum.leakage=0.0', 'controller.integral.rate_gain=[0, 0, 0]']


def _late(sets):
    """(mean position error of each agent over 15-20 s [m], how far the Nussbaum variables xi
    moved over 15-20 s) without leakage."""
    result = api.run(load_scenario(REALISTIC_YAML, STEADY_WIND + sets), trace_every=10)
    assert result.diverged is None
    trace = result.trace
    late = trace['t_s'] >= 15.0
    error = np.linalg.norm(trace['pos_w_m'] - trace['pos_ref_w_m'], axis=2)[late]
    xi = trace['nussbaum_xi'][late]
    return error.mean(axis=0), np.abs(xi[-1] - xi[0]).max()


def test_integral_action_removes_the_steady_error_and_the_drift_of_the_mean_wind():
    """2 m/s of mean wind on the body drag is a steady force. Without integral action the
    law holds it with a steady error e2, and xi' = gamma e2 u never stops: the Nussbaum gain
    grows on. With K_iv = 1 the integral holds the force with e2 = 0: the error left is the
    drag's change around the circle and the tracking lag, on average less than half (quav1
    and quav2 a third), and xi all but stops (measured: 0.0019 against 0.024 over 5 s)."""
    error, drift = _late(['controller.integral.velocity_gain=[0, 0, 0]'])
    error_i, drift_i = _late(['controller.integral.velocity_gain=[1.0, 1.0, 1.0]'])
    assert np.all(error_i < 0.8 * error) and error_i.mean() < error.mean() / 2.0, (error_i,
                                                                                    error)
    assert drift_i < drift / 5.0, (drift_i, drift)
