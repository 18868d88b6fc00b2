"""Shared fixtures: paths, the paper scenario, a command-line runner."""

import os
import subprocess
import sys

import pytest

from quav_core.config import load_scenario, read_yaml, scenario_from_dict

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PAPER_YAML = os.path.join(ROOT, 'config', 'paper.yaml')
REALISTIC_YAML = os.path.join(ROOT, 'config', 'realistic.yaml')
RUN_FORMATION = os.path.join(ROOT, 'scripts', 'run_formation.py')


@pytest.fixture(scope='session')
def paper():
    """The paper scenario as shipped."""
    return load_scenario(PAPER_YAML)


@pytest.fixture
def paper_raw():
    """A fresh mutable copy of config/paper.yaml."""
    return read_yaml(PAPER_YAML)


def scenario_with(raw: dict):
    """Build a scenario from a raw mapping (helper for tests)."""
    return scenario_from_dict(raw)


def run_cli(*args: str, timeout: float = 600.0) -> subprocess.CompletedProcess:
    """Run scripts/run_formation.py with this interpreter; capture text output."""
    return subprocess.run([sys.executable, RUN_FORMATION, *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


FORKED_TIMEOUT_S = 60.0


def run_forked(script: str, args, timeout_s: float = FORKED_TIMEOUT_S
               ) -> subprocess.CompletedProcess:
    """``scripts/<script>.py ARGS`` run by its ``main(argv)`` in a process of its own, forked
    from this one once the script and what it imports are loaded: a fresh process per call
    (its own exit code, stdout and stderr file descriptors, nothing left to the next call),
    without an interpreter start and the imports (half a second) per call. For the many
    quick calls of bad-input tests; a run that starts other processes uses run_cli."""
    import importlib
    import signal
    import tempfile
    import time
    import traceback
    scripts = os.path.join(ROOT, 'scripts')
    if scripts not in sys.path:
        sys.path.insert(0, scripts)
    module = importlib.import_module(script)
    import quav_sim.api                        # noqa: F401 - what every call imports
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        pid = os.fork()
        if pid == 0:                           # the call's process
            code = 1
            try:
                os.chdir(ROOT)
                os.dup2(out.fileno(), 1)
                os.dup2(err.fileno(), 2)
                sys.stdout = open(1, 'w', closefd=False)
                sys.stderr = open(2, 'w', closefd=False)
                code = module.main(list(args))
            except SystemExit as exc:          # argparse's usage errors
                code = exc.code if isinstance(exc.code, int) else 1
            except BaseException:              # noqa: BLE001 - the traceback is the answer
                traceback.print_exc()
            finally:
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(code if isinstance(code, int) else 1)
        deadline = time.monotonic() + timeout_s
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                break
            if time.monotonic() > deadline:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                raise AssertionError(f'{script}.py {args} still running after {timeout_s:g} s')
            time.sleep(0.005)
        out.seek(0)
        err.seek(0)
        return subprocess.CompletedProcess([script, *args], os.waitstatus_to_exitcode(status),
                                           out.read().decode(), err.read().decode())


def pytest_addoption(parser):
    parser.addoption('--plugin', action='append', default=[], metavar='package.module:Class',
                     help='also run the controller or detector contract '
                     '(test/quav_sim/test_plugin_contract.py) against this plugin')


def pytest_collection_modifyitems(items):
    """Mark the tests of test/ros ``ros`` and those of test/scenario ``scenario`` (a
    ``pytestmark`` in a conftest marks nothing), so that ``-m 'not ros'`` deselects them."""
    for item in items:
        parts = item.path.relative_to(ROOT).parts
        if parts[:2] == ('test', 'ros'):
            item.add_marker(pytest.mark.ros)
        elif parts[:2] == ('test', 'scenario'):
            item.add_marker(pytest.mark.scenario)
