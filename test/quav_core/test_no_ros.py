"""The numerical core (quav_core, the roles and kernels of quav_sim, quav_controller and
quav_fault_detector, the in-process engine) imports, runs and exercises every kernel with
rclpy and every message package made unimportable."""

import subprocess
import sys

from conftest import ROOT

BLOCKER = r'''
import importlib.abc, sys
ROS = ('rclpy', 'rcl_interfaces', 'builtin_interfaces', 'rosgraph_msgs', 'std_msgs',
       'geometry_msgs', 'nav_msgs', 'sensor_msgs', 'diagnostic_msgs', 'visualization_msgs',
       'rosidl_runtime_py', 'rpyutils')
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ROS:
            raise ImportError(f'{name} is blocked: the numerical core must not need ROS')
sys.meta_path.insert(0, Block())
'''


def run_without_ros(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-c', BLOCKER + code], capture_output=True,
                          text=True, timeout=300, cwd=ROOT, env={'QUAV_JIT': '0', 'PATH': ''})


def test_core_and_engine_run_without_ros():
    done = run_without_ros(
        'import quav_core.config, quav_core.rigid_body, quav_core.graph, quav_core.jit\n'
        'import quav_core.trace_layout\n'
        'import quav_sim.world.simulator_role, quav_controller.controller_role\n'
        'import quav_fault_detector.detector_role, quav_controller.neighbour_inbox\n'
        'from quav_core.config import load_scenario\n'
        'from quav_sim.run.engine import InProcessEngine\n'
        'sc = load_scenario("config/paper.yaml")\n'
        'for kind in ("nussbaum", "pid", "afo"):\n'
        '    r = InProcessEngine(sc, kind).run(duration_s=0.01)\n'
        '    assert r.steps_done == 10, r.steps_done\n'
        'print("ok")\n')
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == 'ok'


def test_kernel_build_workload_needs_no_ros():
    """build_kernels.py's workload (every kernel with the argument types of a run)."""
    done = run_without_ros(
        'import quav_core.jit, runpy\n'   # QUAV_JIT=0 fixed before the script asks for numba
        'ns = runpy.run_path("scripts/build_kernels.py", run_name="not_main")\n'
        'ns["exercise_kernels"]()\n'
        'print("ok")\n')
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == 'ok'


def test_node_processes_do_not_import_scipy():
    """scipy costs a process about a second to import (scipy.optimize, scipy.signal): the
    node processes of a run in the paper scenario import every node kind's module and build
    a paper run without it (it loads only for turbulence, flight on three rotors and the
    attainable set)."""
    done = subprocess.run([sys.executable, '-c', (
        'import sys\n'
        'from quav_sim.ros.node_host_node import factory\n'
        'for spec in ("simulator", "recorder", "quav1/controller", "quav1/fault_detector"):\n'
        '    factory(spec)\n'
        'from quav_core.config import load_scenario\n'
        'from quav_sim.run.engine import InProcessEngine\n'
        'InProcessEngine(load_scenario("config/paper.yaml"), "nussbaum").run(duration_s=0.01)\n'
        'print(sorted(m for m in sys.modules if m.split(".")[0] == "scipy")[:3])\n')],
        capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == '[]'
