"""The contract checks (quav_sim.plugin_contract): the built-ins and the worked examples pass
them, and each broken plugin of test/plugins is named with what it breaks."""

import os
import subprocess
import sys

import pytest

from conftest import ROOT
from quav_sim.plugin_contract import controller_problems, detector_problems

EXAMPLES = os.path.join(ROOT, 'docs', 'examples')
BROKEN = os.path.join(ROOT, 'test', 'plugins')
CHECK_PLUGIN = os.path.join(ROOT, 'scripts', 'check_plugin.py')


def pytest_generate_tests(metafunc):
    """``pytest --plugin package.module:Class``: the contract for that plugin as well."""
    if 'given_plugin' in metafunc.fixturenames:
        given = metafunc.config.getoption('--plugin') or [
            pytest.param(None, marks=pytest.mark.skip(reason='no --plugin given'))]
        metafunc.parametrize('given_plugin', given)


@pytest.fixture(autouse=True)
def plugins_on_path(monkeypatch):
    for path in (EXAMPLES, BROKEN):
        monkeypatch.syspath_prepend(path)


@pytest.mark.parametrize('kind', ['nussbaum', 'pid', 'afo', 'lqr_controller:LqrController'])
def test_controllers_honour_the_contract(paper, kind):
    assert controller_problems(kind, paper) == []


@pytest.mark.parametrize('kind', ['observer',
                                  'residual_detector:PredictionResidualDetector'])
def test_detectors_honour_the_contract(paper, kind):
    assert detector_problems(kind, paper) == []


@pytest.mark.parametrize('cls, expected', [
    ('NoStep', 'it lacks step'),
    ('RaisesOnBuild', 'RuntimeError: no hardware found'),
    ('WrongErrorShape', 'local_errors returned shape (4, 3), expected (4, 5, 3)'),
    ('WrongThrustShape', 'thrust_n (4, 1)'),
    ('NotReproducible', 'two fresh instances differ'),
    ('FleetDependent', 'the one-agent instance of quav1 differs'),
    ('SideEffectErrors', 'local_errors changed when asked twice'),
    ('NOT_A_CLASS', 'expected a class (it names a int)'),
])
def test_broken_controllers_are_named(paper, cls, expected):
    problems = controller_problems(f'broken_plugins:{cls}', paper)
    assert problems and expected in problems[0], problems


@pytest.mark.parametrize('cls, expected', [
    ('NoAlarm', 'it lacks alarm, detected_s'),
    ('WrongResidualShape', 'residual of shape (4, 3), expected (4, 6)'),
    ('ForgetfulAlarm', 'an alarm was dropped at step 4'),
])
def test_broken_detectors_are_named(paper, cls, expected):
    problems = detector_problems(f'broken_plugins:{cls}', paper)
    assert problems and expected in problems[0], problems


def test_given_plugins_honour_the_contract(paper, given_plugin):
    """Each ``--plugin`` (a controller or a detector, told by its members)."""
    from quav_core.plugins import CONTROLLER_GROUP, load_class
    cls = load_class('--plugin', given_plugin, {}, CONTROLLER_GROUP)
    check = controller_problems if hasattr(cls, 'local_errors') else detector_problems
    assert check(given_plugin, paper) == []


def run_check(*args):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([EXAMPLES, BROKEN,
                                                       os.environ.get('PYTHONPATH', '')]))
    return subprocess.run([sys.executable, CHECK_PLUGIN, *args], capture_output=True,
                          text=True, timeout=300, cwd=ROOT, env=env)


def test_check_plugin_passes_the_examples_and_fails_a_broken_one():
    ok = run_check('lqr_controller:LqrController')
    assert ok.returncode == 0 and 'honours the controller contract' in ok.stdout, ok
    ok = run_check('residual_detector:PredictionResidualDetector')
    assert ok.returncode == 0 and 'honours the detector contract' in ok.stdout, ok
    bad = run_check('broken_plugins:FleetDependent')
    assert bad.returncode == 1 and 'one-agent instance of quav1 differs' in bad.stdout, bad
    bad = run_check('broken_plugins:ForgetfulAlarm', '--kind', 'detector')
    assert bad.returncode == 1 and 'alarm was dropped' in bad.stdout, bad
    missing = run_check('no_such_module:Ctrl')
    assert missing.returncode == 2 and missing.stderr.count('\n') == 1, missing
    assert 'no_such_module does not import' in missing.stderr
