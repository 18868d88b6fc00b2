"""The paper scenario's numbers never change by accident: a 12 s in-process ``--trace`` run must
reproduce, bit for bit, the SHA-256 of every array recorded before the step pipeline was
restructured (test/data/paper_12s_trace_sha256.json, recorded on 2026-12-16; arrays hashed as contiguous
float64)."""

import hashlib
import json
import os

import numpy as np

from conftest import ROOT, run_cli

REFERENCE = os.path.join(ROOT, 'test', 'data', 'paper_12s_trace_sha256.json')


def test_12s_paper_trace_is_bit_identical(tmp_path):
    trace_path = tmp_path / 'trace.npz'
    done = run_cli('--in-process', '--no-progress', '--duration', '12', '--trace',
                   str(trace_path))
    assert done.returncode == 0, done.stderr
    with open(REFERENCE, encoding='utf-8') as stream:
        reference = json.load(stream)
    with np.load(trace_path) as trace:
        differ = []
        for name, expected in reference.items():
            assert name in trace.files, f'{name} missing from the trace'
            array = np.ascontiguousarray(trace[name], dtype=np.float64)
            assert list(array.shape) == expected['shape'], name
            if hashlib.sha256(array.tobytes()).hexdigest() != expected['sha256']:
                differ.append(name)
    assert not differ, f'not bit-identical to the recorded trace: {differ}'
