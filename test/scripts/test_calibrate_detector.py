"""scripts/calibrate_detector.py: a floor campaign run, its floor on held-out seeds, --write,
the trade-off from runs with faults, bad input and a diverging controller.

The runs are config/realistic.yaml (sensor noise, turbulence, rotor limits) with the PID
controller, which flies it (the Nussbaum controller's rotors saturate and it diverges at
t = 0.034 s), a few runs of 2 s each.
"""

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
import yaml

from conftest import ROOT
from quav_core.config import load_scenario, read_yaml
from quav_sim.study import detector_calibration as dc

SCRIPT = os.path.join(ROOT, 'scripts', 'calibrate_detector.py')
REALISTIC = os.path.join(ROOT, 'config', 'realistic_unallocated.yaml')
FAULT_FREE = ['controller.type=pid', 'faults=[]', 'rotor_faults=[]']
HELD_OUT_SEEDS = range(500, 508)


def run_script(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, SCRIPT, *args, '--no-progress', '--workers', '1'],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def error_lines(stderr: str) -> list[str]:
    """The lines of stderr but the kernels' fallback notice (quav_core.jit) and the campaign's
    progress lines."""
    return [line for line in stderr.strip().splitlines()
            if line and not line.startswith('quav_core.jit:') and ': error:' in line]


def floor_campaign(tmp_path, base: str, *, runs=5, seed=100, duration=2.0, fraction=1.0,
                   margin=1.1, grid=None, controller='pid', name='floor.yaml') -> str:
    body = {'name': 'floor', 'base': base, 'runs': runs, 'seed': 0,
            'set': {'timing.duration_s': duration, 'controller.type': controller,
                    'faults': []},
            'sample': {'seed': {'index': seed}}, 'report': ['floor'],
            'calibration': {'fraction': fraction, 'margin': margin},
            'grid': grid or {'rotor_faults': [[]]}}
    path = tmp_path / name
    path.write_text(yaml.safe_dump(body, sort_keys=False))
    return str(path)


def realistic_run(path: str, seed: int, duration_s: float):
    """(ExcessTracker, RunResult) of a fault-free PID run of the scenario at ``path``."""
    from quav_sim.run.engine import InProcessEngine
    sc = load_scenario(path, FAULT_FREE + [f'seed={seed}'])
    tracker = dc.ExcessTracker(sc.n_agents, sc.detector.floor)
    result = InProcessEngine(sc).run(duration_s, keep_trace=False, trace_sinks=[tracker])
    assert result.diverged is None, result.diverged
    return tracker, result


@pytest.fixture(scope='module')
def calibrated(tmp_path_factory):
    """The script on a floor campaign over a copy of config/realistic.yaml, --write into it."""
    tmp = tmp_path_factory.mktemp('calibrate')
    path = str(tmp / 'realistic.yaml')
    shutil.copyfile(REALISTIC, path)
    campaign = floor_campaign(tmp, path)
    proc = run_script(campaign, '--out', str(tmp / 'out'), '--write', path)
    assert proc.returncode == 0, proc.stderr
    with open(tmp / 'out' / 'floor.json', encoding='utf-8') as stream:
        stats = json.load(stream)
    return {'path': path, 'stats': stats, 'proc': proc, 'out': tmp / 'out'}


def test_calibrated_floor_gives_no_false_alarm_on_held_out_seeds(calibrated):
    """What can honestly be asserted, with a handful of runs.

    The floor is M = 1.1 times the P-quantile of m_r (the largest |r| - chi(t) of run r). At
    P = 0.95 the claim is about a rate: with K = 8 held-out runs, a detector whose true
    false-alarm probability is exactly 5 % leaves 2 or more of them alarming 5.7 % of the
    time, so any tolerance that never fails a correct calibration would accept a badly
    wrong one too. Without a margin the distribution-free claim is weak as well: a held-out
    run exceeds the maximum of N = 5 exchangeable runs with probability 1 / (N + 1), and all
    K = 8 stay below it with probability only N / (N + K) = 5 / 13.

    So the test uses P = 1 (the floor is 1.1 times the largest m_r of the calibration runs)
    and asserts the sharp statement: every held-out run is clean. The seeds are fixed, so the
    test is deterministic; it is not vacuous: the held-out maxima are above half the floor,
    and the floor is checked by the engine's own latched alarm with the written file, not by
    the campaign's statistic.
    """
    stats, path = calibrated['stats'], calibrated['path']
    floor = stats['floor']
    assert stats['runs'] == 5 and stats['seeds'] == list(range(100, 105))
    assert stats['false_alarm_runs'] == 0
    assert stats['m_r']['quantile'] == stats['m_r']['max']              # P = 1: the max
    assert floor == dc.round_up(1.1 * stats['m_r']['max'])
    assert load_scenario(path).detector.floor == floor
    # Batched like any campaign, each run's m_r is that of the same run alone.
    alone, _ = realistic_run(path, 100, 2.0)
    assert abs(alone.max.max() - stats['per_run'][0]['m_r']) <= 1e-12
    held_out = []
    for seed in HELD_OUT_SEEDS:
        tracker, result = realistic_run(path, seed, 2.0)
        assert all(a['false_alarms'] == 0 and a['detected_s'] is None
                   for a in result.agents.values()), (seed, result.agents)
        held_out.append(float(tracker.max.max()))
    assert max(held_out) < floor
    assert min(held_out) > floor / 2


def test_write_changes_only_the_floor_line_and_adds_its_comment(calibrated):
    with open(REALISTIC, encoding='utf-8', newline='') as stream:
        before = stream.read().splitlines(keepends=True)
    with open(calibrated['path'], encoding='utf-8', newline='') as stream:
        after = stream.read().splitlines(keepends=True)
    stats = calibrated['stats']
    i = next(k for k, line in enumerate(before) if line.startswith('  floor: '))
    # The shipped file is calibrated already: its calibration note is replaced, not repeated.
    old_note = before[i + 1].startswith(f'  {dc.CALIBRATION_MARK}')
    assert after[:i] == before[:i]                                      # byte for byte
    assert after[i + 2:] == before[i + 1 + old_note:]
    old_value = before[i].split()[1]
    value = dc.format_floor(stats['floor'])
    assert after[i] == before[i].replace(old_value.ljust(8), value.ljust(8), 1)   # comment kept
    note = after[i + 1]
    assert note.startswith(f'  {dc.CALIBRATION_MARK} on 20') and note.endswith('\n')
    for part in ('5 fault-free runs of 2 s', 'seeds 100-104', 'the 1-quantile', '1.1 x',
                 'controller pid'):
        assert part in note, note
    assert f'wrote floor: {value} into' in calibrated['proc'].stdout
    raw = read_yaml(calibrated['path'])
    raw['detector']['floor'] = float(old_value)
    assert raw == read_yaml(REALISTIC)                                 # nothing else moved


def test_output_names_the_statistics(calibrated):
    out = calibrated['proc'].stdout
    stats = calibrated['stats']
    assert f'floor: {stats["floor"]:.4g}' in out
    assert '5 fault-free runs of 2 s (realistic_unallocated, pid), seeds 100-104' in out
    assert f'seed {stats["m_r"]["max_seed"]}' in out and stats['m_r']['max_agent'] in out
    assert 'false alarms at it on these runs: 0 of 5 runs' in out
    assert len(stats['per_run']) == 5 and error_lines(calibrated['proc'].stderr) == []
    report = (calibrated['out'] / 'report.md').read_text()
    assert '## The detector floor' in report and 'floor_tradeoff.png' in report


def test_figure_and_tradeoff_from_runs_with_faults(tmp_path):
    """quav1's rotor faults at 0.8 s so that 1.5 s runs have one: each seed fault-free and
    with the faults (a grid of two)."""
    faults = [{'agent': 'quav1', 'rotor': r, 'kind': 'loss', 'factor': 0.5, 'time_s': 0.8}
              for r in (1, 2, 3, 4)]
    campaign = floor_campaign(tmp_path, REALISTIC, runs=2, seed=1000, duration=1.5,
                              fraction=0.95, grid={'rotor_faults': [[], faults]})
    proc = run_script(campaign, '--out', str(tmp_path / 'out'))
    assert proc.returncode == 0, proc.stderr
    png = tmp_path / 'out' / 'floor_tradeoff.png'
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 20_000
    stats = json.loads((tmp_path / 'out' / 'floor.json').read_text())
    t = stats['tradeoff']
    assert t['fault_seeds'] == [1000, 1001] and stats['seeds'] == [1000, 1001]
    assert t['faulty_agents'] == {'quav1': 0.8}
    assert len(t['floors']) == 15 and t['floors'][7] == stats['floor']
    assert all(len(d) == 2 for d in t['delays_s'])                    # 2 runs x quav1
    assert np.all(np.diff(t['false_alarm_pairs']) <= 0)               # fewer as it rises
    med = np.array([np.nan if m is None else m for m in t['median_s']])   # null: missed
    assert np.all(np.diff(med[np.isfinite(med)]) >= 0)                # later as it rises
    assert all(d is None or d >= 0 for ds in t['delays_s'] for d in ds)
    assert t['false_alarm_pairs'][7] == 0 and 'trade-off: 2 runs with faults' in proc.stdout


def flow_style_copy(tmp_path) -> str:
    """realistic.yaml with every mapping in flow style: no ``floor:`` line of its own."""
    path = tmp_path / 'flow.yaml'
    path.write_text(yaml.safe_dump(read_yaml(REALISTIC), default_flow_style=True))
    return str(path)


@pytest.mark.parametrize('change,field', [
    ({'calibration': {'fraction': 1.5}}, 'campaign.calibration.fraction'),
    ({'calibration': {'margin': 0}}, 'campaign.calibration.margin'),
    ({'calibration': {'quantile': 0.9}}, 'campaign.calibration'),
    ({'sample': {'seed': {'index': -1}}}, 'campaign.sample.seed.index'),
    ({'sample': {'seed': {'index': 3, 'size': 2}}}, 'campaign.sample.seed.size'),
    ({'report': []}, 'campaign.report'),
    ({'set': {'detector.nope': 1}}, 'detector.nope'),
    ({'write': 'FLOW'}, '--write'),
    ({'write': '/nonexistent.yaml'}, '--write'),
])
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, change, field):
    """In process (main() answers before anything runs; the subprocess cases above and below
    check the command line itself)."""
    path = floor_campaign(tmp_path, REALISTIC)
    with open(path, encoding='utf-8') as stream:
        body = yaml.safe_load(stream)
    write = change.pop('write', None)
    for key, value in change.items():
        body[key] = {**body[key], **value} if key == 'set' else value
    with open(path, 'w', encoding='utf-8') as stream:
        yaml.safe_dump(body, stream)
    extra = [] if write is None else ['--write', flow_style_copy(tmp_path)
                                      if write == 'FLOW' else write]
    code = script_main()([path, '--out', str(tmp_path / 'out'), '--no-progress', *extra])
    out, err = capsys.readouterr()
    assert code == 2, err
    lines = error_lines(err)
    assert len(lines) == 1 and field in lines[0], err
    assert out == '' and not (tmp_path / 'out').exists()


def test_a_bad_campaign_exits_2_from_the_command_line(tmp_path):
    path = floor_campaign(tmp_path, REALISTIC, fraction=2.0)
    proc = run_script(path, '--out', str(tmp_path / 'out'))
    assert proc.returncode == 2, proc.stderr
    lines = error_lines(proc.stderr)
    assert len(lines) == 1 and 'campaign.calibration.fraction' in lines[0], proc.stderr
    assert 'Traceback' not in proc.stderr and proc.stdout == ''


def script_main():
    """scripts/calibrate_detector.py's main(), imported from its file."""
    import importlib.util
    spec = importlib.util.spec_from_file_location('calibrate_detector_script', SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.main


def test_diverging_controller_exits_1_naming_the_seed(tmp_path):
    campaign = floor_campaign(tmp_path, REALISTIC, runs=3, seed=1000, duration=1.5,
                              controller='nussbaum')
    proc = run_script(campaign, '--out', str(tmp_path / 'out'))
    assert proc.returncode == 1
    lines = error_lines(proc.stderr)
    assert len(lines) == 1, proc.stderr
    line = lines[0]
    assert 'seed 1000' in line and 'diverged at 0.03' in line and 'does not fly' in line
    assert 'Traceback' not in proc.stderr and proc.stdout == ''
