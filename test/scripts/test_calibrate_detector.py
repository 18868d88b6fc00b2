"""scripts/calibrate_detector.py and quav_sim.study.detector_calibration: the statistic on synthetic
numbers, the trace sink against the detector's own alarm, the calibrated floor on held-out
seeds, --write, bad input and a diverging controller.

The real runs are config/realistic.yaml (sensor noise, turbulence, rotor limits) with the PID
controller, which flies it (the Nussbaum controller's rotors saturate and it diverges at
t = 0.034 s), a few runs of 2 s each.
"""

import json
import math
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
REALISTIC = os.path.join(ROOT, 'config', 'realistic.yaml')
FAULT_FREE = ['controller.type=pid', 'faults=[]', 'rotor_faults=[]']


def run_script(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)


def error_lines(stderr: str) -> list[str]:
    """The lines of stderr but the kernels' fallback notice (quav_core.jit says once when the
    kernels built ahead of time are stale and numba runs them: the same numbers)."""
    return [line for line in stderr.strip().splitlines()
            if line and not line.startswith('quav_core.jit:')]


def realistic_run(path: str, seed: int, duration_s: float, overrides=()):
    """(ExcessTracker, RunResult) of a fault-free PID run of the scenario at ``path``."""
    from quav_sim.run.engine import InProcessEngine
    sc = load_scenario(path, FAULT_FREE + [f'seed={seed}'] + list(overrides))
    tracker = dc.ExcessTracker(sc.n_agents, sc.detector.floor)
    result = InProcessEngine(sc).run(duration_s, keep_trace=False, trace_sinks=[tracker])
    assert result.diverged is None, result.diverged
    return tracker, result


# -- the statistic, on synthetic numbers ---------------------------------------------------


def test_order_quantile_is_the_smallest_value_that_the_fraction_of_runs_stay_below():
    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 5, 7, 19, 20, 21, 40):
        values = rng.lognormal(size=n)
        for fraction in (0.05, 1 / 3, 0.5, 0.8, 0.9, 0.95, 0.99, 1.0):
            q, k = dc.order_quantile(values, fraction)
            assert q in values
            below = np.sum(values <= q)
            assert below == k and below >= fraction * n - 1e-9        # the claim holds
            assert np.sum(values < q) < fraction * n - 1e-9           # and q is the least such
            assert q == np.quantile(values, fraction, method='inverted_cdf')
    values = np.arange(1.0, 21.0)[::-1]                               # 20 runs: 1 .. 20
    assert dc.order_quantile(values, 0.95) == (19.0, 19)              # not the max ('higher')
    assert dc.order_quantile(values, 1.0) == (20.0, 20)
    assert dc.order_quantile(values, 0.5) == (10.0, 10)
    assert dc.order_quantile([3.0, 1.0, 2.0, 5.0, 4.0], 0.8) == (4.0, 4)
    with pytest.raises(ValueError):
        dc.order_quantile([], 0.5)
    with pytest.raises(ValueError):
        dc.order_quantile([1.0], 1.5)


def test_calibrated_floor_is_the_margin_times_the_quantile_rounded_up():
    run_maxima = [0.51, 0.40, 0.93, 0.47, 0.62, 0.58, 0.45, 0.71, 0.55, 0.49]
    cal = dc.calibrated_floor(run_maxima, 0.8, 1.1)
    assert (cal.quantile, cal.rank, cal.runs) == (0.62, 8, 10)
    assert cal.floor == 0.6820 and cal.floor >= 1.1 * 0.62
    # At margin 1 the claim is exact on the runs themselves: at most 1 - P of them alarm.
    exact = dc.calibrated_floor(run_maxima, 0.8, 1.0)
    assert np.sum(dc.false_alarms(run_maxima, exact.floor)) == 2          # 2 of 10: 1 - P
    assert np.sum(dc.false_alarms(run_maxima, 0.999 * exact.floor)) == 3
    assert dc.calibrated_floor(run_maxima, 1.0, 1.0).floor == 0.93
    with pytest.raises(ValueError, match='never rose above chi'):
        dc.calibrated_floor([-0.1, -0.2], 1.0, 1.1)
    with pytest.raises(ValueError):
        dc.calibrated_floor(run_maxima, 0.9, 0.0)
    for value, rounded in ((0.87769, 0.8777), (0.8777, 0.8777), (0.87771, 0.8778),
                           (1234567.0, 1235000.0), (1.23456e-7, 1.235e-7), (0.1, 0.1),
                           (2.0, 2.0)):
        assert dc.round_up(value) == rounded and dc.round_up(value) >= value
        text = dc.format_floor(dc.round_up(value))
        assert 'e' not in text and yaml.safe_load(text) == rounded     # YAML reads a number


def synthetic_trace(rng, steps=2000, n=3, period=0.001, floor=0.02):
    t = np.arange(steps) * period
    chi = 0.3 * np.exp(-5.0 * t)[:, None] * np.array([1.0, 0.5, 0.0])
    residual = np.abs(rng.normal(0.0, 0.01, (steps, n))) + chi * rng.uniform(0, 1.2, (steps, n))
    residual[1500:, 0] += np.linspace(0.0, 0.5, steps - 1500)      # agent 0 faults at 1.5 s
    return {'t_s': t, 'residual_norm': residual, 'threshold': chi + floor}, chi


def test_excess_tracker_agrees_with_the_whole_trace_whatever_the_chunks():
    rng = np.random.default_rng(11)
    trace, chi = synthetic_trace(rng)
    excess = trace['residual_norm'] - chi
    t = trace['t_s']
    grid = [0.01, 0.05, 0.1, 0.3, 0.45, 10.0]
    onsets = [1.5, None, 0.7]
    for chunk_rows in (1, 7, 1000, 5000):
        tr = dc.ExcessTracker(3, 0.02, onsets, grid, settle_s=1.0)
        for start in range(0, len(t), chunk_rows):
            stop = min(len(t), start + chunk_rows)
            chunk = {k: v[start:stop] for k, v in trace.items()}
            tr(chunk, start, stop - start)
        np.testing.assert_allclose(tr.max, excess.max(axis=0), rtol=0, atol=1e-15)
        np.testing.assert_array_equal(tr.max_t_s, t[excess.argmax(axis=0)])
        np.testing.assert_allclose(tr.settled_max, excess[t >= 1.0].max(axis=0), atol=1e-15)
        for a, onset in enumerate(onsets):
            before = t < onset - 1e-9 if onset is not None else np.ones_like(t, bool)
            assert tr.pre_onset_max[a] == pytest.approx(excess[before, a].max(), abs=1e-15)
            for g, floor in enumerate(grid):
                if onset is None:
                    assert np.isnan(tr.crossing_s[a, g])
                    continue
                hits = np.nonzero(~before & (excess[:, a] > floor))[0]
                expected = t[hits[0]] if hits.size else np.nan
                np.testing.assert_equal(tr.crossing_s[a, g], expected)
        assert tr.steps == len(t) and tr.t_end_s == t[-1]


def test_tradeoff_counts_false_alarms_and_misses():
    free = np.array([[0.1, 0.3], [0.2, 0.25], [0.05, 0.4]])            # 3 runs x 2 agents
    tr = dc.ExcessTracker(2, 0.01, [1.0, None], [0.15, 0.35, 1.0])
    tr.pre_onset_max = np.array([0.2, 0.3])
    tr.crossing_s = np.array([[1.002, 1.5, np.nan], [np.nan] * 3])
    out = dc.tradeoff([0.15, 0.35, 1.0], free, [tr, tr])
    assert out['false_alarm_pairs'] == [4, 1, 0]
    assert out['faulty_false_alarm_pairs'] == [4, 0, 0]
    assert out['delays_s'][0] == pytest.approx([0.002, 0.002])
    assert out['missed'] == [0, 0, 2] and out['median_s'][2] == math.inf
    assert out['min_s'][1] == pytest.approx(0.5) and out['max_s'][2] == math.inf


def test_edit_floor_line_changes_the_floor_and_adds_one_comment():
    text = ('# head\nother:\n  floor: 7   # not this one\ndetector:\n  # comment\n'
            '  q1: [1, 2, 3]\n  nested:\n    floor: 8\n  floor: 0.01        # epsilon\n'
            '\n# tail\nfaults: []\n')
    once = dc.edit_floor_line(text, '0.8777', 'note A')
    assert once == text.replace('  floor: 0.01        # epsilon\n',
                                '  floor: 0.8777      # epsilon\n'
                                f'  {dc.CALIBRATION_MARK} note A\n')
    assert yaml.safe_load(once)['detector']['floor'] == 0.8777
    twice = dc.edit_floor_line(once, '12.5', 'note B')                # replaces its comment
    assert twice == text.replace('  floor: 0.01        # epsilon\n',
                                 '  floor: 12.5        # epsilon\n'
                                 f'  {dc.CALIBRATION_MARK} note B\n')
    crlf = text.replace('\n', '\r\n')
    assert dc.edit_floor_line(crlf, '0.8777', 'note A') == once.replace('\n', '\r\n')
    last = 'detector:\n  p: 0.01\n  floor: 0.01'                      # no final line break
    assert dc.edit_floor_line(last, '2', 'n') == \
        f'detector:\n  p: 0.01\n  floor: 2\n  {dc.CALIBRATION_MARK} n'
    for bad in ('detector: {p: 0.01, floor: 0.01}\n', 'other:\n  floor: 1\n',
                'detector:\n  p: 0.01\n  nested:\n    floor: 1\n',
                'detector:\n  floor:\n    - 1\n', 'detector:\n  floor: 1\n  floor: 2\n'):
        with pytest.raises(dc.FloorLineError):
            dc.edit_floor_line(bad, '1', 'n')


def test_tracker_maximum_is_the_floor_where_the_detector_starts_to_alarm():
    """The detector does not act on the loop, so a run's residual is the same whatever the
    floor: the engine's own latched alarm at a floor just above the tracked maximum is
    silent, and just below it fires on the agent of the maximum."""
    tracker, _ = realistic_run(REALISTIC, 7, 2.0)      # armed from 1 s (detector.arm_after_s)
    agent = int(np.argmax(tracker.max))
    m = float(tracker.max[agent])
    _, above = realistic_run(REALISTIC, 7, 2.0, [f'detector.floor={m * (1 + 1e-9)!r}'])
    assert all(a['false_alarms'] == 0 for a in above.agents.values())
    again, below = realistic_run(REALISTIC, 7, 2.0, [f'detector.floor={m * (1 - 1e-9)!r}'])
    names = list(below.agents)
    assert below.agents[names[agent]]['false_alarms'] == 1
    np.testing.assert_allclose(again.max, tracker.max, rtol=0, atol=1e-12)


# -- the command line on real runs ----------------------------------------------------------

CALIBRATION = dict(runs=5, seed=100, duration=2.0, fraction=1.0, margin=1.1)
HELD_OUT_SEEDS = range(500, 508)


@pytest.fixture(scope='module')
def calibrated(tmp_path_factory):
    """The script run on a copy of config/realistic.yaml with --write into the copy."""
    tmp = tmp_path_factory.mktemp('calibrate')
    path, out = str(tmp / 'realistic.yaml'), str(tmp / 'calibration.json')
    shutil.copyfile(REALISTIC, path)
    c = CALIBRATION
    proc = run_script('--config', path, '--controller', 'pid', '--runs', str(c['runs']),
                      '--seed', str(c['seed']), '--duration', str(c['duration']),
                      '--fraction', str(c['fraction']), '--margin', str(c['margin']),
                      '--write', path, '--json', out, '--no-progress')
    assert proc.returncode == 0, proc.stderr
    with open(out, encoding='utf-8') as stream:
        stats = json.load(stream)
    return {'path': path, 'stats': stats, 'proc': proc}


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
    and asserts the sharp statement: every held-out run is clean. It holds because m_r is set
    by the start-up transient (the rotors saturate in the first 60 ms, nearly alike for every
    seed: m_r varies by about 2 % between seeds, the noise and turbulence only move it a
    little), well inside the 10 % margin. The seeds are fixed, so the test is deterministic;
    it is not vacuous: the held-out maxima are above half the floor, and the floor is checked
    by the engine's own latched alarm with the written file, not by the script's statistic.
    """
    stats, path = calibrated['stats'], calibrated['path']
    floor = stats['floor']
    assert stats['runs'] == 5 and stats['seeds'] == list(range(100, 105))
    assert stats['false_alarm_runs'] == 0 and stats['false_alarm_rate'] == 0.0
    assert stats['m_r']['quantile'] == stats['m_r']['max']              # P = 1: the max
    assert floor == dc.round_up(1.1 * stats['m_r']['max'])
    assert load_scenario(path).detector.floor == floor
    held_out = []
    for seed in HELD_OUT_SEEDS:
        tracker, result = realistic_run(path, seed, CALIBRATION['duration'])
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
    assert '5 fault-free runs of 2 s, pid, seeds 100-104' in out
    assert f'seed {stats["m_r"]["max_seed"]}' in out and stats['m_r']['max_agent'] in out
    assert 'false alarms at this floor on the calibration runs: 0 of 5 runs' in out
    assert len(stats['per_run']) == 5 and error_lines(calibrated['proc'].stderr) == []


def flow_style_copy(tmp_path) -> str:
    """realistic.yaml with every mapping in flow style: no ``floor:`` line of its own."""
    path = tmp_path / 'flow.yaml'
    path.write_text(yaml.safe_dump(read_yaml(REALISTIC), default_flow_style=True))
    return str(path)


@pytest.mark.parametrize('args,field', [
    (['--set', 'detector.nope=1'], '--set detector.nope'),
    (['--runs', '0'], '--runs'),
    (['--fraction', '1.5'], '--fraction'),
    (['--fraction', '0'], '--fraction'),
    (['--margin', '0'], '--margin'),
    (['--seed', '-1'], '--seed'),
    (['--duration', 'inf'], '--duration'),
    (['--controller', 'lqr'], '--controller'),
    (['--set', 'detector.floor=-1'], 'detector.floor'),
    (['--write', 'FLOW'], '--write'),
    (['--config', '/nonexistent.yaml'], '--config'),
])
def test_bad_input_exits_2_with_one_line(tmp_path, args, field):
    args = [flow_style_copy(tmp_path) if a == 'FLOW' else a for a in args]
    out = tmp_path / 'out.json'
    proc = run_script('--config', REALISTIC, '--controller', 'pid', '--no-progress',
                      '--json', str(out), *args)
    assert proc.returncode == 2, proc.stderr
    lines = error_lines(proc.stderr)
    assert len(lines) == 1 and field in lines[0], proc.stderr
    assert 'Traceback' not in proc.stderr and proc.stdout == '' and not out.exists()


def test_diverging_controller_exits_1_naming_the_seed(tmp_path):
    out = tmp_path / 'out.json'
    proc = run_script('--config', REALISTIC, '--controller', 'nussbaum', '--runs', '3',
                      '--duration', '1.5', '--json', str(out), '--no-progress')
    assert proc.returncode == 1
    lines = error_lines(proc.stderr)
    assert len(lines) == 1, proc.stderr
    line = lines[0]
    assert 'seed 1000' in line and 'diverged at t = 0.03' in line and '--controller' in line
    assert 'Traceback' not in proc.stderr and proc.stdout == '' and not out.exists()


def test_figure_and_tradeoff_from_runs_with_faults(tmp_path):
    """quav1's rotor faults moved to 0.8 s so that 1.5 s runs have one."""
    png, out = tmp_path / 'f.png', tmp_path / 'f.json'
    moved = [a for r in range(4) for a in ('--set', f'rotor_faults.{r}.time_s=0.8')]
    proc = run_script('--config', REALISTIC, '--controller', 'pid', '--runs', '2',
                      '--duration', '1.5', '--fault-runs', '2', '--figure', str(png),
                      '--json', str(out), '--no-progress', *moved)
    assert proc.returncode == 0, proc.stderr
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 20_000
    stats = json.loads(out.read_text())
    t = stats['tradeoff']
    assert t['fault_seeds'] == [1002, 1003] and stats['seeds'] == [1000, 1001]
    assert t['faulty_agents'] == {'quav1': 0.8}
    assert len(t['floors']) == 15 and t['floors'][7] == stats['floor']
    assert all(len(d) == 2 for d in t['delays_s'])                    # 2 runs x quav1
    assert np.all(np.diff(t['false_alarm_pairs']) <= 0)               # fewer as it rises
    med = np.array([np.nan if m is None else m for m in t['median_s']])   # null: missed
    assert np.all(np.diff(med[np.isfinite(med)]) >= 0)                # later as it rises
    assert all(d is None or d >= 0 for ds in t['delays_s'] for d in ds)
    assert t['false_alarm_pairs'][7] == 0 and 'trade-off: 2 runs' in proc.stdout
