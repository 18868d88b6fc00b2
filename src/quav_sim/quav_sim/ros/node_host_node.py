"""Host several nodes in one process on one executor (the ``per-agent`` and ``single`` layouts).

    python -m quav_sim.ros.node_host_node simulator quav1/controller quav1/fault_detector \
        --ros-args --params-file run/params.yaml

Each node keeps its own name and namespace, so topics, parameters (matched by fully qualified
name in the params file) and the graph look exactly as with one process per node.

With ``QUAV_PROFILE_DIR`` set in its environment the process runs under cProfile and writes
``<dir>/<first node>-<pid>.prof`` when it ends (read it with ``python -m pstats``).
"""

import os
import sys

from quav_msgs_py import names
from quav_sim.ros.processes import START_GATE
from quav_runtime.interrupts import caused_by_interrupt


def factory(spec: str):
    """A callable building the node ``spec``: 'simulator' or '<agent>/<node>'.

    Each node kind is imported only when a process hosts it (the recorder's rosbags and the
    simulator's compiled kernels cost memory in every process otherwise).
    """
    if spec == names.SIMULATOR_NODE:
        from quav_sim.ros.simulator_node import SimulatorNode
        return SimulatorNode
    if spec == names.RECORDER_NODE:
        from quav_sim.record.recorder_node import RecorderNode
        return RecorderNode
    agent, _, kind = spec.partition('/')
    if kind == names.CONTROLLER_NODE and agent:
        from quav_controller.controller_node import ControllerNode
        return lambda: ControllerNode(namespace=f'/{agent}')
    if kind == names.DETECTOR_NODE and agent:
        from quav_fault_detector.fault_detector_node import FaultDetectorNode
        return lambda: FaultDetectorNode(namespace=f'/{agent}')
    raise SystemExit(f'node_host: unknown node {spec!r}: expected simulator, recorder, '
                     f'<agent>/{names.CONTROLLER_NODE} or <agent>/{names.DETECTOR_NODE}')


def main(args=None) -> None:
    """Console entry point ``quav_node_host``."""
    try:
        from rclpy.utilities import remove_ros_args
        from quav_runtime.lockstep_node import run_nodes
        argv = sys.argv if args is None else args
        specs = remove_ros_args(argv)[1:]
        if not specs:
            raise SystemExit('usage: quav_node_host NODE [NODE ...] [--ros-args ...]')
        factories = [factory(s) for s in specs]
        if os.environ.get(START_GATE) == '1' and sys.stdin.readline().strip() != 'go':
            sys.exit(0)       # the launcher refused the run before it started: nothing joined
    except (KeyboardInterrupt, Exception) as exc:
        # Ctrl-C while importing, before run_nodes takes over: nothing was started yet. (An
        # import may wrap the KeyboardInterrupt: rclpy's C library raises ImportError from it.)
        if not caused_by_interrupt(exc):
            raise
        sys.exit(130)
    profile_dir = os.environ.get('QUAV_PROFILE_DIR')
    if not profile_dir:
        sys.exit(run_nodes(factories, args=argv))
    import cProfile
    profiler = cProfile.Profile()
    code = profiler.runcall(run_nodes, factories, args=argv)
    os.makedirs(profile_dir, exist_ok=True)
    profiler.dump_stats(os.path.join(profile_dir, f"{specs[0].replace('/', '_')}-{os.getpid()}"
                                                  '.prof'))
    sys.exit(code)


if __name__ == '__main__':
    main()
