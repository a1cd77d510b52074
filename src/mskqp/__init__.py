"""mskqp: musculoskeletal inverse dynamics as a convex QP on a fully Cartesian core.

Library entry points::

    import mskqp
    case = mskqp.load_case("case5")          # a shipped case, or a path to a .toml file
    result = mskqp.solve(case)               # every frame solved and certified
    result.a                                 # activations (frames × MTUs)
    result.write("results")                  # the data report, results/case5/…
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("mskqp")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+source"

from .errors import KinematicsError, ModelError, MskqpError, SolverUnavailable  # noqa: E402
from .model import Case, load_case, shipped_cases  # noqa: E402
from .qp.certify import Tolerances  # noqa: E402
from .result import Result  # noqa: E402
from .solve import DEFAULT_FORM, DEFAULT_SOLVER, prepare, solve  # noqa: E402

__all__ = [
    "DEFAULT_FORM", "DEFAULT_SOLVER", "Case", "KinematicsError", "ModelError", "MskqpError",
    "Result", "SolverUnavailable", "Tolerances", "__version__", "load_case", "prepare",
    "shipped_cases", "solve",
]
