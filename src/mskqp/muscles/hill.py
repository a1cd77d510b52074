"""Rigid-tendon Hill-type musculotendon model.

Symbols (per frame and MTU; SI units):
  a        activation, 0..1 (-)
  l_mt     musculotendon length (m);  v_mt its lengthening velocity (m/s)
  l_m      fibre length (m): sqrt((l_mt - l_s)² + h²) with h = l0·sin α0 (m),
           the constant fibre thickness;  alpha (rad) = atan2(h, l_mt - l_s)
  v_m      fibre velocity v_mt·cos α (m/s)
  l_tilde  l_m/l0 (-);  v_tilde  v_m/v0 (-), positive when lengthening
  f_l, f_v, f_pe  curve values (-)
  f_hat_ce maximum contractile force in the current state F0·f_l·f_v (N)
  F_ce     contractile force a·f_hat_ce (N);  F_pe passive force F0·f_pe (N)
  F_mt     MTU force (F_ce + F_pe)·cos α (N), linear in a

Two run settings change the force (``muscle_state``'s ``passive`` and ``cos_alpha``):
without passive force F_pe = 0 (OpenSim's StaticOptimization ignores it); without the
pennation projection F_mt = F_ce + F_pe, the fibre force taken along the path, as
OpenSim 4.6's StaticOptimization takes a DeGrooteFregly2016Muscle's (the fibre length
and α are the same either way).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from functools import cached_property, lru_cache

import numpy as np

from ..errors import ModelError
from ..model.schema import Case, Model
from ..curves import CURVE_SETS, CurveSet


@dataclass(frozen=True)
class MuscleState:
    """Activation-independent state of every MTU, arrays (F, nm)."""

    l_mt: np.ndarray
    v_mt: np.ndarray
    l_m: np.ndarray
    v_m: np.ndarray
    l_tilde: np.ndarray
    v_tilde: np.ndarray
    alpha: np.ndarray
    f_l: np.ndarray
    f_v: np.ndarray
    f_pe: np.ndarray
    f_hat_ce: np.ndarray
    F_pe: np.ndarray
    F0: np.ndarray
    projected: bool = True  # F_mt has the pennation's cos α (else the fibre force along the path)
    passive: bool = True  # the curve set's passive force is on (else F_pe = 0)

    @cached_property
    def cos_alpha(self) -> np.ndarray:
        """The factor from fibre force to MTU force: cos α, or 1 where not ``projected``."""
        return np.cos(self.alpha) if self.projected else np.ones_like(self.alpha)

    def __repr__(self) -> str:  # the arrays' names and shape, not their values
        names = ", ".join(f.name for f in fields(self))
        frames, mtus = self.l_mt.shape
        return f"<MuscleState: {frames} frames x {mtus} MTUs; (F, nm) arrays {names}>"

    def forces(self, a: np.ndarray) -> dict[str, np.ndarray]:
        """F_ce, F_pe and F_mt (N) for activations ``a`` (F, nm)."""
        F_ce = a * self.f_hat_ce
        return {"F_ce": F_ce, "F_pe": self.F_pe, "F_mt": (F_ce + self.F_pe) * self.cos_alpha}


@lru_cache(maxsize=64)
def mtu_parameters(model: Model) -> dict[str, np.ndarray]:
    """F0, l0, l_s, alpha0 and v0 of every MTU as read-only arrays (nm,), once per model."""
    out = {}
    for key in ("F0", "l0", "l_s", "alpha0", "v0"):
        out[key] = np.array([getattr(m, key) for m in model.mtus], dtype=float)
        out[key].flags.writeable = False
    return out


@lru_cache(maxsize=64)
def curve_groups(model: Model) -> tuple[tuple[CurveSet, slice | list[int]], ...]:
    """Each curve set of the model once, with the MTU columns it applies to (all of them,
    as a slice, in the usual case of one set)."""
    names = [m.curves for m in model.mtus]
    if len(set(names)) == 1:
        return ((CURVE_SETS[names[0]], slice(None)),)
    return tuple((CURVE_SETS[name], [i for i, n in enumerate(names) if n == name])
                 for name in dict.fromkeys(names))


def muscle_state(case: Case, l_mt: np.ndarray, v_mt: np.ndarray, t: np.ndarray,
                 passive: bool = True, cos_alpha: bool = True) -> MuscleState:
    """Fibre kinematics and curve values of every MTU of ``case``; ``passive`` False
    drops the passive force (F_pe = 0), ``cos_alpha`` False the pennation projection
    of the MTU force.

    Raises :class:`ModelError` when an MTU is at or below its tendon slack length,
    where a rigid tendon leaves the fibre length undefined.
    """
    p = mtu_parameters(case.model)
    slack = l_mt - p["l_s"]
    bad = np.argwhere(slack <= 0)
    if bad.size:
        k, i = bad[0]
        m = case.model.mtus[i]
        raise ModelError(case.model.source or case.name, f"mtus.{m.name}",
                         f"l_MT = {l_mt[k, i]:.6g} m falls to or below the tendon slack length "
                         f"l_s = {m.l_s:.6g} m at t = {t[k]:.6g} s: the rigid-tendon fibre "
                         "length is undefined; lengthen l_ref/l_s or move the path points")
    h = p["l0"] * np.sin(p["alpha0"])
    l_m = np.hypot(slack, h)
    alpha = np.arctan2(h, slack)
    v_m = v_mt * np.cos(alpha)
    l_tilde, v_tilde = l_m / p["l0"], v_m / p["v0"]
    f_l, f_v, f_pe = (np.empty_like(l_mt) for _ in range(3))
    for curves, cols in curve_groups(case.model):
        f_l[:, cols] = curves.f_l(l_tilde[:, cols])
        f_v[:, cols] = curves.f_v(v_tilde[:, cols])
        f_pe[:, cols] = curves.f_pe(l_tilde[:, cols])
    if not passive:
        f_pe[:] = 0.0
    return MuscleState(
        l_mt=l_mt, v_mt=v_mt, l_m=l_m, v_m=v_m, l_tilde=l_tilde, v_tilde=v_tilde, alpha=alpha,
        f_l=f_l, f_v=f_v, f_pe=f_pe, f_hat_ce=p["F0"] * f_l * f_v, F_pe=p["F0"] * f_pe,
        F0=np.broadcast_to(p["F0"], l_mt.shape), projected=cos_alpha, passive=passive,
    )
