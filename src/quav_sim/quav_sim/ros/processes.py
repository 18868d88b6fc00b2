"""The node processes of a distributed run: which nodes each process hosts (the layouts), the
lock of a free ROS domain, a child process and how it ended.

``quav_sim.ros.launcher.Launch`` starts, watches and stops them.
"""

import ctypes
import fcntl
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass

import yaml

from quav_msgs_py import names
from quav_core.errors import QuavError

LAYOUTS = ('per-node', 'per-agent', 'single')
# A node process started with this variable set to 1 imports its nodes' modules, then waits
# for the line 'go' on its stdin before it joins the ROS domain (end of input: it exits 0): the
# imports of every process overlap the launcher's probe of the domain.
START_GATE = 'QUAV_START_GATE'
DOMAIN_LOCK_DIR = os.path.join(tempfile.gettempdir(), 'quav_ftc_domains')


def process_groups(layout: str, agents: tuple[str, ...], record: bool = False
                   ) -> list[tuple[str, list[str]]]:
    """(label, node specs) of each process of ``layout``; the recorder has its own process
    except in ``single``."""
    ctrl, det, rec = names.CONTROLLER_NODE, names.DETECTOR_NODE, names.RECORDER_NODE
    recorder = [(rec, [rec])] if record else []
    if layout == 'per-node':
        return ([('simulator', ['simulator'])] + recorder
                + [(f'{a}_{kind}', [f'{a}/{kind}']) for a in agents for kind in (ctrl, det)])
    if layout == 'per-agent':
        return [('simulator', ['simulator'])] + recorder + [(a, [f'{a}/{ctrl}', f'{a}/{det}'])
                                                            for a in agents]
    if layout == 'single':
        return [('all', ['simulator'] + ([rec] if record else [])
                 + [f'{a}/{k}' for a in agents for k in (ctrl, det)])]
    raise QuavError(f'--layout: got {layout!r}, expected one of ' + ', '.join(LAYOUTS))


RUN_ID_CHARS = set('abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_.-')


class ParamsDumper(yaml.SafeDumper):
    """Writes every string of a ROS params file in double quotes: rcl's own YAML parser takes
    an unquoted ``641190999e35`` (a run id) for a double, where PyYAML writes it bare (seen: the
    node refused its run_id parameter and the run never started)."""


ParamsDumper.add_representer(
    str, lambda dumper, value: dumper.represent_scalar('tag:yaml.org,2002:str', value,
                                                       style='"'))


def check_run_id(run_id: str) -> str:
    """``run_id`` if it can name a run (1-64 of letters, digits, '_', '.', '-')."""
    if not 1 <= len(run_id) <= 64 or not set(run_id) <= RUN_ID_CHARS:
        raise QuavError(f'--run-id: got {run_id!r}, expected 1-64 letters, digits, '
                        "'_', '.' or '-'")
    return run_id


def select_groups(groups: list[tuple[str, list[str]]], layout: str, agents: tuple[str, ...],
                  selection: list[str]) -> list[tuple[str, list[str]]]:
    """The processes of ``groups`` named by ``selection`` (``--nodes``): process labels of
    the layout ('simulator', 'recorder', 'quav1' in per-agent, 'quav1_controller' in
    per-node) or, in per-node, an agent's name for both of its processes."""
    if layout == 'single':
        raise QuavError('--nodes: the single layout runs every node in one process; choose '
                        '--layout per-agent or per-node to spread a run over hosts')
    labels = [label for label, _ in groups]
    chosen: list[str] = []
    for name in selection:
        if name in labels:
            picked = [name]
        elif layout == 'per-node' and name in agents:
            picked = [label for label in labels if label.startswith(f'{name}_')]
        else:
            extra = ' (or an agent name for both of its nodes)' if layout == 'per-node' else ''
            hint = (' (the recorder runs with --record DIR)'
                    if name == names.RECORDER_NODE else '')
            raise QuavError(f'--nodes: no process {name!r} in the {layout} layout{hint}; '
                            f'expected some of {", ".join(labels)}{extra}')
        chosen += [label for label in picked if label not in chosen]
    if names.RECORDER_NODE in chosen and 'simulator' not in chosen:
        raise QuavError('--nodes: the recorder runs on the host of the simulator (that host '
                        'owns the run: its summary, trace and bag)')
    return [(label, nodes) for label, nodes in groups if label in chosen]


def node_fqns(nodes: list[str]) -> list[str]:
    """Fully qualified names of node specs ('simulator', 'quav1/controller')."""
    return [f'/{spec}' for spec in nodes]


class DomainLock:
    """A ROS domain id reserved for this run by an exclusive lock file.

    Two launchers on one machine never pick the same free domain. An explicit id is used as
    given (and locked when the lock is free, so that automatic picks avoid it).
    """

    def __init__(self, domain_id: int | None = None):
        os.makedirs(DOMAIN_LOCK_DIR, exist_ok=True)
        self._fd = None
        if domain_id is not None:
            if not 0 <= domain_id <= 232:
                raise QuavError(f'--domain-id: got {domain_id}, expected 0..232')
            self.domain_id = domain_id
            self._try(domain_id)
            return
        candidates = list(range(1, 101))
        random.SystemRandom().shuffle(candidates)
        for cand in candidates:
            if self._try(cand):
                self.domain_id = cand
                return
        raise QuavError('no free ROS domain id in 1..100 (all locked in ' + DOMAIN_LOCK_DIR + ')')

    def _try(self, cand: int) -> bool:
        fd = os.open(os.path.join(DOMAIN_LOCK_DIR, f'{cand}.lock'), os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            return False
        self._fd = fd
        return True

    def release(self) -> None:
        """Give the domain id back."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


# Fast DDS profile of the runs on one host, lockstep and real time (the file says why).
ONE_HOST_DDS_PROFILE = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))), 'config', 'dds', 'one_host.xml')


def set_dds_profile(env: dict, hosts_profile: str | None) -> None:
    """The node processes' Fast DDS profile in ``env``: ``hosts_profile`` for a run spread
    over hosts (lost packets resent within ms, not after 3 s), ONE_HOST_DDS_PROFILE for a run
    on one host (heartbeats every 50 ms and announcements every 0.5 s, not every 3 s); a
    profile the user named (FASTRTPS_ or FASTDDS_DEFAULT_PROFILES_FILE) wins."""
    if env.get('FASTRTPS_DEFAULT_PROFILES_FILE') or env.get('FASTDDS_DEFAULT_PROFILES_FILE'):
        return
    env['FASTRTPS_DEFAULT_PROFILES_FILE'] = hosts_profile or ONE_HOST_DDS_PROFILE


def _child_setup(batch: bool = False) -> None:
    """In the child before exec: own session, die when the launcher dies, SIGINT at its
    default (the launcher stops its children with it: inherited as ignored, one that came
    before the node's own handler would be lost), and (``batch``) the SCHED_BATCH policy
    (distributed.cpu_scheduling)."""
    os.setsid()
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    if os.getppid() == 1:          # the launcher died before prctl took effect
        os._exit(1)
    if batch and hasattr(os, 'SCHED_BATCH'):
        try:
            os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
        except OSError:
            pass                   # not allowed here: the default policy


@dataclass
class Child:
    """One node process."""

    label: str
    nodes: list[str]
    proc: subprocess.Popen
    log_path: str

    @property
    def hosts_agents_only(self) -> bool:
        """True when every node of this process is an agent's (controller or detector)."""
        return all('/' in spec for spec in self.nodes)

    def describe_exit(self) -> str:
        """'exited with code 1' or 'was killed by SIGKILL'."""
        code = self.proc.returncode
        if code is None:
            return 'is still running'
        if code < 0:
            return f'was killed by {signal.Signals(-code).name}'
        return f'exited with code {code}'

    def failure(self, when: str = '') -> str:
        """'process quav1 (quav1/controller, ..., pid 123) exited with code 1<when>: <its
        last log line>', for error messages."""
        line = self.last_log_line()
        return (f'process {self.label} ({", ".join(self.nodes)}, pid {self.proc.pid}) '
                f'{self.describe_exit()}{when}' + (f': {line}' if line else ''))

    def open_gate(self, go: bool, patience_s: float = 30.0) -> None:
        """Let a process started gated (START_GATE) go on into the run (``go``), or end it
        before it joins the domain and wait for it (exit 0; killed if it has not ended within
        ``patience_s``, still importing on a loaded host); a process already gone is left
        alone."""
        try:
            if go:
                self.proc.stdin.write(b'go\n')
            self.proc.stdin.close()
        except (BrokenPipeError, OSError, ValueError):
            pass
        if not go:
            try:
                self.proc.wait(timeout=patience_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()

    def last_log_line(self) -> str:
        """The last non-empty line the child logged, for error messages."""
        try:
            with open(self.log_path, encoding='utf-8', errors='replace') as stream:
                lines = [ln.strip() for ln in stream if ln.strip()]
        except OSError:
            return ''
        return lines[-1] if lines else ''


def rss_total_mb(pids: list[int]) -> float:
    """The resident memory of the processes ``pids`` summed [MiB] (Linux; a process gone is
    left out)."""
    page_mb = os.sysconf('SC_PAGE_SIZE') / 2**20
    total = 0.0
    for pid in pids:
        try:
            with open(f'/proc/{pid}/statm', encoding='ascii') as stream:
                total += int(stream.read().split()[1]) * page_mb
        except (OSError, ValueError, IndexError):
            pass
    return total


def hung_in_teardown(child: Child, trace_dir: str, teardown_s: float) -> bool:
    """True (and the process killed) when ``child`` finished its work (its process
    statistics, written last before the ROS teardown, exist in ``trace_dir``) but has not
    exited within ``teardown_s``: seen here once in a few hundred runs, the simulator spinning
    in rclpy's destroy_node. Its results are complete; the run goes on as if it had exited."""
    path = os.path.join(trace_dir, f'process-{child.proc.pid}.json')
    try:
        written = os.path.getmtime(path)
    except OSError:
        return False
    if time.time() - written < teardown_s:
        return False
    sys.stderr.write(f'run_formation.py: process {child.label} (pid {child.proc.pid}) '
                     f'finished the run but hung {teardown_s:.0f} s in its ROS teardown; '
                     'killed (its results are complete)\n')
    child.proc.kill()
    child.proc.wait()
    return True
