"""mskqp bench peers: the classical NLP baseline reaches mskqp's certified optimum within
what its tolerance allows, and the runner writes its data and report (OpenSim included,
as it is part of [test]). Pass/fail only: no timing is asserted."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mskqp import Tolerances, kernels, solve
from mskqp.cli import main
from mskqp.bench import nlp, peers
from mskqp.bench.files import read_peers
from mskqp.bench.peers_report import README_END, README_START, summary, write_peers_report
from support import solved


def _frames(name: str, count: int):
    so = solved(name).problem
    return so, nlp.nlp_frames(so)[:count], solved(name).a[:count]


@pytest.mark.parametrize("name", ["case3", "case4", "case5"])
def test_slsqp_reaches_the_certified_optimum(name):
    # SLSQP stops when f is within its precision goal ftol = 1e-6 of the optimum; the
    # objective is strongly convex in a with modulus μ, so |a − a*| ≤ √(2·ftol/μ) (nlp.py).
    # Both the premise (f − f* ≤ ftol) and the conclusion are checked, frame by frame.
    so, frames, a_opt = _frames(name, 25)
    run = nlp.solve_sequence(frames, so.nm, so.star, name)
    acc = nlp.accuracy(frames, run, a_opt)
    assert np.all(acc.objective_excess <= nlp.FTOL)
    assert np.all(acc.activation_error <= acc.bound)
    assert acc.beyond_bound.size == 0
    assert np.all(acc.bound <= 5e-5)  # the bound is informative: stresses in N/cm²
    assert np.all(acc.eom_residual <= nlp.FTOL)  # SLSQP's constraint tolerance
    lam_star = run.x[:, so.nm + so.star]
    assert np.all(np.abs(lam_star) <= 1e-15)


def test_nlp_objective_is_the_stress_objective_and_its_gradient_is_exact():
    r = solved("case5")
    so, frames, a_opt = _frames("case5", 3)
    F0 = np.array([100.0] * 5)  # N, every MTU of case 5 (benchmark description, Table 5)
    sigma = 0.6e6  # Pa, case 5's specific tension: PCSA = F0/σ
    for k, fr in enumerate(frames):
        # Σ (F_M/PCSA)² by hand, F_M = F_CE + F_PE: mskqp reports it in Pa², the NLP states
        # it in (N/cm²)², 1 N/cm² = 1e4 Pa
        stress = (r.F_ce[k] + r.F_pe[k]) * sigma / F0
        assert r.metrics[k].objective == pytest.approx(np.sum(stress**2), rel=1e-12)
        assert fr.objective(a_opt[k]) == pytest.approx(np.sum((stress / 1e4) ** 2), rel=1e-12)
        x = np.concatenate([a_opt[k], np.zeros(so.m)]) + 0.01
        h = 1e-6  # central differences of a quadratic: exact up to rounding ~1e-16·f/h
        fd = [(fr.objective(x + h * e) - fr.objective(x - h * e)) / (2 * h) for e in np.eye(x.size)]
        assert np.allclose(fr.gradient(x), fd, rtol=1e-7, atol=1e-7)
        assert np.allclose(fr.jacobian(x) @ x - fr.c, fr.residual(x), rtol=0, atol=1e-12)


def test_first_guess_is_the_descriptions():
    x = nlp.first_guess(3, 4, np.array([1, 3]))
    assert x.tolist() == [0.5, 0.5, 0.5, 1.0, 0.0, 1.0, 0.0]


def test_slsqp_that_does_not_converge_fails_loudly(monkeypatch):
    so, frames, _ = _frames("case5", 3)
    monkeypatch.setattr(nlp, "MAXITER", 1)  # a fault: SLSQP stops at its iteration limit
    with pytest.raises(nlp.BaselineFailure, match="frame 0 of case5: Iteration limit"):
        nlp.solve_sequence(frames, so.nm, so.star, "case5")


@pytest.fixture(scope="module")
def peers_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("peers")
    cwd = tmp_path_factory.mktemp("cwd")
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(cwd)
        peers.run_peers(out, ["case1", "case5"], repeat=2, frames=6, command="test")
        report = write_peers_report(out)
    return out, report, cwd


def test_peers_writes_its_data_and_report(peers_run):
    out, report, cwd = peers_run
    assert list(cwd.iterdir()) == []  # OpenSim's files and logs stay in a temporary folder
    times, accuracy, meta = read_peers(out)
    stages = {(r["peer"], r["stage"]) for r in times}
    # docs/performance.md: mskqp solving (and with loading, and with the numba kernels where
    # installed), SLSQP's minimize calls, and OpenSim's model loading, tool setup and run,
    # each timed apart
    numba = {("mskqp", "solve:numba")} if "numba" in kernels.available() else set()
    assert stages == {("mskqp", "solve"), ("mskqp", "load+solve"), ("slsqp", "optimize"),
                      ("opensim", "load"), ("opensim", "setup"), ("opensim", "run")} | numba
    assert len(times) == 2 * 2 * (6 + len(numba))  # repeats × cases × stages
    assert all(r["seconds"] > 0 and r["frames"] == 6 for r in times)
    assert meta["blas_threads"] == 1 and meta["versions"]["opensim"].startswith("4.6")
    for row in accuracy:
        assert row["mskqp_certified_frames"] == row["frames"] == 6
        assert row["slsqp_max_activation_error"] <= row["slsqp_min_bound"]
        assert row["opensim_frames"] == 6
        assert row["opensim_max_path_length_difference_m"] <= 1e-9  # docs/opensim.md
    s = summary(times)
    assert [label for label, _ in s["ratios"]][0].startswith("mskqp / OpenSim")
    text = report.read_text()
    assert "Target: mskqp ≥ 200× OpenSim" in text and "| case5 | 6 |" in text
    assert "numpy kernels **" in text and ("numba kernels **" in text) == bool(numba)


def test_peers_report_is_regenerated_and_written_into_the_readme(peers_run, tmp_path):
    out, report, _ = peers_run
    before = report.read_text()
    report.unlink()
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{README_START}\nold\n{README_END}\nrest\n")
    assert main(["bench", "report", str(out), "--readme", str(readme)]) == 0
    assert report.read_text() == before
    text = readme.read_text()
    assert text.startswith("intro\n") and text.endswith("rest\n") and "old" not in text
    assert "frames/s" in text


def test_without_opensim_its_part_is_skipped(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(peers.opensim_peer, "opensim_module", lambda: None)
    assert main(["bench", "peers", "--cases", "case1", "--frames", "3", "--repeat", "1",
                 "--out", str(tmp_path), "--no-progress"]) == 0
    assert "OpenSim is not installed" in capsys.readouterr().err
    times, _, meta = read_peers(tmp_path)
    assert {r["peer"] for r in times} == {"mskqp", "slsqp"}
    assert "pip install" in meta["opensim_skipped"]
    assert "OpenSim skipped" in (tmp_path / "report.md").read_text()


def test_uncertified_mskqp_frames_fail_the_run(tmp_path, monkeypatch, capsys):
    # a fault: tolerances no solver meets, so mskqp's frames are not certified
    strict = Tolerances.uniform(1e-30)
    monkeypatch.setattr(peers, "solve", lambda case: solve(case, tolerances=strict))
    assert main(["bench", "peers", "--cases", "case1", "--frames", "3", "--repeat", "1",
                 "--peers", "mskqp", "--out", str(tmp_path), "--no-progress"]) == 1
    assert "uncertified" in capsys.readouterr().err


def test_meta_records_the_machine_state(peers_run):
    out, _, _ = peers_run
    meta = json.loads((out / "meta.json").read_text())
    assert len(meta["load_average_start"]) == 3 and meta["command"] == "test"
    assert meta["repeat"] == 2 and meta["frames_limit"] == 6


def test_generated_chains_are_peers_cases_too(tmp_path):
    spec = "chain:bodies=2,mtus=2,seed=3"  # its commas are not a list of cases
    assert main(["bench", "peers", "--cases", spec, "case1", "--frames", "3", "--repeat", "1",
                 "--peers", "mskqp", "slsqp", "--out", str(tmp_path), "--no-progress"]) == 0
    times, accuracy, _ = read_peers(tmp_path)
    assert [r["case"] for r in accuracy] == [spec, "case1"]
    assert all(r["slsqp_max_activation_error"] <= r["slsqp_min_bound"] for r in accuracy)
