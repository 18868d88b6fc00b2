"""scripts/make_scenario.py: N agents on a ring, line, star, complete or random graph."""

import importlib.util
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

from conftest import PAPER_YAML, ROOT, RUN_FORMATION
from quav_core.config import load_scenario, read_yaml, scenario_to_dict
from quav_core.graph import is_connected

SCRIPT = os.path.join(ROOT, 'scripts', 'make_scenario.py')
PAPER = load_scenario(PAPER_YAML)
_spec = importlib.util.spec_from_file_location('make_scenario', SCRIPT)
make_scenario = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make_scenario)


def make(capsys, *args: str) -> tuple[int, str, str]:
    """Run the script's main in this process: (exit code, stdout, stderr)."""
    try:
        code = make_scenario.main(list(args))
    except SystemExit as exc:           # argparse's usage errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def made(capsys, tmp_path, *args: str, name: str = 'made.yaml'):
    """Make a file (exit 0 expected); return (scenario, stdout, stderr, path)."""
    path = tmp_path / name
    code, out, err = make(capsys, *args, '--out', str(path))
    assert code == 0, err
    return load_scenario(str(path)), out, err, path


def adjacency(sc) -> np.ndarray:
    return np.array(sc.graph.adjacency)


def degrees(sc) -> list[int]:
    return [int(d) for d in adjacency(sc).sum(axis=1)]


@pytest.mark.parametrize('n', [4, 7, 16])
@pytest.mark.parametrize('kind', ['ring', 'line', 'star', 'complete', 'random'])
def test_every_graph_kind_makes_a_fleet_that_loads(capsys, tmp_path, kind, n):
    sc, out, err, path = made(capsys, tmp_path, '--agents', str(n), '--graph', kind)
    assert sc.agent_names == tuple(f'quav{i + 1}' for i in range(n))
    assert sc.name == f'paper_{kind}_{n}'
    adj = adjacency(sc)
    assert set(np.unique(adj)) <= {0.0, 1.0} and np.array_equal(adj, adj.T)
    assert not adj.diagonal().any() and is_connected(adj)
    deg = degrees(sc)
    edges = int(adj.sum()) // 2
    if kind == 'ring':
        assert deg == [2] * n and all(adj[i, (i + 1) % n] for i in range(n))
    elif kind == 'line':
        assert sorted(deg) == [1, 1] + [2] * (n - 2) and deg[0] == deg[-1] == 1
        assert all(adj[i, i + 1] for i in range(n - 1))
    elif kind == 'star':
        assert deg == [n - 1] + [1] * (n - 1)
    elif kind == 'complete':
        assert deg == [n - 1] * n
    else:   # the default mean degree 3 (N - 1 = 3 for four agents: complete)
        assert edges == math.floor(3 * n / 2 + 0.5)
        assert abs(2 * edges / n - 3) <= 1 / n
    # References spread evenly on the paper's circle, the rest as the paper's first agent's.
    first = scenario_to_dict(PAPER.agents[0].reference)
    for i, agent in enumerate(sc.agents):
        ref = scenario_to_dict(agent.reference)
        assert ref.pop('phase_rad') == pytest.approx(2 * math.pi * i / n, abs=1e-15)
        assert ref == {k: v for k, v in first.items() if k != 'phase_rad'}
        # Initial states as fleet_scaling.ring_fleet: 0.4 m out along the phase, yaw steps.
        phase = 2 * math.pi * i / n
        np.testing.assert_allclose(agent.initial.position_w_m,
                                   [0.4 * math.cos(phase), 0.4 * math.sin(phase), 0.0],
                                   atol=1e-12)
        assert agent.initial.euler_rad == (0.0, 0.0, pytest.approx(0.05 * (i % 4)))
        assert agent.initial.velocity_w_m_s == agent.initial.omega_b_rad_s == (0.0, 0.0, 0.0)
    # The paper's faults stay on quav1..quav3; nothing is dropped.
    assert sc.faults == PAPER.faults and err == ''
    assert out.count('\n') == 1 and f'{n} agents, {kind} graph' in out
    assert f'{edges} edge' in out and 'mean degree' in out
    text = path.read_text()
    assert text.startswith('# Made by scripts/make_scenario.py from config/paper.yaml')
    assert f'#   scripts/make_scenario.py --agents {n} --graph {kind} --out ' in text
    assert '    initial: {position_w_m: [0.4, 0.0, 0.0], velocity_w_m_s:' in text


def test_four_on_a_ring_is_the_paper_scenario(capsys, tmp_path):
    sc, *_ = made(capsys, tmp_path, '--agents', '4', '--graph', 'ring')
    mine, paper = scenario_to_dict(sc), scenario_to_dict(PAPER)
    assert mine.pop('name') == 'paper_ring_4' and paper.pop('name') == 'paper'
    assert mine == paper        # to the last bit: phases, positions, yaws, faults, graph


def test_random_graph_is_reproducible_with_its_seed(capsys, tmp_path):
    for n in (7, 16):
        a, *_ = made(capsys, tmp_path, '--agents', str(n), '--graph', 'random', '--seed', '5',
                     name='a.yaml')
        b, *_, path_b = made(capsys, tmp_path, '--agents', str(n), '--graph', 'random',
                             '--seed', '5', name='b.yaml')
        c, *_ = made(capsys, tmp_path, '--agents', str(n), '--graph', 'random', '--seed', '6',
                     name='c.yaml')
        assert np.array_equal(adjacency(a), adjacency(b))
        assert not np.array_equal(adjacency(a), adjacency(c))
        assert is_connected(adjacency(c))
    # Four agents at mean degree 2.5 (5 of the 6 edges): some seeds differ.
    graphs = set()
    for seed in range(6):
        sc, *_ = made(capsys, tmp_path, '--agents', '4', '--graph', 'random', '--mean-degree',
                      '2.5', '--seed', str(seed))
        assert int(adjacency(sc).sum()) == 10
        graphs.add(adjacency(sc).tobytes())
    assert len(graphs) > 1


@pytest.mark.parametrize('n,degree', [(16, 1.875), (16, 2.5), (16, 4), (16, 15), (7, 2),
                                      (7, 6), (2, 1), (3, 2)])
def test_random_graph_has_the_asked_mean_degree(capsys, tmp_path, n, degree):
    sc, out, *_ = made(capsys, tmp_path, '--agents', str(n), '--graph', 'random',
                       '--mean-degree', str(degree), '--seed', '11')
    adj = adjacency(sc)
    assert is_connected(adj)
    mean = adj.sum() / n
    assert abs(mean - degree) <= 1 / n + 1e-12
    assert '(seed 11)' in out


def test_faults_of_agents_that_do_not_exist_are_dropped_and_said(capsys, tmp_path):
    # The paper's faults are on quav1..quav3: three agents keep them all.
    sc, out, err, _ = made(capsys, tmp_path, '--agents', '3', '--graph', 'ring')
    assert sc.faults == PAPER.faults and err == ''
    # Two agents lose quav3's, with a note.
    sc, out, err, path = made(capsys, tmp_path, '--agents', '2', '--graph', 'line')
    assert sc.faults == PAPER.faults[:2]
    assert err.count('\n') == 1 and 'note: dropped 1 entry' in err
    assert 'faults[2] (agent quav3)' in err and 'faults[2] (agent quav3)' in path.read_text()
    # A base with faults, rotor faults, sensor overrides and disturbances on quav4.
    raw = read_yaml(PAPER_YAML)
    raw['faults'].append({'agent': 'quav4', 'time_s': 20.0, 'factors': [0.5, 1, 1, 1]})
    raw['rotors'] = {'enabled': True}
    raw['rotor_faults'] = [{'agent': a, 'rotor': 2, 'kind': 'failed', 'time_s': 5.0}
                           for a in ('quav1', 'quav4')]
    raw['sensors'] = {'agents': [{'agent': a, 'position': {'white_std': [0.01, 0.01, 0.01]}}
                                 for a in ('quav2', 'quav4')]}
    raw['disturbances'] = [{'agent': 'quav4', 'force_w_n': [1, 0, 0]},
                           {'force_w_n': [0, 1, 0]}]
    base = tmp_path / 'base.yaml'
    base.write_text(yaml.safe_dump(raw, sort_keys=False))
    sc, out, err, _ = made(capsys, tmp_path, '--agents', '4', '--graph', 'star', '--config',
                           str(base))
    assert err == '' and len(sc.faults) == 4 and len(sc.rotor_faults) == 2
    assert len(sc.sensors.agents) == 2 and len(sc.disturbances) == 2
    sc, out, err, _ = made(capsys, tmp_path, '--agents', '3', '--graph', 'complete',
                           '--config', str(base))
    assert [f.agent for f in sc.faults] == ['quav1', 'quav2', 'quav3']
    assert [f.agent for f in sc.rotor_faults] == ['quav1']
    assert [o.agent for o in sc.sensors.agents] == ['quav2']
    assert [d.agent for d in sc.disturbances] == [None]
    assert err.count('\n') == 1 and 'dropped 4 entries' in err
    for entry in ('faults[3]', 'rotor_faults[1]', 'sensors.agents[1]', 'disturbances[0]'):
        assert f'{entry} (agent quav4)' in err
    assert '4 dropped' in out


def test_network_switches_and_cuts_follow_the_new_graph(capsys, tmp_path):
    switching = os.path.join(ROOT, 'config', 'switching_graph.yaml')
    sc, _, err, _ = made(capsys, tmp_path, '--agents', '4', '--graph', 'ring', '--config',
                         switching)
    assert len(sc.network.graphs) == 2 and err == ''      # the base's own graph: kept
    sc, _, err, _ = made(capsys, tmp_path, '--agents', '7', '--graph', 'ring', '--config',
                         switching)
    assert sc.network.graphs == () and 'network.graphs[0] (switch at 25.0 s' in err
    lossy = os.path.join(ROOT, 'config', 'lossy_network.yaml')
    sc, _, err, _ = made(capsys, tmp_path, '--agents', '5', '--graph', 'star', '--config', lossy)
    assert [c.agents for c in sc.network.cuts] == [('quav1', 'quav2')] and err == ''


def test_set_overrides_the_made_scenario(capsys, tmp_path):
    sc, *_ = made(capsys, tmp_path, '--agents', '9', '--graph', 'line', '--set',
                  'agents.quav9.initial.euler_rad=[0, 0, 0.2]', '--set', 'timing.duration_s=5',
                  '--set', 'name=nine')
    assert sc.agents[8].initial.euler_rad == (0.0, 0.0, 0.2)
    assert sc.timing.duration_s == 5.0 and sc.name == 'nine'


def test_out_directories_are_made_and_nothing_partial_is_left(capsys, tmp_path):
    out = tmp_path / 'new' / 'dir' / 'f.yaml'
    code, *_ = make(capsys, '--agents', '5', '--graph', 'star', '--out', str(out))
    assert code == 0 and out.exists()
    assert os.listdir(out.parent) == ['f.yaml']
    before = out.read_text()
    code, _, err = make(capsys, '--agents', '5', '--graph', 'star', '--set', 'timing.nope=1',
                        '--out', str(out))
    assert code == 2 and out.read_text() == before and os.listdir(out.parent) == ['f.yaml']


def test_random_16_agents_fly_a_second_in_process(capsys, tmp_path):
    path = tmp_path / 'r16.yaml'
    code, _, err = make(capsys, '--agents', '16', '--graph', 'random', '--seed', '1', '--out',
                        str(path))
    assert code == 0, err
    proc = subprocess.run([sys.executable, RUN_FORMATION, '--in-process', '--config', str(path),
                           '--duration', '1', '--no-progress'], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert 'quav16' in proc.stdout


@pytest.mark.parametrize('args,field', [
    (['--agents', '1', '--graph', 'line'], '--agents'),
    (['--agents', '0', '--graph', 'complete'], '--agents'),
    (['--agents', 'x', '--graph', 'line'], '--agents'),
    (['--agents', '2', '--graph', 'ring'], '--agents'),
    (['--agents', '4', '--graph', 'tree'], '--graph'),
    (['--graph', 'line'], '--agents'),
    (['--agents', '7', '--graph', 'random', '--mean-degree', '1.5'], '--mean-degree'),
    (['--agents', '7', '--graph', 'random', '--mean-degree', '6.5'], '--mean-degree'),
    (['--agents', '7', '--graph', 'random', '--mean-degree', 'nan'], '--mean-degree'),
    (['--agents', '4', '--graph', 'ring', '--mean-degree', '2'], '--mean-degree'),
    (['--agents', '4', '--graph', 'star', '--seed', '1'], '--seed'),
    (['--agents', '4', '--graph', 'random', '--seed', '-1'], '--seed'),
    (['--agents', '4', '--graph', 'line', '--set', 'timing.nope=1'], '--set timing.nope'),
    (['--agents', '4', '--graph', 'line', '--set', 'noequals'], '--set'),
    (['--agents', '4', '--graph', 'line', '--set', 'faults.0.agent=quav9'], 'faults[0].agent'),
    (['--agents', '4', '--graph', 'line', '--config', '/nonexistent.yaml'], '--config'),
])
def test_bad_input_exits_2_with_one_line(capsys, tmp_path, args, field):
    out = tmp_path / 'x.yaml'
    code, stdout, err = make(capsys, *args, '--out', str(out))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], err
    assert stdout == '' and not out.exists() and os.listdir(tmp_path) == []


def test_bad_out_exits_2_and_never_overwrites_the_base(capsys, tmp_path):
    base = tmp_path / 'base.yaml'
    base.write_text(open(PAPER_YAML, encoding='utf-8').read())
    before = base.read_text()
    for out in (str(base), str(tmp_path), '/proc/nope/x.yaml'):
        code, stdout, err = make(capsys, '--agents', '4', '--graph', 'line', '--config',
                                 str(base), '--out', out)
        assert code == 2 and len(err.strip().splitlines()) == 1 and '--out' in err, err
    assert base.read_text() == before


def test_the_script_itself_answers_bad_input_in_one_line(tmp_path):
    out = tmp_path / 'x.yaml'
    proc = subprocess.run([sys.executable, SCRIPT, '--agents', '1', '--graph', 'ring', '--out',
                           str(out)], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 2 and proc.stdout == '' and not out.exists()
    assert len(proc.stderr.strip().splitlines()) == 1 and 'Traceback' not in proc.stderr
    proc = subprocess.run([sys.executable, SCRIPT, '--agents', '3', '--graph', 'ring', '--out',
                           str(out)], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 0 and load_scenario(str(out)).n_agents == 3
