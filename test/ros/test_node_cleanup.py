"""A node process's clean-up always runs to its end, and a failed one is not silent.

Real rclpy nodes in a real process: the first SIGINT stops the spin; a second one arrives
while the first node cleans up, or the first node's clean-up fails; the second node's clean-up
(what a recorder does to close its bag) must still run to its end.
"""

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

from ros.conftest import free_domain

NODES = textwrap.dedent('''
    import os, signal, sys, time
    from quav_runtime.lockstep_node import LockstepNode, run_nodes

    MARKER, MODE = sys.argv[1], sys.argv[2]

    class Interrupter(LockstepNode):
        def __init__(self):
            super().__init__('interrupter')
            self.sent = False
            self.create_timer(0.2, self.interrupt)

        def interrupt(self):
            if not self.sent:
                self.sent = True
                os.kill(os.getpid(), signal.SIGINT)

        def on_shutdown(self):
            if MODE == 'fail':
                raise OSError('disk full')
            os.kill(os.getpid(), signal.SIGINT)     # a second Ctrl-C, during the clean-up
            time.sleep(0.3)                           # handled here, if it is raised

    class Closer(LockstepNode):
        def __init__(self):
            super().__init__('closer')

        def on_shutdown(self):
            time.sleep(0.1)
            with open(MARKER, 'w') as f:
                f.write('closed')

    sys.exit(run_nodes([Interrupter, Closer], args=sys.argv[3:]))
''')


def run_nodes_script(tmp_path, mode: str) -> tuple[subprocess.CompletedProcess, Path]:
    script = tmp_path / 'nodes.py'
    script.write_text(NODES)
    marker = tmp_path / 'closed'
    env = dict(os.environ, ROS_DOMAIN_ID=str(free_domain()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    proc = subprocess.run([sys.executable, str(script), str(marker), mode], env=env,
                          capture_output=True, text=True, timeout=60)
    return proc, marker


def test_second_sigint_during_cleanup_lets_every_node_finish(tmp_path):
    started = time.monotonic()
    proc, marker = run_nodes_script(tmp_path, 'second-sigint')
    assert proc.returncode == 130, proc.stderr
    assert marker.read_text() == 'closed', proc.stderr
    assert 'Traceback' not in proc.stderr, proc.stderr
    assert time.monotonic() - started < 30.0


def test_failed_cleanup_is_reported_and_the_others_still_run(tmp_path):
    proc, marker = run_nodes_script(tmp_path, 'fail')
    assert proc.returncode == 1, proc.stderr
    assert 'error while shutting down interrupter: OSError: disk full' in proc.stdout
    assert marker.read_text() == 'closed', proc.stderr
