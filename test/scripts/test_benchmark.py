"""scripts/benchmark.py --quick: every part of the benchmark runs and reports (not a speed)."""

import json
import os
import subprocess
import sys

import pytest

from conftest import ROOT


@pytest.mark.ros          # its distributed parts start real node processes
def test_quick_benchmark_writes_tables_plot_and_figures(tmp_path):
    out = tmp_path / 'BENCH.md'
    proc = subprocess.run([sys.executable, os.path.join(ROOT, 'scripts', 'benchmark.py'),
                           '--quick', '--out', str(out), '--work-dir', str(tmp_path / 'work')],
                          capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    text = out.read_text()
    for heading in ('In-process engine, paper scenario', 'ring fleets', 'Bare lockstep ceiling',
                    'Distributed, paper scenario at 1 kHz', 'at 5 ms',
                    'Distributed ring fleets'):
        assert heading in text, heading
    for layout in ('per-node', 'per-agent', 'single'):
        assert f'| {layout} |' in text
    assert '| layout | of ceiling (runs) | RTF (runs) | ceiling RTF (runs) |' in text
    assert (tmp_path / 'bench.png').stat().st_size > 10_000
    res = json.loads((tmp_path / 'bench.json').read_text())
    assert res['machine']['cores'] == os.cpu_count()
    for layout, row in res['distributed'].items():
        assert row['rtf'] > 0 and row['rss_mb'] > 0, layout
        # Each run against its own ceiling, measured just before it.
        assert len(row['fractions']) == len(row['rtfs']) == len(row['ceiling_rtfs']) == 1
        assert row['fractions'][0] == pytest.approx(row['rtfs'][0] / row['ceiling_rtfs'][0])
        assert row['ceiling_layout'] == ('single' if layout == 'single' else 'per-agent')
        # 4 states and 4 commands a step at least: over DDS between processes, in process
        # within one (single).
        moved = row['deliveries_per_step'] + row['handed_off_per_step']
        assert moved > 8 and row['wakeups_per_step'] > 0, layout
        if layout == 'single':
            assert row['deliveries_per_step'] < 1 < row['handed_off_per_step']
        # Against the ceiling with the neighbour errors too (slower than the bare one).
        assert row['fraction_of_errors_ceiling'] == pytest.approx(
            row['rtfs'][0] / row['errors_ceiling_rtf'])
        assert row['errors_ceiling_rtf'] > 0
        assert 'simulator' in row['processes'] or 'all' in row['processes']
    assert res['ceiling']['4-per-agent']['step_ms'] > 0
    assert set(res['inprocess']) == {'nussbaum', 'pid', 'afo'}
    assert all(p is None or 0 <= p <= 100 for p in res['distributed']['single']['steal_pcts'])
    # --only remeasures one part and keeps the others, saying when each was measured.
    proc = subprocess.run([sys.executable, os.path.join(ROOT, 'scripts', 'benchmark.py'),
                           '--quick', '--only', 'inprocess', '--out', str(out), '--work-dir',
                           str(tmp_path / 'work2')],
                          capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    again = json.loads((tmp_path / 'bench.json').read_text())
    assert again['distributed'] == res['distributed'] and again['ceiling'] == res['ceiling']
    assert again['inprocess'] != res['inprocess']
    assert set(again['measured_at']) >= {'inprocess', 'distributed', 'ceiling'}


def test_unknown_part_is_a_usage_error():
    proc = subprocess.run([sys.executable, os.path.join(ROOT, 'scripts', 'benchmark.py'),
                           '--only', 'nonsense'], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and 'nonsense' in proc.stderr


@pytest.mark.parametrize('flags, words', [
    (['--runs', '3'], ['1 run(s) per figure', 'this run makes 3', '--runs 1']),
    (['--quick', '--runs', '1'], ['other sizes', 'paper_s']),
])
def test_only_refuses_to_mix_parts_measured_otherwise(tmp_path, flags, words):
    """--only keeps the other parts of the earlier run beside its file; parts measured with
    other runs per figure or other sizes cannot stand beside the new ones: a usage error
    before anything is measured, the earlier files untouched (they were dropped silently)."""
    out = tmp_path / 'BENCH.md'
    earlier = {'runs': 1, 'sizes': {'paper_s': 60.0}, 'machine': {'date': 'then'},
               'inprocess': {'nussbaum': {}}}
    (tmp_path / 'bench.json').write_text(json.dumps(earlier))
    out.write_text('# Benchmarks\n')
    proc = subprocess.run([sys.executable, os.path.join(ROOT, 'scripts', 'benchmark.py'),
                           '--only', 'inprocess', '--out', str(out), *flags],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert all(w in proc.stderr for w in words), proc.stderr
    assert json.loads((tmp_path / 'bench.json').read_text()) == earlier
    assert out.read_text() == '# Benchmarks\n'
