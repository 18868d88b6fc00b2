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
