"""Output paths are checked before step 0; a failure while writing at the end keeps the rest;
--trace-every decimates the trace and not the summary."""

import json
import os

import numpy as np
import pytest

from conftest import run_cli
from quav_sim.run.run_output import METADATA_ENTRIES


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
        'def broken(directory, path, rows=None, extra=None):\n'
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
            if name == 'metadata_json':      # the description; its provenance names each run
                da, db = (json.loads(str(v[name])) for v in (a, b))
                assert da.pop('provenance')['scenario_sha256'] == \
                    db.pop('provenance')['scenario_sha256']
                assert da == db
            elif name in METADATA_ENTRIES:
                np.testing.assert_array_equal(b[name], a[name])
            else:
                np.testing.assert_array_equal(b[name], a[name][::7])
    assert sums[1]['agents'] == sums[7]['agents']
    assert not os.path.exists(str(full) + '.rows')


def test_trace_every_must_be_positive():
    done = run_cli('--in-process', '--trace-every', '0', timeout=60)
    assert done.returncode == 2 and '--trace-every' in done.stderr


@pytest.mark.parametrize('mode', ['memory', 'rows'])
def test_the_trace_says_its_agents_units_and_frames(tmp_path, mode):
    """Both ways a trace file is written (from the arrays in memory, from the rows streamed
    to disk) store the agents in the order of axis 1 and, per field, its unit, meaning and
    components; every field has a real description, none 'unknown'."""
    from quav_sim.run.run_output import metadata_arrays, write_outputs
    from quav_sim import api
    result = api.run(api.load_scenario(None, {'timing.duration_s': 0.05,
                                              'sensors.position.white_std': [0.001] * 3}))
    path = str(tmp_path / 'trace.npz')
    if mode == 'memory':
        assert write_outputs(result.summary, trace_path=path, trace=result.trace) == []
    else:
        run = run_cli('--in-process', '--no-progress', '--duration', '0.05', '--trace', path,
                      '--set', 'sensors.position.white_std=[0.001, 0.001, 0.001]')
        assert run.returncode == 0, run.stderr
    with np.load(path) as trace:
        assert trace['agents'].tolist() == ['quav1', 'quav2', 'quav3', 'quav4']
        meta = json.loads(str(trace['metadata_json']))
        steps = [name for name in trace.files if name not in METADATA_ENTRIES]
    assert meta['agents'] == ['quav1', 'quav2', 'quav3', 'quav4']
    assert sorted(meta['fields']) == sorted(steps) and 'state_measured' in steps
    for name, field in meta['fields'].items():
        assert field['unit'] != 'unknown' and field['meaning'] != 'unknown', name
    assert meta['fields']['pos_w_m'] == {'unit': 'm', 'meaning': 'world ENU, true position',
                                         'components': ['x', 'y', 'z']}
    assert meta['fields']['euler_rad']['components'] == ['roll', 'pitch', 'yaw']
    assert 'REP 103' in meta['conventions']
    # the description covers every field any model records
    from quav_core.trace_layout import FIELD_META, fields_for, network_fields
    every = api.load_scenario('config/realistic.yaml', {'network.enabled': True})
    assert {f.name for f in fields_for(every)} | {'t_s'} <= set(FIELD_META)
    assert {f.name for f in network_fields(4)} <= set(FIELD_META)
    assert metadata_arrays(['a'], ['t_s'])['agents'].tolist() == ['a']
