"""Per-agent actuator fault detector: observer residual against threshold, latched alarm."""

from dataclasses import dataclass

import numpy as np

from quav_fault_detector.observer import AuxiliaryStateObserver
from quav_fault_detector.threshold import Threshold
from quav_msgs_py.config import Scenario


@dataclass(frozen=True)
class DetectorSample:
    """What the detector says about ``m`` agents at one step.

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

    def step(self, t_s: float, state: np.ndarray, thrust_n: np.ndarray,
             torque_b_nm: np.ndarray) -> DetectorSample:
        """Evaluate the residual at ``t_s`` and advance the observer with the command."""
        if self._t0_s is None:
            self.observer.reset(state, self.initial_error)
            self._t0_s = t_s
        residual = self.observer.residual(state)
        norm = np.linalg.norm(residual, axis=1)
        if t_s == self._t0_s:
            self._r0_norm = norm
        threshold = self.threshold.at(t_s - self._t0_s, self._r0_norm)
        exceeded = norm > threshold
        newly = exceeded & ~self.alarm
        self.detected_s = np.where(newly, t_s, self.detected_s)
        self.alarm = self.alarm | exceeded
        self.observer.propagate(state, thrust_n, torque_b_nm)
        return DetectorSample(residual=residual, residual_norm=norm, threshold=threshold,
                              exceeded=exceeded, alarm=self.alarm.copy(),
                              detected_s=self.detected_s.copy())
