"""Errors mskqp raises for problems a user can fix (the CLI prints them in one line)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any


def one_line(text: str) -> str:
    """``text`` with every character that is not printable (line breaks, tabs, other
    control characters) written as its escape (``\\n``): names and paths quoted in a
    message keep it on one line."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


class MskqpError(Exception):
    """A problem with the user's input or request; the message says what to do, in one
    line whatever the names and paths it quotes hold."""

    def __str__(self) -> str:
        return one_line(super().__str__())


class ModelError(MskqpError):
    """A model file that cannot be used, located as ``file: key: what is wrong``."""

    def __init__(self, source: str | Path | None, key: str, message: str) -> None:
        self.source = str(source) if source is not None else "<model>"
        self.key = key
        self.message = message
        where = f"{self.source}: {key}" if key else self.source
        super().__init__(one_line(f"{where}: {message}"))


class ArgumentValueError(MskqpError, ValueError):
    """A public function called with an argument value it does not take; the message names
    the argument and the values it takes."""


class ArgumentTypeError(MskqpError, TypeError):
    """A public function called with an argument of a type it does not take; the message
    names the argument and the types it takes."""


class KinematicsError(MskqpError):
    """The prescribed motion cannot be assembled (drivers contradict the joints)."""


class SolverUnavailable(MskqpError):
    """A QP backend or profile was asked for that is not available."""


class ProfileError(MskqpError):
    """An accuracy profile in ``solvers/<backend>.toml`` that its solver refuses."""


def given(value: Any) -> str:
    """How a message shows a value: its repr, shortened, and its type unless a str."""
    text = repr(value)
    text = text if len(text) <= 60 else text[:57] + "..."
    return text if isinstance(value, str) else f"{text} ({type(value).__name__})"


def positive(argument: str, value: Any, unit: str) -> float | None:
    """``value`` as a float if it is None or a positive finite number (in ``unit``), else
    an :class:`ArgumentTypeError` or :class:`ArgumentValueError` naming ``argument``."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ArgumentTypeError(f"{argument}={given(value)}: must be a number ({unit}) or None")
    if not (math.isfinite(value) and value > 0):
        raise ArgumentValueError(f"{argument}={value!r}: must be a positive finite number "
                                 f"({unit}) or None")
    return float(value)
