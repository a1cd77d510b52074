"""Names of a package loaded on first use (a module ``__getattr__``, PEP 562)."""

from __future__ import annotations

from collections.abc import Callable
from importlib import import_module
from typing import Any


def lazy_getattr(package: str, names: dict[str, tuple[str, str]],
                 namespace: dict[str, Any]) -> Callable[[str], Any]:
    """The ``__getattr__`` of ``package`` that imports ``names[name] = (module, attribute)``
    (``module`` relative to the package) when ``name`` is first asked for, and keeps it in
    the package's ``namespace`` so that later lookups are plain."""

    def __getattr__(name: str) -> Any:
        try:
            module, attribute = names[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        value = namespace[name] = getattr(import_module(f"{package}.{module}"), attribute)
        return value

    return __getattr__
