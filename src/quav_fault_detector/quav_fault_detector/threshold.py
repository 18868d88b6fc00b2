"""The detection threshold of Theorem 1 with the practical floor of docs/design.md 1.2.

``Upsilon = P Q + Q^T P - P A A^T P`` with ``A A^T`` bounded using ``|o| <= 1``:
``A A^T <= diag(1/m^2 I3, J^-2)``. With ``rho = lambda_min(Upsilon) / lambda_max(P)``,
``chi(t) = sqrt(lambda_max(P) / lambda_min(P)) |r(t0)| exp(-rho (t - t0) / 2)``, and a fault is
declared when ``|r(t)| > chi(t) + floor``.
"""

from dataclasses import dataclass

import numpy as np

from quav_core.errors import ConfigError


def upsilon(p: np.ndarray, q1: np.ndarray, q2: np.ndarray, mass_kg: float,
            inertia_kg_m2: np.ndarray) -> np.ndarray:
    """Upsilon of Theorem 1, ``(6, 6)``, with the bound ``|o| <= 1`` in A."""
    q = np.diag(np.concatenate((q1, q2)))
    aat = np.diag(np.concatenate((np.full(3, 1.0 / mass_kg ** 2),
                                  1.0 / np.asarray(inertia_kg_m2) ** 2)))
    return p @ q + q.T @ p - p @ aat @ p


@dataclass(frozen=True)
class Threshold:
    """chi(t) + floor for one observer configuration."""

    gain: float          # sqrt(lambda_max(P) / lambda_min(P))
    decay_rate: float    # rho = lambda_min(Upsilon) / lambda_max(P) [1/s]
    floor: float         # epsilon [mixed m/s and rad/s]

    @classmethod
    def from_parameters(cls, p: np.ndarray, q1: np.ndarray, q2: np.ndarray, mass_kg: float,
                        inertia_kg_m2: np.ndarray, floor: float) -> 'Threshold':
        """Check that P makes Upsilon positive definite and build the threshold."""
        p = np.asarray(p, dtype=float)
        eig_p = np.linalg.eigvalsh(p)
        eig_u = np.linalg.eigvalsh(upsilon(p, np.asarray(q1), np.asarray(q2), mass_kg,
                                           inertia_kg_m2))
        if eig_u[0] <= 0.0:
            bound = 2.0 * min(np.min(q2) * np.min(inertia_kg_m2) ** 2, np.min(q1) * mass_kg ** 2)
            raise ConfigError('detector.p', np.round(p, 6).tolist() if p.ndim else p,
                              'a P that makes Upsilon positive definite (lambda_min = '
                              f'{eig_u[0]:.4g}); for P = p I6, p < {bound:.4g}')
        return cls(gain=float(np.sqrt(eig_p[-1] / eig_p[0])),
                   decay_rate=float(eig_u[0] / eig_p[-1]), floor=float(floor))

    def at(self, elapsed_s: float, initial_residual_norm: np.ndarray) -> np.ndarray:
        """chi(t) + floor at ``elapsed_s = t - t0`` for each agent's ``|r(t0)|``."""
        return (self.gain * np.asarray(initial_residual_norm)
                * np.exp(-0.5 * self.decay_rate * elapsed_s) + self.floor)
