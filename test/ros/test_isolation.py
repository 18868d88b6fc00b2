"""Two distributed runs at once on one machine never see each other."""

import numpy as np

from conftest import run_cli
from ros.conftest import assert_traces_agree, launcher


def test_two_runs_at_once_each_equal_a_solo_run(tmp_path):
    common = ['--duration', '1.0', '--layout', 'single']
    solo = tmp_path / 'solo.npz'
    proc = run_cli('--in-process', '--no-progress', '--set', 'timing.neighbour_delay_steps=1',
                   '--trace', str(solo), *common[:2])
    assert proc.returncode == 0, proc.stderr
    runs = [launcher(*common, '--trace', str(tmp_path / f'run{k}.npz')) for k in range(2)]
    for proc in runs:
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
    reference = np.load(solo)
    for k in range(2):
        assert_traces_agree(reference, np.load(tmp_path / f'run{k}.npz'))
