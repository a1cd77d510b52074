"""Property-based tests (hypothesis).

Random valid models: chains of 2-6 bodies hung from a grounded first body, each joint
revolute (one driver), universal (two drivers) or fixed (not the second); spherical
joints cannot be driven, so they appear only among the corrupted files. One to four
MTUs per model, each across a joint that moves, from a random body (or the ground) to
a body further down with via points on the bodies between, all on short radial arms so
no path ever folds onto itself; reserves keep every motion feasible. For each: constraint
and path Jacobians match central differences, every frame certifies, and the full and
reduced forms agree.

Random corruptions of the shipped case files: every one gives exit code 0, 1 or
the one-line error of an input fault (exit 2, nothing written); never a traceback,
never a hang (an alarm bounds each example).
"""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

import mskqp
from support import case_text, solver_for, time_bound
from mskqp.cli import main
from mskqp.kinematics.fcc import FCCFormulation
from mskqp import shipped_cases
from mskqp.model import parse_case
from mskqp.muscles import path_kinematics

H = 1e-6
# Derandomized (the same examples on every run) and without shrinking, so that CI time
# stays bounded; a failure prints its example, which reproduces it.
FAST = settings(deadline=None, derandomize=True, database=None,
                phases=(Phase.explicit, Phase.generate),
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
# A fallback chain, as users are advised to give: ProxQP's tight profile alone passed 400
# random examples (with reserves unscaled and λ* boxed beside them, it missed frames in
# about 1 of 100: the examples that made mskqp scale them and drop the box).
CHAIN = ["proxqp:high", "clarabel:tight"]


def _vec(v) -> str:
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


@st.composite
def chain_models(draw) -> str:
    """A random valid chain as TOML text (see the module docstring)."""
    nb = draw(st.integers(2, 6))
    length = [draw(st.floats(0.3, 1.0)) for _ in range(nb)]
    lines = ['name = "chain"', "[analysis]", "t_end = 0.2", "rate = 50.0"]
    top = 0.0
    centre = []
    for i in range(nb):
        a, b, c = (draw(st.floats(0.01, 0.2)) for _ in range(3))
        centre.append(top - length[i] / 2)
        lines += ["[[bodies]]", f'name = "b{i}"', f"mass = {draw(st.floats(0.5, 5.0))!r}",
                  # principal moments from second moments J: I_x = J_y + J_z, … (always valid)
                  f"inertia = {_vec((b + c, a + c, a + b))}",
                  f"position = {_vec((0.0, 0.0, centre[-1]))}"]
        top -= length[i]
    lines += ["[[joints]]", 'name = "J0"', 'type = "fixed"', 'body1 = "ground"', 'body2 = "b0"',
              f"point2 = {_vec((0, 0, length[0] / 2))}"]
    drivers, moving = [], []
    for i in range(1, nb):
        # J1 moves, so that every model has a joint for its MTUs to span
        kind = draw(st.sampled_from(["revolute", "universal"] + ["fixed"] * (i > 1)))
        if kind != "fixed":
            moving.append(i)
        lines += ["[[joints]]", f'name = "J{i}"', f'type = "{kind}"', f'body1 = "b{i - 1}"',
                  f'body2 = "b{i}"', f"point1 = {_vec((0, 0, -length[i - 1] / 2))}",
                  f"point2 = {_vec((0, 0, length[i] / 2))}"]
        if kind == "revolute":
            axis = draw(st.sampled_from([(1, 0, 0), (0, 1, 0), (1, 1, 0), (0.3, 1, 0.2)]))
            lines.append(f"axis1 = {_vec(axis)}")
            drivers.append((f"J{i}", "axis1"))
        elif kind == "universal":
            arms = draw(st.sampled_from([((1, 0, 0), (0, 1, 0)), ((0, 1, 0), (1, 0, 0))]))
            lines += [f"axis1 = {_vec(arms[0])}", f"axis2 = {_vec(arms[1])}"]
            drivers += [(f"J{i}", "axis1"), (f"J{i}", "axis2")]
    for n, (joint, coordinate) in enumerate(drivers):
        lines += ["[[drivers]]", f'name = "d{n}"', f'joint = "{joint}"', 'law = "sine"',
                  f'coordinate = "{coordinate}"',
                  f"amplitude_deg = {draw(st.floats(-35.0, 35.0))!r}",
                  f"period = {draw(st.floats(0.5, 4.0))!r}"]
    for m in range(draw(st.integers(1, 4))):
        spans = draw(st.sampled_from(moving))  # a joint that moves: Jk joins b(k-1) and bk
        start = draw(st.integers(-1, spans - 1))  # -1: the ground
        end = draw(st.integers(spans, nb - 1))
        points, prev = [], None
        for body in range(start, end + 1):
            if body > start and body < end and not draw(st.booleans()):
                continue  # a via point on this body, or not
            rho, phi = draw(st.floats(0.02, 0.05)), draw(st.floats(0.0, 2 * math.pi))
            if body < 0:
                local = (rho * math.cos(phi), rho * math.sin(phi), draw(st.floats(0.05, 0.3)))
                where = ("ground", local)
                glob = np.array(local)
            else:
                z = draw(st.floats(-0.35, 0.35)) * length[body]
                local = (rho * math.cos(phi), rho * math.sin(phi), z)
                where = (f"b{body}", local)
                glob = np.array([local[0], local[1], centre[body] + z])
            points.append(where)
            # path length at t = 0, where every body hangs straight with identity frames
            prev_len = 0.0 if prev is None else float(np.linalg.norm(glob - prev))
            prev = glob
            if len(points) == 1:
                l_mt = 0.0
            l_mt += prev_len
        l0 = l_mt / draw(st.floats(0.85, 1.1))  # l_s = 0, α0 = 0: l̃(0) = l_MT/l0
        lines += ["[[mtus]]", f'name = "m{m}"', f"F0 = {draw(st.floats(50.0, 1000.0))!r}",
                  f"l0 = {l0!r}", "l_s = 0.0", "alpha0_deg = 0.0", "points = ["]
        lines += [f'  {{ body = "{b}", local = {_vec(p)} }},' for b, p in points] + ["]"]
    return "\n".join(lines) + "\n"


def _fd_columns(fun, x: np.ndarray) -> np.ndarray:
    return np.stack([(fun(x + H * e) - fun(x - H * e)) / (2 * H) for e in np.eye(len(x))], -1)


@settings(FAST, max_examples=30)
# Reserves of optimal forces 10 to 100 N·m: cheap, they take a large share of the moments.
@given(text=chain_models(), optimal_force=st.floats(10.0, 100.0),
       seed=st.integers(0, 2**32 - 1))
def test_random_chains_certify_and_their_derivatives_match(text, optimal_force, seed):
    case = parse_case(tomllib.loads(text))
    f = FCCFormulation(case)
    rng = np.random.default_rng(seed)
    q = f.initial_guess() + 0.2 * rng.standard_normal(f.n)
    T = np.array([0.13])
    # Φ is quadratic in q: central differences are exact up to rounding (~1e-16/H)
    J_fd = _fd_columns(lambda x: f.phi(x[None], T)[0], q)
    assert np.max(np.abs(f.phi_q(q[None], T)[0] - J_fd)) < 1e-8
    L_fd = _fd_columns(lambda x: path_kinematics(case, f, x[None], q[None]).l_mt[0], q)
    assert np.max(np.abs(path_kinematics(case, f, q[None], q[None]).L[0] - L_fd)) < 1e-7

    answers = {}
    for form in ("full", "reduced"):
        r = mskqp.solve(case, solver=solver_for(form), form=form,
                        reserves=optimal_force, polish=False, fallback=CHAIN)
        assert r.ok, r.failures[:2]
        assert np.max(r.kinematic_violation) < 1e-10
        answers[form] = (r.a, r.reserves)
    # each form within the 1e-9 activation tolerance of the exact optimum, so of each other
    assert np.max(np.abs(answers["full"][0] - answers["reduced"][0])) <= 2e-9
    assert np.allclose(answers["full"][1], answers["reduced"][1], rtol=1e-6, atol=1e-6)


# -- corrupted model files ------------------------------------------------------------
TOKENS = ["nan", "inf", "-inf", "0", "0.0", "-1", "1e308", "-1e308", "1e-308", '"text"',
          '""', "true", "[]", "[1.0, 2.0]", "[0.0, 0.0, 0.0]", "{}", '"ground"', '"body1"',
          '"J1"', '"revolute"', '"spherical"', '"fixed"', '"axis2"', "[1e308, 0.0, 0.0]"]
BASES = {name: case_text(name).replace("rate = 100.0", "rate = 10.0")
         for name in shipped_cases()}


@st.composite
def corrupted(draw) -> str:
    lines = BASES[draw(st.sampled_from(sorted(BASES)))].splitlines()
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(lines) - 1))
        how = draw(st.sampled_from(["value", "value", "value", "delete", "duplicate", "key",
                                    "swap", "truncate", "char"]))
        line = lines[i]
        if how == "value" and "=" in line:
            key = line.split("=", 1)[0]
            lines[i] = f"{key}= {draw(st.sampled_from(TOKENS) | st.floats().map(repr))}"
        elif how == "delete":
            del lines[i]
        elif how == "duplicate":
            lines.insert(i, line)
        elif how == "key" and "=" in line:
            key, rest = line.split("=", 1)
            lines[i] = key.strip()[:-1] + draw(st.sampled_from("sxe_")) + " =" + rest
        elif how == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], line
        elif how == "truncate":
            lines = lines[:i] + [line[: draw(st.integers(0, len(line)))]]
        elif how == "char":
            pos = draw(st.integers(0, len(line)))
            lines[i] = line[:pos] + draw(st.sampled_from('[]{}="#,.\\\n')) + line[pos:]
        if not lines:
            lines = [""]
    return "\n".join(lines) + "\n"


@settings(FAST, max_examples=80)
@given(text=corrupted())
def test_corrupted_files_give_a_clean_error_or_a_clean_run(tmp_path_factory, capsys, text):
    folder = tmp_path_factory.mktemp("corrupt")
    path, out = folder / "model.toml", folder / "out"
    path.write_text(text)
    with time_bound(30.0):
        code = main(["run", str(path), "--out", str(out)])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert code in (0, 1, 2)
    if code == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"mskqp: error: {path}"), err
        assert not out.exists()
    else:
        (report,) = out.iterdir()
        summary = json.loads((report / "summary.json").read_text())
        assert set(summary["files"]) == {p.name for p in report.iterdir()}


@pytest.mark.parametrize("name", shipped_cases())
def test_bases_of_the_corruptions_run_clean(tmp_path, name):
    path = tmp_path / f"{name}.toml"
    path.write_text(BASES[name])
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 0
