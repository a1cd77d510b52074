"""A progress bar for long commands, shown only when stderr is a terminal (tqdm)."""

from __future__ import annotations

import sys
from contextlib import contextmanager
from typing import Iterator, Protocol


class Progress(Protocol):
    def update(self, n: int = 1) -> None: ...
    def set_postfix_str(self, s: str, refresh: bool = True) -> None: ...


class _Silent:
    def update(self, n: int = 1) -> None:
        pass

    def set_postfix_str(self, s: str, refresh: bool = True) -> None:
        pass


def wanted(quiet: bool = False) -> bool:
    """A bar only for a person watching: stderr is a terminal and output is not for a script."""
    return not quiet and sys.stderr.isatty()


@contextmanager
def progress(total: int, description: str, enabled: bool, unit: str = "case") -> Iterator[Progress]:
    """A bar over ``total`` steps (of ``unit``) on stderr when ``enabled``, else a silent
    stand-in with the same methods."""
    if not enabled:
        yield _Silent()
        return
    from tqdm import tqdm

    with tqdm(total=total, desc=description, unit=unit, file=sys.stderr, leave=False,
              dynamic_ncols=True) as bar:
        yield bar
