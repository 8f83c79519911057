"""The convergence criterion of Def. 4 (eq 46) with a floor (docs/equations.md erratum 9)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class ConvergenceCriterion:
    """Def. 4, eq (46), with an absolute floor (docs/equations.md erratum 9).

    ``||ref - est|| < eps_abs + eps_rel * ||ref||``. The paper's relative form alone,
    ``||(ref - est) / ref|| < eps``, divides by zero for a zero reference; it is
    ``eps_abs = 0`` here, which never converges to a zero reference.

    Example:
        >>> ConvergenceCriterion(eps_rel=0.0, eps_abs=0.01).converged([1.0, 0.0], [0.995, 0.0])
        True
    """

    eps_rel: float
    eps_abs: float

    def __post_init__(self) -> None:
        if not (self.eps_rel >= 0.0 and self.eps_abs >= 0.0
                and self.eps_rel + self.eps_abs > 0.0):
            raise ValueError("eps_rel and eps_abs must be >= 0, not both 0")

    def converged(self, reference: ArrayLike, estimate: ArrayLike) -> bool:
        """True when the error meets eq (46) with the floor."""
        ref = np.asarray(reference, dtype=np.float64)
        err = ref - np.asarray(estimate, dtype=np.float64)
        # eq. (46), Def. 4, with an absolute floor: ||e|| < eps_abs + eps_rel ||ref||
        return bool(np.linalg.norm(err) < self.eps_abs + self.eps_rel * np.linalg.norm(ref))
