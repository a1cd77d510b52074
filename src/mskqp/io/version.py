"""The installed version of mskqp, for the files it writes."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("mskqp")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+source"
