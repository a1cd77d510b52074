"""Which implementation runs mskqp's per-frame inner loops: numpy (the default) or compiled.

The five benchmark cases are small (a few MTUs, one or two muscle-driven coordinates), so
their solves are bound by the fixed cost of numpy calls, not by arithmetic. The
``numba`` kernels (the ``[numba]`` extra) run the same algorithms frame by frame as
compiled loops: the kinematic-violation check, the exact dual Newton solve, and
certification's residuals and error bound (these last three on dense equality rows only:
on the sparse rows of long chains numpy's structured products are faster). They pay in a
warm process (an analysis script, a batch worker, ``mskqp bench peers``), not in a fresh
command: importing numba and loading its cached machine code takes about half a second,
and the first use on a machine compiles them (about 15 s, then cached on disk). So they
are chosen, never automatic:

- ``MSKQP_KERNELS=numba`` in the environment (read on first use), or
- ``mskqp.kernels.use("numba")`` (also a context manager: ``with use("numba"): ...``).

Both paths give the same answers up to rounding (the tests hold them to each other), and
every answer is certified the same way.
"""

from __future__ import annotations

import os

from .errors import MskqpError

NAMES = ("numpy", "numba")
ENVIRONMENT = "MSKQP_KERNELS"


def _checked(name: str, where: str) -> str:
    if name not in NAMES:
        raise MskqpError(f"{where}: unknown kernels; choose one of {', '.join(NAMES)}")
    if name == "numba":
        try:
            import numba  # noqa: F401
        except ImportError:
            raise MskqpError(f"{where}: the numba kernels need numba: "
                             "pip install 'mskqp[numba]'") from None
    return name


# the choice, read from the environment on first use (a bad value then fails the call
# that asked, as a one-line error, rather than the import of mskqp)
_active: list[str | None] = [None]


def available() -> tuple[str, ...]:
    """The kernels this installation can run (numba's found, not imported)."""
    from importlib.util import find_spec

    return tuple(n for n in NAMES if n == "numpy" or find_spec(n) is not None)


def active() -> str:
    """The kernels in use: ``"numpy"`` or ``"numba"``."""
    name = _active[0]
    if name is None:
        chosen = os.environ.get(ENVIRONMENT)
        name = _active[0] = _checked(chosen, f"{ENVIRONMENT}={chosen}") if chosen else "numpy"
    return name


def compiled() -> bool:
    """Whether the compiled (numba) kernels are in use."""
    return active() == "numba"


class use:
    """Choose the kernels for this process (``use("numba")``), or for a block
    (``with use("numba"): ...``, the previous choice restored after it)."""

    def __init__(self, name: str) -> None:
        self._previous = active()
        _active[0] = _checked(name, f"kernels {name!r}")

    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> None:
        _active[0] = self._previous
