"""quadprog (Goldfarb-Idnani dual active set): option check; qpsolvers path only.

quadprog keeps no state between calls, so it has no native path. It refuses a
singular Hessian, such as the full form's zero block on the multipliers: those
frames fail (and are reported so); the reduced form suits it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .base import CHECKS, probe

NAME = "quadprog"


def check(path: str, options: dict[str, Any]) -> None:
    """qpsolvers passes options to ``quadprog.solve_qp`` as keywords; it refuses unknown ones."""
    import quadprog

    probe(options, lambda o: quadprog.solve_qp(np.eye(1), np.zeros(1), **o))


CHECKS[NAME] = check
