"""Where a comparison was measured: the machine and the versions of every package."""

from __future__ import annotations

import json
import os
import platform
from contextlib import nullcontext
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from ..io.version import __version__
from ..pipeline.solve import DEFAULT_SOLVER
from ..backends import known_backends
from ..backends.base import distribution_version
from ..errors import MskqpError
from ..io.files import atomic_write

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
    out = {"mskqp": __version__, **{name: distribution_version(name) for name in BASE_PACKAGES}}
    out.update({i.distribution: i.version() for i in known_backends().values()})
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


def timed_run(command: str, repeat: int, threads: int | None, **extra: Any) -> dict[str, Any]:
    """The meta.json of a timed run (bench peers, scaling) as it starts: :func:`describe`
    and what :func:`run_line` reads; :func:`write_meta` adds the load at the end."""
    return {**describe(), "command": command, "repeat": repeat, "blas_threads": threads,
            "default_solver": DEFAULT_SOLVER, **extra,
            "load_average_start": list(os.getloadavg())}


def write_meta(out: Path, meta: dict[str, Any]) -> None:
    """``out/meta.json`` of a finished timed run, with the load average at its end."""
    meta["load_average_end"] = list(os.getloadavg())
    atomic_write(out / "meta.json", json.dumps(meta, indent=2) + "\n")


def read_meta(out: Path, data: str, command: str) -> dict[str, Any]:
    """The meta.json of a folder whose data file ``data`` a timed run ``command`` wrote."""
    if not (out / data).exists():
        raise MskqpError(f"{out}: no {data} (not a folder written by mskqp bench {command})")
    return json.loads((out / "meta.json").read_text(encoding="utf-8"))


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
