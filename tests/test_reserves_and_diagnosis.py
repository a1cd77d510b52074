"""Infeasible motions: the diagnosis names the frame, the angle and the missing moment;
reserve moments make every frame solvable and enter the equations of motion right.

Case 1 with muscles 100 times weaker (F0 = 1 N) cannot hold its motion. The moments
are checked against the joint-space calculation of test_physics, written independently
of mskqp's multibody core."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.optimize import minimize

import mskqp
from support import case_text, weak, weak_path
from mskqp.cli import main
from test_physics import muscle_moment, required_moment

def joint_space(result: mskqp.Result, k: int) -> tuple[float, float, float, float]:
    """Active moment T needed about y at J1, and the range of the muscles' active moment,
    from joint-space mechanics (N·m): (T, low, high, passive)."""
    case, t, s = result.case, float(result.t[k]), result.muscles
    cos = np.cos(s.alpha[k])
    passive = muscle_moment(case, "case1", t, s.F_pe[k] * cos, 1)[1]
    need = required_moment(case, "case1", t, 1)
    full = [muscle_moment(case, "case1", t, np.where(np.arange(2) == i, s.f_hat_ce[k] * cos, 0.0),
                          1)[1] for i in range(2)]
    return need - passive, sum(min(0.0, m) for m in full), sum(max(0.0, m) for m in full), passive


def test_infeasible_frames_name_the_angle_and_the_missing_moment():
    r = weak()
    assert not r.ok and r.infeasible
    diagnosed = {d.frame: d for d in r.infeasible}
    for k in range(len(r.t)):
        T, low, high, _ = joint_space(r, k)
        gap = T - min(max(T, low), high)  # one angle: the closest moment the muscles reach
        if abs(gap) < 1e-6:
            assert k not in diagnosed  # feasible frames are not blamed on the muscles
            continue
        d = diagnosed[k]
        assert not r.certified[k] and np.isnan(r.a[k]).all()
        (s,) = d.shortfalls
        assert (s.coordinate, s.joint) == ("theta_J1", "J1")
        assert s.required == pytest.approx(T, abs=1e-8)
        assert (s.low, s.high) == pytest.approx((low, high), abs=1e-8)
        assert s.missing == pytest.approx(gap, abs=1e-8)
        failure = next(f for f in r.failures if f.frame == k)
        assert failure.checks[0].startswith(
            f"infeasible: the muscles cannot produce this frame's motion: theta_J1 (J1) lacks "
            f"{abs(gap):.4g} N·m")


@pytest.mark.parametrize("form", ["full", "reduced"])
def test_reserves_make_every_frame_certify_and_balance_the_motion(form):
    r = weak(1.0, form)
    assert r.ok, r.failures[:2]
    assert r.reserve_names == ("theta_J1",) and r.reserves.shape == (201, 1)
    assert np.nanmax(np.abs(r.lambda_star)) < 1e-9  # the driver still supplies nothing
    for k in range(0, 201, 5):
        t = float(r.t[k])
        muscles = muscle_moment(r.case, "case1", t, r.F_mt[k], 1)[1]
        # muscles and reserve together supply what the motion needs (τ along +y = θ)
        assert muscles + r.reserves[k, 0] == pytest.approx(required_moment(r.case, "case1", t, 1),
                                                           abs=1e-8)
    assert np.max(np.abs(r.a - weak(1.0, "reduced" if form == "full" else "full").a)) < 1e-9


def test_reserve_optimum_matches_an_independent_optimizer():
    # With τ = T - μ(a) eliminated, the frame is min Σ((a f̂ + F_PE)/F0)² + ((T - μ(a))/τ_opt)²
    # over 0 ≤ a ≤ 1 for reserves of optimal force τ_opt (N·m): solved here by L-BFGS-B,
    # knowing nothing of mskqp's QP.
    tau_opt = 2.0
    w = 1.0 / tau_opt**2
    r = weak(tau_opt)
    for k in (20, 60, 140):
        s, cos = r.muscles, np.cos(r.muscles.alpha[k])
        T, _, _, _ = joint_space(r, k)
        arm = np.array([muscle_moment(r.case, "case1", float(r.t[k]),
                                      np.where(np.arange(2) == i, s.f_hat_ce[k] * cos, 0.0), 1)[1]
                        for i in range(2)])

        def cost(a):
            res = T - arm @ a
            stress = (a * s.f_hat_ce[k] + s.F_pe[k]) / s.F0[k]
            grad = 2 * stress * s.f_hat_ce[k] / s.F0[k] - 2 * w * res * arm
            return stress @ stress + w * res**2, grad

        best = minimize(cost, np.full(2, 0.5), jac=True, bounds=[(0, 1)] * 2, method="L-BFGS-B",
                        options={"ftol": 1e-15, "gtol": 1e-12})
        assert np.max(np.abs(best.x - r.a[k])) < 1e-6
        assert r.reserves[k, 0] == pytest.approx(T - arm @ r.a[k], abs=1e-8)


def test_reserve_flags_follow_the_share_of_the_needed_moment():
    weak_flags = weak(1.0).reserve_flags()["theta_J1"]
    assert weak_flags["non_negligible"] and weak_flags["frames_above"] > 150
    T = np.array([joint_space(weak(1.0), k)[0] for k in range(201)])
    assert weak_flags["peak_required_Nm"] == pytest.approx(np.max(np.abs(T)), abs=1e-8)
    strong = mskqp.solve("case1", reserves=0.1)  # optimal force 0.1 N·m: dear reserves
    flags = strong.reserve_flags()["theta_J1"]
    assert not flags["non_negligible"] and flags["max_abs_Nm"] < flags["negligible_below_Nm"]
    # expensive reserves leave the muscles' answer nearly as without them
    assert np.max(np.abs(strong.a - mskqp.solve("case1").a)) < 1e-4


def test_cli_reports_infeasibility_and_reserves(tmp_path, capsys):
    assert main(["run", str(weak_path()), "--out", str(tmp_path / "plain")]) == 1
    err = capsys.readouterr().err
    line = next(ln for ln in err.splitlines() if ln.startswith("  INFEASIBLE"))
    n = len(weak().infeasible)
    assert f"INFEASIBLE case1: {n} frame(s) need more moment than the muscles can give" in line
    assert "theta_J1 (J1) lacks" in line and "--reserves TAU_OPT" in line
    summary = json.loads((tmp_path / "plain" / "case1" / "summary.json").read_text())
    assert len(summary["infeasible_frames"]) == n
    first = summary["infeasible_frames"][0]
    missing = weak().infeasible[0].shortfalls[0].missing
    assert first["missing_Nm"]["theta_J1"] == pytest.approx(missing)

    assert main(["run", str(weak_path()), "--out", str(tmp_path / "res"), "--reserves", "1"]) == 0
    err = capsys.readouterr().err
    assert "RESERVE case1: theta_J1 supplies up to" in err
    folder = tmp_path / "res" / "case1"
    rows = np.loadtxt(folder / "reserves.txt", comments="#")
    assert rows.shape == (201, 2)
    assert np.allclose(rows[:, 1], weak(1.0).reserves[:, 0], rtol=1e-14, atol=1e-15)
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["reserves"]["non_negligible"] is True
    assert summary["reserves"]["coordinates"]["theta_J1"]["frames_above"] > 150


def test_an_mtu_without_active_force_is_held_inactive():
    # v0 = 0.05 m/s: the fibres shorten faster than v0 in many frames, where f_v = 0 and
    # the MTU's activation would be arbitrary; it is held at 0 there, and frames certify.
    text = case_text("case1").replace("alpha0_deg = 10.0", "alpha0_deg = 10.0\nv0 = 0.05")
    path = weak_path().parent / "slow.toml"
    path.write_text(text)
    r = mskqp.solve(path, reserves=10.0)
    no_force = r.muscles.f_hat_ce == 0.0
    assert no_force.sum() > 50 and np.all(r.muscles.v_tilde[no_force] < -1.0)
    assert r.ok and np.all(r.a[no_force] == 0.0)


def test_a_reserve_of_its_optimal_force_costs_as_much_as_a_muscle_at_full_force():
    # The optimality conditions by hand, on frames of the weak case 1 with a free activation:
    # the muscles cost Σ((a f̂ + F_PE)/F0)², the reserve (τ/τ_opt)², so at the optimum the
    # marginal cost of a moment, 2 τ/τ_opt² from the reserve, equals the muscle's
    # 2 (F_M/F0)(f̂/F0) per N·m of its moment per unit activation.
    for tau_opt in (0.5, 1.0, 4.0):
        r = weak(tau_opt)
        s = r.muscles
        free = (r.a > 1e-6) & (r.a < 1 - 1e-6)
        frames = np.flatnonzero(free.any(axis=1))
        assert len(frames) > 20
        for k in frames[::10]:
            i = int(np.flatnonzero(free[k])[0])
            arm = muscle_moment(r.case, "case1", float(r.t[k]),
                                np.where(np.arange(2) == i, s.f_hat_ce[k] * np.cos(s.alpha[k]),
                                         0.0), 1)[1]
            stress = (r.a[k, i] * s.f_hat_ce[k, i] + s.F_pe[k, i]) / s.F0[k, i]
            marginal = 2 * stress * s.f_hat_ce[k, i] / s.F0[k, i] / arm
            assert 2 * r.reserves[k, 0] / tau_opt**2 == pytest.approx(marginal, rel=1e-6)


def test_reserve_warning_claims_infeasibility_only_when_established(tmp_path, capsys):
    # case 5: its muscles produce the motion alone (every frame certifies without reserves)
    assert mskqp.solve("case5").ok
    assert main(["run", "case5", "--reserves", "10", "--out", str(tmp_path / "cheap")]) == 0
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("  RESERVE case5")]
    assert len(lines) == 2  # both angles take a share of up to 2.6 N·m ...
    assert "theta_J1 supplies up to 2.628 N·m" in lines[0]
    for line in lines:  # ... and the line says why, not that the muscles cannot do it
        assert "although the muscles alone can produce the motion in every frame" in line
        assert "optimal force 10 N·m" in line and "cannot produce" not in line
    summary = json.loads((tmp_path / "cheap" / "case5" / "summary.json").read_text())
    assert summary["reserves"]["optimal_force_Nm"] == 10.0
    flags = summary["reserves"]["coordinates"]["theta_J1"]
    assert flags["frames_above"] == 201 and flags["frames_above_infeasible_without"] == 0
    # OpenSim's usual reserve of 1 N·m: dear enough to stay below 1 % (0.04 N·m, README)
    dear = mskqp.solve("case5", reserves=1.0)
    assert np.nanmax(np.abs(dear.reserves)) < 0.04
    assert not any(f["non_negligible"] for f in dear.reserve_flags().values())
    # the share falls about as τ_opt² (README): τ/τ_opt² varies by less than a factor 1.5
    # while τ_opt² falls by 10⁴, and settles as τ_opt → 0 (the muscles' marginal cost)
    ratio = [np.nanmax(np.abs(mskqp.solve("case5", reserves=t).reserves[:, 0])) / t**2
             for t in (10.0, 1.0, 0.1)]
    assert max(ratio) / min(ratio) < 1.5 and ratio[1] == pytest.approx(ratio[2], rel=0.02)

    # the weak case 1: most frames cannot be produced without reserves, and the line says so
    assert main(["run", str(weak_path()), "--reserves", "1", "--out", str(tmp_path / "w")]) == 0
    line = next(ln for ln in capsys.readouterr().err.splitlines() if "RESERVE" in ln)
    n = len(weak().infeasible)
    assert f"in {n} of them the muscles alone cannot produce the motion" in line
    assert weak(1.0).reserve_flags()["theta_J1"]["frames_above_infeasible_without"] == n
