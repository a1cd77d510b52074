"""Where a comparison was measured: the machine and the versions of every package."""

from __future__ import annotations

import importlib.metadata
import os
import platform
from contextlib import nullcontext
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


def run_line(meta: dict[str, Any]) -> str:
    """Machine, load, BLAS threads and versions of a timed run (bench peers, scaling)."""
    la0 = "/".join(f"{x:.2f}" for x in meta["load_average_start"])
    la1 = "/".join(f"{x:.2f}" for x in meta["load_average_end"])
    v = meta["versions"]
    return (f"{summary_line(meta)}; load average (1/5/15 min) {la0} at the start, "
            f"{la1} at the end; BLAS threads {meta['blas_threads'] or 'unlimited'}; "
            f"mskqp {v['mskqp']} (default solver `{meta['default_solver']}`), numpy {v['numpy']}, "
            f"scipy {v['scipy']}" + (f", OpenSim {v['opensim']}" if "opensim" in v else "")
            + f"; {meta['repeat']} repeats")


def blas_limits(threads: int | None):
    """A context limiting BLAS/OpenMP threads to ``threads`` (threadpoolctl); None: no limit."""
    if threads is None:
        return nullcontext()
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=threads)
