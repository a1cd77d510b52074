"""The robustness options of ``mskqp run`` (reserves, fallback chain, time limit) and
the lines that report what they did."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from ..backends.base import known_backends
from ..errors import MskqpError
from ..problem.reserves import NEGLIGIBLE_SHARE
from ..pipeline.result import Result


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--reserves", metavar="TAU_OPT",
                   help="add one reserve moment τ per muscle-driven angle, of optimal force "
                        "TAU_OPT (N·m) as an OpenSim reserve actuator: penalised by "
                        "(τ/TAU_OPT)², so that a reserve of TAU_OPT costs as much as one "
                        "muscle at full isometric force (smaller: dearer reserves; OpenSim's "
                        "usual is 1)")
    p.add_argument("--fallback", metavar="SOLVERS",
                   help="comma-separated backend[/path][:profile] list, tried in order on "
                        "a frame the solver fails")
    p.add_argument("--time-limit", metavar="SECONDS",
                   help="wall time allowed per backend call; slower answers are rejected")


def _positive(option: str, text: str | None) -> float | None:
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise MskqpError(f"{option} needs a positive number, got '{text}'")
    return value


def options(args: argparse.Namespace) -> dict[str, Any]:
    """Keyword arguments of :func:`mskqp.solve` from the parsed command line."""
    fallback = [s.strip() for s in (args.fallback or "").split(",") if s.strip()]
    return {"reserves": _positive("--reserves", args.reserves), "fallback": fallback,
            "time_limit": _positive("--time-limit", args.time_limit)}


def report(result: Result) -> None:
    """Infeasible frames, non-negligible reserves and fallbacks used, on stderr."""
    name = result.case.name
    if result.infeasible:
        first = result.infeasible[0]
        worst = max(result.infeasible, key=lambda d: d.missing)
        print(f"  INFEASIBLE {name}: {len(result.infeasible)} frame(s) need more moment than "
              f"the muscles can give; first frame {first.frame} (t = {first.t:.2f} s): "
              f"{'; '.join(map(str, first.shortfalls))}; largest at frame {worst.frame} "
              f"(t = {worst.t:.2f} s): {'; '.join(map(str, worst.shortfalls))}; add reserve "
              "moments with --reserves TAU_OPT (their optimal force, N·m; e.g. 1)",
              file=sys.stderr)
    tau_opt = result.reserve_optimal_force
    for coordinate, f in result.reserve_flags().items():
        if not f["non_negligible"]:
            continue
        head = (f"  RESERVE {name}: {coordinate} supplies up to {f['max_abs_Nm']:.4g} N·m, above "
                f"{NEGLIGIBLE_SHARE:.0%} of the {f['peak_required_Nm']:.4g} N·m the motion needs, "
                f"in {f['frames_above']} frame(s)")
        short = f["frames_above_infeasible_without"]
        if short:
            why = (f"; in {short} of them the muscles alone cannot produce the motion (without "
                   "reserves those frames are infeasible)")
        else:
            why = (", although the muscles alone can produce the motion in every frame: the "
                   f"optimum shares the moment with reserves of optimal force {tau_opt:g} N·m, "
                   "which are cheap next to these muscles; a smaller --reserves makes them "
                   "dearer (the share falls about as its square)")
        print(f"{head}{why} (see reserves.txt)", file=sys.stderr)
    advice = hint(result)
    if advice:
        print(f"  hint {name}: {advice}", file=sys.stderr)
    rescued = [m for m in result.metrics if m.rejected and m.check.ok]
    if rescued:
        by = {}
        for m in rescued:
            by[m.solver] = by.get(m.solver, 0) + 1
        print(f"  fallback {name}: {len(rescued)} frame(s) solved after an earlier backend "
              f"failed: " + ", ".join(f"{n} by {s}" for s, n in sorted(by.items())),
              file=sys.stderr)


def hint(result: Result) -> str | None:
    """What helps with frames that failed certification although the muscles can produce
    them (the infeasible ones have their own line): the exact solve as a fallback, the
    backend's tightest profile, or the exact solve itself."""
    infeasible = {d.frame for d in result.infeasible}
    failed = [f for f in result.failures if f.frame not in infeasible]
    if not failed:
        return None
    spec, reduced = result.spec, result.form == "reduced"
    chain = (spec.backend, *(label.split("/")[0].split(":")[0] for label in result.fallback))
    helps = []
    if reduced and "exact" not in chain:
        helps.append("--fallback exact (re-solves only those frames with mskqp's exact solve)")
    info = known_backends().get(spec.backend)
    profiles = info.profiles if info else {}
    tightest = min(profiles.values(), key=lambda p: p.tolerance, default=None)
    if tightest and spec.profile in profiles \
            and tightest.tolerance < profiles[spec.profile].tolerance:
        path = "" if spec.path == "qpsolvers" else f"/{spec.path}"
        helps.append(f"its tightest profile (--solver {spec.backend}{path}:{tightest.name})")
    if reduced and spec.backend != "exact":
        helps.append("--solver exact (the default)")
    if not reduced and "proxqp" not in chain:
        helps.append("--fallback proxqp:tight (a full-form backend)")
    if not helps:
        return None
    return (f"{len(failed)} frame(s) failed the checks of the backends' answers; "
            "what may help: " + ", or ".join(helps))
