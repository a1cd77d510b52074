"""HiGHS (active set QP solver): option check; qpsolvers path only.

HiGHS' ``setOptionValue`` reports an unknown option or a value out of range by its
return status, which qpsolvers does not read: the check reads it. HiGHS keeps its
tolerances at or above 1e-10.
"""

from __future__ import annotations

import ctypes
import os
import sys
from functools import cache
from typing import Any

from .base import CHECKS

NAME = "highs"


@cache
def _quiet_start() -> None:
    """HiGHS writes its copyright banner to standard output when a process creates its first
    solver object, before any option can say otherwise; later objects stay silent. Create
    that first one with the output descriptor on the null device (C buffers flushed before
    it is restored), so that a bench or a run prints only mskqp's own lines."""
    import highspy

    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            highspy.Highs()
            try:
                ctypes.CDLL(None).fflush(None)
            except (OSError, AttributeError, TypeError):  # no C library to flush (Windows)
                pass
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def check(path: str, options: dict[str, Any]) -> None:
    import highspy

    _quiet_start()
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    for key, value in options.items():
        if h.setOptionValue(key, value) != highspy.HighsStatus.kOk:
            raise ValueError(f"HiGHS refuses option '{key}' = {value!r} "
                             "(unknown name, wrong type or out of range)")


CHECKS[NAME] = check
