"""Traces in chunks: the rows that reach each sink, raw files on disk (also when the writer
never closed), their NPZ, and the online summary against the whole-array one."""

import numpy as np

from quav_core import trace_layout
from quav_core.trace_store import (ChunkBuffer, every_nth, MemorySink, raw_to_npz, RawTrace,
                                   RawTraceWriter)
from quav_sim.run.metrics import StreamingSummary, summarize

SHAPES = {'t_s': ((), np.dtype(float)), 'x': ((2, 3), np.dtype(float)),
          'flag': ((2,), np.dtype(bool))}


def fill(buffer: ChunkBuffer, steps: int) -> None:
    for k in range(steps):
        r = buffer.next_row()
        buffer.arrays['t_s'][r] = k * 0.5
        buffer.arrays['x'][r] = k
        buffer.arrays['flag'][r] = [k % 3 == 0, k % 2 == 0]
    buffer.flush()


def test_chunks_reach_every_sink_whole_and_decimated(tmp_path):
    whole, every = MemorySink(SHAPES), MemorySink(SHAPES)
    writer = RawTraceWriter(str(tmp_path / 'raw'), SHAPES)
    fill(ChunkBuffer(SHAPES, [whole, every_nth(every, 4), writer], chunk_rows=7), 30)
    writer.close({'agent': 'quav1'})
    full = whole.arrays()
    assert full['x'].shape == (30, 2, 3)
    np.testing.assert_array_equal(full['t_s'], np.arange(30) * 0.5)
    np.testing.assert_array_equal(every.arrays()['t_s'], np.arange(0, 30, 4) * 0.5)
    raw = RawTrace(str(tmp_path / 'raw'))
    assert raw.rows == 30 and raw.meta == {'agent': 'quav1', 'rows': 30}
    np.testing.assert_array_equal(raw.read('flag', 5, 9), full['flag'][5:9])
    raw_to_npz(str(tmp_path / 'raw'), str(tmp_path / 't.npz'))
    with np.load(tmp_path / 't.npz') as npz:
        assert sorted(npz.files) == sorted(SHAPES)
        for name in SHAPES:
            np.testing.assert_array_equal(npz[name], full[name])
            assert npz[name].dtype == full[name].dtype


def test_a_writer_that_never_closed_keeps_its_complete_chunks(tmp_path):
    writer = RawTraceWriter(str(tmp_path / 'raw'), SHAPES)
    buffer = ChunkBuffer(SHAPES, [writer], chunk_rows=10)
    for _ in range(25):                  # two chunks flushed, five rows still in memory
        buffer.arrays['t_s'][buffer.next_row()] = 1.0
    with open(tmp_path / 'raw' / 'x.bin', 'ab') as stream:
        stream.write(b'\0' * 5)          # half a row, as a kill mid-write leaves it
    raw = RawTrace(str(tmp_path / 'raw'))
    assert raw.meta is None and raw.rows == 20


def test_streaming_summary_equals_the_whole_array_summary():
    rng = np.random.default_rng(3)
    steps, n = 2500, 2
    trace = trace_layout.allocate(steps, n)
    trace['t_s'][:] = np.arange(steps) * 0.01
    for name in ('pos_w_m', 'pos_ref_w_m', 'euler_rad', 'euler_ref_rad'):
        trace[name][:] = rng.normal(size=trace[name].shape)
    trace['exceeded'][:] = rng.random((steps, n)) > 0.97
    trace['alarm'][:] = np.logical_or.accumulate(trace['exceeded'], axis=0)
    windows = ((0.0, 5.0), (3.0, 25.0), (30.0, 40.0))
    online = StreamingSummary(('a', 'b'), [12.0, None], windows)
    for start in range(0, steps, 333):
        online.add({k: v[start:start + 333] for k, v in trace.items()})
    whole = summarize(trace, ('a', 'b'), [12.0, None], windows)
    got = online.result()
    for agent in ('a', 'b'):
        for key in ('detected_s', 'false_alarms', 'fault_onset_s', 'detection_delay_s'):
            assert got[agent][key] == whole[agent][key]
        for label, stats in whole[agent]['windows'].items():
            for stat, value in stats.items():
                if value is None:
                    assert got[agent]['windows'][label][stat] is None
                else:
                    np.testing.assert_allclose(got[agent]['windows'][label][stat], value,
                                               rtol=1e-12)
    # Reference rule: RMS as sqrt(mean(err^2)) over the window's rows.
    err = np.linalg.norm(trace['pos_w_m'] - trace['pos_ref_w_m'], axis=-1)
    mask = (trace['t_s'] >= 3.0 - 1e-9) & (trace['t_s'] < 25.0 - 1e-9)
    np.testing.assert_allclose(got['a']['windows']['3-25']['pos_rms_m'],
                               np.sqrt(np.mean(err[mask, 0] ** 2)), rtol=1e-12)
    rising = trace['exceeded'][:, 0] & ~np.concatenate(([False], trace['exceeded'][:-1, 0]))
    assert got['a']['false_alarms'] == int(np.count_nonzero(rising & (trace['t_s'] < 12.0)))
