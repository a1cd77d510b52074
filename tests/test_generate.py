"""Generated chains: deterministic, valid, written and read back, with kinematics and
Jacobians checked against mskqp's own (and finite differences), every frame certified."""

from __future__ import annotations

import tomllib
from dataclasses import replace

import numpy as np
import pytest

import mskqp
from chain_oracle import ChainKinematics
from mskqp.cli import main
from mskqp.errors import ModelError
from mskqp.kinematics.topology import spanned_joints
from mskqp.model import load_case_file
from mskqp.generate.chains import chain_case, chain_document, parse_spec
from mskqp.io.toml import toml_text
from mskqp.muscles import path_kinematics
from mskqp.muscles.moment_arms import moment_arms

from support import solved

# small chains covering revolute and universal joints, uni- and biarticular MTUs
SPECS = ("chain:bodies=1,mtus=2", "chain:bodies=2,mtus=3,seed=4",
         "chain:bodies=3,mtus=4,universal=2,frames=41",
         "chain:bodies=4,mtus=6,universal=3,biarticular=0.5,seed=7,frames=41")


def test_same_seed_same_model_other_seed_other_model():
    a, b = chain_document(parse_spec("chain:bodies=5,mtus=4,seed=3")), chain_document(
        parse_spec("chain:bodies=5,mtus=4,seed=3"))
    assert a == b
    c = chain_document(parse_spec("chain:bodies=5,mtus=4,seed=4"))
    assert [m["F0"] for m in a["mtus"]] != [m["F0"] for m in c["mtus"]]
    assert chain_case(5, 4, seed=3) == mskqp.load_case("chain:bodies=5,mtus=4,seed=3")


@pytest.mark.parametrize("spec", SPECS)
def test_structure_follows_the_options(spec):
    opts = parse_spec(spec)
    case = mskqp.load_case(spec)
    N, k = opts.bodies, opts.mtus
    assert len(case.model.bodies) == len(case.model.joints) == N and len(case.model.mtus) == N * k
    universal = [j.name for j in case.model.joints if j.type == "universal"]
    assert universal == ([f"J{i}" for i in range(opts.universal, N + 1, opts.universal)]
                         if opts.universal else [])
    assert len(case.model.drivers) == N + len(universal)
    assert case.motion.analysis.times.size == opts.frames
    for m in case.model.mtus:  # names say what each MTU spans: J3_u0 spans J3, J3_J4_b1 spans both
        assert spanned_joints(case.model, m.name) == m.name.split("_")[:-1]
    bi = [m for m in case.model.mtus if m.name.count("_") == 2]
    expected_bi = sum(min(round(opts.biarticular * k), k - (4 if j.type == "universal" else 2))
                      for j in case.model.joints[:-1])
    assert len(bi) == expected_bi


def test_written_case_file_reads_back_to_the_same_case(tmp_path):
    spec = SPECS[3]
    doc = chain_document(parse_spec(spec))
    assert tomllib.loads(toml_text(doc)) == doc
    path = tmp_path / "chain.toml"
    assert main(["cases", "--write", spec, str(path)]) == 0
    assert "mskqp cases --write" in path.read_text()
    written, generated = load_case_file(path).model, mskqp.load_case(spec).model
    assert replace(written, source=None) == replace(generated, source=None)


@pytest.mark.parametrize("spec, key", [
    ("chain:mtus=4", "bodies"), ("chain:bodies=3,mtus=x", "mtus"),
    ("chain:bodies=3,mtus=4,colour=red", "colour"), ("chain:bodies=3,mtus=1", "mtus"),
    ("chain:bodies=3,mtus=3,universal=2", "mtus"),
    ("chain:bodies=2,mtus=2,amplitude_deg=100", "amplitude_deg"),
    ("chain:bodies=1,mtus=2,amplitude_deg=60", "amplitude_deg"),  # fibres stretched by 25 %
])
def test_bad_specs_name_the_key(spec, key):
    with pytest.raises(ModelError, match=f": {key}: "):
        mskqp.load_case(spec)


@pytest.mark.parametrize("spec", SPECS)
def test_every_frame_certifies_and_fibres_stay_near_optimal_length(spec):
    r = solved(spec)
    assert r.ok, r.failures[:3]
    assert np.max(r.kinematic_violation) <= 1e-10
    s = r.muscles
    assert np.all(s.l_mt - np.array([m.l_s for m in r.case.model.mtus]) > 0)
    assert 0.8 <= s.l_tilde.min() and s.l_tilde.max() <= 1.25  # the benchmark's l_M/l0 ≈ 1
    assert np.nanmax(r.a) < 0.9  # strength 3: nowhere near the activation bound


@pytest.mark.parametrize("spec", SPECS[2:])
def test_closed_form_poses_are_mskqps_position_analysis(spec):
    r = solved(spec)
    m = r.problem.motion
    R, p, _ = ChainKinematics(r.case).pose(m.t)
    com, _ = r.problem.formulation.com(m.q, m.qd)
    frames, _ = r.problem.formulation.frames(m.q, m.qd)
    assert np.max(np.abs(com - p)) <= 1e-10
    assert np.max(np.abs(frames - R)) <= 1e-10


@pytest.mark.parametrize("spec", SPECS[2:])
def test_muscle_moments_are_the_moments_the_motion_needs(spec):
    # Independent inverse dynamics: the generator's finite-difference Newton-Euler moments
    # about each joint axis of the bodies beyond it must equal Σ r F_MT of mskqp's muscle
    # forces (λ* = 0). Central differences with h = 1e-4 s: truncation ~h²·|θ''''| ~ 1e-7
    # relative, rounding ~1e-16 m / h² ~ 1e-8 m/s².
    r = solved(spec)
    so = r.problem
    drivers, arms = moment_arms(so.formulation, so.motion, so.paths.L)
    ours = np.einsum("fid,fi->fd", arms, r.F_mt)
    need = ChainKinematics(r.case).joint_moments(r.t)
    theirs = np.stack([need[d] for d in drivers], axis=1)
    assert np.max(np.abs(ours - theirs)) <= 1e-6 * np.max(np.abs(theirs))


def test_jacobians_match_finite_differences():
    case = mskqp.load_case("chain:bodies=3,mtus=4,universal=2,frames=3")
    so = mskqp.prepare(case)
    f, q, t = so.formulation, so.motion.q, so.motion.t
    h = 1e-6  # central differences: truncation h²·|q'''| ~ 1e-12, rounding 1e-16/h ~ 1e-10
    eye = np.eye(f.n)
    d_phi = np.stack([(f.phi(q + h * e, t) - f.phi(q - h * e, t)) / (2 * h) for e in eye], axis=2)
    assert np.max(np.abs(d_phi - f.phi_q(q, t))) <= 1e-8
    L = path_kinematics(case, f, q, so.motion.qd).L
    d_l = np.stack([(path_kinematics(case, f, q + h * e, so.motion.qd).l_mt
                     - path_kinematics(case, f, q - h * e, so.motion.qd).l_mt) / (2 * h)
                    for e in eye], axis=2)
    assert np.max(np.abs(d_l - L)) <= 1e-8
