"""scripts/network_study.py: the coupling x delay x loss x policy x cut grid, --quick."""

import csv
import json
import os
import subprocess
import sys
import time

from conftest import ROOT

SCRIPT = os.path.join(ROOT, 'scripts', 'network_study.py')
# --quick: couplings 0.001,1 x delays 0,20 x losses 0,0.5 x hold,drop x with/without cut, N 4.
QUICK_POINTS = 2 * 2 * 2 * 2 * 2


def run(*args: str, timeout: float = 120.0) -> tuple[subprocess.CompletedProcess, float]:
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)
    return proc, time.perf_counter() - start


def key(row: dict) -> tuple:
    return tuple(str(row[k]) for k in ('agents', 'coupling', 'delay_steps', 'loss', 'policy',
                                       'cut', 'cut_start_s', 'cut_end_s', 'duration_s'))


def csv_rows(path) -> list[dict]:
    with open(path, newline='', encoding='utf-8') as stream:
        return list(csv.DictReader(stream))


def jsonl_lines(path) -> list[str]:
    return [ln for ln in path.read_text(encoding='utf-8').splitlines() if ln.strip()]


def results(rows: list[dict]) -> dict:
    """What a run found, by grid point (everything but the wall time)."""
    return {key(r): {k: v for k, v in r.items() if k != 'wall_s'} for r in rows}


def test_quick_grid_csv_png_and_resume(tmp_path):
    out = tmp_path / 'study'
    common = ('--quick', '--out-dir', str(out), '--workers', '2', '--no-progress')
    proc, first_s = run(*common)
    assert proc.returncode == 0, proc.stderr
    rows = csv_rows(out / 'network_study.csv')
    assert len(rows) == QUICK_POINTS
    assert len({key(r) for r in rows}) == QUICK_POINTS
    assert {r['status'] for r in rows} <= {'completed', 'diverged'}
    assert {r['coupling'] for r in rows} == {'0.001', '1.0'}
    assert {r['delay_steps'] for r in rows} == {'0', '20'}
    assert {r['policy'] for r in rows} == {'hold', 'drop'}
    assert {r['cut'] for r in rows} == {'True', 'False'}
    for r in rows:
        if r['status'] == 'completed':
            assert float(r['shape_rms_m']) > 0 and float(r['simulated_s']) == 3.0
        else:
            assert r['diverged_agent'] and float(r['diverged_t_s']) < 3.0 and r['diverged_what']
    # The paper coupling flies every network of the quick grid.
    assert all(r['status'] == 'completed' for r in rows if r['coupling'] == '0.001')
    png = (out / 'network_study.png').read_bytes()
    assert png[:8] == b'\x89PNG\r\n\x1a\n' and len(png) > 10_000
    summary = json.loads((out / 'network_study.json').read_text())
    assert summary['runs'] == QUICK_POINTS and len(summary['groups']) == 8
    assert 'delay margin' in proc.stdout and 'w=0.001' in proc.stdout
    jsonl = out / 'network_study.jsonl'
    lines = jsonl_lines(jsonl)
    assert len(lines) == QUICK_POINTS

    # Everything is in the JSONL: --resume runs nothing and changes nothing.
    proc, second_s = run(*common, '--resume')
    assert proc.returncode == 0, proc.stderr
    assert f'{QUICK_POINTS} already in' in proc.stderr and ' 0 to run' in proc.stderr
    assert jsonl_lines(jsonl) == lines
    assert second_s < first_s
    assert results(csv_rows(out / 'network_study.csv')) == results(rows)

    # One line gone: --resume runs exactly that grid point again, with the same result.
    removed = json.loads(lines[5])
    jsonl.write_text('\n'.join(lines[:5] + lines[6:]) + '\n', encoding='utf-8')
    proc, _ = run(*common, '--resume')
    assert proc.returncode == 0, proc.stderr
    assert ' 1 to run' in proc.stderr
    now = jsonl_lines(jsonl)
    assert len(now) == QUICK_POINTS
    again = json.loads(now[-1])
    assert key(again) == key(removed)
    assert {k: v for k, v in again.items() if k != 'wall_s'} == \
        {k: v for k, v in removed.items() if k != 'wall_s'}
    assert results(csv_rows(out / 'network_study.csv')) == results(rows)


def test_bad_input_exits_2_with_one_line(tmp_path):
    blocker = tmp_path / 'a_file'
    blocker.write_text('not a directory')
    cases = [['--policies', 'hold,forget'], ['--delays', '0,-1'], ['--losses', '0,1.5'],
             ['--couplings', '-0.1'], ['--agents', '1'], ['--agents', 'four'],
             ['--duration', '0'], ['--workers', '0'], ['--cut', 'sometimes'],
             ['--out-dir', str(blocker / 'sub')]]
    for args in cases:
        proc, _ = run('--quick', '--out-dir', str(tmp_path / 'out'), *args, timeout=60)
        assert proc.returncode == 2, (args, proc.stderr)
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and 'error' in lines[0] and 'Traceback' not in proc.stderr, \
            (args, proc.stderr)
    assert not (tmp_path / 'out' / 'network_study.jsonl').exists()
