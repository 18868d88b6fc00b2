"""Optional compilation of the numeric kernels with numba.

The per-step maths (plant RK4, guards, observer, controller laws) is written as small
``@kernel`` functions over float arrays with explicit loops over agents and ``math``
functions. With numba they compile to machine code (cached on disk); without it they run as
the same plain Python. Each process decides once, at import, from ``QUAV_JIT``:

- unset or ``1``: compile when numba imports (the in-process engine, the simulator);
- ``0``: plain Python. ``import numba`` costs about 120 MB of memory per process, so the
  launcher sets ``QUAV_JIT=0`` for node processes that host no simulator: one agent's maths
  is cheap in plain Python, and their cost is dominated by message handling anyway.

Compiled and plain Python give the same numbers to rounding (``math`` functions from the C
library in both; numba does not reorder floating-point operations without ``fastmath``).
"""

import os

_REQUESTED = os.environ.get('QUAV_JIT', '1') != '0'

try:
    if not _REQUESTED:
        raise ImportError('QUAV_JIT=0')
    import numba
    ENABLED = True
except ImportError:
    numba = None
    ENABLED = False


def kernel(fn):
    """Compile ``fn`` with ``numba.njit(cache=True)`` when enabled, else return it as is."""
    if not ENABLED:
        return fn
    return numba.njit(cache=True, nogil=True)(fn)
