"""A simple residual detector: the one-step prediction error of the nominal model.

A worked example of a detector plugin (docs/plugins.md). Run it with

    PYTHONPATH=docs/examples scripts/run_formation.py --in-process \\
        --set detector.type=residual_detector:PredictionResidualDetector

Where the paper's detector runs an observer with gains Q1, Q2 and a decaying threshold
(Theorem 1), this one is the plainest analytical-redundancy residual, a parity relation of
one step (Chow and Willsky, "Analytical redundancy and the design of robust failure
detection systems", IEEE TAC 29(7), 1984): predict this step's velocity and body rates from
the previous step's state and command with the nominal model (forward Euler over the control
period h),

    v_pred = v(k-1) + h (T(k-1)/m o(eta(k-1)) + G),
    w_pred = w(k-1) + h (f(w(k-1)) + J^-1 M(k-1)),

take ``r = [v(k) - v_pred, w(k) - w_pred]`` [m/s, rad/s], low-pass it with the time constant
``detector.params.tau_s`` (default 0.02 s) and raise a latched alarm when its norm exceeds the
constant ``detector.params.threshold`` (default 0.002). A thrust loss of 1 - k1 shows as
``h (1 - k1) T / m`` in the vertical velocity residual (4 mm/s at 1 kHz for k1 = 0.6 at
hover). ``detector.arm_after_s`` acts as for the built-in detector. Its residual is zero at
the first step (there is no previous one).
"""

import math

import numpy as np

from quav_core.config import model_vehicle
from quav_core.errors import ConfigError
from quav_core.rigid_body import gyroscopic_accel, thrust_direction
from quav_core.state_layout import EULER, OMEGA, VEL
from quav_fault_detector.detector import DetectorSample

DEFAULTS = {'threshold': 0.002, 'tau_s': 0.02}


class PredictionResidualDetector:
    """One-step prediction residual detector of the agents ``indices`` of ``scenario``."""

    def __init__(self, scenario, indices):
        params = scenario.detector.params
        for key in params:
            if key not in DEFAULTS:
                raise ConfigError(f'detector.params.{key}', params[key],
                                  'nothing: known keys are ' + ', '.join(DEFAULTS))
        for key in DEFAULTS:
            value = params.get(key, DEFAULTS[key])
            if isinstance(value, bool) or not isinstance(value, (int, float)) or value <= 0:
                raise ConfigError(f'detector.params.{key}', value, 'a positive number')
        self.threshold_value = float(params.get('threshold', DEFAULTS['threshold']))
        tau_s = float(params.get('tau_s', DEFAULTS['tau_s']))
        self.period_s = scenario.timing.control_period_s
        self.smoothing = 1.0 - math.exp(-self.period_s / tau_s)
        self.arm_after_s = scenario.detector.arm_after_s
        veh = model_vehicle(scenario)
        self.mass_kg, self.inertia_kg_m2 = veh.mass_kg, np.asarray(veh.inertia_kg_m2)
        self.gravity_w_m_s2 = np.array([0.0, 0.0, -veh.gravity_m_s2])
        self.agent_names = tuple(scenario.agent_names[i] for i in indices)
        m = len(self.agent_names)
        self._previous = None            # (state, thrust, torque) of the previous step
        self._filtered = np.zeros((m, 6))
        self._t0_s = None
        self._alarm = np.zeros(m, dtype=bool)
        self._detected_s = np.full(m, np.nan)

    @property
    def alarm(self):
        """Latched alarm of each agent after the last step, ``(m,)`` bool."""
        return self._alarm

    @property
    def detected_s(self):
        """Time of each agent's first crossing [s], ``(m,)``; NaN while there is none."""
        return self._detected_s

    def step(self, t_s, state, thrust_n, torque_b_nm):
        """The residual at ``t_s`` from the previous step's prediction, the alarm; then keep
        this step's state and command for the next prediction."""
        state = np.asarray(state, dtype=float)
        m = state.shape[0]
        if self._t0_s is None:
            self._t0_s = t_s
        residual = np.zeros((m, 6))
        if self._previous is not None:
            x, thrust, torque = self._previous
            h = self.period_s
            accel = (thrust[:, None] / self.mass_kg) * thrust_direction(x[:, EULER]) \
                + self.gravity_w_m_s2
            ang_accel = gyroscopic_accel(x[:, OMEGA], self.inertia_kg_m2) \
                + torque / self.inertia_kg_m2
            residual[:, :3] = state[:, VEL] - (x[:, VEL] + h * accel)
            residual[:, 3:] = state[:, OMEGA] - (x[:, OMEGA] + h * ang_accel)
        self._filtered = self._filtered + self.smoothing * (residual - self._filtered)
        norm = np.linalg.norm(self._filtered, axis=1)
        armed = t_s >= self._t0_s + self.arm_after_s - 1e-9
        threshold = np.full(m, self.threshold_value if armed else math.inf)
        exceeded = norm > threshold
        new = exceeded & ~self._alarm
        self._detected_s = np.where(new, t_s, self._detected_s)
        self._alarm = self._alarm | exceeded
        self._previous = (state.copy(), np.array(thrust_n, dtype=float),
                          np.array(torque_b_nm, dtype=float))
        return DetectorSample(residual=self._filtered.copy(), residual_norm=norm,
                              threshold=threshold, exceeded=exceeded,
                              alarm=self._alarm.copy(), detected_s=self._detected_s.copy())
