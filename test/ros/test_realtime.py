"""The distributed system in real time (distributed.timing realtime, run_formation.py --timing
realtime): real node processes on the wall clock, no barrier, and what the run measured in its
summary, its last line, its figure and its bag."""

import json
import os
import subprocess
import sys

import pytest

from conftest import ROOT, RUN_FORMATION
from quav_sim import api
from quav_sim.record.bag_reader import read_messages
from ros.conftest import free_domain, node_processes

pytestmark = pytest.mark.ros

PAPER_5MS = os.path.join(ROOT, 'config', 'paper_5ms.yaml')
PLUGINS = os.path.join(ROOT, 'test', 'plugins')


def run_realtime(tmp_path, *flags, env=None, timeout_s=240):
    summary = tmp_path / 's.json'
    domain = free_domain()
    proc = subprocess.run([sys.executable, RUN_FORMATION, '--no-progress', '--config', PAPER_5MS,
                           '--timing', 'realtime', '--domain-id', str(domain),
                           '--summary', str(summary), *flags],
                          capture_output=True, text=True, cwd=ROOT, timeout=timeout_s,
                          env=env)
    assert node_processes(domain) == []
    return proc, json.loads(summary.read_text()) if summary.exists() else None


def test_a_realtime_run_flies_the_formation_and_says_what_it_measured(tmp_path):
    """config/paper_5ms.yaml, 10 s per agent, recorded: every step was integrated on the wall
    clock (as many as the run has, the simulator's lateness measured at each), every agent's
    commands were measured, every edge's data ages and losses counted; the formation flies as
    the in-process run with the same delay d = 1 (the lockstep run a real-time run equals when
    every command is in time) flies it; the last line and the bag's per-second status say
    what was measured, and the figure is drawn."""
    bag, figure = tmp_path / 'bag', tmp_path / 'rt.png'
    proc, data = run_realtime(tmp_path, '--duration', '10', '--layout', 'per-agent',
                              '--record', str(bag), '--realtime-figure', str(figure))
    assert proc.returncode == 0, proc.stderr
    assert data['timing'] == 'realtime' and data['completed']
    block = data['realtime']
    steps = 2000
    assert block['steps'] == steps
    assert block['simulator_lateness']['count'] == steps
    assert set(block['agents']) == {'quav1', 'quav2', 'quav3', 'quav4'}
    for name, a in block['agents'].items():
        # Every command but step 0's (the start, not measured) came, after its state.
        assert a['latency']['count'] == steps - 1, name
        assert 0.0 < a['latency']['p50_ms'] <= a['latency']['max_ms']
        assert 0 <= a['deadline_misses'] < steps
    # The ring: each agent hears its two neighbours; each edge had every step but the first.
    assert len(block['edges']) == 8
    for name, edge in block['edges'].items():
        assert edge['due'] == steps - 1, name
        assert sum(edge['age']['count']) + edge['age']['unused'] == steps
        assert edge['age']['max_steps'] is not None and edge['age']['max_steps'] < 50
    assert block['line'] in proc.stdout + proc.stderr
    last = (proc.stdout if block['kept_up'] else proc.stderr).strip().splitlines()[-1]
    assert last == f'run_formation.py: {block["line"]}'
    assert figure.stat().st_size > 10_000
    in_process = api.run(api.load_scenario(PAPER_5MS, ['timing.neighbour_delay_steps=1']),
                         duration_s=10.0, keep_trace=False).summary
    for name, a in data['agents'].items():
        got = a['windows']['5-10']['pos_rms_m']
        want = in_process['agents'][name]['windows']['5-10']['pos_rms_m']
        assert got == pytest.approx(want, rel=0.25), name
    statuses = [s for topic, _, msg in read_messages(str(bag)) if topic == '/diagnostics'
                for s in msg.status if s.name == 'simulator: real time']
    assert len(statuses) == 10          # one a second of sim time
    values = {kv.key: kv.value for kv in statuses[-1].values}
    assert int(values['steps']) == 200
    assert {f'{a}.deadline_misses' for a in block['agents']} <= set(values)
    assert data['bag']['complete'], data['bag']


def test_a_host_that_cannot_keep_up_runs_and_says_so(tmp_path):
    """Controllers late by 12 ms every 25th step (test/plugins/late_controller.py) at a 5 ms
    period: the run is not refused and nothing waits for them; the late commands act late (the
    previous one held meanwhile), the misses are counted (at least two steps a late one), the
    command latency's maximum shows the 12 ms, and the summary and the last line say that the
    host did not keep up."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [PLUGINS] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    proc, data = run_realtime(tmp_path, '--duration', '3', '--layout', 'per-agent',
                              '--set', 'controller.type=late_controller:LateNussbaum', env=env)
    assert proc.returncode in (0, 3), proc.stderr     # completed, or diverged: not refused
    block = data['realtime']
    assert not block['kept_up']
    late_steps = block['steps'] // 25
    for name, a in block['agents'].items():
        assert a['deadline_misses'] >= 2 * (late_steps - 1), name
        assert a['latency']['max_ms'] > 12.0, name
    assert 'did NOT keep up' in block['line']
    # The detectors take the command the plant integrated: a late one raises no false alarm
    # (the faults of paper_5ms.yaml come at 10 s and later).
    assert all(a['detected_s'] is None for a in data['agents'].values()), data['agents']
    assert proc.stderr.strip().splitlines()[-1] == f'run_formation.py: {block["line"]}'

