"""Plugins that break the contract, one way each: the checks must name every one
(test/quav_sim/test_plugin_contract.py, test/quav_core/test_plugins.py). Imported as
``broken_plugins`` with test/plugins on the path."""

import numpy as np

from quav_controller.pid_controller import PidController
from quav_fault_detector.detector import DetectorSample, FaultDetector

NOT_A_CLASS = 3


class NoStep:
    """Has no step."""

    def __init__(self, scenario, indices):
        self.agent_names = tuple(scenario.agent_names[i] for i in indices)

    def reference_at(self, t_s):
        ...

    def local_errors(self, t_s, state):
        ...

    attitude_ref_rad = nussbaum_xi = nussbaum_zeta = None


class RaisesOnBuild(PidController):
    def __init__(self, scenario, indices):
        raise RuntimeError('no hardware found')


class WrongErrorShape(PidController):
    """local_errors returns (m, 3)."""

    def local_errors(self, t_s, state):
        return np.zeros((state.shape[0], 3))


class WrongThrustShape(PidController):
    """step returns a (m, 1) thrust."""

    def step(self, t_s, state, own, nsum):
        cmd = super().step(t_s, state, own, nsum)
        return type(cmd)(cmd.thrust_n[:, None], cmd.torque_b_nm)


class NotReproducible(PidController):
    """Unseeded noise on the thrust."""

    def step_arrays(self, t_s, state, own, nsum):
        cmd = super().step_arrays(t_s, state, own, nsum)
        return type(cmd)(cmd.thrust_n + np.random.default_rng().normal(scale=1e-3,
                                                                       size=cmd.thrust_n.shape),
                         cmd.torque_b_nm)


class FleetDependent(PidController):
    """Adds the number of agents it drives to the thrust: a node (one agent) differs from the
    in-process fleet."""

    def step_arrays(self, t_s, state, own, nsum):
        cmd = super().step_arrays(t_s, state, own, nsum)
        return type(cmd)(cmd.thrust_n + 1e-3 * state.shape[0], cmd.torque_b_nm)


class SideEffectErrors(PidController):
    """local_errors advances a counter that shifts the errors."""

    calls = 0

    def local_errors_arrays(self, t_s, state):
        self.calls += 1
        out = super().local_errors_arrays(t_s, state)
        return out + 1e-6 * self.calls


class NoAlarm:
    """A detector without alarm and detected_s."""

    def __init__(self, scenario, indices):
        self.agent_names = tuple(scenario.agent_names[i] for i in indices)

    def step(self, t_s, state, thrust_n, torque_b_nm):
        ...


class WrongResidualShape(FaultDetector):
    """Returns a (m, 3) residual."""

    def step(self, t_s, state, thrust_n, torque_b_nm):
        s = super().step(t_s, state, thrust_n, torque_b_nm)
        return s._replace(residual=s.residual[:, :3])


class ForgetfulAlarm(FaultDetector):
    """Alarms at step 3 only, then drops it (no latch)."""

    def __init__(self, scenario, indices):
        super().__init__(scenario, indices)
        self.k = 0
        self._alarm_now = np.zeros(len(indices), dtype=bool)

    @property
    def alarm(self):
        return self._alarm_now

    @property
    def detected_s(self):
        return np.where(self._alarm_now, self._t_s, np.nan)

    def step(self, t_s, state, thrust_n, torque_b_nm):
        s = super().step(t_s, state, thrust_n, torque_b_nm)
        self._t_s = t_s
        self._alarm_now = np.full(len(self.agent_names), self.k == 3)
        self.k += 1
        return DetectorSample(residual=s.residual, residual_norm=s.residual_norm,
                              threshold=s.threshold, exceeded=self._alarm_now.copy(),
                              alarm=self._alarm_now.copy(), detected_s=self.detected_s)
