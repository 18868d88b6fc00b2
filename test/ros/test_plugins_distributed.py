"""Plugins in the distributed system: the example controller and detector (docs/examples),
named on the command line only, load in the node processes of every layout (the launcher puts
their import root on the nodes' path) and compute what the in-process engine computes; the
Python API's run_distributed gives the same."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT, RUN_FORMATION
from ros.conftest import assert_traces_agree

pytestmark = pytest.mark.ros

EXAMPLES = os.path.join(ROOT, 'docs', 'examples')
PLUGINS = ('--set', 'controller.type=lqr_controller:LqrController',
           '--set', 'detector.type=residual_detector:PredictionResidualDetector',
           '--set', 'faults.0.time_s=0.5')


def run(tmp_path, name, *flags):
    """run_formation.py from a working directory with the examples importable as the user
    has them (cwd = docs/examples, nothing on PYTHONPATH)."""
    trace, summary = tmp_path / f'{name}.npz', tmp_path / f'{name}.json'
    env = {k: v for k, v in os.environ.items() if k != 'PYTHONPATH'}
    proc = subprocess.run([sys.executable, RUN_FORMATION, *flags, '--no-progress',
                           '--duration', '1.0', '--set', 'timing.neighbour_delay_steps=1',
                           *PLUGINS, '--trace', str(trace), '--summary', str(summary)],
                          capture_output=True, text=True, timeout=600, cwd=EXAMPLES, env=env)
    assert proc.returncode == 0, proc.stderr
    return np.load(trace), json.loads(summary.read_text())


@pytest.mark.parametrize('layout', ['per-node', 'per-agent', 'single'])
def test_example_plugins_distributed_equal_in_process(tmp_path, layout):
    t_in, s_in = run(tmp_path, 'in', '--in-process')
    t_ds, s_ds = run(tmp_path, 'ds', '--layout', layout)
    assert s_ds['controller'] == 'lqr_controller:LqrController'
    assert_traces_agree(t_in, t_ds)
    assert s_ds['agents']['quav1']['detected_s'] == s_in['agents']['quav1']['detected_s']
    assert s_in['agents']['quav1']['detected_s'] == pytest.approx(0.5, abs=0.02)


def test_api_run_distributed_equals_api_run(monkeypatch):
    from quav_sim import api
    monkeypatch.syspath_prepend(EXAMPLES)
    sc = api.load_scenario(None, {'timing.duration_s': 0.5,
                                  'timing.neighbour_delay_steps': 1,
                                  'controller.type': 'lqr_controller:LqrController'})
    alone = api.run(sc)
    dist = api.run_distributed(sc, layout='single')
    assert dist.completed and dist.summary['mode'] == 'distributed'
    assert dist.extra['run_dir'] is None            # a run that ended well leaves nothing
    for name in ('pos_w_m', 'thrust_n', 'torque_b_nm', 'residual_norm'):
        np.testing.assert_allclose(dist.trace[name], alone.trace[name], rtol=0, atol=1e-9)
