"""The detector role: one step of the Theorem 1 fault detectors of a set of agents, without
any transport (the in-process engine holds one for the fleet, a detector node one for its
agent): residual of the observer, threshold, latched alarm, then the observer's advance."""

import numpy as np

from quav_core.config import Scenario
from quav_core.trace_layout import DETECTOR, role_fields
from quav_fault_detector.detector import DetectorSample, FaultDetector


class DetectorRole:
    """Fault detectors of the agents ``indices`` of ``scenario``."""

    TRACE_FIELDS = role_fields(DETECTOR)

    def __init__(self, scenario: Scenario, indices: tuple[int, ...]):
        self.period_s = scenario.timing.control_period_s
        self.detector = FaultDetector(scenario, tuple(indices))

    @property
    def alarm(self) -> np.ndarray:
        """Latched alarms ``(m,)`` after the last step."""
        return self.detector.alarm

    def step(self, k: int, state, thrust_n, torque_b_nm) -> DetectorSample:
        """Evaluate step k from the states ``(m, 12)`` and the commands ``(m,)``, ``(m, 3)``."""
        return self.detector.step(k * self.period_s, state, thrust_n, torque_b_nm)

    @staticmethod
    def record(rows: dict, r: int, sample: DetectorSample) -> None:
        """Write this role's trace fields into row ``r`` of ``rows``."""
        rows['residual_norm'][r] = sample.residual_norm
        rows['threshold'][r] = sample.threshold
        rows['exceeded'][r] = sample.exceeded
        rows['alarm'][r] = sample.alarm
