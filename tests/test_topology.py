"""Which joints MTUs span and which drivers are muscle-driven: from the body graph, or as
the model file says, and what that does to the solution."""

from __future__ import annotations

import re

import numpy as np
import pytest

import mskqp
from support import with_model
from mskqp import load_case
from mskqp.kinematics.topology import muscle_driven, spanned_joints
from mskqp.model import Joint
from support import case1_mtu_by_hand, case_text, edited


def test_case5_spans_follow_the_paths():
    case = load_case("case5")
    spans = {m.name: spanned_joints(case.model, m.name) for m in case.model.mtus}
    # the weld J0 has every MTU body on its far side: no MTU spans it
    assert spans == {"F1": ["J1"], "E1": ["J1"], "F2": ["J2"], "E2": ["J2"], "E12": ["J1", "J2"]}
    assert [muscle_driven(case.model, d) for d in case.model.drivers] == [True, True]


def test_a_driver_no_mtu_spans_may_supply_its_moment():
    case = load_case("case5")
    only_j1 = tuple(m for m in case.model.mtus if m.name in ("F1", "E1"))
    case = with_model(case, mtus=only_j1)
    assert [muscle_driven(case.model, d) for d in case.model.drivers] == [True, False]


def test_a_joint_in_a_loop_counts_as_spanned_by_any_mtu_on_two_bodies():
    case = load_case("case5")
    loop = Joint("J3", "spherical", "body1", "body3", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    case = with_model(case, joints=case.model.joints + (loop,))
    assert spanned_joints(case.model, "F2") == ["J1", "J2", "J3"]


# -- an explicit muscle_driven in the model file ----------------------------------------------

def _solve_text(tmp_path, text: str) -> mskqp.Result:
    path = tmp_path / "model.toml"
    path.write_text(text)
    return mskqp.solve(path)


def test_a_spanned_driver_marked_not_muscle_driven_supplies_the_whole_moment(tmp_path):
    # J1 of case 1 is spanned by both MTUs; marked false, its driver's multiplier is free.
    # Activations only add stress, so the optimum is a = 0 in every frame, and the driver
    # supplies what gravity, inertia and the passive forces leave: by hand, body 2 is a
    # pendulum of mass 1 kg, CoM 0.5 m below J1, I_yy = 1/12 kg·m² about it,
    #   τ = (I_yy + m d²) θ̈ + m g d sin θ,  θ = -(π/6) sin(π t),
    # and each MTU adds -F_MT d l_MT/dθ. With M q̈ + Φ_qᵀ λ = Q and ∂Φ/∂θ = 1 the driver
    # adds -λ about +y: λ = -(τ - Σ -F_MT d l_MT/dθ).
    r = _solve_text(tmp_path, edited(("period = 2.0                       # s\n",
                                      "period = 2.0\nmuscle_driven = false\n")))
    assert r.ok and r.lambda_star.shape == (201, 0)
    assert np.all(r.a == 0.0)
    t = r.t
    theta, theta_ddot = -np.pi / 6 * np.sin(np.pi * t), np.pi**3 / 6 * np.sin(np.pi * t)
    tau = (1 / 12 + 1.0 * 0.5**2) * theta_ddot + 1.0 * 9.81 * 0.5 * np.sin(theta)
    arms = np.array([[case1_mtu_by_hand(name, float(tk))["dl_dtheta"] for name in ("F", "E")]
                     for tk in t])
    passive = np.sum(-r.F_mt * arms, axis=1)
    assert np.max(np.abs(passive)) > 0.1  # the passive forces matter here (N·m)
    lam = r.multipliers[:, r.constraint_names.index("theta_J1")]
    assert np.max(np.abs(lam + (tau - passive))) <= 1e-9


def _case5_without_the_j2_mtus() -> str:
    # case 5 with F2, E2 and E12 left out (no MTU spans J2) and F1, E1 four times stronger,
    # enough to hold J1 alone
    text = case_text("case5")
    third = [m.start() for m in re.finditer(r"\[\[mtus\]\]", text)][2]
    return text[:third].replace("F0 = 100.0", "F0 = 400.0")


def test_an_unspanned_driver_supplies_its_moment_by_default(tmp_path):
    r = _solve_text(tmp_path, _case5_without_the_j2_mtus())
    assert r.ok and r.lambda_star.shape == (201, 1)  # theta_J1's only
    # at t = 0 body 3 is horizontal, CoM 0.25 m beyond J2, the 20 N tip load 0.75 m beyond
    # it, and body 2 turns at θ̇1 = π²/12 rad/s with θ̈1 = 0: about J2 the driver holds
    # τ = 0.75·20 - 0.25·1·(g + θ̇1²) (tip load, weight, centrifugal force), λ = -τ
    tau = 0.75 * 20.0 - 0.25 * 1.0 * (9.81 + (np.pi**2 / 12) ** 2)
    assert r.multipliers[0, r.constraint_names.index("theta_J2")] == pytest.approx(-tau,
                                                                                rel=1e-12)


def test_an_unspanned_driver_marked_muscle_driven_is_reported_infeasible(tmp_path):
    text = _case5_without_the_j2_mtus()
    old = 'offset_deg = -90.0\n'
    assert text.count(old) == 1
    r = _solve_text(tmp_path, text.replace(old, old + "muscle_driven = true\n"))
    assert not r.ok and len(r.failures) == 201 and np.all(np.isnan(r.a))
    first = str(r.infeasible[0])
    assert "theta_J2 (J2) lacks" in first and "its muscles reach 0 to 0 N·m" in first
    assert "theta_J1" not in first  # J1 alone is feasible
    needs = float(re.search(r"theta_J2 \(J2\) lacks \S+ N·m \(needs (\S+) N·m", first).group(1))
    tau = 0.75 * 20.0 - 0.25 * 1.0 * (9.81 + (np.pi**2 / 12) ** 2)  # as above, 12.378 N·m
    assert needs == pytest.approx(tau, abs=0.005)  # printed to 4 significant digits
