"""Second-order command filter, exactly discretised for a zero-order-held input (docs/design.md 1.5).

``y'' = wn^2 (u - y) - 2 zeta wn y'``; the output ``y`` and its derivative ``y'`` at step k
depend on inputs up to step k-1 only, so they are known at the start of a step.
"""

import numpy as np

from quav_core.jit import kernel


def expm(mat: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Taylor series (small dense matrices)."""
    norm = np.linalg.norm(mat, ord=np.inf)
    squarings = max(0, int(np.ceil(np.log2(norm / 0.25))) if norm > 0.25 else 0)
    scaled = mat / (2.0 ** squarings)
    result = np.eye(mat.shape[0])
    term = np.eye(mat.shape[0])
    for k in range(1, 18):
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


class CommandFilter:
    """A bank of identical second-order filters, one per element of an ``(m, 3)`` signal."""

    def __init__(self, natural_freq_rad_s: float, damping: float, period_s: float,
                 initial: np.ndarray):
        wn, zeta = natural_freq_rad_s, damping
        cont = np.array([[0.0, 1.0, 0.0],
                         [-wn * wn, -2.0 * zeta * wn, wn * wn],
                         [0.0, 0.0, 0.0]])
        disc = expm(cont * period_s)
        self._a = np.ascontiguousarray(disc[:2, :2])
        self._b = np.ascontiguousarray(disc[:2, 2])
        self.value = np.array(initial, dtype=float)
        self.rate = np.zeros_like(self.value)

    def update(self, command: np.ndarray) -> None:
        """Advance one period with ``command`` held; ``value`` and ``rate`` move to step k+1."""
        new_value, new_rate = np.empty_like(self.value), np.empty_like(self.rate)
        _filter_update(self._a, self._b, self.value, self.rate,
                       np.ascontiguousarray(command, dtype=float), new_value, new_rate)
        self.value, self.rate = new_value, new_rate


@kernel
def _filter_update(a, b, value, rate, command, new_value, new_rate):
    for i in range(value.shape[0]):
        for j in range(value.shape[1]):
            new_value[i, j] = a[0, 0] * value[i, j] + a[0, 1] * rate[i, j] + b[0] * command[i, j]
            new_rate[i, j] = a[1, 0] * value[i, j] + a[1, 1] * rate[i, j] + b[1] * command[i, j]
