"""Solve and judge: one run is a case's 201 frames through one solver, path, profile, form
and objective.

Kinematics, muscle states and every frame's QP are computed once per case and
form, before any timing. Each pass hands the whole batch to a fresh solver, as
:func:`mskqp.solve` does (so warm starts run as they would in one analysis); the time
of a frame is that of its backend call, the solver's data handling included (a
batched call's time shared evenly), the median over ``repeat`` passes. Every frame of
the first pass is judged by :func:`~mskqp.pipeline.certify.certify` with every check at
the profile's tolerance; a frame succeeds only if the solver claims success *and* every
check passes, so a solver that claims success wrongly is counted as such. An objective
that is not quadratic runs as :func:`mskqp.solve` runs it, a sequence of QPs through the
solver (:mod:`mskqp.pipeline.sequence`); a backend runs only the objectives it can take
(rows G x ≤ h on one of its ``inequalities`` paths).
"""

from __future__ import annotations


from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from ..backends import available_backends, backend_paths, known_backends, make_solver, parse_spec
from ..errors import MskqpError
from ..pipeline.cases import shipped_cases
from ..problem.static_optimization import FORMS
from ..backends.base import Answers
from ..pipeline.certify import Tolerances, certify
from ..qp.bound import error_bound
from ..qp.exact import exact_solve
from ..model.objective import parse_objective
from ..pipeline.prepare import prepare
from ..pipeline.sequence import SequenceSolver
from ..problem.objectives import adds_inequalities
from . import machine
from .store import Store, row_key

REFERENCES = ("cvxpy",)  # backends that are references, not contenders: run when named


def case_label(case: str) -> str:
    """A case's name in the results: the shipped name, or a case file's stem."""
    return Path(case).stem if case.endswith(".toml") else case


@dataclass(frozen=True)
class Config:
    case: str  # shipped case name or case file
    solver: str  # backend name
    path: str
    profile: str
    form: str
    objective: str = "stress"

    @property
    def fields(self) -> dict[str, str]:
        """The row fields that identify this run."""
        return {**vars(self), "case": case_label(self.case)}

    @property
    def key(self) -> str:
        return row_key(self.fields)

    @property
    def spec(self) -> str:
        return f"{self.solver}/{self.path}:{self.profile}"


def default_solvers() -> list[str]:
    return [b for b in available_backends() if b not in REFERENCES]


def expand(cases: Iterable[str] | None = None, solvers: Iterable[str] | None = None,
           profiles: Iterable[str] | None = None,
           forms: Iterable[str] | None = None,
           objectives: Iterable[str] | None = None) -> list[Config]:
    """Every run of the comparison, ordered case, form, objective, solver, path, profile.

    ``solvers``: backend names (every path it has here) or ``backend/path``;
    default every installed backend but the references. ``profiles``: default
    every profile of each backend. ``objectives``: names (default ``stress``); a run is
    made only where the backend's path takes the objective's inequality rows, if any.
    """
    cases = list(cases or shipped_cases())
    forms = list(forms or FORMS)
    for form in forms:
        if form not in FORMS:
            raise MskqpError(f"unknown form '{form}'; forms: {', '.join(FORMS)}")
    names = []
    for objective in objectives or ["stress"]:
        try:
            names.append(parse_objective(objective).name)
        except ValueError as exc:
            raise MskqpError(str(exc)) from None
    runs = []
    for item in solvers or default_solvers():
        name, _, path = item.partition("/")
        spec = parse_spec(item)  # a clear error for an unknown or missing backend or path
        paths = [path] if path else backend_paths(spec.backend)
        for p in profiles or known_backends()[name].profiles:
            for one in paths:
                parse_spec(f"{name}/{one}:{p}")
                runs.append((name, one, p))
    return [Config(case, name, path, profile, form, objective)
            for case in cases for form in forms for objective in names
            for name, path, profile in runs
            if form in known_backends()[name].forms
            and (path in known_backends()[name].inequalities or not adds_inequalities(objective))]


class CaseData:
    """A case's frames in one form and objective, built once: the batch of QPs the
    backends get."""

    def __init__(self, case: str, form: str, objective: str = "stress"):
        self.form = form
        self.so = prepare(case, form=form, objective=objective)
        self.batch = self.so.batch(form)

    @cached_property
    def reference(self) -> dict[str, Any]:
        """The accuracy of the reference optimum (exact active set, enumerated) over every
        frame: the a-posteriori bound of its distance to the true optimum."""
        reduced = self.so.batch("reduced")
        F, n, me = reduced.frames, reduced.n, reduced.A.shape[1]
        x, mu, z = np.full((F, n), np.nan), np.full((F, me), np.nan), np.full((F, n), np.nan)
        for k in range(F):
            ref = exact_solve(reduced.frame(k))
            if ref.found:
                x[k], mu[k], z[k] = ref.x, ref.y, ref.z_box
        bounds = error_bound(reduced, x, mu, z)
        return {"frames": F, "max_error_bound": float(bounds.max()),
                "median_error_bound": float(np.median(bounds))}


def sequence(config: Config, data: CaseData) -> tuple[Answers, int]:
    """One pass through every frame with a fresh solver, as :func:`mskqp.solve` runs it: the
    answers (with each frame's time) and the number of solver setups."""
    solver = make_solver(config.spec)
    driver = solver if data.so.objective.quadratic else SequenceSolver(solver, data.so)
    answers = driver.solve_batch(data.batch, np.arange(data.batch.frames))
    # a native path counts its setups; a batch is set up once, the qpsolvers path every frame
    if solver.setups is not None:
        return answers, solver.setups
    return answers, 1 if known_backends()[config.solver].batch else data.batch.frames


def run_config(config: Config, data: CaseData,
               repeat: int = 1) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Solve and judge one run: its results row and its frame rows."""
    tolerance = known_backends()[config.solver].profiles[config.profile].tolerance
    tol = Tolerances.uniform(tolerance)
    answers, setups = sequence(config, data)
    times = [answers.seconds] + [sequence(config, data)[0].seconds for _ in range(repeat - 1)]
    solve_us = np.median(np.array(times), axis=0) * 1e6
    so = data.so
    checks = certify(so, config.form, answers, tol)
    frames = []
    for k in range(data.batch.frames):
        c = checks.frame(k)
        frames.append({
            "frame": k, "t": float(so.motion.t[k]), "status": answers.status[k],
            "found": bool(answers.found[k]), "iterations": int(answers.iterations[k]),
            "solve_us": float(solve_us[k]),
            "eom_residual": c.eom_residual, "primal_residual": c.primal_residual,
            "dual_residual": c.dual_residual, "duality_gap": c.duality_gap,
            "bound_violation": c.bound_violation, "lambda_star_max": c.lambda_star_max,
            "activation_error": c.activation_error, "success": c.ok,
            "failures": "; ".join(c.failures) or "-",
        })
    return summarize(config, tolerance, frames, solve_us, setups, repeat), frames


def _max(values: list[float]) -> float:
    arr = np.array(values, dtype=float)
    return float(np.nanmax(arr)) if np.any(~np.isnan(arr)) else float("nan")


def summarize(config: Config, tolerance: float, frames: list[dict[str, Any]],
              solve_us: np.ndarray, setups: int, repeat: int) -> dict[str, Any]:
    success = np.array([f["success"] for f in frames])
    found = np.array([f["found"] for f in frames])
    iterations = [f["iterations"] for f in frames if f["iterations"] >= 0]
    return {
        **config.fields, "tolerance": tolerance, "frames": len(frames),
        "success_rate": float(success.mean()),
        "claimed_but_failed": int(np.sum(found & ~success)),
        "failed_frames": int(np.sum(~success)),
        "max_activation_error": _max([f["activation_error"] for f in frames]),
        "max_primal_residual": _max([f["primal_residual"] for f in frames]),
        "max_dual_residual": _max([f["dual_residual"] for f in frames]),
        "max_duality_gap": _max([f["duality_gap"] for f in frames]),
        "median_solve_us": float(np.median(solve_us)),
        "p95_solve_us": float(np.percentile(solve_us, 95)),
        "total_s": float(np.sum(solve_us) * 1e-6),
        "median_iterations": float(np.median(iterations)) if iterations else -1.0,
        "setups": setups, "repeat": repeat,
    }


def run_bench(out: str, configs: list[Config], repeat: int = 1,
              progress: Callable[[Config], None] | None = None,
              command: str = "") -> Store:
    """Run every config not yet in ``out/results.csv``; finished rows are kept."""
    if repeat < 1:
        raise MskqpError(f"--repeat must be at least 1, got {repeat}")
    store = Store(out)
    store.create()
    store.add_session({**machine.describe(), "command": command})
    done = store.done()
    references = store.references()
    data: dict[tuple[str, str], CaseData] = {}
    for config in configs:
        if config.key in done:
            if progress:
                progress(config)
            continue
        case_form = (config.case, config.form, config.objective)
        if case_form not in data:
            data.clear()  # configs come ordered by case, form, objective: keep one in memory
            data[case_form] = CaseData(*case_form)
            label = case_label(config.case)
            if label not in references and config.objective == "stress":
                references[label] = {**data[case_form].reference, "case": label}
                store.add_reference(references[label])
        row, frames = run_config(config, data[case_form], repeat)
        store.add(row, frames)
        if progress:
            progress(config)
    return store
