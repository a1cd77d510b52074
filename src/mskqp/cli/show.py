"""``mskqp show``: print a model (a shipped case or a case file)."""

from __future__ import annotations

import argparse
import math

from ..kinematics.fcc import FCCFormulation
from ..kinematics.topology import muscle_driven, spanned_joints
from ..pipeline.cases import load_case
from ..model.schema import Case, Driver


def _vec(v) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def _law(d: Driver) -> str:
    deg = math.degrees
    if d.law == "constant":
        return f"constant {deg(d.offset):.4g}°"
    span = " for 0 ≤ t ≤ T/2, else the offset" if d.law == "half_sine" else ""
    sign = "-" if d.amplitude < 0 else "+"
    return (f"{d.law}: {deg(d.offset):.4g}° {sign} "
            f"{abs(deg(d.amplitude)):.4g}°·sin(2πt/{d.period:g} s"
            + (f" + {deg(d.phase):.4g}°" if d.phase else "") + f"){span}")


def degrees_of_freedom(case: Case) -> int:
    """Degrees of freedom of the joints alone: coordinates minus body and joint constraints
    (FCC-GRB, whose constraint set has no redundant equations)."""
    f = FCCFormulation(case)
    return f.n - sum(c.kind in ("body", "joint") for c in f.constraints)


def describe(case: Case) -> str:
    """Bodies, joints, drivers, degrees of freedom and MTUs of ``case``, as text."""
    out = [f"{case.name}: {case.description}"]
    if case.source:
        out.append(f"model file: {case.source}")
    a = case.analysis
    out.append(f"analysis: t = {a.t_start:g} … {a.t_end:g} s at {a.rate:g} Hz "
               f"({len(a.times)} frames); gravity {_vec(case.gravity)} m/s²; "
               f"specific tension {case.specific_tension:g} Pa")
    out.append(f"\nbodies ({len(case.bodies)}):")
    for b in case.bodies:
        size = "".join(f", {k} {v:g} m" for k, v in (("length", b.length), ("radius", b.radius))
                       if v is not None)
        out.append(f"  {b.name}: mass {b.mass:g} kg, principal inertia {_vec(b.inertia)} kg·m²"
                   f"{size}")
    out.append(f"\njoints ({len(case.joints)}):")
    for j in case.joints:
        axes = "".join(f", {k} {_vec(getattr(j, k))}" for k in ("axis1", "axis2")
                       if getattr(j, k) is not None)
        out.append(f"  {j.name}: {j.type} {j.body1} {_vec(j.point1)} m – {j.body2} "
                   f"{_vec(j.point2)} m{axes}")
    dof = degrees_of_freedom(case)
    out.append(f"\ndegrees of freedom: {dof}; drivers ({len(case.drivers)}):")
    for d in case.drivers:
        role = "muscle-driven (λ* = 0)" if muscle_driven(case, d) else "may supply a moment"
        out.append(f"  {d.name}: {d.joint}.{d.coordinate}, {_law(d)}; {role}")
    out.append(f"\nforces ({len(case.forces)}):" if case.forces else "\nforces: none")
    for f in case.forces:
        out.append(f"  {f.name}: {_vec(f.vector)} N (global) at {f.body} {_vec(f.point)} m")
    out.append(f"\nMTUs ({len(case.mtus)}):")
    for m in case.mtus:
        out.append(f"  {m.name}: F0 {m.F0:g} N, l0 {m.l0:.6g} m, l_s {m.l_s:.6g} m, "
                   f"α0 {math.degrees(m.alpha0):.4g}°, v0 {m.v0:.6g} m/s, curves {m.curves}; "
                   f"spans {', '.join(spanned_joints(case, m.name)) or 'no joint'}")
        for k, p in enumerate(m.points):
            role = "origin" if k == 0 else "insertion" if k == len(m.points) - 1 else "via point"
            out.append(f"      {role:<9} {p.body} {_vec(p.local)} m")
    return "\n".join(out)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("show", help="print a model: bodies, joints, drivers, MTUs",
                       description="Print a model's bodies, joints, drivers, degrees of freedom "
                                   "and MTUs with their parameters and the joints they span.")
    p.add_argument("case", help="a shipped case name (case1 … case5) or a case file (.toml)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    print(describe(load_case(args.case)))
    return 0
