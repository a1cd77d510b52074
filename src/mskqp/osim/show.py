"""What ``mskqp show MODEL.osim`` prints: an OpenSim model's coordinates, muscles and other
actuators, and which free coordinates each muscle's path spans."""

from __future__ import annotations

import math

from .engine import OsimModel


def _range(c) -> str:
    lo, hi = c.range
    if c.motion == "rotational":
        return f"{math.degrees(lo):.4g} … {math.degrees(hi):.4g}°"
    return f"{lo:.4g} … {hi:.4g} m"


def describe(model: OsimModel) -> str:
    """The model's coordinates (joint, motion type, status, range), its muscles (class,
    parameters, control bounds, the free coordinates they span) and other actuators."""
    out = [f"{model.name}: OpenSim model", f"model file: {model.path}",
           f"\ncoordinates ({len(model.coordinates)}; {len(model.free)} free):"]
    for c in model.coordinates:
        out.append(f"  {c.name}: joint {c.joint}, {c.motion}, {c.status}, range {_range(c)}")
    out.append(f"\nmuscles ({len(model.muscles)}):")
    for m in model.muscles:
        out.append(f"  {m.name}: {m.kind}, F0 {m.max_isometric_force:g} N, l0 "
                   f"{m.optimal_fiber_length:.6g} m, l_s {m.tendon_slack_length:.6g} m, α0 "
                   f"{math.degrees(m.pennation_angle):.4g}°, v_max "
                   f"{m.max_contraction_velocity:g} l0/s, control {m.min_control:g} … "
                   f"{m.max_control:g}; spans {', '.join(m.spans) or 'no free coordinate'}")
    out.append(f"\nother actuators ({len(model.actuators)}):" if model.actuators
               else "\nother actuators: none")
    for a in model.actuators:
        out.append(f"  {a.name}: {a.kind} on {a.acts_on}, optimal force {a.optimal_force:g}, "
                   f"control {a.min_control:g} … {a.max_control:g}"
                   + ("; residual" if a.residual else ""))
    return "\n".join(out)
