"""scripts/conditions_table.py: one in-process run per scenario and controller, tabulated."""

import json
import os
import subprocess
import sys

from conftest import ROOT

SCRIPT = os.path.join(ROOT, 'scripts', 'conditions_table.py')
ROTOR_FAILURE = os.path.join(ROOT, 'config', 'rotor_failure.yaml')


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)


def test_rotor_failure_row_says_what_happened(tmp_path):
    out = tmp_path / 'rows.json'
    proc = run('--config', ROTOR_FAILURE, '--controllers', 'pid', '--duration', '11',
               '--json', str(out))
    assert proc.returncode == 0, proc.stderr
    (row,) = json.loads(out.read_text())
    assert row['scenario'] == 'rotor_failure' and row['controller'] == 'pid'
    # The failed rotor is detected at once and loses QUAV1 within a second.
    assert row['detection_delay_s']['quav1'] <= 0.002
    assert row['diverged']['agent'] == 'quav1' and 10.0 < row['diverged']['t_s'] < 11.0
    assert row['false_alarms'] == 0 and row['missed'] == []
    assert '| rotor_failure | pid | diverges at 10.' in proc.stdout


def test_bad_input_exits_2_with_one_line():
    for args in (['--controllers', 'lqr'], ['--duration', '-1'],
                 ['--config', ROTOR_FAILURE, '--set', 'rotors.nope=1']):
        proc = run(*args)
        assert proc.returncode == 2, (args, proc.stderr)
        lines = [ln for ln in proc.stderr.splitlines() if 'error' in ln]
        assert len(lines) == 1 and 'Traceback' not in proc.stderr, proc.stderr
