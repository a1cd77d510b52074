"""Which joints MTUs span and which drivers are muscle-driven, from the body graph."""

from __future__ import annotations


from support import with_model
from mskqp import load_case
from mskqp.kinematics.topology import muscle_driven, spanned_joints
from mskqp.model import Joint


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
