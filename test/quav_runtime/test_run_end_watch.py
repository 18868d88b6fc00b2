"""A node still waiting for steps after the run's end (LockstepNode._watch_simulator, the
'over' phase), with a real rclpy node in this process on an isolated domain: it goes on while
its steps come, and gives up, exit code 1 and why, once none has come for
``simulator_lost_after_s`` (a host that would otherwise wait for ever). A node of a paused run
(the 'paused' phase: run_formation.py --paused) waits as long as the simulator's run status has
a writer, and gives up as soon, once it has none."""

import time

from diagnostic_msgs.msg import DiagnosticStatus
import pytest
import rclpy

from quav_msgs_py import names
from quav_msgs_py.qos import LATCHED_QOS
from quav_runtime.lockstep_node import LockstepNode, spin_until_finished
from ros.conftest import free_domain

pytestmark = pytest.mark.ros

PATIENCE_S = 1.2


class AfterTheEnd(LockstepNode):
    """Told the run is over after 10 steps; has done 5, and does one more every ``every_s``
    (never, with None) up to ``stop_at``; finishes when caught up (or after 10 s)."""

    def __init__(self, context, every_s: float | None, stop_at: int):
        super().__init__('after_the_end', context=context)
        self.follow_run_status(watch_simulator=True)
        self.simulator_lost_after_s = PATIENCE_S
        self.run_status = {'message': 'complete', 'steps_done': '10'}
        self.next_step, self.stop_at = 5, stop_at
        if every_s is not None:
            self.create_timer(every_s, self._one_more)
        # The test's own limit: a node that would wait for ever ends here, exit code 0.
        self.create_timer(10.0, self._enough)

    def _enough(self) -> None:
        self.finished = True

    def _one_more(self) -> None:
        if self.next_step < self.stop_at:
            self.next_step += 1
        self.check_finished()

    def check_finished(self) -> None:
        if self.caught_up(self.next_step):
            self.finished = True

    def steps_done_here(self) -> int:
        return self.next_step


class InAPausedRun(LockstepNode):
    """Told the run is paused; with ``simulator`` a writer of the run status is on the domain
    (the simulator, waiting for its start), without none is; finishes after ``enough_s``."""

    def __init__(self, context, simulator: bool, enough_s: float):
        super().__init__('in_a_paused_run', context=context)
        self.follow_run_status(watch_simulator=True)
        self.simulator_lost_after_s = PATIENCE_S
        self.run_status = {'message': 'paused'}
        if simulator:
            self.status_writer = self.create_publisher(DiagnosticStatus, names.RUN_STATUS,
                                                       LATCHED_QOS)
        self.create_timer(enough_s, self._enough)

    def _enough(self) -> None:
        self.finished = True


def spin(every_s, stop_at, make=None):
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=free_domain())
    try:
        node = make(context) if make else AfterTheEnd(context, every_s, stop_at)
        started = time.monotonic()
        code = spin_until_finished([node], timeout_s=0.05)
        wall = time.monotonic() - started
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    return node, code, wall


def test_a_node_whose_last_steps_never_come_gives_up_and_says_why():
    node, code, wall = spin(None, 10)
    assert code == 1
    said = node.simulator_lost
    prefix = 'lost the simulator: the run ended after 10 steps, this node has done 5 and none '
    assert said.startswith(prefix + 'more for ') and said.endswith(' s'), said
    assert float(said[len(prefix + 'more for '):-2]) >= round(PATIENCE_S), said
    assert PATIENCE_S <= wall < PATIENCE_S + 2.0


def test_a_node_that_catches_up_slowly_after_the_end_is_let_finish():
    # A step every 0.5 s: 2.5 s to catch up, longer than the patience, never a pause as long.
    node, code, wall = spin(0.5, 10)
    assert code == 0 and node.simulator_lost is None
    assert node.next_step == 10 and wall >= 2.0


def test_a_node_that_stops_catching_up_gives_up_from_its_last_step():
    node, code, wall = spin(0.2, 7)
    assert code == 1 and node.next_step == 7
    assert 'has done 7 and none more' in node.simulator_lost


def test_a_paused_run_s_node_waits_while_the_simulator_is_there():
    node, code, wall = spin(None, None, lambda c: InAPausedRun(c, True, 3 * PATIENCE_S))
    assert code == 0 and node.simulator_lost is None
    assert wall >= 3 * PATIENCE_S


def test_a_paused_run_s_node_gives_up_once_the_simulator_is_gone():
    node, code, wall = spin(None, None, lambda c: InAPausedRun(c, False, 10.0))
    assert code == 1
    said = node.simulator_lost
    assert said.startswith('lost the simulator: /simulator gone from the paused run for '), said
    assert PATIENCE_S <= wall < PATIENCE_S + 2.0
