"""Which nodes of this system are on a ROS domain: the launcher's check before a run starts
(``probe_domain`` runs this module as a process and reads its answer).

    python -m quav_sim.ros.domain_probe [WAIT_S] [--whole-wait]

Joins the domain of its environment (ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE) as a node
without any topic, watches the graph for up to WAIT_S (default 2 s: seen here, the first
node of a running system shows within 0.8 s, all of them within 2 s), stops 0.3 s after the
first node of this system shows (with ``--whole-wait``, for a run spread over hosts whose
other hosts' nodes are expected there, it watches the whole time: the launcher gives it 4 s,
as a loaded host was seen to show another launcher's nodes only after 2 s), and prints, as JSON, the fully qualified names of the nodes
it found that belong to a run of this system (simulator, recorder, controllers, fault
detectors) or publish its topics (a bag player), on one line, before its ROS teardown.
"""

import json
import os
import subprocess
import sys
import time
from typing import Callable

from quav_core.errors import QuavError

SYSTEM_NODES = ('simulator', 'recorder', 'controller', 'fault_detector', 'bag_player')


def system_nodes(names_and_namespaces) -> list[str]:
    """The fully qualified names of the nodes of this system among (name, namespace) pairs."""
    out = []
    for name, namespace in names_and_namespaces:
        if name in SYSTEM_NODES:
            out.append(f'{namespace.rstrip("/")}/{name}')
    return sorted(set(out))


class StartInterrupted(QuavError):
    """A stop was requested (Ctrl-C, SIGTERM) while the run was starting: nothing runs."""

    def __init__(self, request: str):
        self.request = request
        super().__init__(f'stopped by {request} before the run started')


# The domain probe's answer comes within its watch (2 s, 4 s spread over hosts) plus the
# start of an interpreter with rclpy; on a loaded host give it this long [s].
PROBE_PATIENCE_S = 30.0


def probe_domain(env: dict, args: list[str],
                 should_stop: Callable[[], str | None] = lambda: None,
                 module: str = 'quav_sim.ros.domain_probe') -> list[str]:
    """The nodes of this system on the domain of ``env`` (the probe ``module``), [] when the
    probe could not answer; StartInterrupted when ``should_stop()`` says so first."""
    proc = subprocess.Popen([sys.executable, '-m', module, *args],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            stdin=subprocess.DEVNULL, env=env)
    fd = proc.stdout.fileno()
    os.set_blocking(fd, False)
    buffer = b''
    try:
        deadline = time.monotonic() + PROBE_PATIENCE_S
        while time.monotonic() < deadline and b'\n' not in buffer:
            request = should_stop()
            if request:
                raise StartInterrupted(request)
            try:
                chunk = os.read(fd, 65536)
            except BlockingIOError:
                chunk = None
            if chunk:
                buffer += chunk
            elif chunk == b'':
                break                       # it exited (or closed its output)
            else:
                time.sleep(0.05)
    finally:
        if proc.poll() is None:
            try:
                proc.wait(timeout=1.0)          # its teardown, briefly
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        proc.stdout.close()
    line = buffer.split(b'\n', 1)[0].decode('utf-8', 'replace')
    try:
        found = json.loads(line) if line else []
    except ValueError:
        found = []          # the check could not run: the run's own checks remain
    return found if isinstance(found, list) else []


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    whole_wait = '--whole-wait' in argv
    argv = [a for a in argv if a != '--whole-wait']
    wait_s = float(argv[0]) if argv else 2.0
    import rclpy
    rclpy.init()
    node = rclpy.create_node('quav_domain_probe')
    try:
        deadline = time.monotonic() + wait_s
        found: list[str] = []
        while time.monotonic() < deadline:
            found = system_nodes(node.get_node_names_and_namespaces())
            if found and not whole_wait:
                deadline = min(deadline, time.monotonic() + 0.3)
            time.sleep(0.1)
        found = system_nodes(node.get_node_names_and_namespaces()) or found
        # The answer before the teardown, which the launcher does not wait for.
        print(json.dumps(found), flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
