"""Output paths are checked before step 0; a failure while writing at the end keeps the rest;
--trace-every decimates the trace and not the summary."""

import json
import os

import numpy as np
import pytest

from conftest import run_cli


@pytest.mark.parametrize('flag, path', [('--trace', '/proc/nope.npz'),
                                        ('--summary', '/proc/nope.json'),
                                        ('--summary', '/tmp'),
                                        ('--run-dir', '/proc/nope')])
def test_an_unwritable_output_path_is_bad_input(flag, path):
    for mode in (['--in-process'], []):
        done = run_cli(*mode, '--no-progress', '--duration', '600', flag, path, timeout=60)
        assert done.returncode == 2, (mode, done.stderr)
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and flag in lines[0], done.stderr
        assert done.stdout == ''                 # nothing ran


def test_unwritable_record_dir_is_bad_input():
    done = run_cli('--no-progress', '--record', '/proc/nope/bag', timeout=60)
    assert done.returncode == 2 and '--record' in done.stderr


def test_a_trace_that_cannot_be_written_at_the_end_keeps_the_summary(tmp_path):
    trace = tmp_path / 'out' / 'trace.npz'
    summary = tmp_path / 'summary.json'
    # The trace's directory turns into a file while the run goes: the NPZ cannot be written.
    code = (
        'import os, sys, runpy\n'
        'from quav_core import trace_store\n'
        'def broken(directory, path, rows=None):\n'
        '    raise OSError(28, "No space left on device")\n'
        'trace_store.raw_to_npz = broken\n'
        'import quav_sim.run.run_output as out\n'
        'out.raw_to_npz = broken\n'
        'sys.argv = ["run_formation.py"] + sys.argv[1:]\n'
        'runpy.run_path("scripts/run_formation.py", run_name="__main__")\n')
    import subprocess
    import sys
    from conftest import ROOT
    done = subprocess.run([sys.executable, '-c', code, '--in-process', '--no-progress',
                           '--duration', '0.2', '--trace', str(trace), '--summary',
                           str(summary)], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 1, done.stderr
    assert json.loads(summary.read_text())['duration_s'] == pytest.approx(0.2)
    assert 'the trace could not be written' in done.stderr and 'kept in' in done.stderr
    rows = str(trace) + '.rows'
    assert os.path.isdir(rows)
    from quav_core.trace_store import raw_to_npz, RawTrace
    assert RawTrace(rows).rows == 200
    raw_to_npz(rows, str(trace))
    assert np.load(trace)['t_s'].shape == (200,)


def test_trace_every_decimates_the_trace_not_the_summary(tmp_path):
    full, every = tmp_path / 'full.npz', tmp_path / 'every.npz'
    sums = {}
    for path, n in ((full, 1), (every, 7)):
        summary = tmp_path / f'{n}.json'
        done = run_cli('--in-process', '--no-progress', '--duration', '0.5', '--trace',
                       str(path), '--trace-every', str(n), '--summary', str(summary))
        assert done.returncode == 0, done.stderr
        sums[n] = json.loads(summary.read_text())
    with np.load(full) as a, np.load(every) as b:
        for name in a.files:
            np.testing.assert_array_equal(b[name], a[name][::7])
    assert sums[1]['agents'] == sums[7]['agents']
    assert not os.path.exists(str(full) + '.rows')


def test_trace_every_must_be_positive():
    done = run_cli('--in-process', '--trace-every', '0', timeout=60)
    assert done.returncode == 2 and '--trace-every' in done.stderr
