"""HiGHS (active set QP solver): option check; qpsolvers path only.

HiGHS' ``setOptionValue`` reports an unknown option or a value out of range by its
return status, which qpsolvers does not read: the check reads it. HiGHS keeps its
tolerances at or above 1e-10.
"""

from __future__ import annotations

from typing import Any

from .base import CHECKS

NAME = "highs"


def check(path: str, options: dict[str, Any]) -> None:
    import highspy

    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    for key, value in options.items():
        if h.setOptionValue(key, value) != highspy.HighsStatus.kOk:
            raise ValueError(f"HiGHS refuses option '{key}' = {value!r} "
                             "(unknown name, wrong type or out of range)")


CHECKS[NAME] = check
