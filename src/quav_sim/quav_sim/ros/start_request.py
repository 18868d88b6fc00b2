"""A run that starts on request (``run_formation.py --paused``): what SimulatorNode adds for it,
as a mixin of its methods (quav_sim.ros.simulator_node).

With the parameter ``start_paused`` the simulator does not take step 0 once every node is
ready: it publishes the run status ``paused`` and waits until its service ``/simulator/start``
(std_srvs/srv/Trigger) is called, as Gazebo's ``--pause`` waits for its unpause. Tools that
must see the run from its first step (``ros2 topic echo`` of a latched alarm, RViz, an outside
recorder) are started and left to discover the run's publishers, which takes DDS anything from
a tenth of a second to several (a participant announces itself every 3 s by default), and the
run is started after them. The start-up timeout stops counting once every node is ready: a
paused run waits as long as its user does. A request that comes before every node is ready is
taken, and the run starts once they are. Without the parameter the service is there too and
answers that the run was not paused.
"""

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from std_srvs.srv import Trigger

from quav_msgs_py import names


class StartRequest:
    """The start-on-request methods of SimulatorNode; ``init_start_request`` from its
    constructor, before its watchdog starts."""

    def init_start_request(self) -> None:
        self.declare_parameter('start_paused', False, ParameterDescriptor(
            type=ParameterType.PARAMETER_BOOL,
            description='once every node is ready, wait for a call of /simulator/start '
            '(std_srvs/srv/Trigger) before step 0'))
        self.start_paused = bool(self.get_parameter('start_paused').value)
        self.start_requested = not self.start_paused
        self.create_service(Trigger, names.START, self._on_start_request)

    def may_start(self) -> bool:
        """True once the run may take step 0 (not paused, or its start was requested)."""
        return self.start_requested

    def pause(self) -> None:
        """Every node is ready and no start was requested: say so, and wait."""
        self.phase = 'paused'
        self._publish_status('paused', {'what': f'waiting for a call of {names.START}'})
        self.get_logger().info(f'every node is ready; paused before step 0 until '
                               f'{names.START} (std_srvs/srv/Trigger) is called')

    def _on_start_request(self, request: Trigger.Request,
                          response: Trigger.Response) -> Trigger.Response:
        if not self.start_paused:
            response.success, response.message = False, 'the run was not started paused'
        elif self.phase == 'paused':
            self.start_requested = True
            response.success, response.message = True, 'starting'
        elif self.phase == 'waiting':
            self.start_requested = True
            missing = self.not_ready()
            response.success = True
            response.message = ('starts once every node is ready; waiting for: '
                                + ', '.join(missing)) if missing else 'starting'
        else:
            response.success = False
            response.message = f'the run is {self.phase} (step {self.k})'
        self.get_logger().info(f'{names.START}: {response.message}')
        return response
