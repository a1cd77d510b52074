"""Which joints the MTUs span, from the body graph of the model."""

from __future__ import annotations

from ..model.schema import Case, Driver, Joint


def _side(case: Case, cut: Joint) -> set[str]:
    """Bodies connected to ``cut.body2`` once joint ``cut`` is removed."""
    seen, stack = {cut.body2}, [cut.body2]
    while stack:
        body = stack.pop()
        for j in case.joints:
            if j is cut or body not in (j.body1, j.body2):
                continue
            other = j.body2 if body == j.body1 else j.body1
            if other not in seen:
                seen.add(other)
                stack.append(other)
    return seen


def spanned_joints(case: Case, mtu_name: str) -> list[str]:
    """Joints an MTU crosses: its path has points on both sides of the joint.

    A joint inside a closed loop has no sides; it counts as spanned when the
    MTU's points are not all on one body.
    """
    mtu = next(m for m in case.mtus if m.name == mtu_name)
    bodies = {p.body for p in mtu.points}
    out = []
    for joint in case.joints:
        side = _side(case, joint)
        loop = joint.body1 in side
        if (loop and len(bodies) > 1) or (not loop and bodies & side and bodies - side):
            out.append(joint.name)
    return out


def muscle_driven(case: Case, driver: Driver) -> bool:
    """Whether a driver's multiplier is a λ* (explicit in the file, else from spanning)."""
    if driver.muscle_driven is not None:
        return driver.muscle_driven
    return any(driver.joint in spanned_joints(case, m.name) for m in case.mtus)


__all__ = ["spanned_joints", "muscle_driven"]
