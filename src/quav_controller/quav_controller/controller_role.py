"""The controller role: one control step of the formation controllers of a set of agents,
without any transport. The in-process engine holds one for the whole fleet; a controller node
holds one for its agent and feeds its inbox from its neighbours' messages.

A step k (t = k h) is: ``own = shared_errors(k, state)`` (what the agents share), then, once
the inbox holds what the step needs (``inbox.missing(k)`` is empty), ``command(k, state, own)``.
"""

import numpy as np

from quav_controller.factory import make_controller
from quav_controller.interface import Command
from quav_controller.neighbour_inbox import NeighbourInbox
from quav_core.config import Scenario
from quav_core.trace_layout import CONTROLLER, role_fields


class ControllerRole:
    """Controllers ``kind`` (default: the scenario's) of the agents ``indices``."""

    TRACE_FIELDS = role_fields(CONTROLLER)

    def __init__(self, scenario: Scenario, indices: tuple[int, ...], kind: str | None = None):
        self.indices = tuple(indices)
        self.period_s = scenario.timing.control_period_s
        self.controller = make_controller(scenario, self.indices, kind)
        self.inbox = NeighbourInbox(scenario.graph.adjacency, self.indices,
                                    scenario.timing.neighbour_delay_steps)

    def shared_errors(self, k: int, state) -> np.ndarray:
        """Errors e1, e1', e1'', e3, e3' ``(m, 5, 3)`` of step k from the states ``(m, 12)``."""
        return self.controller.local_errors(k * self.period_s, state)

    def command(self, k: int, state, own) -> Command:
        """The command of step k from the states ``(m, 12)``, the own errors ``(m, 5, 3)``
        and the inbox; advances the controllers."""
        return self.controller.step(k * self.period_s, state, own, self.inbox.sums(k))

    def reference_w_m(self, k: int) -> np.ndarray:
        """Reference positions ``(m, 3)`` [m; world] at step k."""
        return self.controller.reference_at(k * self.period_s)[0]

    def record(self, rows: dict, r: int, k: int, thrust_n, torque_b_nm) -> None:
        """Write this role's trace fields of step k into row ``r`` of ``rows``."""
        ctrl = self.controller
        rows['pos_ref_w_m'][r] = ctrl.reference_at(k * self.period_s)[0]
        rows['euler_ref_rad'][r] = ctrl.attitude_ref_rad
        rows['thrust_n'][r] = thrust_n
        rows['torque_b_nm'][r] = torque_b_nm
        rows['nussbaum_xi'][r] = ctrl.nussbaum_xi
        rows['nussbaum_zeta'][r] = ctrl.nussbaum_zeta
