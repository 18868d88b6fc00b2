"""Every output says what produced it, and a run replays from its summary alone."""

import json

import numpy as np
import pytest

from conftest import run_cli, run_forked

MODIFIED = ('--set', 'faults.0.time_s=0.3', '--set', 'seed=7', '--set',
            'sensors.position.white_std=[0.001, 0.001, 0.001]', '--set',
            'wind.mean_w_m_s=[1.0, 0.0, 0.0]', '--set', 'wind.drag_n_s_m=[0.3, 0.3, 0.4]',
            '--duration', '1.0', '--windows', '0-0.5,0.5-1')


def _numbers(agents: dict) -> list[float]:
    out = []
    for a in agents.values():
        for key in ('fault_onset_s', 'detected_s', 'detection_delay_s', 'false_alarms'):
            out.append(np.nan if a[key] is None else float(a[key]))
        for w in a['windows'].values():
            out += [float(v) for v in w.values()]
    return out


def test_a_modified_run_says_so_and_replays_from_its_summary_alone(tmp_path):
    first, again = tmp_path / 'first.json', tmp_path / 'again.json'
    trace = tmp_path / 'first.npz'
    done = run_cli('--in-process', '--no-progress', *MODIFIED, '--summary', str(first),
                   '--trace', str(trace))
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[0].startswith('paper (modified: 6 overrides) |')
    summary = json.loads(first.read_text())
    prov = summary['provenance']
    assert summary['scenario'] == 'paper (modified: 6 overrides)'
    assert prov['scenario_name'] == 'paper' and prov['config'] == 'config/paper.yaml'
    assert prov['overridden'] and prov['overrides'][0] == 'faults.0.time_s=0.3'
    assert prov['seed'] == 7 and prov['windows'] == [[0.0, 0.5], [0.5, 1.0]]
    assert prov['resolved_scenario']['wind']['mean_w_m_s'] == [1.0, 0.0, 0.0]
    assert len(prov['scenario_sha256']) == 64 and prov['kernel_backend']
    assert {'python', 'numpy', 'numba', 'rclpy'} <= set(prov['versions'])
    assert set(prov['code']) == {'version', 'commit', 'dirty'} and prov['host']
    assert prov['started_utc'].endswith('+00:00')
    with np.load(trace) as npz:
        meta = json.loads(str(npz['metadata_json']))
    assert meta['provenance']['scenario_sha256'] == prov['scenario_sha256']
    # Replayed from the summary alone (no --config, no --set): the same numbers.
    done = run_cli('--in-process', '--no-progress', '--replay', str(first), '--summary',
                   str(again))
    assert done.returncode == 0, done.stderr
    replay = json.loads(again.read_text())
    assert list(replay['agents']['quav1']['windows']) == ['0-0.5', '0.5-1']
    np.testing.assert_allclose(_numbers(replay['agents']), _numbers(summary['agents']),
                               rtol=0, atol=1e-12)
    assert replay['provenance']['replay_of'].endswith('first.json')
    assert replay['provenance']['scenario_sha256'] == prov['scenario_sha256']
    # and from the trace file alone
    from_trace = tmp_path / 'from_trace.json'
    done = run_cli('--in-process', '--no-progress', '--replay', str(trace), '--summary',
                   str(from_trace))
    assert done.returncode == 0, done.stderr
    np.testing.assert_allclose(_numbers(json.loads(from_trace.read_text())['agents']),
                               _numbers(summary['agents']), rtol=0, atol=1e-12)


def test_one_override_is_named_with_its_file(tmp_path):
    path = tmp_path / 's.json'
    done = run_cli('--in-process', '--no-progress', '--summary', str(path),
                   '--config', 'config/paper_5ms.yaml', '--set', 'timing.duration_s=0.05')
    assert done.returncode == 0, done.stderr
    summary = json.loads(path.read_text())
    assert summary['scenario'] == 'paper-5ms (modified: 1 override)'
    prov = summary['provenance']
    assert prov['overrides'] == ['timing.duration_s=0.05'] and prov['config'] == \
        'config/paper_5ms.yaml'


@pytest.mark.parametrize('args, needle', [
    (['--replay', 'nope.json'], '--replay: cannot read'),
    (['--replay', 'config/paper.yaml'], '--replay: cannot read'),
    (['--replay', 'nope.npz'], '--replay: cannot read'),
    (['--replay', 'SUMMARY', '--set', 'seed=1'], '--set: nothing with --replay'),
    (['--replay', 'SUMMARY', '--duration', '2'], '--duration: nothing with --replay'),
    (['--replay', 'NOPROV'], 'a summary without provenance'),
])
def test_bad_replay_input_is_one_line(tmp_path, args, needle):
    (tmp_path / 'noprov.json').write_text(json.dumps({'agents': {}}))
    (tmp_path / 'ok.json').write_text(json.dumps({'agents': {}, 'provenance': {}}))
    args = [str(tmp_path / 'ok.json') if a == 'SUMMARY' else
            str(tmp_path / 'noprov.json') if a == 'NOPROV' else a for a in args]
    bad = run_forked('run_formation', ['--in-process', '--no-progress', *args])
    assert bad.returncode == 2, bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1 and needle in bad.stderr, bad.stderr
