"""Which joints the MTUs span, from the body graph of the model."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping
from functools import lru_cache
from types import MappingProxyType

from ..model.schema import GROUND, Driver, Joint, Model

_Sides = tuple[tuple[Joint, frozenset[str], bool], ...]


@lru_cache(maxsize=64)
def joint_sides(model: Model) -> _Sides:
    """Per joint: the bodies connected to its ``body2`` once it is removed, and whether
    the joint closes a loop (its ``body1`` is then among them). One graph walk per joint
    over an adjacency list: linear in the model size per joint; once per case, as every
    driver and MTU of the model asks."""
    around: dict[str, list[tuple[int, str]]] = defaultdict(list)
    for k, j in enumerate(model.joints):
        around[j.body1].append((k, j.body2))
        around[j.body2].append((k, j.body1))
    out = []
    for cut, joint in enumerate(model.joints):
        seen, stack = {joint.body2}, [joint.body2]
        while stack:
            for k, other in around[stack.pop()]:
                if k != cut and other not in seen:
                    seen.add(other)
                    stack.append(other)
        out.append((joint, frozenset(seen), joint.body1 in seen))
    return tuple(out)


def ungrounded_bodies(model: Model) -> list[str]:
    """The bodies no chain of joints connects to the ground (in model order)."""
    around: dict[str, set[str]] = defaultdict(set)
    for j in model.joints:
        around[j.body1].add(j.body2)
        around[j.body2].add(j.body1)
    seen, stack = {GROUND}, [GROUND]
    while stack:
        for other in around[stack.pop()] - seen:
            seen.add(other)
            stack.append(other)
    return [b.name for b in model.bodies if b.name not in seen]


def _spanned(bodies: set[str], sides: _Sides) -> list[str]:
    return [joint.name for joint, side, loop in sides
            if (loop and len(bodies) > 1) or (not loop and bodies & side and bodies - side)]


def spanned_joints(model: Model, mtu_name: str) -> list[str]:
    """Joints an MTU crosses: its path has points on both sides of the joint.

    A joint inside a closed loop has no sides; it counts as spanned when the
    MTU's points are not all on one body.
    """
    return list(spans(model)[mtu_name])


@lru_cache(maxsize=64)
def spans(model: Model) -> Mapping[str, tuple[str, ...]]:
    """The joints every MTU spans (:func:`spanned_joints`), by MTU name; once per model."""
    sides = joint_sides(model)
    return MappingProxyType({m.name: tuple(_spanned({p.body for p in m.points}, sides))
                             for m in model.mtus})


def muscle_driven(model: Model, driver: Driver) -> bool:
    """Whether a driver's multiplier is a λ* (explicit in the file, else from spanning)."""
    if driver.muscle_driven is not None:
        return driver.muscle_driven
    return any(driver.joint in joints for joints in spans(model).values())


__all__ = ["joint_sides", "spans", "spanned_joints", "muscle_driven", "ungrounded_bodies"]
