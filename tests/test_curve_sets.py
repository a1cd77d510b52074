"""The named curve sets (De Groote 2016, Thelen 2003) against their papers and OpenSim 4.6.

Paper checks compute each characteristic from the paper's own equation in the test (for
Thelen's force-velocity, the paper's forward equation, which the module inverts); OpenSim
checks build the muscle from the class and properties the set's ``opensim`` gives an MTU.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from support import opensim_or_skip, with_model

from mskqp import load_case
from mskqp.model.schema import MTU
from mskqp.curves import CURVE_SETS, DE_GROOTE_2016, SILVA_2003, THELEN_2003
from mskqp.curves import degroote2016, thelen2003
from mskqp.muscles.hill import muscle_state

OPENSIM_TOL = 1e-9  # curve values, and forces relative to F0


def mtu(curves: str, alpha0: float = 0.3, F0: float = 1000.0) -> MTU:
    """A test MTU: l0 = 0.1 m, l_s = 0.2 m, v0 = 1 m/s (10 l0/s)."""
    return MTU("m", F0, 0.1, 0.2, alpha0, 1.0, load_case("case1").model.mtus[0].points, curves)


def test_registry_keeps_silva_the_default():
    assert list(CURVE_SETS) == ["silva2003", "degroote2016", "thelen2003"]
    assert MTU.__dataclass_fields__["curves"].default == "silva2003"
    assert SILVA_2003.opensim is None  # exported as Millard with its own curves
    for name, module in (("degroote2016", degroote2016), ("thelen2003", thelen2003)):
        assert CURVE_SETS[name] is module.CURVES and CURVE_SETS[name].name == name


# --- De Groote et al. 2016, supplementary material ---------------------------------------

# the supplement's table of constants, three decimals
TABLE_B = ((0.815, 1.055, 0.162, 0.063), (0.433, 0.717, -0.030, 0.200),
           (0.100, 1.000, 0.354, 0.000))
TABLE_D = (-0.318, -8.149, -0.374, 0.886)


def paper_active(l, b):
    return sum(b1 * math.exp(-0.5 * (l - b2) ** 2 / (b3 + b4 * l) ** 2) for b1, b2, b3, b4 in b)


def paper_velocity(v, d):
    d1, d2, d3, d4 = d
    t = d2 * v + d3
    return d1 * math.log(t + math.sqrt(t * t + 1.0)) + d4


def test_degroote_constants_are_the_table_at_full_precision():
    for row, table_row in zip(degroote2016.ACTIVE_FORCE_LENGTH, TABLE_B):
        for value, table in zip(row, table_row):
            assert abs(value - table) <= 0.0005 + 1e-15  # the table's rounding
    _, d2, d3, _ = degroote2016.FORCE_VELOCITY
    assert (d2, d3) == TABLE_D[1:3]
    assert degroote2016.PASSIVE_SHAPE == 4.0 and degroote2016.PASSIVE_STRAIN == 0.6


def test_degroote_curves_pass_through_their_defining_points():
    b, d = degroote2016.ACTIVE_FORCE_LENGTH, degroote2016.FORCE_VELOCITY
    # b11, d1 and d4 are solved for these points; the table's rounded values miss them
    assert paper_active(1.0, b) == pytest.approx(1.0, abs=1e-15)
    assert paper_velocity(0.0, d) == pytest.approx(1.0, abs=1e-15)
    assert paper_velocity(-1.0, d) == pytest.approx(0.0, abs=1e-15)
    assert paper_active(1.0, TABLE_B) == pytest.approx(0.99933, abs=1e-5)
    assert paper_velocity(0.0, TABLE_D) == pytest.approx(1.00232, abs=1e-5)
    assert paper_velocity(-1.0, TABLE_D) == pytest.approx(0.01208, abs=1e-5)
    c = DE_GROOTE_2016
    assert c.f_l(1.0) == pytest.approx(1.0, abs=1e-15)
    assert c.f_v(0.0) == pytest.approx(1.0, abs=1e-15)
    assert c.f_v(-1.0) == pytest.approx(0.0, abs=1e-15)
    assert c.f_pe(1.0 + 0.6) == pytest.approx(1.0, abs=1e-14)  # F0 at the strain ε0
    assert c.f_pe(0.2) == pytest.approx(0.0, abs=1e-15)


def test_degroote_curves_are_the_supplement_formulas():
    b, d = degroote2016.ACTIVE_FORCE_LENGTH, degroote2016.FORCE_VELOCITY
    ls = np.linspace(0.3, 1.9, 161)
    vs = np.linspace(-1.0, 1.5, 126)
    assert np.allclose(DE_GROOTE_2016.f_l(ls), [paper_active(x, b) for x in ls], rtol=0, atol=1e-15)
    # the module's asinh is the supplement's logarithm (which loses digits for d2·ṽ + d3 ≪ 0)
    assert np.allclose(DE_GROOTE_2016.f_v(vs), [paper_velocity(x, d) for x in vs],
                       rtol=0, atol=1e-13)
    # faster than the maximum contraction velocity the muscle gives no force (not < 0)
    assert np.all(DE_GROOTE_2016.f_v(np.array([-1.01, -1.5, -3.0])) == 0.0)
    assert np.all(np.diff(DE_GROOTE_2016.f_v(vs)) > 0)
    # passive: the supplement's (E − 1)/(D − 1), E = exp(4(l̃ − 1)/0.6), D = e⁴, shifted to
    # (E − c)/(D − c) with c = E(0.2): the two differ by (1 − c)(D − E)/((D − c)(D − 1))
    E, D = np.exp(4.0 * (ls - 1.0) / 0.6), math.exp(4.0)
    cc = math.exp(4.0 * (0.2 - 1.0) / 0.6)
    paper = (E - 1.0) / (D - 1.0)
    assert np.allclose(DE_GROOTE_2016.f_pe(ls) - paper,
                       (1.0 - cc) * (D - E) / ((D - cc) * (D - 1.0)), rtol=0, atol=1e-15)
    assert DE_GROOTE_2016.f_pe(1.0) == pytest.approx((1.0 - cc) / (D - cc), abs=1e-16)  # 0.0182


def test_degroote_width_scale_stretches_the_active_curve_about_the_optimum():
    wide = degroote2016.curve_set(width_scale=1.5)
    ls = np.linspace(0.4, 1.8, 15)
    assert np.allclose(wide.f_l(ls), DE_GROOTE_2016.f_l((ls - 1.0) / 1.5 + 1.0), rtol=0,
                       atol=1e-15)
    with pytest.raises(ValueError, match="width_scale"):
        degroote2016.curve_set(width_scale=0.9)


# --- Thelen 2003 ---------------------------------------------------------------------------

def thelen_velocity(F, a=1.0, f_l=1.0, A_f=0.25, F_len=1.4):
    """Thelen 2003 eqs. 6-7: normalised fibre velocity (in V_max) at muscle force F (in F0)."""
    afl = a * f_l
    b = afl + F / A_f if F <= afl else (2.0 + 2.0 / A_f) * (afl * F_len - F) / (F_len - 1.0)
    return (0.25 + 0.75 * a) * (F - afl) / b


def test_thelen_force_length_curves_at_the_papers_points():
    c, gamma = THELEN_2003, 0.45
    assert c.f_l(1.0) == 1.0
    for side in (-1.0, 1.0):  # the Gaussian falls to 1/e at √γ from the optimum
        assert c.f_l(1.0 + side * math.sqrt(gamma)) == pytest.approx(math.exp(-1.0), abs=1e-15)
    assert c.f_pe(1.0) == 0.0 and c.f_pe(0.8) == 0.0  # no push below the optimal length
    assert c.f_pe(1.0 + 0.6) == pytest.approx(1.0, abs=1e-14)  # F0 at the strain ε0 = 0.6
    ls = np.linspace(1.0, 1.8, 81)
    paper = (np.exp(5.0 * (ls - 1.0) / 0.6) - 1.0) / (math.exp(5.0) - 1.0)
    assert np.allclose(c.f_pe(ls), paper, rtol=1e-15, atol=0)


def test_thelen_force_velocity_inverts_the_papers_equations():
    c = THELEN_2003
    f_star = 0.95 * 1.4
    for F in np.linspace(0.0, f_star, 134)[:-1]:
        v = thelen_velocity(F)
        assert c.f_v(v) == pytest.approx(F, rel=1e-14, abs=1e-15)
        # at full activation the curve does not depend on f_l: the force scales with it
        assert thelen_velocity(0.7 * F, f_l=0.7) == pytest.approx(v, rel=1e-14, abs=1e-16)
    assert c.f_v(-1.0) == 0.0 and c.f_v(-1.4) == 0.0 and c.f_v(0.0) == 1.0
    # beyond 0.95 F_len: the straight line that leaves the curve there with its slope
    v_star, h = thelen_velocity(f_star), 1e-5
    slope = 2 * h / (thelen_velocity(f_star + h) - thelen_velocity(f_star - h))  # dF/dṽ, O(h²)
    assert c.f_v(v_star) == pytest.approx(f_star, abs=1e-14)
    for dv in (0.1, 0.5, 2.0):
        assert c.f_v(v_star + dv) == pytest.approx(f_star + slope * dv, rel=1e-8)


def test_thelen_parameters_are_checked():
    with pytest.raises(ValueError, match="max_lengthening"):
        thelen2003.curve_set(max_lengthening=1.0)
    with pytest.raises(ValueError, match="extrapolation"):
        thelen2003.curve_set(extrapolation=0.5)


# --- OpenSim 4.6 ---------------------------------------------------------------------------

def one_muscle_model(osim, unit: MTU):
    """A body on a slider whose coordinate is the MTU length (m): the path runs from the
    ground origin to the body origin. Returns (model, state, muscle, coordinate)."""
    spec = CURVE_SETS[unit.curves].opensim(unit)
    model = osim.Model()
    body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(0.1))
    model.addBody(body)
    joint = osim.SliderJoint("slider", model.getGround(), body)
    model.addJoint(joint)
    muscle = getattr(osim, spec.class_name)()
    muscle.setName(unit.name)
    for name, value in spec.properties.items():
        getattr(muscle, "set_" + name)(value)
    muscle.addNewPathPoint("origin", model.getGround(), osim.Vec3(0))
    muscle.addNewPathPoint("insertion", body, osim.Vec3(0))
    model.addForce(muscle)
    state = model.initSystem()
    muscle = getattr(osim, spec.class_name).safeDownCast(model.getMuscles().get(0))
    for name, value in spec.properties.items():  # as written, as read back
        assert getattr(muscle, "get_" + name)() == value, name
    return model, state, muscle, joint.getCoordinate()


@pytest.mark.parametrize("width_scale, passive_strain", [(1.0, 0.6), (1.5, 0.45)])
def test_degroote_curves_match_opensim(width_scale, passive_strain):
    osim = opensim_or_skip()
    curves = degroote2016.curve_set(width_scale, passive_strain)
    muscle = osim.DeGrooteFregly2016Muscle()
    muscle.set_active_force_width_scale(width_scale)
    muscle.set_passive_fiber_strain_at_one_norm_force(passive_strain)
    ls = np.linspace(0.25, 1.9, 331)
    vs = np.linspace(-1.0, 1.5, 251)  # OpenSim's stated domain is [-1, 1]
    fl = [muscle.calcActiveForceLengthMultiplier(x) for x in ls]
    fpe = [muscle.calcPassiveForceMultiplier(x) for x in ls]
    fv = [osim.DeGrooteFregly2016Muscle.calcForceVelocityMultiplier(x) for x in vs]
    assert np.abs(curves.f_l(ls) - fl).max() < OPENSIM_TOL
    assert np.abs(curves.f_pe(ls) - fpe).max() < OPENSIM_TOL
    assert np.abs(curves.f_v(vs) - fv).max() < OPENSIM_TOL
    # below ṽ = -1 OpenSim's curve goes negative; mskqp's stays at 0
    assert osim.DeGrooteFregly2016Muscle.calcForceVelocityMultiplier(-1.2) < 0


def test_thelen_curves_match_opensim():
    osim = opensim_or_skip()
    unit = mtu("thelen2003", alpha0=0.0, F0=1.0)  # l̃ = 1 at l_MT = 0.3 m, ṽ = v_MT / (1 m/s)
    model, state, muscle, q = one_muscle_model(osim, unit)
    ls = np.linspace(0.5, 1.8, 131)
    fl, fpe = [], []
    for x in ls:  # the fibre length is a state of OpenSim's (compliant-tendon) Thelen muscle
        muscle.setFiberLength(state, x * unit.l0)
        model.realizeVelocity(state)
        fl.append(muscle.getActiveForceLengthMultiplier(state))
        fpe.append(muscle.getPassiveForceMultiplier(state))
    assert np.abs(THELEN_2003.f_l(ls) - fl).max() < OPENSIM_TOL
    assert np.abs(THELEN_2003.f_pe(ls) - fpe).max() < OPENSIM_TOL
    vs = np.linspace(-1.3, 2.0, 331)
    fv = []
    for v in vs:  # at l̃ = 1, α = 0, F0 = 1 N the rigid-tendon capacity is f_v
        q.setValue(state, 0.3)
        q.setSpeedValue(state, v * unit.v0)
        model.realizeVelocity(state)
        fv.append(muscle.calcInextensibleTendonActiveFiberForce(state, 1.0))
    # OpenSim inverts eqs. 6-7 by Newton iteration to 1e-6 in ṽ, then one more step
    assert np.abs(THELEN_2003.f_v(vs) - fv).max() < OPENSIM_TOL


POSES = [(0.27, 0.3), (0.29, -0.95), (0.30, 0.0), (0.31, -0.5), (0.33, 0.9), (0.35, -0.2)]


def test_rigid_tendon_forces_match_opensim():
    """mskqp's capacity and passive force of pennated MTUs (α0 = 0.3 rad), both sets in one
    case, against OpenSim's muscles at the same MTU lengths (m) and speeds (m/s)."""
    osim = opensim_or_skip()
    units = (mtu("degroote2016"), mtu("thelen2003"))
    case = with_model(load_case("case1"), mtus=units)
    l_mt = np.array([[p[0], p[0]] for p in POSES])
    v_mt = np.array([[p[1], p[1]] for p in POSES])
    s = muscle_state(case, l_mt, v_mt, np.zeros(len(POSES)))
    F_mt = s.forces(np.ones_like(l_mt))["F_mt"]
    assert 0.6 < s.l_tilde.min() and s.l_tilde.max() < 1.6 and np.abs(s.v_tilde).max() > 0.9
    for i, unit in enumerate(units):
        model, state, muscle, q = one_muscle_model(osim, unit)
        tol = OPENSIM_TOL * unit.F0
        for k, (length, speed) in enumerate(POSES):
            q.setValue(state, length)
            q.setSpeedValue(state, speed)
            if unit.curves == "thelen2003":
                muscle.setFiberLength(state, s.l_m[k, i])  # its state: put it where a rigid one is
            muscle.setActivation(state, 1.0)
            model.realizeDynamics(state)
            capacity = muscle.calcInextensibleTendonActiveFiberForce(state, 1.0)
            assert muscle.getPennationAngle(state) == pytest.approx(s.alpha[k, i], abs=1e-15)
            assert muscle.getPassiveFiberForce(state) == pytest.approx(s.F_pe[k, i], abs=tol)
            assert muscle.getPassiveFiberForceAlongTendon(state) == pytest.approx(
                s.F_pe[k, i] * s.cos_alpha[k, i], abs=tol)
            if unit.curves == "thelen2003":  # along the tendon, as mskqp's
                assert capacity == pytest.approx(s.f_hat_ce[k, i] * s.cos_alpha[k, i], abs=tol)
            else:  # along the fibre: the force OpenSim's static optimization puts on the path
                assert capacity == pytest.approx(s.f_hat_ce[k, i], abs=tol)
                assert muscle.getActiveFiberForceAlongTendon(state) == pytest.approx(
                    s.f_hat_ce[k, i] * s.cos_alpha[k, i], abs=tol)
                assert muscle.getTendonForce(state) == pytest.approx(F_mt[k, i], abs=tol)


def test_opensim_thelen_muscle_has_no_rigid_tendon_option():
    """Why thelen2003 exports a compliant tendon: OpenSim 4.6 refuses the flag."""
    osim = opensim_or_skip()
    muscle = osim.Thelen2003Muscle()
    muscle.set_ignore_tendon_compliance(True)
    model = osim.Model()
    model.addForce(muscle)
    muscle.addNewPathPoint("o", model.getGround(), osim.Vec3(0))
    muscle.addNewPathPoint("i", model.getGround(), osim.Vec3(1, 0, 0))
    with pytest.raises(RuntimeError, match="ignore_tendon_compliance"):
        model.initSystem()


def test_opensim_properties_of_an_mtu():
    unit = mtu("degroote2016")
    for curves in (DE_GROOTE_2016, THELEN_2003):
        p = curves.opensim(unit).properties
        assert (p["max_isometric_force"], p["optimal_fiber_length"], p["tendon_slack_length"],
                p["pennation_angle_at_optimal"]) == (1000.0, 0.1, 0.2, 0.3)
        assert p["max_contraction_velocity"] == pytest.approx(10.0, rel=1e-15)  # v0/l0, 1/s
        assert p["max_control"] == 1.0
    assert DE_GROOTE_2016.opensim(unit).properties["min_control"] == 0.0
    assert DE_GROOTE_2016.opensim(unit).properties["fiber_damping"] == 0.0
    assert THELEN_2003.opensim(unit).properties["min_control"] == 0.01


def test_several_curve_sets_in_one_case(tmp_path):
    # case 5 with E12 on De Groote's curves and E2 on Thelen's, the others on Silva's: each
    # MTU's curve values are its own set's (by the papers' formulas, evaluated here), the
    # case still certifies, and the biarticular's share of the work changes
    import mskqp
    from support import case_text

    text = case_text("case5")
    for name, curves in (("E12", "degroote2016"), ("E2", "thelen2003")):
        start = text.index(f'name = "{name}"')
        text = text[:start] + f'name = "{name}"\ncurves = "{curves}"' + \
            text[start + len(f'name = "{name}"'):]
    path = tmp_path / "mixed.toml"
    path.write_text(text)
    mixed, silva = mskqp.solve(path), mskqp.solve("case5")
    assert mixed.ok, mixed.failures[:3]
    s, names = mixed.muscles, mixed.mtu_names
    e12, e2 = names.index("E12"), names.index("E2")
    l12 = s.l_tilde[:, e12]
    assert np.allclose(s.f_l[:, e12], [paper_active(v, TABLE_B) for v in l12], atol=0.003)
    assert np.allclose(s.f_l[:, e2], np.exp(-(s.l_tilde[:, e2] - 1.0) ** 2 / 0.45), atol=1e-12)
    others = [i for i in range(len(names)) if i not in (e12, e2)]
    x = 2.25 * (s.l_tilde[:, others] - 0.95)
    assert np.allclose(s.f_l[:, others], np.exp(-x**4 - 0.25 * x**2), atol=1e-15)
    assert np.max(np.abs(mixed.a - silva.a)) > 1e-3
