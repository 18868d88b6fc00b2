"""A controller that is late now and then: the paper's Nussbaum law, which every
``LATE_EVERY``-th step takes ``LATE_S`` of wall time more than a control period allows
(test/ros/test_realtime.py: a host that cannot keep up is measured, not refused)."""

import time

from quav_controller.nussbaum_controller import NussbaumController

LATE_EVERY = 25
LATE_S = 0.012


class LateNussbaum(NussbaumController):
    """NussbaumController, ``LATE_S`` late every ``LATE_EVERY``-th step."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._calls = 0

    def step_arrays(self, *args, **kwargs):
        self._calls += 1
        if self._calls % LATE_EVERY == 0:
            time.sleep(LATE_S)
        return super().step_arrays(*args, **kwargs)
