"""FCC-GRB and Euler parameters cross-validated: the same dynamics at random 3-D
states, and the same answers, column by column, on every benchmark case."""

from __future__ import annotations

import numpy as np
import pytest

from mskqp import load_case
from mskqp.cli import main
from mskqp.validation.formulations import ACTIVATION_TOLERANCE, VALUE_TOLERANCE, compare_results
from mskqp.kinematics.euler import EulerFormulation
from mskqp.kinematics.fcc import FCCFormulation
from mskqp.geometry.rotations import euler_L, rotation_from_euler_parameters
from mskqp.report.writer import BODY_COLUMNS, MTU_COLUMNS
from support import CASES, solved

rng = np.random.default_rng(7)


def _rigid_motion(nb: int):
    """A random non-planar state of nb free bodies and a random virtual displacement,
    in both formulations' coordinates: (q, q̇, q̈, δq) for FCC-GRB and for Euler."""
    fcc, eul = [], []
    for _ in range(nb):
        r, v, a, dr = rng.standard_normal((4, 3))
        w, w_dot, dpi = rng.standard_normal((3, 3))  # ω', ω̇', δπ' in body axes
        p = rng.standard_normal(4)
        p /= np.linalg.norm(p)
        L, A = euler_L(p), rotation_from_euler_parameters(p)
        pd = 0.5 * L.T @ w
        pdd = 0.5 * L.T @ w_dot - (pd @ pd) * p  # 2Lp̈ = ω̇', pᵀp̈ = -ṗᵀṗ
        eul.append((np.r_[r, p], np.r_[v, pd], np.r_[a, pdd], np.r_[dr, 0.5 * L.T @ dpi]))
        wg, ag, dg = A @ w, A @ w_dot, A @ dpi  # global ω, α, δπ
        e = A.T  # rows u, v, w
        ed = np.cross(wg, e)
        edd = np.cross(ag, e) + np.cross(wg, ed)
        fcc.append((np.r_[r, e.ravel()], np.r_[v, ed.ravel()], np.r_[a, edd.ravel()],
                    np.r_[dr, np.cross(dg, e).ravel()]))
    return ([np.concatenate(x)[None] for x in zip(*fcc)],
            [np.concatenate(x)[None] for x in zip(*eul)])


def test_both_formulations_do_the_same_virtual_work_in_3d_motion():
    # The benchmark's rotations are about principal axes, where ω' × J'ω' = 0; here
    # ω' is random, so the gyroscopic term counts. FCC-GRB has no such explicit term:
    # its constant mass matrix gets the same moment out of ü, v̈, ẅ.
    case = load_case("case5")  # three bodies, gravity and an external point force
    f, e = FCCFormulation(case), EulerFormulation(case)
    for _ in range(5):
        (qf, qdf, qddf, dqf), (qe, qde, qdde, dqe) = _rigid_motion(len(case.model.bodies))
        inertia_f = dqf @ f.inertia_forces(qf, qdf, qddf)[0]
        inertia_e = dqe @ e.inertia_forces(qe, qde, qdde)[0]
        assert inertia_e == pytest.approx(inertia_f, rel=1e-12, abs=1e-12)
        known_f = dqf @ f.known_forces(qf, qdf, qddf)[0]
        known_e = dqe @ e.known_forces(qe, qde, qdde)[0]
        assert known_e == pytest.approx(known_f, rel=1e-12, abs=1e-12)
        assert abs(inertia_f) > 1e-3  # a real test, not 0 = 0


def test_gyroscopic_term_of_a_spinning_axisymmetric_body():
    # Independent textbook value: torque-free spin ω' = (0, Ω_t, Ω_s) of a body with
    # J' = diag(I, I, I_s) and ω̇' = 0 needs the moment ω' × J'ω' = (Ω_t Ω_s (I_s - I), 0, 0).
    case = load_case("case1")
    e = EulerFormulation(case)
    I, I_s = case.model.bodies[0].inertia[0], case.model.bodies[0].inertia[2]
    w_t, w_s = 0.7, 5.0
    p = np.array([1.0, 0.0, 0.0, 0.0])
    pd = 0.5 * euler_L(p).T @ np.array([0.0, w_t, w_s])
    pdd = -(pd @ pd) * p  # ω̇' = 0
    q = np.tile(np.r_[0, 0, 0, p], 2)[None]
    qd = np.tile(np.r_[0, 0, 0, pd], 2)[None]
    qdd = np.tile(np.r_[0, 0, 0, pdd], 2)[None]
    Q_p = e.inertia_forces(q, qd, qdd)[0, 3:7]
    moment = 0.5 * euler_L(p) @ Q_p  # Q_p = 2Lᵀn' and L Lᵀ = I
    assert moment == pytest.approx([w_t * w_s * (I_s - I), 0.0, 0.0], abs=1e-15)


@pytest.mark.parametrize("name", CASES)
def test_every_reported_column_and_reaction_agrees_between_formulations(name):
    fcc, euler = solved(name), solved(name, formulation="euler")
    assert fcc.ok and euler.ok, euler.failures[:3]
    c = compare_results(fcc, euler)
    by_name = {d.name: d for d in c.differences}
    expected = [n for n, _ in MTU_COLUMNS[1:]] + [
        f"{b}.{n}" for b in fcc.body_names for n, _ in BODY_COLUMNS]
    assert list(by_name)[:len(expected)] == expected  # every report column but t
    assert by_name["a"].max_abs <= ACTIVATION_TOLERANCE
    for d in c.differences:
        assert d.max_abs <= VALUE_TOLERANCE or d.name == "a", (d.name, d.max_abs)
    # joint reaction forces (N, global components) and moments, matched by name
    reaction = by_name["joint reaction forces (global)"]
    assert reaction.unit == "N" and reaction.max_abs <= VALUE_TOLERANCE
    assert by_name["joint reaction moments"].max_abs <= VALUE_TOLERANCE
    assert c.ok
    # the multipliers compared are real forces: the fixed joint J0 carries the chain's
    # weight plus inertia, tens of newtons
    z = fcc.constraint_names.index("J0.z")
    assert np.max(np.abs(fcc.multipliers[:, z])) > 10.0
    for r in (fcc, euler):
        assert np.all(r.kinematic_violation <= 1e-10)


def test_compare_formulations_command(capsys):
    assert main(["compare-formulations", "case1"]) == 0
    out = capsys.readouterr().out
    for row in ("F_MT", "f_v", "body2.v_z", "joint reaction forces (global)",
                "euler: max phi_ddot"):
        assert row in out
    assert "all 1 case(s) agree" in out


def test_compare_formulations_fails_on_a_disagreement(capsys, monkeypatch):
    # Simulated fault: the Euler formulation's inertia 0.1 % too large.
    original = EulerFormulation.inertia_forces
    monkeypatch.setattr(EulerFormulation, "inertia_forces",
                        lambda self, q, qd, qdd: 1.001 * original(self, q, qd, qdd))
    assert main(["compare-formulations", "case1"]) == 1
    err = capsys.readouterr().err
    assert "case1: a differs by" in err and "joint reaction forces" in err


def test_run_with_the_euler_formulation(tmp_path):
    assert main(["run", "case1", "--formulation", "euler", "--out", str(tmp_path)]) == 0
    lines = (tmp_path / "case1" / "F.txt").read_text().splitlines()
    assert any("formulation: euler" in ln for ln in lines if ln.startswith("#"))
    rows = np.array([[float(v) for v in ln.split("\t")] for ln in lines if ln[0] != "#"])
    assert np.allclose(rows[:, 1], solved("case1", formulation="euler").a[:, 0], atol=1e-15)
