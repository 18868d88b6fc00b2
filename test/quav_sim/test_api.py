"""The Python API (quav_sim.api): what the README shows runs as printed, and the API gives the
very numbers of the engines and the scripts."""

import os
import re
import subprocess
import sys

import numpy as np
import pytest
import yaml

from conftest import PAPER_YAML, ROOT
from quav_core.config import load_scenario as core_load
from quav_core.errors import ConfigError
from quav_sim import api
from quav_sim.run.engine import InProcessEngine

EXAMPLES = os.path.join(ROOT, 'docs', 'examples')


def readme_example() -> str:
    text = open(os.path.join(ROOT, 'README.md'), encoding='utf-8').read()
    match = re.search(r'<!-- readme-example[^\n]*-->\n```python\n(.*?)```', text, re.S)
    assert match, 'the README has no marked Python example'
    return match.group(1)


def test_the_readme_example_runs_as_printed():
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([EXAMPLES,
                                                       os.environ.get('PYTHONPATH', '')]))
    proc = subprocess.run([sys.executable, '-c', readme_example()], capture_output=True,
                          text=True, timeout=600, cwd=ROOT, env=env)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0] == "{'quav1': 10.002, 'quav2': None, 'quav3': None, 'quav4': None}"
    assert re.fullmatch(r'QUAV1 5-10 s: \d+\.\d\d mm RMS', lines[1])


def test_load_scenario_takes_a_path_a_mapping_a_scenario_and_overrides():
    from_path = api.load_scenario(PAPER_YAML, ['timing.duration_s=3'])
    assert from_path == core_load(PAPER_YAML, ['timing.duration_s=3'])
    assert api.load_scenario() == core_load(PAPER_YAML)
    raw = yaml.safe_load(open(PAPER_YAML, encoding='utf-8'))
    assert api.load_scenario(raw, {'timing.duration_s': 3}) == from_path
    assert raw['timing']['duration_s'] == 60.0            # the caller's mapping is untouched
    again = api.load_scenario(from_path, {'agents.quav2.initial.position_w_m':
                                          np.array([1.0, 2.0, 3.0])})
    assert again.agents[1].initial.position_w_m == (1.0, 2.0, 3.0)
    assert again.timing.duration_s == 3.0
    with pytest.raises(ConfigError, match='timing.duration_s'):
        api.load_scenario(PAPER_YAML, {'timing.duration_s': -1})
    with pytest.raises(ConfigError, match='scenario'):
        api.load_scenario(3)


def test_run_equals_the_engine_and_gives_named_arrays():
    sc = api.load_scenario(PAPER_YAML, {'timing.duration_s': 0.5,
                                        'faults.0.time_s': 0.2})
    result = api.run(sc)
    direct = InProcessEngine(sc).run()
    assert set(result.trace) == set(direct.trace)
    for name, a in direct.trace.items():
        assert np.array_equal(result.trace[name], a), name
    assert result.summary['agents'] == direct.agents and result.completed
    assert result.time_s.shape == (500,)
    one = result.of_agent('quav2')
    assert one['pos_w_m'].shape == (500, 3) and np.array_equal(one['pos_w_m'],
                                                             direct.trace['pos_w_m'][:, 1])
    np.testing.assert_allclose(result.position_error_m()[:, 0], np.linalg.norm(
        direct.trace['pos_w_m'][:, 0] - direct.trace['pos_ref_w_m'][:, 0], axis=-1))
    assert result.detected_s()['quav1'] == direct.agents['quav1']['detected_s']
    lean = api.run(sc, keep_trace=False, controller='pid')
    assert lean.trace is None and lean.summary['controller'] == 'pid'
    with pytest.raises(ValueError, match='kept no trace'):
        lean.time_s


def test_a_diverged_run_is_a_result_not_an_exception():
    sc = api.load_scenario(PAPER_YAML, {'timing.duration_s': 1.0,
                                        'agents.quav2.initial.position_w_m': [3, 0.4, 0]})
    result = api.run(sc)
    assert result.diverged is not None and not result.completed
    assert result.summary['diverged']['agent'] == 'quav2'


def test_run_campaign_compares_a_plugin_with_the_built_ins(tmp_path, monkeypatch):
    """A campaign over controller.type with the example LQR plugin beside the built-ins:
    every run of each controller batched equals the same run alone (quav_sim.study.batch)."""
    monkeypatch.syspath_prepend(EXAMPLES)
    monkeypatch.setenv('PYTHONPATH', os.pathsep.join([EXAMPLES,
                                                      os.environ.get('PYTHONPATH', '')]))
    path = tmp_path / 'c.yaml'
    path.write_text(yaml.safe_dump({
        'name': 'plugins', 'base': PAPER_YAML, 'runs': 3, 'seed': 5,
        'set': {'timing.duration_s': 2.0, 'faults': [
            {'agent': 'quav1', 'time_s': 1.0, 'factors': [0.6, 1.0, 1.0, 1.0]}]},
        'sample': {'faults.0.time_s': {'uniform': [0.5, 1.5]}},
        'grid': {'controller.type': ['nussbaum', 'lqr_controller:LqrController'],
                 'detector.type': ['observer', 'residual_detector:PredictionResidualDetector']},
        'trace_runs': list(range(12))}))
    result = api.run_campaign(path, out=str(tmp_path / 'out'), workers=1, report=False)
    assert not result.failed and result.summary['runs'] == 12
    table = result.table()
    cols = table.column_names
    ctrl = table.column('param.controller.type').to_pylist()
    assert set(ctrl) == {'nussbaum', 'lqr_controller:LqrController'}
    assert 'detected_s' in cols
    from quav_sim.study.campaign import load_campaign, plan, scenario_of
    campaign = load_campaign(str(path))
    runs = plan(campaign)
    traces = sorted(os.listdir(tmp_path / 'out' / 'traces'))
    assert len(traces) == 12
    for run in runs:
        alone = InProcessEngine(scenario_of(campaign, run)).run()
        stored = np.load(tmp_path / 'out' / 'traces' / f'run-{run.run:05d}.npz')
        for name in ('pos_w_m', 'thrust_n', 'residual_norm', 'alarm'):
            np.testing.assert_allclose(stored[name], alone.trace[name], rtol=0, atol=1e-9,
                                       err_msg=f'run {run.run} {name}')
