"""Compilation of the numeric kernels: ahead of time, just in time, or none.

The per-step maths (plant RK4, guards, observer, controller laws) is written as small
``@kernel`` functions over float arrays with explicit loops over agents and ``math``
functions. They run in one of three forms, the same numbers in each (``math`` functions from
the C library in all three; numba does not reorder floating-point operations without
``fastmath``):

- **aot**: machine code built ahead of time by ``scripts/build_kernels.py`` (run by
  ``scripts/setup.sh``) into the extension module ``quav_core._aot_kernels``. Loading it
  costs about 1 MB and no start-up time; numba is not imported at all.
- **numba**: ``numba.njit(cache=True)`` at first call (about 120 MB of memory per process for
  numba and LLVM, and ~2 s to load the cached code).
- **python**: the functions as written, interpreted (about 5 times slower per step).

Each process decides once, at its first kernel, from ``QUAV_JIT``:

- unset or ``1``: aot when the built module matches the sources, else numba, else python;
- ``aot``: aot when it matches, else python (no numba: the launcher's choice for node
  processes, whose memory counts once per process);
- ``numba``: numba only (what ``build_kernels.py`` compiles from);
- ``0``: python.

The built module records the path and SHA-256 of every source file that defines kernels
(``_aot_kernels.json``); when any of them changed since the build it is not used (a warning
says so once), so edited kernels never run as stale machine code.
"""

import hashlib
import importlib
import json
import os
import sys

import numpy as np

MODE = os.environ.get('QUAV_JIT', '1').strip().lower()
if MODE not in ('1', '0', 'aot', 'numba'):
    raise ImportError(f"QUAV_JIT={MODE!r}: expected 1, 0, aot or numba")

AOT_MODULE = 'quav_core._aot_kernels'
AOT_MANIFEST = os.path.join(os.path.dirname(os.path.abspath(__file__)), '_aot_kernels.json')

# Every kernel by export name (module path with '__' for '.', then the function name): the
# plain Python function, for build_kernels.py and for tests comparing the compiled forms.
REGISTRY: dict[str, object] = {}
_PYTHON_OF: dict[int, object] = {}
_aot_exports: dict | None = None
NOT_BUILT = 'not built (scripts/build_kernels.py)'
_numba = None
BACKEND: str | None = None      # 'aot', 'numba' or 'python' of the last kernel made
BACKENDS: dict[str, str] = {}    # export name -> backend of every kernel made
_announced = False


def export_name(fn) -> str:
    """The name under which ``fn`` is exported from the ahead-of-time module."""
    return fn.__module__.replace('.', '__') + '__' + fn.__name__


def _file_sha(path: str) -> str | None:
    try:
        with open(path, 'rb') as stream:
            return hashlib.sha256(stream.read()).hexdigest()
    except OSError:
        return None


def aot_staleness() -> str | None:
    """Why the ahead-of-time module cannot be used (None when it can)."""
    try:
        with open(AOT_MANIFEST, encoding='utf-8') as stream:
            manifest = json.load(stream)
    except (OSError, ValueError):
        return NOT_BUILT
    for path, sha in manifest.get('sources', {}).items():
        if _file_sha(path) != sha:
            return f'{path} changed since they were built'
    import numpy
    for what, version in (('python', sys.version.split()[0]), ('numpy', numpy.__version__)):
        if manifest.get(what) != version:
            return f'built for {what} {manifest.get(what)}, this is {version}'
    return None


def _load_aot() -> dict:
    """Export name -> compiled function of the ahead-of-time module ({} when unusable)."""
    global _aot_exports
    if _aot_exports is None:
        _aot_exports = {}
        if MODE in ('1', 'aot'):
            why = aot_staleness()
            if why is None:
                try:
                    module = importlib.import_module(AOT_MODULE)
                    _aot_exports = {k: getattr(module, k) for k in dir(module)
                                    if not k.startswith('_')}
                except ImportError as exc:
                    why = f'does not import ({exc})'
            if why is not None:
                _announce(f'the kernels built ahead of time are not used: {why}')
    return _aot_exports


def _announce(why: str) -> None:
    """Say once per process, on stderr, that kernels fall back to a slower form."""
    global _announced
    if _announced:
        return
    _announced = True
    fallback = 'numba' if _load_numba() is not None else 'plain Python'
    sys.stderr.write(f'quav_core.jit: {why}; kernels run as {fallback} '
                     '(scripts/setup.sh rebuilds them)\n')


def _load_numba():
    global _numba
    if _numba is None and MODE in ('1', 'numba'):
        try:
            import numba
            _numba = numba
        except ImportError:
            _numba = False
    return _numba or None


def kernel(fn):
    """Return the fastest available form of ``fn`` (see the module docstring)."""
    global BACKEND
    name = export_name(fn)
    REGISTRY[name] = fn
    compiled = None if MODE in ('0', 'numba') else _load_aot().get(name)
    if compiled is None and MODE in ('1', 'aot') and _aot_exports:
        _announce(f'the kernel {name} is not in the build')
    if compiled is not None:
        BACKEND = 'aot'
    elif (numba := _load_numba()) is not None:
        compiled = numba.njit(cache=True, nogil=True)(fn)
        BACKEND = 'numba'
    else:
        BACKEND = 'python'
        BACKENDS[name] = BACKEND
        return fn
    BACKENDS[name] = BACKEND
    _PYTHON_OF[id(compiled)] = fn
    return compiled


def backend() -> str:
    """The form the kernels of this process run in: 'aot', 'numba' or 'python', or 'mixed'
    followed by the count of each when they differ (for summaries and process statistics)."""
    kinds = sorted(set(BACKENDS.values()))
    if len(kinds) <= 1:
        return kinds[0] if kinds else 'none'
    counts = {k: sum(1 for v in BACKENDS.values() if v == k) for k in kinds}
    return 'mixed (' + ', '.join(f'{counts[k]} {k}' for k in kinds) + ')'


_contiguous, _FLOAT64 = np.ascontiguousarray, np.float64


def float_array(value, shape: tuple[int, ...], what: str):
    """``value`` as a C-contiguous float64 array of exactly ``shape`` (a copy only when it is
    not one already); raises ValueError naming ``what`` otherwise.

    The kernels built ahead of time do not check their arguments (numba.pycc reads any array
    as the dtype and memory layout of its one exported signature: a strided view or an int64
    array gives wrong numbers), so every array from outside a role passes through here once,
    at the role's entry (quav_sim.world.simulator_role, quav_controller.controller_role,
    quav_fault_detector.detector_role, quav_controller.neighbour_inbox); the arrays a role
    makes itself are C-contiguous float64 by construction.
    """
    try:
        array = _contiguous(value, dtype=_FLOAT64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{what}: expected a float array of shape {shape}: {exc}') from None
    if array.shape != shape:
        raise ValueError(f'{what}: expected shape {shape}, got {array.shape}')
    return array


def python_function(compiled):
    """The plain Python function behind a kernel (the kernel itself when interpreted)."""
    return _PYTHON_OF.get(id(compiled), compiled)


def needs_warm_up() -> bool:
    """True when kernels compile or load at their first call (numba), so that a run should
    call them once before it is timed."""
    return 'numba' in BACKENDS.values()


def compiled() -> bool:
    """True when every kernel runs as machine code (aot or numba)."""
    return bool(BACKENDS) and 'python' not in BACKENDS.values()
