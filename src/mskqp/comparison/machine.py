"""Where a comparison was measured: the machine and the versions of every package."""

from __future__ import annotations

import importlib.metadata
import os
import platform
from datetime import datetime, timezone
from typing import Any

from .. import __version__
from ..backends import known_backends

BASE_PACKAGES = ("numpy", "scipy", "qpsolvers")


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def versions() -> dict[str, str]:
    out = {"mskqp": __version__}
    names = list(BASE_PACKAGES) + [i.distribution for i in known_backends().values()]
    for name in names:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def describe() -> dict[str, Any]:
    """The machine and package versions of this run, as stored in ``meta.json``."""
    return {
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "system": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
        "versions": versions(),
    }


def summary_line(meta: dict[str, Any]) -> str:
    return (f"{meta['cpu']}, {meta['cores']} cores, {meta['system']}, Python {meta['python']} "
            f"({meta['date'][:10]})")
