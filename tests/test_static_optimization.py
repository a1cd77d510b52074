"""The per-frame QP: forms agree, the default solver is exact, certification bites,
and the benchmark's expected behaviours show in the numbers."""

from __future__ import annotations

import numpy as np
import pytest

import mskqp
from mskqp.backends.base import Answers
from mskqp.pipeline.certify import Tolerances, certify
from mskqp.qp.exact import exact_solve
from mskqp.qp.problem import QPSolution
from support import CASES, solved, weak


@pytest.mark.parametrize("name", CASES)
def test_every_frame_certifies_with_the_default_solver(name):
    r = solved(name)
    assert r.ok, r.failures[:3]
    assert r.a.shape == (201, len(r.mtu_names))
    assert r.max_metric("eom_residual") < 1e-8
    assert np.nanmax(np.abs(r.lambda_star)) < 1e-9


@pytest.mark.parametrize("name", CASES)
def test_full_and_reduced_forms_agree(name):
    full, reduced = solved(name, "full"), solved(name, "reduced")
    assert reduced.ok
    assert np.max(np.abs(full.a - reduced.a)) <= 1e-7


@pytest.mark.parametrize("name", CASES)
def test_default_solver_matches_an_exhaustive_active_set_solution(name):
    # Reference without any guess: every active set is tried, KKT decides.
    r = solved(name)
    so = r.problem
    for k in range(0, so.frames, 4):
        ref = exact_solve(so.batch('reduced').frame(k))
        assert ref.found
        assert np.max(np.abs(r.a[k] - ref.x)) <= 1e-9


def test_activations_are_within_bounds_and_stress_is_minimal():
    r = solved("case3")
    assert np.all(r.a >= -1e-9) and np.all(r.a <= 1 + 1e-9)
    so = r.problem
    k = 40
    qp = so.batch('reduced').frame(k)
    a = r.a[k]
    cost = lambda x: 0.5 * x @ qp.P @ x + qp.q @ x  # noqa: E731
    # any feasible move along the equality null space raises the objective
    null = np.linalg.svd(qp.A)[2][qp.A.shape[0]:]
    for d in null:
        for step in (1e-4, -1e-4):
            x = a + step * d
            if np.all(x >= 0):
                assert cost(x) > cost(a)


def _answer(so, k: int, sol) -> Answers:
    """Frame k's answer ``sol`` to the problem's own form, as a backend hands it over."""
    batch = so.batch()
    answers = Answers.empty(batch, [k])
    answers.record(k, batch.frame(k), sol, 0.0)
    return answers


def test_certification_rejects_a_wrong_answer_that_claims_success():
    so, k = mskqp.prepare("case1", form="full"), 50
    qp = so.batch().frame(k)
    ref = exact_solve(so.batch("reduced").frame(k))
    sol = mskqp.backends.make_solver("proxqp:tight").solve(qp)
    ok = certify(so, "full", _answer(so, k, sol), Tolerances()).frame(k)
    assert ok.ok and ok.activation_error < 1e-9
    assert np.max(np.abs(ok.optimum - ref.x)) <= 1e-14  # the verified optimum is reported
    x = sol.x.copy()
    x[0] += 1e-6  # a small error in one activation, status still "solved"
    bad = certify(so, "full", _answer(so, k, QPSolution(x, sol.y, sol.z_box, True, "solved")),
                  Tolerances()).frame(k)
    assert not bad.ok
    failed = {f.split(":")[0] for f in bad.failures}
    assert {"eom", "activation"} <= failed
    assert bad.activation_error == pytest.approx(1e-6, rel=1e-6)


def test_an_infeasible_frame_is_reported_failed_not_written_as_good():
    # Muscles 100 times weaker cannot hold the motion: no activation in [0, 1] balances it.
    r = weak(form="reduced")
    assert not r.ok and len(r.failures) > 100
    bad = [f.frame for f in r.failures]
    assert np.all(np.isnan(r.a[bad])) and np.all(np.isnan(r.F_mt[bad]))


def test_case3_recruits_both_muscles_of_each_pair():
    r = solved("case3")
    a = dict(zip(r.mtu_names, r.a.T))
    flexing = (a["F_Med"] > 1e-3) | (a["F_Lat"] > 1e-3)
    extending = (a["E_Med"] > 1e-3) | (a["E_Lat"] > 1e-3)
    assert flexing.sum() > 50 and extending.sum() > 50
    assert np.all((a["F_Med"] > 1e-3)[flexing] & (a["F_Lat"] > 1e-3)[flexing])
    assert np.all((a["E_Med"] > 1e-3)[extending] & (a["E_Lat"] > 1e-3)[extending])


def test_case4_antagonists_coactivate_to_cancel_the_frontal_moment():
    r3, r4 = solved("case3"), solved("case4")
    a3, a4 = dict(zip(r3.mtu_names, r3.a.T)), dict(zip(r4.mtu_names, r4.a.T))
    extending = (r4.t > 1.05) & (r4.t < 1.95)
    # In case 4 the medial flexor works with the extensors; in case 3 it rests.
    assert np.all(a4["F_Med"][extending] > 1e-3)
    assert np.all(a4["E_Lat"][extending] > 1e-3)
    assert np.all(a3["F_Med"][extending] < 1e-6)
    # ... which costs extra stress: the objective is higher in case 4
    obj3 = np.array([m.objective for m in r3.metrics])
    obj4 = np.array([m.objective for m in r4.metrics])
    assert np.all(obj4[extending] > obj3[extending])


def test_case5_biarticular_extensor_carries_the_largest_extensor_peak():
    peaks = solved("case5").peak_activation()
    assert peaks["E12"] > peaks["E1"] and peaks["E12"] > peaks["E2"]
    assert peaks["E12"] == max(peaks.values())
