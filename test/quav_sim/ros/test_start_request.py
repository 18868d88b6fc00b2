"""The start of a paused run (quav_sim.ros.start_request): what /simulator/start answers in
each phase, and when the simulator may take step 0. The node's methods on a stand-in that has
what they read (no ROS graph: the service callback is a plain function)."""

from std_srvs.srv import Trigger

from quav_sim.ros.simulator_node import SimulatorNode
from quav_sim.ros.start_request import StartRequest

EXPECTED = {'/quav1/controller', '/quav1/fault_detector'}


class Logger:
    def __init__(self):
        self.lines = []

    def info(self, line: str) -> None:
        self.lines.append(line)


class StandIn(StartRequest):
    not_ready = SimulatorNode.not_ready

    def __init__(self, paused: bool, phase: str = 'waiting', ready=(), missing=()):
        self.start_paused, self.start_requested = paused, not paused
        self.phase, self.k = phase, 0
        self.expected_nodes = EXPECTED
        self.ready_nodes = set(ready)
        self._missing = list(missing)
        self.logger = Logger()
        self.statuses = []

    def missing_peers(self):
        return self._missing

    def get_logger(self):
        return self.logger

    def _publish_status(self, phase, extra=None):
        self.statuses.append((phase, extra))


def ask(node: StandIn) -> Trigger.Response:
    return node._on_start_request(Trigger.Request(), Trigger.Response())


def test_a_run_not_paused_starts_at_once_and_refuses_the_request():
    node = StandIn(paused=False)
    assert node.may_start()
    answer = ask(node)
    assert not answer.success and answer.message == 'the run was not started paused'


def test_a_paused_run_starts_only_once_asked():
    node = StandIn(paused=True, ready=EXPECTED)
    assert not node.may_start()
    node.pause()
    assert node.phase == 'paused' and node.statuses == [
        ('paused', {'what': 'waiting for a call of /simulator/start'})]
    assert not node.may_start()
    answer = ask(node)
    assert answer.success and answer.message == 'starting' and node.may_start()
    assert node.logger.lines[-1] == '/simulator/start: starting'


def test_a_request_before_every_node_is_ready_is_taken_and_says_what_is_missing():
    node = StandIn(paused=True, ready={'/quav1/controller'},
                   missing=['/quav1/state subscribers (1/2)'])
    answer = ask(node)
    assert answer.success and node.may_start()
    assert answer.message == ('starts once every node is ready; waiting for: '
                              '/quav1/fault_detector, /quav1/state subscribers (1/2)')
    node = StandIn(paused=True, ready=EXPECTED)
    answer = ask(node)
    assert answer.success and answer.message == 'starting'


def test_a_run_under_way_or_over_refuses_and_says_its_phase():
    for phase in ('running', 'complete', 'diverged', 'failed'):
        node = StandIn(paused=True, phase=phase)
        node.k = 1234
        answer = ask(node)
        assert not answer.success and answer.message == f'the run is {phase} (step 1234)'
