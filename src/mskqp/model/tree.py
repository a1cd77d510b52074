"""The joints of a model in tree order, parent before child, from the ground outwards.

A model is a tree when every body hangs from the ground through exactly one chain of
joints, each with ``body1`` on the ground side. The closed-form kinematics of fully
driven trees and the OpenSim export (whose joints are parent-child) both walk the
joints in this order; a model that is no such tree is told apart with the reason.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from .schema import GROUND, Joint, Model


@dataclass(frozen=True)
class TreeOrder:
    """``joints`` in parent-before-child order, or, when the model is not a tree from the
    ground, ``problem``: the item at fault (``joints.NAME`` or ``bodies.NAME``) and why."""

    joints: tuple[Joint, ...]
    problem: tuple[str, str] | None = None


@lru_cache(maxsize=64)
def tree_order(model: Model) -> TreeOrder:
    """The tree order of ``model``'s joints (see :class:`TreeOrder`)."""
    placed, order, pending = {GROUND}, [], list(model.joints)
    while pending:
        ready = [j for j in pending if j.body1 in placed]
        if not ready:
            j = pending[0]
            if j.body2 in placed:
                return TreeOrder(tuple(order), (f"joints.{j.name}", "body1 must be on the ground "
                                 "side of the joint; swap body1 and body2 (and their points and "
                                 "axes)"))
            return TreeOrder(tuple(order), (f"joints.{j.name}", f"body '{j.body1}' is not "
                             "connected to the ground"))
        for j in ready:
            if j.body2 in placed:
                return TreeOrder(tuple(order), (f"joints.{j.name}", "this joint closes a loop"))
            placed.add(j.body2)
            order.append(j)
            pending.remove(j)
    missing = [b.name for b in model.bodies if b.name not in placed]
    if missing:
        return TreeOrder(tuple(order), (f"bodies.{missing[0]}", "has no joint to the ground"))
    return TreeOrder(tuple(order))
