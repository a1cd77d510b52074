"""mskqp: musculoskeletal inverse dynamics as a convex QP on a fully Cartesian core.

Library entry points::

    import mskqp
    case = mskqp.load_case("case5")          # a shipped case, or a path to a .toml file
    result = mskqp.solve(case)               # every frame solved and certified
    result.a                                 # activations (frames × MTUs)
    mskqp.write_report(result, "results")    # the data report, results/case5/…
"""

from typing import TYPE_CHECKING

from .errors import KinematicsError, ModelError, MskqpError, SolverUnavailable
from .io.version import __version__
from .lazy import lazy_getattr

# the library's entry points load on first use, so that ``mskqp --version`` and commands
# that need only part of the library import only that part
_LAZY = {
    "Case": ("model", "Case"), "load_case": ("pipeline.cases", "load_case"),
    "shipped_cases": ("pipeline.cases", "shipped_cases"),
    "Tolerances": ("pipeline.certify", "Tolerances"),
    "DEFAULT_FORM": ("pipeline.prepare", "DEFAULT_FORM"),
    "prepare": ("pipeline.prepare", "prepare"),
    "Result": ("pipeline.result", "Result"),
    "DEFAULT_SOLVER": ("pipeline.solve", "DEFAULT_SOLVER"), "solve": ("pipeline.solve", "solve"),
    "to_frame": ("report.tidy", "to_frame"),
    "write_report": ("report.opensim", "write_report"),
}

if TYPE_CHECKING:
    from .model import Case
    from .pipeline.cases import load_case, shipped_cases
    from .pipeline.certify import Tolerances
    from .pipeline.prepare import DEFAULT_FORM, prepare
    from .pipeline.result import Result
    from .pipeline.solve import DEFAULT_SOLVER, solve
    from .report.tidy import to_frame
    from .report.opensim import write_report


__getattr__ = lazy_getattr(__name__, _LAZY, globals())

__all__ = [
    "DEFAULT_FORM", "DEFAULT_SOLVER", "Case", "KinematicsError", "ModelError", "MskqpError",
    "Result", "SolverUnavailable", "Tolerances", "__version__", "load_case", "prepare",
    "shipped_cases", "solve", "to_frame", "write_report",
]


def __dir__() -> list[str]:  # the public names, not the subpackages imported on the way
    return sorted(__all__)
