"""Finding plugins (quav_core.plugins, the factories): paths, entry points, bad input named by
its key before anything runs."""

import os
import subprocess
import sys

import pytest

from conftest import PAPER_YAML, ROOT, RUN_FORMATION
from quav_controller.factory import make_controller
from quav_core.config import load_scenario
from quav_core.errors import ConfigError
from quav_core.plugins import CONTROLLER_GROUP, import_roots, load_class, registered
from quav_fault_detector.factory import make_detector

EXAMPLES = os.path.join(ROOT, 'docs', 'examples')
BROKEN = os.path.join(ROOT, 'test', 'plugins')


@pytest.fixture
def on_path(monkeypatch):
    for path in (EXAMPLES, BROKEN):
        monkeypatch.syspath_prepend(path)


def test_builtins_need_no_plugin(paper):
    assert type(make_controller(paper, (0,), 'pid')).__name__ == 'PidController'
    assert type(make_detector(paper, (0,))).__name__ == 'FaultDetector'


def test_a_path_loads_the_class(on_path):
    sc = load_scenario(PAPER_YAML, ['controller.type=lqr_controller:LqrController',
                                    'detector.type=residual_detector:PredictionResidualDetector'])
    assert type(make_controller(sc, (0, 1))).__name__ == 'LqrController'
    assert make_detector(sc, (2,)).agent_names == ('quav3',)


def test_a_nested_class_path(on_path):
    import broken_plugins
    broken_plugins.Outer = type('Outer', (), {'Inner': broken_plugins.NoStep})
    assert load_class('k', 'broken_plugins:Outer.Inner', {}, CONTROLLER_GROUP) \
        is broken_plugins.NoStep


@pytest.mark.parametrize('value, expected', [
    ('lqr', 'expected nussbaum, nussbaum_sat, pid, afo, a package.module:Class path or a name registered'),
    ('my module:Ctrl', 'expected nussbaum, nussbaum_sat, pid, afo'),
    ('', 'a non-empty string'),
])
def test_a_malformed_or_unknown_name_fails_when_the_scenario_loads(value, expected):
    with pytest.raises(ConfigError, match='controller.type') as info:
        load_scenario(PAPER_YAML, [f'controller.type={value!r}' if value else
                                   "controller.type=''"])
    assert expected in str(info.value)


@pytest.mark.parametrize('spec, expected', [
    ('no_such_module:Ctrl', 'an importable module (no_such_module does not import'),
    ('broken_plugins:Missing', 'a class in broken_plugins (it has no Missing)'),
    ('broken_plugins:NOT_A_CLASS', 'a class (it names a int)'),
    ('broken_plugins:NoStep', 'it lacks step'),
    ('broken_plugins:RaisesOnBuild', 'RuntimeError: no hardware found'),
    ('broken_plugins:WrongErrorShape', 'local_errors returned shape (4, 3)'),
    ('broken_plugins:WrongThrustShape', 'thrust_n (4, 1) and torque_b_nm (4, 3)'),
])
def test_a_bad_controller_is_a_config_error_naming_the_key(on_path, spec, expected):
    sc = load_scenario(PAPER_YAML, [f'controller.type={spec}'])
    with pytest.raises(ConfigError) as info:
        make_controller(sc, (0, 1, 2, 3))
    assert info.value.field == 'controller.type' and expected in str(info.value)


@pytest.mark.parametrize('spec, expected', [
    ('broken_plugins:NoAlarm', 'it lacks alarm, detected_s'),
    ('broken_plugins:WrongResidualShape', 'residual of shape (4, 3), expected (4, 6)'),
])
def test_a_bad_detector_is_a_config_error_naming_the_key(on_path, spec, expected):
    sc = load_scenario(PAPER_YAML, [f'detector.type={spec}'])
    with pytest.raises(ConfigError) as info:
        make_detector(sc, (0,))
    assert info.value.field == 'detector.type' and expected in str(info.value)


def test_plugin_params_take_any_mapping_and_overrides():
    sc = load_scenario(PAPER_YAML, ['controller.params.q_position=[1, 2, 3]',
                                    'controller.params.nested.gain=0.5',
                                    'detector.params.threshold=0.01'])
    assert sc.controller.params == {'q_position': [1, 2, 3], 'nested': {'gain': 0.5}}
    assert sc.detector.params == {'threshold': 0.01}
    assert load_scenario(PAPER_YAML).controller.params == {}
    with pytest.raises(ConfigError, match='controller.params'):
        load_scenario(PAPER_YAML, ['controller.params=3'])


def test_a_plugin_checks_its_own_params(on_path):
    sc = load_scenario(PAPER_YAML, ['controller.type=lqr_controller:LqrController',
                                    'controller.params.q_position=-1'])
    with pytest.raises(ConfigError, match=r'controller.params.q_position: got -1'):
        make_controller(sc, (0,))


@pytest.fixture
def entry_point(tmp_path, monkeypatch):
    """A distribution on sys.path registering the example controller as ``my_lqr`` (what
    ``pip install`` of a package with [project.entry-points."quav_ftc.controllers"] makes)."""
    dist = tmp_path / 'my_plugins-1.0.dist-info'
    dist.mkdir()
    (dist / 'METADATA').write_text('Metadata-Version: 2.1\nName: my-plugins\nVersion: 1.0\n')
    (dist / 'entry_points.txt').write_text(
        '[quav_ftc.controllers]\nmy_lqr = lqr_controller:LqrController\n'
        'broken = no_such_module:Nothing\n'
        '[quav_ftc.detectors]\nmy_residual = residual_detector:PredictionResidualDetector\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.syspath_prepend(EXAMPLES)
    return tmp_path


def test_entry_point_names_load(entry_point):
    assert 'my_lqr' in registered(CONTROLLER_GROUP)
    sc = load_scenario(PAPER_YAML, ['controller.type=my_lqr', 'detector.type=my_residual'])
    assert type(make_controller(sc, (0,))).__name__ == 'LqrController'
    assert type(make_detector(sc, (0,))).__name__ == 'PredictionResidualDetector'
    sc = load_scenario(PAPER_YAML, ['controller.type=broken'])
    with pytest.raises(ConfigError, match='an entry point that loads'):
        make_controller(sc, (0,))
    with pytest.raises(ConfigError, match=r'registered in quav_ftc.controllers \(broken, '
                       r'my_lqr\)'):
        load_scenario(PAPER_YAML, ['controller.type=my_lqq'])


def test_import_roots_are_where_the_plugins_import_from(on_path):
    assert import_roots(['lqr_controller:LqrController', 'nussbaum',
                         'residual_detector:PredictionResidualDetector']) == [EXAMPLES]
    import yaml
    assert import_roots(['yaml:SafeLoader']) == [os.path.dirname(os.path.dirname(
        os.path.abspath(yaml.__file__)))]


@pytest.mark.parametrize('mode', [['--in-process'], ['--layout', 'single']])
def test_run_formation_refuses_a_bad_plugin_in_one_line_before_anything_starts(mode):
    env = dict(os.environ, PYTHONPATH=BROKEN)
    proc = subprocess.run([sys.executable, RUN_FORMATION, *mode, '--set',
                           'controller.type=broken_plugins:WrongErrorShape'], capture_output=True, text=True, timeout=120,
                          cwd=ROOT, env=env)
    assert proc.returncode == 2, proc
    assert proc.stderr.count('\n') == 1
    assert proc.stderr.startswith('run_formation.py: error: controller.type: got '
                                  "'broken_plugins:WrongErrorShape', expected a controller whose "
                                  'local_errors returned shape (4, 3)')


def test_a_plugin_module_in_the_working_directory_is_found():
    """run_formation.py is a script (its folder, not the working directory, starts sys.path):
    a module beside the user still imports, as uvicorn finds ``module:app``."""
    env = {k: v for k, v in os.environ.items() if k != 'PYTHONPATH'}
    proc = subprocess.run([sys.executable, RUN_FORMATION, '--in-process', '--no-progress',
                           '--duration', '0.05', '--set',
                           'controller.type=lqr_controller:LqrController'],
                          capture_output=True, text=True, timeout=120, cwd=EXAMPLES, env=env)
    assert proc.returncode == 0, proc.stderr
