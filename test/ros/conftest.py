"""Helpers of the ROS tests: real node processes on isolated domains."""

import json
import os
import select
import signal
import subprocess
import sys
import time

import numpy as np

from quav_sim.ros.processes import DomainLock

from conftest import RUN_FORMATION, ROOT



def free_domain() -> int:
    """A ROS domain id no other launcher holds right now."""
    lock = DomainLock()
    domain = lock.domain_id
    lock.release()
    return domain


def node_processes(domain_id: int) -> list[int]:
    """PIDs of node host processes running on ``domain_id``."""
    pids = []
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/cmdline', 'rb') as f:
                cmd = f.read()
            if b'quav_sim.ros.node_host_node' not in cmd:
                continue
            with open(f'/proc/{entry}/environ', 'rb') as f:
                env = f.read().split(b'\0')
            with open(f'/proc/{entry}/stat', 'rb') as f:
                state = f.read().split(b') ')[-1][:1]
        except OSError:
            continue
        if f'ROS_DOMAIN_ID={domain_id}'.encode() in env and state != b'Z':
            pids.append(int(entry))
    return pids


def launcher(*args: str) -> subprocess.Popen:
    """Start scripts/run_formation.py in the background, output captured. Python's fault
    handler is on: SIGABRT (``dump_and_kill``) prints every thread's stack first."""
    return subprocess.Popen([sys.executable, RUN_FORMATION, '--no-progress', *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                            env=dict(os.environ, PYTHONFAULTHANDLER='1'))


def echo_alarms(domain: int, *args: str, patience_s: float = 60.0) -> subprocess.Popen:
    """scripts/echo_alarms.py on ``domain`` in the background, output captured, returned once
    it listens (its stderr says so): subscribed, but not yet matched with the run's publishers.
    DDS matches them within seconds and the run does not wait for it (measured: 3.4-3.7 s in 7
    of 20 starts on a loaded host), so a test that needs what a run published before a given
    step starts the run ``--paused`` and starts it (``start_run``) once the echo has printed."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    proc = subprocess.Popen([sys.executable, os.path.join(ROOT, 'scripts', 'echo_alarms.py'),
                             *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)
    seen, listening = read_until(proc.stderr, lambda seen: b'echo_alarms.py: listening' in seen
                                 and seen.endswith(b'\n'), patience_s)
    if listening:
        return proc
    proc.kill()
    out, err = proc.communicate()
    raise AssertionError(f'echo_alarms.py did not listen within {patience_s} s: '
                         f'{seen.decode(errors="replace")}{err}{out}')


def read_until(stream, done, timeout_s: float) -> tuple[bytes, bool]:
    """What a child writes on ``stream`` (its stdout or stderr pipe), read from the descriptor
    as it comes, unbuffered (a later communicate() reads the rest the same way), until
    ``done(seen)``; (seen, False) when the stream ends or ``timeout_s`` is over first."""
    deadline, seen, fd = time.monotonic() + timeout_s, b'', stream.fileno()
    while not done(seen):
        ready, _, _ = select.select([fd], [], [], max(0.0, deadline - time.monotonic()))
        chunk = os.read(fd, 4096) if ready else b''
        if not chunk:                       # the time is over, or it ended
            return seen, False
        seen += chunk
    return seen, True


def read_lines(proc: subprocess.Popen, count: int, timeout_s: float = 60.0) -> str:
    """The first ``count`` lines ``proc`` writes on stdout (a later communicate() returns the
    rest); AssertionError after ``timeout_s``."""
    seen, written = read_until(proc.stdout, lambda seen: seen.count(b'\n') >= count, timeout_s)
    if not written:
        raise AssertionError(f'{count} lines not written within {timeout_s} s: '
                             f'{seen.decode(errors="replace")!r}')
    return seen.decode()


def start_run(domain: int, timeout_s: float = 30.0) -> subprocess.CompletedProcess:
    """scripts/start_run.py on ``domain``: the start of a run launched ``--paused``."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return subprocess.run([sys.executable, os.path.join(ROOT, 'scripts', 'start_run.py'),
                           '--timeout', str(timeout_s)], capture_output=True, text=True,
                          env=env, timeout=timeout_s + 30)


def reap(*procs: subprocess.Popen) -> None:
    """Kill and wait for every one of ``procs`` still running (a test's clean-up)."""
    for p in procs:
        if p.poll() is None:
            p.kill()
            p.communicate()


def dump_and_kill(proc: subprocess.Popen) -> str:
    """Stop a launcher that hangs with SIGABRT (its fault handler prints where each thread
    is), then SIGKILL; its stderr."""
    proc.send_signal(signal.SIGABRT)
    try:
        _, err = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return err


def wait_for_running(run_dir: str, timeout_s: float = 60.0) -> None:
    """Block until the lockstep has taken steps: the simulator's progress file reports a sim
    time above 0. (Its first write comes with the phase 'running', possibly before step 0 is
    done: on a loaded machine a signal sent then stopped a run of 0 steps, and a test that
    expects a run stopped midway failed.)"""
    path = os.path.join(run_dir, 'progress')
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            with open(path, encoding='utf-8') as stream:
                if float(stream.read().split()[0]) > 0.0:
                    return
        except (OSError, ValueError, IndexError):
            pass                       # not written yet (it is replaced whole, never partial)
        time.sleep(0.1)
    raise AssertionError('the distributed run did not start stepping')


def assert_traces_agree(a, b, atol=1e-9) -> None:
    """Every array of two traces equal to ``atol`` (booleans exactly)."""
    assert set(a.files) == set(b.files)
    for key in a.files:
        x, y = a[key], b[key]
        assert x.shape == y.shape, key
        if key == 'metadata_json':          # the description; its provenance names each run
            x, y = (json.loads(str(v)) for v in (x, y))
            x.pop('provenance', None), y.pop('provenance', None)
            assert x == y, key
        elif x.dtype == bool or x.dtype.kind == 'U':    # alarms; the agents
            np.testing.assert_array_equal(x, y, err_msg=key)
        else:
            np.testing.assert_allclose(x, y, rtol=0, atol=atol, err_msg=key, equal_nan=True)
