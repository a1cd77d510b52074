"""Solver faults never give a silent bad frame: each is caught, the frame goes to the next
backend of the chain, and a frame no backend solves is reported failed.

The fault simulator below is the one mock of the suite: it wraps the real ProxQP
backend and, by frame, raises, returns NaN, returns a wrong answer that claims
success, returns a vector of the wrong size, or answers too slowly."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

import mskqp
from mskqp.backends import FrameLoop, known_backends, make_solver
from mskqp.backends.exact import ExactSolver
from mskqp.cli import main
from mskqp.qp.problem import QP, QPSolution
from support import solved

FAULTS = ("ok", "raise", "nan", "wrong", "shape")
SLOW = {7, 107}  # frames answered after SLEEP s, over the LIMIT
SLEEP, LIMIT = 0.6, 0.25


def fault_of(k: int) -> str:
    return "slow" if k in SLOW else FAULTS[k % len(FAULTS)]


class FaultySolver(FrameLoop):
    """A FrameSolver that simulates a faulty backend on a schedule of frames."""

    backend, path, profile, tolerance = "faulty", "simulated", "tight", 1e-12

    def __init__(self, schedule=fault_of):
        self.real = make_solver("proxqp:tight")
        self.options = {}
        self.schedule, self.calls = schedule, 0

    def solve(self, qp: QP, x0: np.ndarray | None = None) -> QPSolution:
        fault = self.schedule(self.calls)  # one call per frame: the call count is the frame
        self.calls += 1
        if fault == "raise":
            raise RuntimeError("simulated crash\n(in the backend)")
        sol = self.real.solve(qp, x0)
        if fault == "nan":
            return QPSolution(np.full(qp.n, np.nan), sol.y, sol.z_box, True, "solved")
        if fault == "wrong":  # a plausible answer that claims success
            x = sol.x.copy()
            x[0] = min(1.0, x[0] + 1e-4)
            return QPSolution(x, sol.y, sol.z_box, True, "solved", sol.iterations)
        if fault == "shape":
            return QPSolution(sol.x[:3], sol.y, sol.z_box, True, "solved")
        if fault == "slow":
            time.sleep(SLEEP)
        return sol


REASONS = {
    "raise": "raised RuntimeError: simulated crash (in the backend)",
    "nan": "finite: the solver returned no finite solution",
    "wrong": "eom: ",
    "shape": "shape: x has shape (3,), expected",
    "slow": "time limit: ",
}


def test_every_faulty_frame_is_caught_and_solved_by_the_fallback():
    r = mskqp.solve("case1", solver=FaultySolver(), fallback=["proxqp:tight"], time_limit=LIMIT,
                    form="full")
    assert r.ok, r.failures[:3]
    faults = [fault_of(k) for k in range(201)]
    bad = sum(f != "ok" for f in faults)
    assert r.frames_by_solver() == {"faulty/simulated:tight": 201 - bad,
                                    "proxqp/qpsolvers:tight": bad}
    for m, fault in zip(r.metrics, faults):
        if fault == "ok":
            assert m.solver == "faulty/simulated:tight" and not m.rejected
            continue
        assert m.solver == "proxqp/qpsolvers:tight"
        (attempt,) = m.rejected
        assert attempt.solver == "faulty/simulated:tight"
        assert REASONS[fault] in attempt.reason, (m.frame, attempt.reason)
        if fault == "wrong":
            assert "activation: " in attempt.reason and "1e-09" in attempt.reason
        if fault == "slow":
            assert attempt.seconds >= SLEEP
    # the answer is the one a healthy backend gives, frame by frame
    assert np.max(np.abs(r.a - solved("case1", "full").a)) < 1e-12


def test_a_frame_no_backend_solves_is_failed_with_every_reason(tmp_path):
    always = lambda fault: FaultySolver(lambda k: fault)  # noqa: E731
    r = mskqp.solve("case1", solver=always("raise"), fallback=[always("nan"), always("wrong")],
                    form="full")
    assert not r.ok and len(r.failures) == 201
    assert np.isnan(r.a).all() and np.isnan(r.F_mt).all() and np.isnan(r.multipliers).all()
    m = r.metrics[10]
    assert [a.solver for a in m.rejected] == ["faulty/simulated:tight"] * 2
    assert REASONS["raise"] in m.rejected[0].reason and REASONS["nan"] in m.rejected[1].reason
    assert any(f.startswith("activation: ") for f in m.check.failures)
    folder = mskqp.write_report(r, tmp_path)
    rows = [ln.split("\t") for ln in (folder / "optimization.txt").read_text().splitlines()
            if not ln.startswith("#")]
    assert all(row[-2] == "FAILED" and "simulated crash" in row[-3] for row in rows)
    mtu = np.loadtxt(folder / "F.txt", comments="#")
    assert np.isnan(mtu[:, 1:4]).all()  # a, F_MT, F_CE: never a plausible number
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["certified_frames"] == 0 and summary["peak_activation"]["F"] is None


def test_the_last_backend_raising_still_gives_a_failed_frame():
    r = mskqp.solve("case1", solver=FaultySolver(lambda k: "raise"))
    assert not r.ok and len(r.failures) == 201
    assert r.failures[0].checks == (REASONS["raise"],)


def test_cli_fallback_rescues_frames_a_loose_solver_gets_wrong(tmp_path, capsys):
    # OSQP at its own 1e-3 defaults claims success on answers that fail certification:
    # a real backend reporting success wrongly.
    assert main(["run", "case1", "--solver", "osqp", "--fallback", "proxqp:tight",
                 "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    rows = [ln.split("\t") for ln in (tmp_path / "case1" / "optimization.txt").read_text()
            .splitlines() if not ln.startswith("#")]
    rescued = [row for row in rows if row[2] == "proxqp/qpsolvers:tight"]
    assert rescued and all(row[-3].startswith("osqp/qpsolvers:default: ") for row in rescued)
    assert all(row[-3] == "-" for row in rows if row[2] == "osqp/qpsolvers:default")
    assert f"fallback case1: {len(rescued)} frame(s) solved after an earlier backend failed" in err
    summary = json.loads((tmp_path / "case1" / "summary.json").read_text())
    assert summary["solver"]["frames_by_solver"]["proxqp/qpsolvers:tight"] == len(rescued)
    assert summary["solver"]["fallback"] == ["proxqp/qpsolvers:tight"]


def test_time_limit_is_handed_to_solvers_that_have_one():
    from mskqp.pipeline.chain import SolverChain

    chain = SolverChain.of("osqp:high", ["clarabel:high", "proxqp:high"], time_limit=2.0)
    assert [s.options.get("time_limit") for s in chain.solvers] == [2.0, 2.0, None]
    with pytest.raises(mskqp.MskqpError, match="time limit must be a positive number"):
        SolverChain.of("osqp:high", time_limit=0.0)


class Recorder(FrameLoop):
    """The real ProxQP backend, recording the warm start each frame is handed."""

    backend, path, profile, tolerance = "recorder", "simulated", "tight", 1e-12

    def __init__(self):
        self.real = make_solver("proxqp:tight")
        self.options, self.starts = {}, {}

    def solve_batch(self, batch, frames, warm=None):
        self.frames = list(frames)
        return super().solve_batch(batch, frames, warm)

    def solve(self, qp, x0=None):
        self.starts[len(self.starts)] = None if x0 is None else x0.copy()
        return self.real.solve(qp, x0)


class ExactWithFaults(ExactSolver):
    """The exact batch with simulated faults: every seventh frame unconverged, or, with
    ``slow``, every frame's share of the call taking that many seconds."""

    def __init__(self, slow: float = 0.0):
        super().__init__(known_backends()["exact"], known_backends()["exact"].profiles["default"])
        self.slow = slow

    def solve_batch(self, batch, frames, warm=None):
        answers = super().solve_batch(batch, frames, warm)
        if self.slow:
            answers.seconds[answers.frames] = self.slow
            return answers
        for k in answers.frames[answers.frames % 7 == 3]:
            answers.x[k], answers.found[k], answers.status[k] = np.nan, False, "not found"
        return answers


def test_the_exact_batch_hands_its_failures_to_the_fallback_with_warm_starts():
    # the frames the batch fails go to the fallback together, and each starts from the
    # accepted answer of the frame before it
    fallback = Recorder()
    r = mskqp.solve("case5", solver=ExactWithFaults(), fallback=[fallback])
    assert r.ok, r.failures[:3]
    retried = fallback.frames
    assert retried == [k for k in range(201) if k % 7 == 3]
    assert r.frames_by_solver() == {"exact/native:default": 201 - len(retried),
                                    "recorder/simulated:tight": len(retried)}
    for i, k in enumerate(retried):
        reason = r.metrics[k].rejected[0]
        assert reason.solver == "exact/native:default"
        assert reason.reason.startswith("finite: the solver returned no finite solution")
        assert np.array_equal(fallback.starts[i], r.run.x[k - 1])  # its accepted neighbour
    # the polished answers of the retried frames are the exact optimum as well
    assert np.max(np.abs(r.a - solved("case5").a)) <= 1e-12


def test_a_batch_over_the_time_limit_fails_every_frame_and_the_fallback_takes_them():
    # the batch's time is shared by its frames: 1 s a frame is over a 0.5 s limit that
    # ProxQP's frames (about a millisecond each) keep, even on a loaded machine
    r = mskqp.solve("case1", solver=ExactWithFaults(slow=1.0), fallback=["proxqp:tight"],
                    time_limit=0.5)
    assert r.ok
    assert r.frames_by_solver() == {"proxqp/qpsolvers:tight": 201}
    for m in r.metrics:
        assert m.rejected[0].solver == "exact/native:default"
        assert "time limit: " in m.rejected[0].reason
    alone = mskqp.solve("case1", solver=ExactWithFaults(slow=1.0), time_limit=0.5)
    assert not alone.ok and len(alone.failures) == 201
    assert all(f.checks[-1].startswith("time limit: ") for f in alone.failures)
