"""Host several nodes in one process on one executor (the ``per-agent`` and ``single`` layouts).

    python -m quav_sim.node_host_node simulator quav1/controller quav1/fault_detector \
        --ros-args --params-file run/params.yaml

Each node keeps its own name and namespace, so topics, parameters (matched by fully qualified
name in the params file) and the graph look exactly as with one process per node.
"""

import sys

from rclpy.utilities import remove_ros_args

from quav_controller.controller_node import ControllerNode
from quav_fault_detector.fault_detector_node import FaultDetectorNode
from quav_msgs_py import names
from quav_msgs_py.lockstep_node import run_nodes
from quav_sim.recorder_node import RecorderNode
from quav_sim.simulator_node import SimulatorNode

KINDS = {names.CONTROLLER_NODE: ControllerNode, names.DETECTOR_NODE: FaultDetectorNode}


def factory(spec: str):
    """A callable building the node ``spec``: 'simulator' or '<agent>/<node>'."""
    if spec == names.SIMULATOR_NODE:
        return SimulatorNode
    if spec == names.RECORDER_NODE:
        return RecorderNode
    agent, _, kind = spec.partition('/')
    if kind not in KINDS or not agent:
        raise SystemExit(f'node_host: unknown node {spec!r}: expected simulator, recorder, '
                         f'<agent>/{names.CONTROLLER_NODE} or <agent>/{names.DETECTOR_NODE}')
    return lambda: KINDS[kind](namespace=f'/{agent}')


def main(args=None) -> None:
    """Console entry point ``quav_node_host``."""
    argv = sys.argv if args is None else args
    specs = remove_ros_args(argv)[1:]
    if not specs:
        raise SystemExit('usage: quav_node_host NODE [NODE ...] [--ros-args ...]')
    sys.exit(run_nodes([factory(s) for s in specs], args=argv))


if __name__ == '__main__':
    main()
