"""The Nussbaum-type function of the paper, Y(s) = s^2 cos(s) (Definition 1)."""

import numpy as np


def nussbaum(s: np.ndarray) -> np.ndarray:
    """Y(s) = s^2 cos(s), elementwise."""
    return s * s * np.cos(s)


def nussbaum_slope(s: np.ndarray) -> np.ndarray:
    """dY/ds = 2 s cos(s) - s^2 sin(s), elementwise."""
    return 2.0 * s * np.cos(s) - s * s * np.sin(s)
