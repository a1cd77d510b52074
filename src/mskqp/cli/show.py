"""``mskqp show``: print a model (a shipped case or a case file)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..kinematics.fcc import FCCFormulation
from ..kinematics.topology import muscle_driven, spanned_joints
from ..osim.engine import OsimModel
from ..osim.show import describe as describe_osim
from ..pipeline.cases import OSIM_SUFFIX, load_case
from ..model.joint_types import JOINT_TYPES
from ..model.schema import Analysis, Case


def _vec(v) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def degrees_of_freedom(case: Case) -> int:
    """Degrees of freedom of the joints alone: coordinates minus body and joint constraints
    (FCC-GRB, whose constraint set has no redundant equations)."""
    f = FCCFormulation(case)
    return f.n - sum(c.kind in ("body", "joint") for c in f.constraints)


def describe(case: Case) -> str:
    """Bodies, joints, drivers, degrees of freedom and MTUs of ``case``, as text."""
    out = [f"{case.name}: {case.model.description}"]
    if case.model.source:
        out.append(f"model file: {case.model.source}")
    a = case.motion.analysis
    rate = f"{a.rate:g} Hz" if isinstance(a, Analysis) else a.text()
    out.append(f"analysis: t = {a.t_start:g} … {a.t_end:g} s at {rate} "
               f"({len(a.times)} frames); gravity {_vec(case.model.gravity)} m/s²; "
               f"specific tension {case.model.specific_tension:g} Pa")
    if case.motion.recording:
        out.append(case.motion.recording.text())
    out.append(f"\nbodies ({len(case.model.bodies)}):")
    for b in case.model.bodies:
        size = "".join(f", {k} {v:g} m" for k, v in (("length", b.length), ("radius", b.radius))
                       if v is not None)
        out.append(f"  {b.name}: mass {b.mass:g} kg, principal inertia {_vec(b.inertia)} kg·m²"
                   f"{size}")
    out.append(f"\njoints ({len(case.model.joints)}):")
    for j in case.model.joints:
        out.append(f"  {JOINT_TYPES[j.type].text(j)}")
    dof = degrees_of_freedom(case)
    out.append(f"\ndegrees of freedom: {dof}; drivers ({len(case.model.drivers)}):")
    for k, d in enumerate(case.model.drivers):
        role = "muscle-driven (λ* = 0)" if muscle_driven(case.model, d) else "may supply a moment"
        out.append(f"  {d.name}: {d.joint}.{d.coordinate}, {case.law(k).text()}; {role}")
    loads = case.motion.loads
    count = len(case.model.forces) + len(loads)
    out.append(f"\nforces ({count}):" if count else "\nforces: none")
    for f in case.model.forces:
        out.append(f"  {f.name}: {_vec(f.vector)} N (global) at {f.body} {_vec(f.point)} m")
    for load in loads:
        out.append(f"  {load.text()}")
    out.append(f"\nMTUs ({len(case.model.mtus)}):")
    for m in case.model.mtus:
        out.append(f"  {m.name}: F0 {m.F0:g} N, l0 {m.l0:.6g} m, l_s {m.l_s:.6g} m, "
                   f"α0 {math.degrees(m.alpha0):.4g}°, v0 {m.v0:.6g} m/s, curves {m.curves}; "
                   f"spans {', '.join(spanned_joints(case.model, m.name)) or 'no joint'}")
        for k, p in enumerate(m.points):
            role = "origin" if k == 0 else "insertion" if k == len(m.points) - 1 else "via point"
            out.append(f"      {role:<9} {p.body} {_vec(p.local)} m")
    return "\n".join(out)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("show", help="print a model: bodies, joints, drivers, MTUs (an OpenSim "
                                    "model: coordinates, muscles, actuators)",
                       description="Print a model's bodies, joints, drivers, degrees of freedom "
                                   "and MTUs with their parameters and the joints they span.")
    p.add_argument("case", help="a shipped case name (case1 … case5), a case file (.toml) or "
                                "an OpenSim model (.osim: its coordinates, muscles, actuators "
                                "and what spans what)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if Path(args.case).suffix.lower() == OSIM_SUFFIX:
        print(describe_osim(OsimModel(args.case)))
    else:
        print(describe(load_case(args.case)))
    return 0
