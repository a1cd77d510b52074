"""Every bad input ends as one line naming the file, the item and the fix: exit code 2,
no traceback, nothing written."""

from __future__ import annotations

import importlib.util
import math
import re
from pathlib import Path

import numpy as np
import pytest

from mskqp import KinematicsError, load_case
from mskqp.cli import main
from mskqp.kinematics.analysis import analyse, dependent_constraints
from mskqp.kinematics.formulations import formulation_for
from mskqp.kinematics.fcc import FCCFormulation
from support import case_text, edited

CASE1 = case_text("case1")
MODELS = Path(__file__).parent / "models"
J1 = '''[[joints]]
name = "J1"
type = "revolute"
body1 = "body1"
body2 = "body2"
point1 = [0.0, 0.0, -0.5]
point2 = [0.0, 0.0, 0.5]
axis1 = [0.0, 1.0, 0.0]            # eta1 || eta2
ref1 = [0.0, 0.0, 1.0]             # zero angle: zeta1 || zeta2
'''
# every backend of solvers/ and the package it needs, in file order: those that import here
BACKEND_PACKAGES = {"clarabel": "clarabel", "cvxpy": "cvxpy", "daqp": "daqp", "exact": "mskqp",
                    "highs": "highspy", "osqp": "osqp", "piqp": "piqp", "proxqp": "proxsuite",
                    "quadprog": "quadprog"}
INSTALLED = ", ".join(name for name, package in BACKEND_PACKAGES.items()
                      if importlib.util.find_spec(package) is not None)
DRIVER = re.search(r"\[\[drivers\]\].*?period = 2.0[^\n]*\n", CASE1, re.S).group(0)


def joint(name: str, axis: str, ref: str) -> str:
    return (f'[[joints]]\nname = "{name}"\ntype = "revolute"\nbody1 = "body1"\n'
            f'body2 = "body2"\npoint1 = [0.0, 0.0, -0.5]\npoint2 = [0.0, 0.0, 0.5]\n'
            f"axis1 = {axis}\nref1 = {ref}\n\n")


DOUBLED = joint("J1b", "[0.0, 1.0, 0.0]", "[0.0, 0.0, 1.0]")  # J1 again
LOCKING = joint("J1x", "[1.0, 0.0, 0.0]", "[0.0, 0.0, 1.0]")  # a hinge across J1's axis


def spherical(name: str, body1: str, point1: str, point2: str) -> str:
    return (f'[[joints]]\nname = "{name}"\ntype = "spherical"\nbody1 = "{body1}"\n'
            f'body2 = "body2"\npoint1 = {point1}\npoint2 = {point2}\n\n')


# (label, model text, key the message names, what it must say)
FAULTS = [
    ("malformed TOML", edited(("mass = 1.0", "mass = = 1.0")), "", "malformed TOML"),
    ("unknown key", edited(("mass = 1.0", "mas = 1.0")), "bodies.body1.mas",
     "unknown key (did you mean 'mass'?)"),
    ("missing key", edited(("F0 = 100.0", "")), "mtus.F.F0", "missing required key"),
    ("wrong type", edited(("F0 = 100.0", 'F0 = "strong"')), "mtus.F.F0",
     "must be a number, got a string"),
    ("not finite", edited(("period = 2.0", "period = inf")), "drivers.theta_J1.period",
     "must be a finite number"),
    ("NaN", edited(("position = [0.0, 0.0, -1.5]", "position = [0.0, nan, -1.5]")),
     "bodies.body2.position[1]", "must be a finite number"),
    ("zero mass", edited(("mass = 1.0", "mass = 0.0")), "bodies.body1.mass", "must be positive"),
    ("negative mass", edited(("mass = 1.0", "mass = -2.0")), "bodies.body1.mass",
     "must be positive"),
    ("triangle inequality", edited(("inertia = [0.08333333333333333, 0.08333333333333333, "
                                  "3.125e-4]", "inertia = [0.5, 0.1, 0.1]")),
     "bodies.body1.inertia", "triangle inequality"),
    ("point on no body", edited(('{ body = "body2", local = [0.075', '{ body = "body3", local = '
                                                                     '[0.075')),
     "mtus.F.points[1].body", "no body named 'body3' (did you mean 'body2'?)"),
    ("joint on no body", edited(('body2 = "body2"', 'body2 = "bodyX"')), "joints.J1.body2",
     "no body named 'bodyX'"),
    ("duplicate body", edited(('name = "body2"', 'name = "body1"')), "bodies.body1",
     "duplicate name 'body1'"),
    ("duplicate MTU", edited(('name = "E"', 'name = "F"')), "mtus.F", "duplicate name 'F'"),
    ("coincident points", edited(('{ body = "body2", local = [0.075, 0.0, 0.400] }',
                                '{ body = "body1", local = [0.075, 0.0, 0.500] }')),
     "mtus.F.points[1]", "coincides with points[0]"),
    ("points meet in motion", edited(
        ('{ body = "body1", local = [0.075, 0.0, 0.500] }',
         '{ body = "body1", local = [0.0, 0.0, -0.5] }'),
        ('{ body = "body2", local = [0.075, 0.0, 0.400] }',
         '{ body = "body2", local = [0.0, 0.0, 0.5] }')),
     "mtus.F.points[1]", "meets points[0] at frame 0 (t = 0 s"),
    ("slack length", edited(("l_ref = 1.100", "l_ref = 1.5")), "mtus.F",
     "l_MT = 1.1 m falls to or below the tendon slack length l_s = 1.125 m at t = 0 s"),
    ("doubled joint", edited(("[[drivers]]", DOUBLED + "[[drivers]]")),
     "", "over-constrained, 29 constraints for 24 coordinates; dependent constraints at the "
         "initial pose: J1b.x (on J1.x); J1b.y (on J1.y); J1b.z (on J1.z); J1b.axis.ref (on "
         "J1.axis.ref); J1b.axis.normal (on J1.axis.normal)"),
    ("driver on a locked angle", edited(("[[drivers]]", LOCKING + "[[drivers]]")),
     "", "theta_J1 (on J1x.axis.ref)"),  # x1·z2 = 0 is what holds the angle about y
    ("free spin (singular)", edited(
        (J1, spherical("J1", "body1", "[0.0, 0.0, -0.5]", "[0.0, 0.0, 0.5]")
         + spherical("J2", "ground", "[0.0, 0.0, -2.0]", "[0.0, 0.0, -0.5]")), (DRIVER, "")),
     "", "singular constraint Jacobian at frame 0 (t = 0 s): dependent constraints J2.z"),
    ("free spin, pose to correct", edited(
        (J1, spherical("J1", "body1", "[0.0, 0.0, -0.5]", "[0.0, 0.0, 0.5]")
         + spherical("J2", "ground", "[0.0, 0.0, -2.0]", "[0.0, 0.0, -0.5]")), (DRIVER, ""),
        ("position = [0.0, 0.0, -1.5]", "position = [0.01, 0.0, -1.49]")),
     "", "position analysis failed at frame 0 (t = 0 s): residual max |Φ| = 0.01 (largest in "
         "'J1.z') where the constraint Jacobian is singular (dependent: J2.z"),
    ("overflow", edited(("mass = 1.0", "mass = 1e308")), "bodies.body1",
     "overflow at frame 0 (t = 0 s) in coordinate body1."),
    ("too many frames", edited(("rate = 100.0", "rate = 1e308")), "analysis.rate",
     "gives inf frames"),
    ("path in a name", edited(('name = "case1"', 'name = "../elsewhere"')), "name",
     "'../elsewhere' holds '/'"),
    ("reserved MTU name", edited(('name = "F"', 'name = "optimization"')), "mtus.optimization",
     "is reserved (the data report has a file of that name); reserved: optimization, reserves"),
    ("names equal but for case", edited(('name = "E"', 'name = "f"')), "mtus.f",
     "differ only in case"),
    ("no MTU", CASE1[:CASE1.index("[[mtus]]")], "mtus", "at least one MTU is needed"),
]


def _run_fault(tmp_path: Path, text: str, capsys, extra: tuple[str, ...] = ()) -> str:
    path = tmp_path / "model.toml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), *extra]) == 2
    captured = capsys.readouterr()
    err = captured.err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists(), "nothing may be written for a bad input"
    return err.strip()


@pytest.mark.parametrize("label, text, key, expected", FAULTS, ids=[f[0] for f in FAULTS])
def test_each_fault_gives_one_located_line(tmp_path, capsys, label, text, key, expected):
    err = _run_fault(tmp_path, text, capsys)
    where = f"mskqp: error: {tmp_path / 'model.toml'}: " + (f"{key}: " if key else "")
    assert err.startswith(where), err
    assert expected in err, err


def test_a_driver_past_a_dead_point_names_the_frame_and_the_residual(tmp_path, capsys):
    # The crank reaches the stretched-out pose when |B - D| = coupler + rocker; computed
    # here from the loop's geometry: A = (0, 0, -1), D = (1, 0, -1), crank 1.2 m,
    # coupler from B0 = (0, 0, -2.2) to C0 = (1, 0, -2), rocker 1 m.
    crank, coupler, rocker = 1.2, math.hypot(1.0, 0.2), 1.0
    s = ((coupler + rocker) ** 2 - 1.0 - crank**2) / (2 * crank)
    theta_max = math.asin(s)  # |B - D|² = 1 + 2·crank·sin θ + crank²
    t = np.arange(101) / 100
    first = int(np.argmax(np.radians(80.0) * np.sin(np.pi * t) > theta_max))
    err = _run_fault(tmp_path, (MODELS / "dead_point.toml").read_text(), capsys)
    assert f"position analysis did not converge at frame {first} (t = {t[first]:.6g} s): " \
           "residual max |Φ| = " in err, err
    residual = float(re.search(r"max \|Φ\| = ([0-9.e+-]+)", err).group(1))
    assert residual > 1e-3  # a real contradiction, far above the 1e-12 Newton tolerance


@pytest.mark.parametrize("extra, expected", [
    (("--solver", "nosolver"), "unknown solver 'nosolver'; available here: " + INSTALLED),
    (("--solver", "proxqp:ultra"), "solver 'proxqp' has no profile 'ultra'; profiles: default, "
                                   "low, mid, high, tight"),
    (("--fallback", "osqp:high,nosolver"), "unknown solver 'nosolver'"),
    (("--reserves", "-1"), "--reserves needs a positive number, got '-1'"),
    (("--time-limit", "soon"), "--time-limit needs a positive number, got 'soon'"),
    (("--form", "full"), "solves the reduced form only; use form 'reduced' or a QP backend"),
])
def test_bad_solver_options_list_what_is_available(tmp_path, capsys, extra, expected):
    err = _run_fault(tmp_path, CASE1, capsys, extra)
    assert expected in err, err


def test_dependent_constraints_are_exactly_the_redundant_rows():
    # A doubled hinge: its five rows depend each on its twin and on nothing else; the
    # Jacobian is evaluated at a random state, so no coincidence of the pose helps.
    path_text = edited(("[[drivers]]", DOUBLED + "[[drivers]]"))
    from mskqp.model import parse_case
    import tomllib

    f = FCCFormulation(parse_case(tomllib.loads(path_text)))
    rng = np.random.default_rng(7)
    J = f.phi_q((f.initial_guess() + 0.1 * rng.standard_normal(f.n))[None], np.array([0.3]))[0]
    deps = dict(dependent_constraints(f, J))
    assert deps == {f"J1b.{c}": [f"J1.{c}"] for c in ("x", "y", "z", "axis.ref", "axis.normal")}
    # A well-posed model has none.
    f1 = FCCFormulation(load_case("case5"))
    J1_ = f1.phi_q(f1.initial_guess()[None], np.array([0.0]))[0]
    assert dependent_constraints(f1, J1_) == []
    # The rank deficiency they report is the true one.
    assert np.linalg.matrix_rank(J) == J.shape[0] - len(deps)


def test_library_raises_the_same_located_error(tmp_path):
    path = tmp_path / "locked.toml"
    path.write_text(edited(("[[drivers]]", LOCKING + "[[drivers]]")))
    import mskqp

    with pytest.raises(KinematicsError, match=re.escape(f"{path}: the model is over-constrained")):
        mskqp.solve(path)


FLIPPED = edited(("orientation = [1.0, 0.0, 0.0, 0.0]\nlength = 1.0\nradius = 0.025\n\n[[joints]]",
               "orientation = [0.0, 0.0, 1.0, 0.0]\nlength = 1.0\nradius = 0.025\n\n[[joints]]"))


@pytest.mark.parametrize("form", ["fcc", "euler"])
def test_a_flipped_initial_pose_is_refused_where_newton_assembles(tmp_path, form):
    # Newton from a pose half a turn off lands where sin(θ - θ(t)) = 0 as well: refused.
    path = tmp_path / "model.toml"
    path.write_text(FLIPPED)
    case = load_case(path)
    f = formulation_for(case, form)
    with pytest.raises(KinematicsError, match="assembled driver 'theta_J1' 180° away from its "
                                              "prescribed angle: the initial pose is flipped"):
        analyse(f, case.motion.analysis.times, closed_form=False)
    # The closed-form tree motion starts from the drivers, not from the file's guess.
    motion = analyse(f, case.motion.analysis.times)
    assert np.allclose(f.driver_cosines(motion.q, motion.t), 1.0, rtol=0, atol=1e-12)


@pytest.mark.parametrize("label", ["driver on a locked angle", "free spin (singular)",
                                   "points meet in motion", "overflow"])
def test_kinematic_faults_read_the_same_in_euler_parameters(tmp_path, capsys, label):
    _, text, key, expected = next(f for f in FAULTS if f[0] == label)
    err = _run_fault(tmp_path, text, capsys, ("--formulation", "euler"))
    where = f"mskqp: error: {tmp_path / 'model.toml'}: " + (f"{key}: " if key else "")
    assert err.startswith(where) and expected in err, err
