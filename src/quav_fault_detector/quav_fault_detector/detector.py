"""Per-agent actuator fault detector: observer residual against threshold, latched alarm."""

import math
from typing import NamedTuple

import numpy as np

from quav_fault_detector.observer import _propagate, _residual, AuxiliaryStateObserver
from quav_fault_detector.threshold import Threshold
from quav_core.config import Scenario
from quav_core.jit import kernel


class DetectorSample(NamedTuple):
    """What the detector says about ``m`` agents at one step (an immutable NamedTuple).

    Attributes
    ----------
    residual : (m, 6) array
        r = [x2 - x2_hat, x4 - x4_hat] [m/s, rad/s].
    residual_norm, threshold : (m,) arrays
        |r| and chi + floor.
    exceeded : (m,) bool array
        |r| > chi + floor at this step.
    alarm : (m,) bool array
        Latched: the threshold has been exceeded at some step so far.
    detected_s : (m,) array
        Time of the first crossing [s]; NaN while there is none.
    """

    residual: np.ndarray
    residual_norm: np.ndarray
    threshold: np.ndarray
    exceeded: np.ndarray
    alarm: np.ndarray
    detected_s: np.ndarray


class FaultDetector:
    """Theorem 1 detector for the agents ``indices`` of ``scenario``.

    Each step: residual of the estimate propagated from the previous step, compare, latch the
    first crossing, then propagate the observer with this step's state and command.
    """

    def __init__(self, scenario: Scenario, indices: tuple[int, ...]):
        det, veh = scenario.detector, scenario.vehicle
        self.agent_names = tuple(scenario.agent_names[i] for i in indices)
        self.observer = AuxiliaryStateObserver(
            veh.mass_kg, veh.gravity_m_s2, np.array(veh.inertia_kg_m2), np.array(det.q1),
            np.array(det.q2), scenario.timing.control_period_s)
        self.threshold = Threshold.from_parameters(
            np.array(det.p), np.array(det.q1), np.array(det.q2), veh.mass_kg,
            np.array(veh.inertia_kg_m2), det.floor)
        self.initial_error = np.array(det.initial_estimate_error)
        m = len(indices)
        self._t0_s: float | None = None
        self._r0_norm = np.zeros(m)
        self.alarm = np.zeros(m, dtype=bool)
        self.detected_s = np.full(m, np.nan)
        self._nominal_thrust, self._nominal_torque = np.ones(m), np.ones((m, 3))

    def step(self, t_s: float, state: np.ndarray, thrust_n: np.ndarray,
             torque_b_nm: np.ndarray) -> DetectorSample:
        """Evaluate the residual at ``t_s`` and advance the observer with the command."""
        if self._t0_s is None:
            self.observer.reset(state, self.initial_error)
            self._t0_s = t_s
        obs, thr = self.observer, self.threshold
        m = state.shape[0]
        residual = np.empty((m, 6))
        norm, threshold = np.empty(m), np.empty(m)
        exceeded, alarm = np.empty(m, dtype=bool), np.empty(m, dtype=bool)
        detected = self.detected_s.copy()
        new_vel, new_omega = np.empty((m, 3)), np.empty((m, 3))
        _detector_step(state, thrust_n,
                       torque_b_nm, self._nominal_thrust,
                       self._nominal_torque, obs.vel_hat_w_m_s, obs.omega_hat_b_rad_s,
                       obs.mass_kg, float(obs.gravity_w_m_s2[2]), obs.inertia_kg_m2, obs.q1,
                       obs.q2, float(obs.period_s), self._r0_norm, t_s == self._t0_s, thr.gain,
                       thr.decay_rate, thr.floor, float(t_s - self._t0_s), float(t_s),
                       self.alarm, residual, norm, threshold, exceeded, alarm, detected,
                       new_vel, new_omega)
        obs.vel_hat_w_m_s, obs.omega_hat_b_rad_s = new_vel, new_omega
        self.alarm, self.detected_s = alarm, detected
        return DetectorSample(residual=residual, residual_norm=norm, threshold=threshold,
                              exceeded=exceeded, alarm=alarm, detected_s=detected)


@kernel
def _detector_step(state, thrust_n, torque_b_nm, thrust_factor, torque_factor, vel_hat,
                   omega_hat, mass_kg, gravity_z, inertia_kg_m2, q1, q2, h, r0_norm, first,
                   gain, decay_rate, floor, elapsed_s, t_s, alarm, residual, norm, threshold,
                   exceeded, new_alarm, new_detected, new_vel, new_omega):
    """One step of FaultDetector in one call: residual, evaluation, observer propagation."""
    _residual(state, vel_hat, omega_hat, residual)
    _evaluate(residual, r0_norm, first, gain, decay_rate, floor, elapsed_s, t_s, alarm, norm,
              threshold, exceeded, new_alarm, new_detected)
    _propagate(state, thrust_n, torque_b_nm, thrust_factor, torque_factor, vel_hat, omega_hat,
               mass_kg, gravity_z, inertia_kg_m2, q1, q2, h, new_vel, new_omega)


@kernel
def _evaluate(residual, r0_norm, first, gain, decay_rate, floor, elapsed_s, t_s, alarm, norm,
              threshold, exceeded, new_alarm, new_detected):
    """|r|, chi + floor (Threshold.at), the crossing and the latched alarm (``new_alarm``,
    ``new_detected`` holding the detection times so far) of each agent; at the first step
    ``r0_norm`` takes |r|."""
    m = residual.shape[0]
    decay = math.exp(-0.5 * decay_rate * elapsed_s)
    for i in range(m):
        acc = 0.0
        for j in range(residual.shape[1]):
            acc += residual[i, j] * residual[i, j]
        norm[i] = math.sqrt(acc)
        if first:
            r0_norm[i] = norm[i]
        threshold[i] = gain * r0_norm[i] * decay + floor
        exceeded[i] = norm[i] > threshold[i]
        if exceeded[i] and not alarm[i]:
            new_detected[i] = t_s
        new_alarm[i] = alarm[i] or exceeded[i]
