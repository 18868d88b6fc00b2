"""Campaign files: distributions, grids, the plan of runs and the errors of a bad file."""

import glob
import os

import numpy as np
import pytest
import yaml

from quav_core.errors import ConfigError
from quav_sim.study.campaign import (_yaml_text, load_campaign, plan, replay_command,
                                     scenario_from_overrides, scenario_of)
from quav_sim.study.campaign_runner import plan_batches, plan_digest

from conftest import ROOT  # noqa: E402 - the repository root
PAPER = os.path.join(ROOT, 'config', 'paper.yaml')
SHIPPED = sorted(glob.glob(os.path.join(ROOT, 'config', 'campaigns', '*.yaml')))


def write(tmp_path, body: dict, name='c.yaml') -> str:
    body = {'name': 'c', 'base': PAPER, 'runs': 3, **body}
    path = tmp_path / name
    path.write_text(yaml.safe_dump(body))
    return str(path)


def test_the_shipped_campaigns_are_valid():
    names = {os.path.basename(p) for p in SHIPPED}
    assert {'paper_faults.yaml', 'controllers.yaml', 'detector_roc.yaml', 'network_study.yaml',
            'conditions.yaml', 'detector_floor.yaml'} <= names
    sizes = {}
    for path in SHIPPED:
        c = load_campaign(path)
        runs = plan(c, limit=2)
        for r in runs[::max(1, len(runs) // 40)]:     # some of every grid axis' values
            scenario_of(c, r)
        sizes[c.name] = c.total_runs
    assert sizes['paper_faults'] == 1000
    assert sizes['controllers'] == 900
    assert sizes['detector_roc'] == 900
    assert sizes['network_study'] == 600
    assert sizes['conditions'] == 12
    assert sizes['detector_floor'] == 40


def test_draws_follow_their_distributions(tmp_path):
    c = load_campaign(write(tmp_path, {'runs': 2000, 'sample': {
        'faults.0.time_s': {'uniform': [5.0, 50.0]},
        'detector.floor': {'log_uniform': [1e-4, 1e-1]},
        'seed': {'integers': [10, 20]},
        'faults.0.agent': {'choice': ['quav1', 'quav2'], 'weights': [3, 1]},
        'faults.0.factors': {'uniform': [0.2, 0.9], 'size': 4},
        'controller.formation.omega2': {'normal': [0.001, 0.0001]}}}))
    runs = plan(c)
    values = {k: [dict(r.values)[k] for r in runs] for k, _ in c.sample}
    t = np.array(values['faults.0.time_s'])
    assert t.min() >= 5.0 and t.max() < 50.0 and abs(t.mean() - 27.5) < 1.0
    floor = np.log10(values['detector.floor'])
    assert floor.min() >= -4 and floor.max() < -1 and abs(floor.mean() + 2.5) < 0.05
    seeds = np.array(values['seed'])
    assert set(seeds.tolist()) == set(range(10, 20))
    assert abs(np.mean(np.array(values['faults.0.agent']) == 'quav1') - 0.75) < 0.03
    factors = np.array(values['faults.0.factors'])
    assert factors.shape == (2000, 4) and factors.min() >= 0.2 and factors.max() < 0.9
    omega = np.array(values['controller.formation.omega2'])
    assert abs(omega.mean() - 0.001) < 1e-5 and abs(omega.std() - 1e-4) < 5e-6


def test_a_run_depends_on_the_seed_and_its_sample_only(tmp_path):
    body = {'seed': 5, 'sample': {'faults.0.time_s': {'uniform': [5.0, 50.0]}},
            'grid': {'controller.type': ['nussbaum', 'pid'],
                     'detector.floor': {'geomspace': [0.01, 1.0, 3]}}}
    c = load_campaign(write(tmp_path, {**body, 'runs': 10}))
    short = load_campaign(write(tmp_path, {**body, 'runs': 4}, 'short.yaml'))
    runs = plan(c)
    assert len(runs) == c.total_runs == 60 and [r.run for r in runs] == list(range(60))
    assert plan(short) == runs[:24]
    # Every grid point of a sample shares its draws (paired comparisons).
    first = [r for r in runs if r.sample == 0]
    assert len({dict(r.values)['faults.0.time_s'] for r in first}) == 1
    assert [dict(r.values)['detector.floor'] for r in first[:3]] == pytest.approx(
        [0.01, 0.1, 1.0])
    other = load_campaign(write(tmp_path, {**body, 'runs': 10, 'seed': 6}, 'other.yaml'))
    assert plan(other)[0].values != runs[0].values


def test_floats_replay_exactly():
    for value in (1e-05, 0.1, 1 / 3, 32.026478175881515, 1e22, -2.5e-300):
        assert yaml.safe_load(_yaml_text(value)) == value
    assert yaml.safe_load(_yaml_text([1e-05, {'a': 2e-7}])) == [1e-05, {'a': 2e-7}]


def test_replay_command_names_the_base_and_every_override(tmp_path):
    c = load_campaign(write(tmp_path, {'sample': {'detector.floor': {'uniform': [0.01, 0.1]}}}))
    run = plan(c)[1]
    cmd = replay_command(c, run, cwd=ROOT)
    assert cmd.startswith('scripts/run_formation.py --in-process --config config/paper.yaml')
    assert f"--set detector.floor={dict(run.values)['detector.floor']!r}" in cmd


def test_batches_group_runs_that_can_share_a_fleet(tmp_path):
    c = load_campaign(write(tmp_path, {'runs': 5, 'sample': {
        'faults.0.time_s': {'uniform': [5.0, 50.0]}},
        'grid': {'controller.type': ['nussbaum', 'pid']}}))
    tasks = plan_batches(c, batch_runs=2)
    # Per controller: runs 0, 2, 4, 6, 8 (nussbaum) and 1, 3, ... (pid), two per batch.
    assert [tuple(r for r, _ in t.runs) for t in tasks] == [
        (0, 2), (1, 3), (4, 6), (5, 7), (8,), (9,)]
    assert all(t.batchable for t in tasks)
    assert plan_digest(c, tasks) == plan_digest(c, plan_batches(c, batch_runs=2))
    assert plan_digest(c, tasks) != plan_digest(c, plan_batches(c, batch_runs=3))
    # Network-model runs batch too (each run's links keyed by its own seed and indices).
    net = load_campaign(write(tmp_path, {'set': {'network.enabled': True}}, 'net.yaml'))
    assert [(t.batchable, len(t.runs)) for t in plan_batches(net)] == [(True, 3)]


def test_zipped_axes_and_a_grid_over_the_base_scenario(tmp_path):
    """A zipped axis sets its keys together; ``base`` picks the scenario file of each run:
    every run builds from its own base, and its replay names it."""
    import shutil
    shutil.copy(PAPER, tmp_path / 'paper.yaml')
    with open(PAPER, encoding='utf-8') as stream:
        raw = yaml.safe_load(stream)
    raw['seed'] = 11
    (tmp_path / 'other.yaml').write_text(yaml.safe_dump(raw))
    c = load_campaign(write(tmp_path, {'base': 'paper.yaml', 'runs': 1, 'grid': {
        'fleet': {'base': ['paper.yaml', 'other.yaml']},
        'coupling': {'controller.formation.omega2': [0.001, 0.5],
                     'controller.formation.omega4': [0.001, 0.5]}}}))
    runs = plan(c)
    assert len(runs) == 4
    # (yaml.safe_dump sorts the axes: coupling, then fleet)
    assert [dict(r.values)['controller.formation.omega4'] for r in runs] == [0.001, 0.001,
                                                                             0.5, 0.5]
    assert [r.base for r in runs] == [0, 1, 0, 1]
    scenarios = [scenario_of(c, r) for r in runs]
    assert [s.seed for s in scenarios] == [0, 11, 0, 11]
    assert [s.controller.formation.omega2 for s in scenarios] == [0.001, 0.001, 0.5, 0.5]
    assert all(not o.startswith('base=') for r in runs for o in r.overrides)
    assert '--config other.yaml' in replay_command(c, runs[3], cwd=str(tmp_path))
    assert '--config paper.yaml' in replay_command(c, runs[2], cwd=str(tmp_path))
    tasks = plan_batches(c)
    assert sorted(b for t in tasks for b in t.run_bases) == [0, 0, 1, 1]
    assert [sc.seed for t in tasks for sc in
            [scenario_from_overrides(b, o) for b, (_, o) in zip(t.base_raws(), t.runs)]] \
        == [s.seed for s in scenarios]


@pytest.mark.parametrize('body, field', [
    ({'runz': 3}, 'campaign.runz'),
    ({'runs': 0}, 'campaign.runs'),
    ({'base': 'nope.yaml'}, 'campaign.base'),
    ({'seed': -1}, 'campaign.seed'),
    ({'sample': {'detector.floor': {'uniform': [0.1, 0.01]}}}, 'campaign.sample.detector.floor'),
    ({'sample': {'detector.floor': {'log_uniform': [0.0, 0.01]}}},
     'campaign.sample.detector.floor.log_uniform'),
    ({'sample': {'detector.floor': {'gaussian': [0.0, 0.01]}}},
     'campaign.sample.detector.floor.gaussian'),
    ({'sample': {'detector.floor': {'normal': [0.1, -1]}}}, 'campaign.sample.detector.floor'),
    ({'sample': {'faults.0.agent': {'choice': []}}}, 'campaign.sample.faults.0.agent.choice'),
    ({'sample': {'seed': {'integers': [5, 5]}}}, 'campaign.sample.seed.integers'),
    ({'sample': {'seed': {'integers': [0, 5], 'size': 0}}}, 'campaign.sample.seed.size'),
    ({'grid': {'detector.floor': []}}, 'campaign.grid.detector.floor'),
    ({'grid': {'detector.floor': {'linspace': [0.1, 1.0, 0]}}},
     'campaign.grid.detector.floor.linspace'),
    ({'sample': {'detector.florr': {'uniform': [0.1, 0.2]}}}, '--set detector.florr'),
    ({'sample': {'faults.7.time_s': {'uniform': [0.1, 0.2]}}}, '--set faults.7.time_s'),
    ({'grid': {'controller.type': ['nussbaum', 'lqr']}}, 'controller.type'),
])
def test_a_bad_campaign_names_its_field(tmp_path, body, field):
    with pytest.raises(ConfigError) as err:
        c = load_campaign(write(tmp_path, body))
        for run in plan(c):
            scenario_of(c, run)
    assert field in err.value.field


def test_a_draw_the_scenario_rejects_names_the_run(tmp_path):
    c = load_campaign(write(tmp_path, {'runs': 200, 'sample': {
        'detector.floor': {'normal': [0.05, 0.03]}}}))
    with pytest.raises(ConfigError) as err:
        plan_batches(c)
    assert err.value.field.startswith('run ') and err.value.field.endswith('detector.floor')


@pytest.mark.parametrize('workers', [1, 2])
def test_a_failing_batch_is_reported_and_the_others_are_kept(tmp_path, workers):
    from quav_sim.study.campaign_runner import BatchTask, run_local
    c = load_campaign(write(tmp_path, {'runs': 2, 'set': {'timing.duration_s': 0.05}}))
    good = plan_batches(c, batch_runs=1)
    bad = BatchTask(batch=9, base_raw=c.base_raw, runs=((9, ('detector.floor=-1',)),),
                    batchable=True)
    taken = []
    failed = run_local([good[0], bad, good[1]], workers, lambda t, r: taken.append(t.batch))
    assert sorted(taken) == [0, 1], failed
    assert [(t.batch, 'detector.floor' in e) for t, e in failed] == [(9, True)]


def test_default_windows_are_those_inside_the_runs(tmp_path):
    """A campaign of 20 s runs scores 0-10 and 5-10 s only (10-30 would cover 10-20 s under a
    10-30 label); runs shorter than every default window are scored over the whole run; runs
    of 60 s keep the defaults (None: the plan and its digest as before)."""
    short = load_campaign(write(tmp_path, {'set': {'timing.duration_s': 20.0}}))
    assert short.windows == ((0.0, 10.0), (5.0, 10.0))
    tiny = load_campaign(write(tmp_path, {'set': {'timing.duration_s': 2.5}}, 't.yaml'))
    assert tiny.windows == ((0.0, 2.5),)
    assert load_campaign(write(tmp_path, {}, 'full.yaml')).windows is None
    # a grid over the duration: the shortest run decides
    grid = load_campaign(write(tmp_path, {'grid': {'timing.duration_s': [60.0, 35.0]}},
                               'g.yaml'))
    assert grid.windows == ((0.0, 10.0), (5.0, 10.0), (10.0, 30.0))


def test_chosen_windows_must_lie_inside_every_run(tmp_path):
    body = {'set': {'timing.duration_s': 20.0}, 'windows': [[0.0, 5.0], [5.0, 30.0]]}
    with pytest.raises(ConfigError) as err:
        load_campaign(write(tmp_path, body))
    assert err.value.field == 'campaign.windows.1' and 'run 0 lasts 20 s' in str(err.value)
    ok = load_campaign(write(tmp_path, {**body, 'windows': [[0.0, 5.0], [5.0, 20.0]]}, 'ok.yaml'))
    assert ok.windows == ((0.0, 5.0), (5.0, 20.0))
    # the command line's windows replace the file's, checked alike
    path = write(tmp_path, body, 'cli.yaml')
    assert load_campaign(path, windows=[(2.0, 12.0)]).windows == ((2.0, 12.0),)
    with pytest.raises(ConfigError) as err:
        load_campaign(path, windows=[(2.0, 25.0)])
    assert err.value.field == '--windows.0'
    sampled = {'runs': 30, 'sample': {'timing.duration_s': {'uniform': [12.0, 40.0]}},
               'windows': [[0.0, 20.0]]}
    with pytest.raises(ConfigError, match='a window inside the runs'):
        load_campaign(write(tmp_path, sampled, 's.yaml'))


def test_run_campaign_windows_on_the_command_line(tmp_path):
    """--windows scores the runs over the windows given, and a window past their end is bad
    input: exit 2, one line, nothing run."""
    import subprocess
    import sys
    script = os.path.join(ROOT, 'scripts', 'run_campaign.py')
    path = write(tmp_path, {'runs': 1, 'set': {'timing.duration_s': 0.2}})
    bad = subprocess.run([sys.executable, script, path, '--out', str(tmp_path / 'bad'),
                          '--windows', '0-0.1,0.1-0.5', '--no-progress'],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1, bad.stderr
    assert '--windows.1' in bad.stderr and not (tmp_path / 'bad' / 'parts').exists()
    good = subprocess.run([sys.executable, script, path, '--out', str(tmp_path / 'good'),
                           '--windows', '0-0.1,0.1-0.2', '--no-progress', '--no-report',
                           '--workers', '1'], capture_output=True, text=True, timeout=300)
    assert good.returncode == 0, good.stderr
    import pyarrow.parquet as pq
    columns = pq.read_table(tmp_path / 'good' / 'results.parquet').column_names
    assert {'pos_rms_m.0-0.1', 'pos_rms_m.0.1-0.2'} <= set(columns)
    assert not any(c.startswith('pos_rms_m.10-30') for c in columns)
