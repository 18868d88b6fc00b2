"""A controller that diverges, late: the paper's Nussbaum law until its ``DIVERGE_AT``-th step,
which takes ``LATE_S`` of wall time and then fails as eq 31 fails when Uz <= 0
(test/ros/test_hosts.py: in real time the simulator integrates steps past the one the
controllers diverged at, with their last commands held, until the non-finite ones come, and
every launcher must still end)."""

import time

from quav_controller.nussbaum_controller import NussbaumController
from quav_core.errors import DivergenceError

DIVERGE_AT = 200
LATE_S = 0.02


class DivergingNussbaum(NussbaumController):
    """NussbaumController that diverges at its ``DIVERGE_AT``-th step, ``LATE_S`` late."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._calls = 0

    def step_arrays(self, t_s, *args, **kwargs):
        self._calls += 1
        if self._calls == DIVERGE_AT:
            time.sleep(LATE_S)
            raise DivergenceError(self.agent_names[0], t_s, 'made to diverge by the test')
        return super().step_arrays(t_s, *args, **kwargs)
