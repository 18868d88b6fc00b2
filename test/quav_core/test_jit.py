"""How the kernels are compiled (quav_core.jit): the ahead-of-time module is used only when it
matches the sources, and a process using it never imports numba."""

import importlib
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from quav_core import jit

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def backend_of_fresh_process(mode: str) -> dict:
    code = ('import json, sys; import quav_sim.run.engine, quav_controller.controller_node; '
            'from quav_core import jit; '
            'print(json.dumps({"backend": jit.BACKEND, "numba": "numba" in sys.modules}))')
    out = subprocess.run([sys.executable, '-c', code], env=dict(os.environ, QUAV_JIT=mode),
                         capture_output=True, text=True, timeout=120, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(jit.aot_staleness() is not None,
                    reason=f'kernels not built ahead of time: {jit.aot_staleness()}')
def test_built_kernels_load_without_numba():
    assert backend_of_fresh_process('1') == {'backend': 'aot', 'numba': False}
    assert backend_of_fresh_process('aot') == {'backend': 'aot', 'numba': False}


def test_interpreted_kernels_on_request():
    assert backend_of_fresh_process('0') == {'backend': 'python', 'numba': False}


def test_bad_mode_is_refused():
    out = subprocess.run([sys.executable, '-c', 'import quav_core.jit'],
                         env=dict(os.environ, QUAV_JIT='fast'), capture_output=True, text=True,
                         timeout=60)
    assert out.returncode != 0 and "QUAV_JIT='fast'" in out.stderr


def test_a_changed_source_makes_the_build_stale(tmp_path, monkeypatch):
    source = tmp_path / 'kernels.py'
    source.write_text('x = 1\n')
    manifest = {'python': sys.version.split()[0], 'numpy': np.__version__,
                'sources': {str(source): jit._file_sha(str(source))}, 'exports': {}}
    path = tmp_path / 'manifest.json'
    path.write_text(json.dumps(manifest))
    monkeypatch.setattr(jit, 'AOT_MANIFEST', str(path))
    assert jit.aot_staleness() is None
    source.write_text('x = 2\n')
    assert 'changed since they were built' in jit.aot_staleness()
    source.unlink()
    assert 'changed since they were built' in jit.aot_staleness()
    monkeypatch.setattr(jit, 'AOT_MANIFEST', str(tmp_path / 'none.json'))
    assert jit.aot_staleness() == jit.NOT_BUILT


def test_every_kernel_is_in_the_build():
    manifest_path = jit.AOT_MANIFEST
    if not os.path.exists(manifest_path):
        pytest.skip('kernels not built ahead of time')
    for module in ('quav_sim.run.engine', 'quav_msgs_py.converters'):   # every kernel module
        importlib.import_module(module)
    with open(manifest_path, encoding='utf-8') as stream:
        exports = json.load(stream)['exports']
    assert set(jit.REGISTRY) <= set(exports)


@pytest.mark.parametrize('controller', ['nussbaum', 'pid', 'afo'])
def test_all_backends_give_the_same_run(tmp_path, controller):
    """The paper scenario's first second with each controller, run with the kernels
    interpreted, compiled by numba and (when built) ahead of time: the same trace to rounding,
    and each summary names the backend that ran."""
    traces = {}
    for mode, backend in (('0', 'python'), ('numba', 'numba'), ('1', 'aot')):
        out, summary = tmp_path / f'trace-{mode}.npz', tmp_path / f'summary-{mode}.json'
        subprocess.run([sys.executable, os.path.join(ROOT, 'scripts', 'run_formation.py'),
                        '--in-process', '--no-progress', '--duration', '1.0', '--controller',
                        controller, '--trace', str(out), '--summary', str(summary)],
                       env=dict(os.environ, QUAV_JIT=mode), check=True,
                       capture_output=True, timeout=600)
        with np.load(out) as npz:       # the steps (the description names the backend)
            traces[mode] = {k: npz[k] for k in npz.files if k != 'metadata_json'}
        assert traces[mode]['t_s'].shape == (1000,)
        used = json.loads(summary.read_text())['kernel_backend']
        if mode != '1' or os.path.exists(jit.AOT_MANIFEST):
            assert used == backend, (mode, used)
    for mode in ('numba', '1'):
        for key, want in traces['0'].items():
            if want.dtype.kind == 'f':
                np.testing.assert_allclose(traces[mode][key], want, rtol=0, atol=1e-12,
                                           err_msg=f'{key} with QUAV_JIT={mode}')
            else:
                np.testing.assert_array_equal(traces[mode][key], want, err_msg=key)


def test_a_fallback_is_announced_once_and_recorded():
    """Without a usable build, the kernels fall back (numba here) with one line on stderr,
    and the run's summary says which backend ran."""
    code = ('import quav_core.jit as jit\n'
            'jit.AOT_MANIFEST = "/nonexistent/_aot_kernels.json"\n'
            'from quav_core.config import load_scenario\n'
            'from quav_sim.run.engine import InProcessEngine\n'
            'from quav_sim.run.run_output import summary_dict\n'
            'r = InProcessEngine(load_scenario("config/paper.yaml")).run(duration_s=0.01)\n'
            'print(summary_dict(r)["kernel_backend"])\n')
    done = subprocess.run([sys.executable, '-c', code], cwd=ROOT, capture_output=True,
                          text=True, timeout=600, env=dict(os.environ, QUAV_JIT='1'))
    assert done.returncode == 0, done.stderr
    lines = [ln for ln in done.stderr.splitlines() if ln.startswith('quav_core.jit:')]
    assert len(lines) == 1 and 'not used' in lines[0] and 'numba' in lines[0], done.stderr
    assert done.stdout.strip() == 'numba'
