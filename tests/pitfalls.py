"""The QP-solver pitfalls mskqp works around, each a named check of the solver's own
behaviour, with the package versions it was measured with.

mskqp's tests of its workarounds (test_solver_pitfalls.py, test_backends.py) hold whatever
a solver does; a check here says whether the solver still does what a workaround is for.
A new release may fix a pitfall; that is news, not a broken build, so each verdict names
the pitfall and the versions:

- ``holds``: the pitfall shows with the installed versions;
- ``no longer holds``: it does not show with versions other than the measured ones (or its
  check no longer runs against the new API): update the workaround, its documentation and
  the versions here and in constraints.txt;
- ``not installed``: a package it concerns is missing (an optional extra).

``pytest -m pitfall`` runs them as tests: with the measured versions installed (CI installs
constraints.txt) a pitfall that does not show fails the test; with other versions it is an
expected failure whose reason names the pitfall and the versions. ``python
tests/pitfalls.py`` prints every verdict as a table (the drift check against new releases).
"""

from __future__ import annotations

import importlib.metadata
import sys
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import numpy as np

# the versions every pitfall was measured with (Python 3.11, wheels from PyPI)
MEASURED = {
    "qpsolvers": "4.13.0", "osqp": "1.1.3", "clarabel": "0.11.1", "proxsuite": "0.8.0",
    "daqp": "0.11.0", "piqp": "0.7.0", "quadprog": "0.1.14", "highspy": "1.16.0",
    "cvxpy": "1.9.3",
}
# the mskqp extra that installs a distribution (the others come with mskqp itself)
EXTRAS = {"daqp": "daqp", "piqp": "piqp", "quadprog": "quadprog", "highspy": "highs",
          "cvxpy": "cvxpy"}


@dataclass(frozen=True)
class Observation:
    holds: bool
    detail: str  # what the check saw, with its figures


@dataclass(frozen=True)
class Pitfall:
    name: str
    what: str  # the solver behaviour, one line
    packages: tuple[str, ...]  # the distributions whose behaviour it is
    check: Callable[[], Observation]


@dataclass(frozen=True)
class Verdict:
    pitfall: Pitfall
    status: str  # "holds", "no longer holds" or "not installed"
    detail: str
    installed: dict[str, str | None]  # distribution -> installed version (None: missing)

    @property
    def drift(self) -> dict[str, tuple[str, str]]:
        """Distributions installed in a version other than the measured one."""
        return {d: (MEASURED[d], v) for d, v in self.installed.items()
                if v is not None and v != MEASURED[d]}

    def message(self) -> str:
        p = self.pitfall
        if self.status == "not installed":
            missing = [d for d, v in self.installed.items() if v is None]
            hints = ", ".join(f"pip install 'mskqp[{EXTRAS[d]}]'" if d in EXTRAS
                              else f"pip install {d}" for d in missing)
            return f"{p.name}: {', '.join(missing)} not installed ({hints})"
        if self.status == "holds":
            return f"{p.name}: holds ({self.detail})"
        if self.drift:
            changed = ", ".join(f"{d} {new} (measured with {old})"
                                for d, (old, new) in self.drift.items())
            return (f"{p.name}: no longer holds with {changed}: {self.detail}; review the "
                    "workaround, then update the versions in tests/pitfalls.py and "
                    "constraints.txt")
        versions = ", ".join(f"{d} {v}" for d, v in self.installed.items())
        return (f"{p.name}: does not show with the versions it was measured with "
                f"({versions}): {self.detail}")


PITFALLS: list[Pitfall] = []


def pitfall(name: str, what: str, *packages: str):
    """Register the decorated check as the pitfall ``name`` of ``packages``."""
    def register(check: Callable[[], Observation]) -> Callable[[], Observation]:
        PITFALLS.append(Pitfall(name, what, packages, check))
        return check
    return register


def _version(distribution: str) -> str | None:
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return None


def judge(p: Pitfall) -> Verdict:
    """Run one pitfall's check against the installed packages."""
    installed = {d: _version(d) for d in p.packages}
    if any(v is None for v in installed.values()):
        return Verdict(p, "not installed", "", installed)
    drifted = any(v != MEASURED[d] for d, v in installed.items())
    try:
        seen = p.check()
    except Exception as exc:  # noqa: BLE001 - with new versions a changed API is drift too
        if not drifted:
            raise
        return Verdict(p, "no longer holds", f"its check raised {type(exc).__name__}: {exc}",
                       installed)
    return Verdict(p, "holds" if seen.holds else "no longer holds", seen.detail, installed)


# -- what the checks solve ----------------------------------------------------------------

@cache
def case_frames(case: str, form: str):
    """A case's QPs of every frame in one form, built once (mskqp's bench data)."""
    from mskqp.bench.runner import CaseData

    return CaseData(case, form)


def bench_run(case: str, solver: str, path: str, profile: str, form: str):
    """mskqp's bench judgement of one run: its row and its frames."""
    from mskqp.bench.runner import Config, run_config

    return run_config(Config(case, solver, path, profile, form), case_frames(case, form))


def _muscle_like_sequence(frames: int = 300, n: int = 30, m: int = 6):
    """Slowly varying QPs shaped as the force-sharing problem: diagonal P, 0 ≤ x ≤ 1, a few
    equalities, feasible by construction (seeded)."""
    from mskqp.qp.problem import QP

    rng = np.random.default_rng(0)
    p0, q0, A0, x0 = (rng.uniform(0.5, 2.0, n), rng.normal(size=n), rng.normal(size=(m, n)),
                      rng.uniform(0.0, 1.0, n))
    dp, dq, dA = rng.normal(size=n), rng.normal(size=n), rng.normal(size=(m, n))
    for k in range(frames):
        s = np.sin(2 * np.pi * k / frames)
        A = A0 + 0.2 * s * dA
        yield QP(np.diag(p0 * (1 + 0.3 * s * np.tanh(dp))), q0 + 0.5 * s * dq, A,
                 A @ (x0 + 0.2 * s), np.zeros(n), np.ones(n))


def _quiet(call: Callable):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return call()


# -- the pitfalls -------------------------------------------------------------------------

@pitfall("osqp-default-claims-success",
         "OSQP at its default eps 1e-3 reports 'solved' with activations outside [0, 1] "
         "or off the optimum", "osqp")
def _osqp_default() -> Observation:
    _, frames = bench_run("case1", "osqp", "native", "default", "full")
    wrong = [f for f in frames if f["found"] and not f["success"]]
    error = max((f["activation_error"] for f in wrong), default=0.0)
    outside = max((f["bound_violation"] for f in wrong), default=0.0)
    return Observation(error > 1e-4 and outside > 1e-9,
                       f"case1, full form: {len(wrong)} of {len(frames)} frames reported solved "
                       f"fail the checks, activations off by up to {error:.1e} and outside "
                       f"their bounds by up to {outside:.1e}")


@pitfall("osqp-warns-without-raise-error",
         "osqp 1.x warns on every solve() unless raise_error is given", "osqp")
def _osqp_warns() -> Observation:
    import osqp
    import scipy.sparse as sp

    one = sp.csc_matrix(np.eye(2))
    solver = osqp.OSQP()
    solver.setup(P=one, q=np.ones(2), A=one, l=np.zeros(2), u=np.ones(2), verbose=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        solver.solve()
        solver.solve()
    text = sorted({f"{w.category.__name__}: {w.message}" for w in caught})
    return Observation(len(caught) >= 2, f"{len(caught)} warnings in 2 solves: "
                       + ("; ".join(text) or "none"))


@pitfall("proxqp-warm-start-stale-answers",
         "ProxQP's WARM_START_WITH_PREVIOUS_RESULT returns 'solved' with x far off (stale "
         "duality gap); COLD_START_WITH_PREVIOUS_RESULT does not", "proxsuite")
def _proxqp_stale() -> Observation:
    from proxsuite import proxqp

    from mskqp.backends import make_solver
    from mskqp.backends.base import solve_one

    eps = 1e-6
    qps = list(_muscle_like_sequence())
    exact = make_solver("exact:tight")  # diagonal P, bounds, equalities: its kind of QP
    reference = [solve_one(exact, qp).x for qp in qps]

    def stale(mode) -> list[tuple[int, int, float]]:
        first = qps[0]
        qp_ = proxqp.dense.QP(first.n, first.A.shape[0], 0, True,
                              proxqp.dense.HessianType.Diagonal)
        qp_.settings.eps_abs, qp_.settings.eps_rel = eps, 0.0
        qp_.settings.initial_guess = mode
        qp_.init(first.P, first.q, first.A, first.b, None, None, None, first.lb, first.ub)
        out = []
        for k, qp in enumerate(qps):
            if k:
                qp_.update(qp.P, qp.q, qp.A, qp.b, None, None, None, qp.lb, qp.ub)
            qp_.solve()
            r = qp_.results
            error = float(np.max(np.abs(np.asarray(r.x) - reference[k])))
            if r.info.status == proxqp.QPSolverOutput.PROXQP_SOLVED and error > 100 * eps:
                out.append((k, int(r.info.iter), error))
        return out

    warm = stale(proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT)
    cold = stale(proxqp.InitialGuess.COLD_START_WITH_PREVIOUS_RESULT)
    worst = max((e for _, _, e in warm), default=0.0)
    return Observation(bool(warm) and not cold,
                       f"eps_abs {eps:g}, {len(qps)} frames: warm start 'solved' {len(warm)} "
                       f"frames off by more than 100·eps (worst {worst:.1e}, some after "
                       f"{min((i for _, i, _ in warm), default=0)} iteration(s)); cold start "
                       f"with the previous result: {len(cold)}")


@pitfall("clarabel-no-update-after-presolve",
         "Clarabel refuses data updates once presolve removed a row (any infinite bound)",
         "clarabel")
def _clarabel_presolve() -> Observation:
    import clarabel
    import scipy.sparse as sp

    s = clarabel.DefaultSettings()
    s.verbose = False
    eye = sp.csc_matrix(np.eye(2))
    cones = [clarabel.NonnegativeConeT(2)]
    finite = clarabel.DefaultSolver(eye, np.zeros(2), eye, np.array([1.0, 1.0]), cones, s)
    infinite = clarabel.DefaultSolver(eye, np.zeros(2), eye, np.array([1.0, np.inf]), cones, s)
    ok, refused = finite.is_data_update_allowed(), not infinite.is_data_update_allowed()
    return Observation(ok and refused, f"update allowed with finite rows: {ok}; with an "
                       f"infinite row: {not refused}")


@pitfall("clarabel-high-misses-activations",
         "Clarabel at 1e-9 passes the residual checks yet its activations miss the optimum "
         "by more than 1e-9 near weakly active bounds", "clarabel")
def _clarabel_high() -> Observation:
    _, frames = bench_run("case1", "clarabel", "native", "high", "full")
    caught = [f for f in frames if f["found"] and f["failures"].startswith("activation")
              and ";" not in f["failures"]
              and max(f["primal_residual"], f["dual_residual"], f["duality_gap"]) <= 1e-9]
    error = max((f["activation_error"] for f in caught), default=0.0)
    return Observation(error > 1e-8, f"case1, full form: {len(caught)} frames pass every "
                       f"residual check, activations off by up to {error:.1e}")


@pitfall("quadprog-refuses-singular-hessian",
         "quadprog refuses a positive semidefinite (singular) Hessian", "quadprog")
def _quadprog_singular() -> Observation:
    import quadprog

    try:
        x = quadprog.solve_qp(np.diag([2.0, 0.0]), np.zeros(2))[0]
    except ValueError as exc:
        return Observation("positive definite" in str(exc), f"raised ValueError: {exc}")
    return Observation(False, f"solved it: x = {x}")


@pitfall("daqp-solves-singular-full-form",
         "DAQP solves the full form (zero Hessian block on the multipliers) by its proximal "
         "regularisation", "daqp")
def _daqp_singular() -> Observation:
    row, frames = bench_run("case1", "daqp", "native", "high", "full")
    error = max(f["activation_error"] for f in frames)
    return Observation(row["success_rate"] == 1.0 and error <= 1e-11,
                       f"case1, full form: success rate {row['success_rate']:.3f}, activations "
                       f"off by up to {error:.1e}")


@pitfall("qpsolvers-initvals-primal-only",
         "qpsolvers' initvals is a primal-only warm start: OSQP kept between frames (primal "
         "and dual) needs fewer iterations", "qpsolvers", "osqp")
def _initvals() -> Observation:
    native, _ = bench_run("case1", "osqp", "native", "mid", "reduced")
    through, _ = bench_run("case1", "osqp", "qpsolvers", "mid", "reduced")
    a, b = native["median_iterations"], through["median_iterations"]
    return Observation(a < b, f"case1, reduced form, eps 1e-6: median iterations {a:g} native, "
                       f"{b:g} through qpsolvers")


def _ignores_unknown_option(solver: str) -> Observation:
    import qpsolvers

    from mskqp.qp.problem import QP

    qp = QP(P=np.diag([2.0, 2.0, 2.0]), q=np.array([-2.0, -6.0, -4.0]),
            A=np.array([[1.0, 1.0, 0.0]]), b=np.array([1.5]),
            lb=np.array([0.0, 0.0, -np.inf]), ub=np.array([5.0, 5.0, np.inf]))
    problem = qpsolvers.Problem(qp.P, qp.q, None, None, qp.A, qp.b, qp.lb, qp.ub)
    try:
        sol = _quiet(lambda: qpsolvers.solve_problem(problem, solver, eps_absolute=1e-9))
    except Exception as exc:  # noqa: BLE001 - refusing the typo is the fix
        return Observation(False, f"refused the unknown option: {type(exc).__name__}: {exc}")
    right = sol.found and np.allclose(sol.x, [0.0, 1.5, 2.0], atol=1e-6)
    return Observation(right, f"the unknown option eps_absolute was ignored; found {sol.found}, "
                       f"x = {sol.x}")


@pitfall("piqp-ignores-unknown-options",
         "PIQP through qpsolvers ignores an unknown option silently", "qpsolvers", "piqp")
def _piqp_unknown() -> Observation:
    return _ignores_unknown_option("piqp")


@pitfall("highs-ignores-unknown-options",
         "HiGHS through qpsolvers ignores an unknown option silently", "qpsolvers", "highspy")
def _highs_unknown() -> Observation:
    return _ignores_unknown_option("highs")


@pitfall("highs-tolerance-floor",
         "HiGHS refuses feasibility tolerances below 1e-10", "highspy")
def _highs_floor() -> Observation:
    import highspy

    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    name = "primal_feasibility_tolerance"
    status = {tol: h.setOptionValue(name, tol) == highspy.HighsStatus.kOk
              for tol in (1e-10, 1e-11, 1e-12)}
    return Observation(status == {1e-10: True, 1e-11: False, 1e-12: False},
                       f"{name} accepted: " + ", ".join(f"{t:g} {ok}"
                                                         for t, ok in status.items()))


@pitfall("qpsolvers-infeasible-does-not-raise",
         "qpsolvers does not raise on an infeasible problem: found is False, x may be garbage",
         "qpsolvers", "osqp", "proxsuite", "clarabel")
def _infeasible() -> Observation:
    import qpsolvers

    # x1 + x2 = 20 with 0 ≤ x ≤ 5: no feasible point
    problem = qpsolvers.Problem(np.eye(2), np.zeros(2), None, None, np.ones((1, 2)),
                                np.array([20.0]), np.zeros(2), np.full(2, 5.0))
    seen = {}
    for solver in ("osqp", "proxqp", "clarabel"):
        try:
            sol = _quiet(lambda: qpsolvers.solve_problem(problem, solver))
            seen[solver] = "found" if sol.found else f"not found, x = {np.round(sol.x, 3)}"
        except Exception as exc:  # noqa: BLE001 - raising is the change this watches for
            seen[solver] = f"raised {type(exc).__name__}"
    return Observation(all(v.startswith("not found") for v in seen.values()),
                       "; ".join(f"{k}: {v}" for k, v in seen.items()))


@pitfall("qpsolvers-highs-extra-pins-highspy",
         "qpsolvers[highs] pins highspy below 1.14 (mskqp's [highs] extra asks for highspy "
         "itself)", "qpsolvers")
def _highs_pin() -> Observation:
    from packaging.requirements import Requirement

    pins = [Requirement(r) for r in importlib.metadata.requires("qpsolvers") or []]
    highs = [str(r.specifier) for r in pins if r.name == "highspy"
             and r.marker is not None and r.marker.evaluate({"extra": "highs"})]
    return Observation(any("<1.14" in s for s in highs),
                       f"qpsolvers[highs] asks for highspy {' or '.join(highs) or 'nothing'}")


@pitfall("cvxpy-default-qp-solver-is-osqp",
         "cvxpy solves a QP with OSQP unless a solver is named (so a reference names its "
         "solver)", "cvxpy")
def _cvxpy_default() -> Observation:
    import cvxpy as cp

    x = cp.Variable(2)
    problem = cp.Problem(cp.Minimize(cp.sum_squares(x - 1)), [x >= 0, cp.sum(x) == 1])
    _quiet(problem.solve)
    name = problem.solver_stats.solver_name
    return Observation(name == "OSQP", f"cvxpy chose {name}")


# -- the drift table ----------------------------------------------------------------------

def table(verdicts: list[Verdict]) -> str:
    """The verdicts as a text table, then what each check saw."""
    rows = [("pitfall", "status", "versions (measured -> installed)")]
    for v in verdicts:
        versions = ", ".join(f"{d} {MEASURED[d]}" + (f" -> {got}" if got != MEASURED[d] else "")
                             if got else f"{d} missing" for d, got in v.installed.items())
        rows.append((v.pitfall.name, v.status, versions))
    width = [max(len(r[i]) for r in rows) for i in range(2)]
    lines = [f"{r[0]:<{width[0]}}  {r[1]:<{width[1]}}  {r[2]}" for r in rows]
    lines += [""] + [f"{v.pitfall.name}: {v.pitfall.what}.\n    {v.detail or '-'}"
                     for v in verdicts]
    return "\n".join(lines)


def main() -> int:
    verdicts = [judge(p) for p in PITFALLS]
    print(table(verdicts))
    gone = [v.pitfall.name for v in verdicts if v.status == "no longer holds"]
    print(f"\n{len(verdicts)} pitfalls: {len(verdicts) - len(gone)} hold or are not installed"
          + (f"; no longer holding: {', '.join(gone)}" if gone else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
