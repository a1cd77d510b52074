"""Generated models: chains of N bodies with k MTUs per joint, deterministic from a seed.

They measure how mskqp scales with model size (``mskqp bench scaling``). A chain hangs
from the ground along -z: body i (a cylinder of length ℓ = length/N, mass mass/N) is
hinged to its parent (the ground for body 1) by joint Ji at the parent's distal end.
Joints are revolute about η (y), or, every ``universal``-th one, universal (cross arm
ξ of the parent, then η of the child, as in case 4). Every joint coordinate follows a
sine of random period, phase and offset; amplitudes are ``amplitude_deg``/N, so the
whole chain sways by about ``amplitude_deg`` whatever N.

Each joint has k MTUs: uniarticular flexors and extensors on both sides (and, at
universal joints, on both sides of the frontal plane too), plus about
``biarticular``·k MTUs that start on the parent and span this joint and the next.
Paths are origin, via points at joint level and insertion, as in the benchmark. As
there (``l_ref``), l0 = l_ref/4 and l_s = 3 l_ref/4 with l_ref the MTU length at the
mean pose, so l_M/l0 stays near 1 and l_MT far above l_s. Peak forces F0 are
``strength`` times what the muscles on one side of a joint must supply for the
largest joint moment of the motion (gravity and inertia of the bodies beyond the joint,
from the closed-form tree kinematics, :mod:`mskqp.kinematics.tree`), so every frame is
feasible.

Spec strings (what :func:`mskqp.load_case` accepts, and every command taking a case):
``chain:bodies=20,mtus=10,seed=1`` — ``mtus`` counts MTUs *per joint*, so that chain
has 200; further keys are the keyword options of :func:`chain_case`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ModelError
from ..geometry.rotations import euler_parameters_from_rotation
from ..io.toml import write_toml
from ..kinematics.tree import BodyMotion, TreeKinematics
from ..model.loader import parse_case, parse_joint
from ..model.schema import GROUND, Analysis, Body, Case, Driver, Model, Motion
from ..motion.laws import Sine

SPEC_PREFIX = "chain:"
_ARM_STEP = 1e-6  # rad, angle step of the finite-difference moment arms


@dataclass(frozen=True)
class ChainOptions:
    """Every choice of a generated chain (defaults give a benchmark-like model).

    ``bodies``: N; ``mtus``: k, MTUs per joint; ``universal``: every ``universal``-th
    joint is universal (0: none); ``biarticular``: fraction of each joint's MTUs that
    also span the next joint; ``frames`` at ``rate`` Hz from t = 0; ``length`` (m) and
    ``mass`` (kg) of the whole chain; ``amplitude_deg``: total sway; ``strength``: the
    factor on the estimated muscle forces needed.
    """

    bodies: int
    mtus: int
    seed: int = 0
    universal: int = 0
    biarticular: float = 0.25
    frames: int = 201
    rate: float = 100.0
    length: float = 2.0
    mass: float = 2.0
    amplitude_deg: float = 30.0
    strength: float = 3.0

    @property
    def name(self) -> str:
        """A file-name-safe case name listing every option away from its default."""
        short = {"bodies": "b", "mtus": "k", "seed": "s"}
        parts = [f"{short[k]}{getattr(self, k)}" for k in short]
        defaults = ChainOptions(1, 1)
        parts += [f"{f.name}{getattr(self, f.name):g}" for f in fields(self)
                  if f.name not in short and getattr(self, f.name) != getattr(defaults, f.name)]
        return "chain_" + "_".join(parts)

    def check(self, source: str) -> None:
        def fail(key: str, message: str) -> None:
            raise ModelError(source, key, message)

        if self.bodies < 1:
            fail("bodies", f"must be at least 1, got {self.bodies}")
        if self.frames < 2:
            fail("frames", f"must be at least 2, got {self.frames}")
        least = 4 if self.universal else 2
        if self.mtus < least:
            fail("mtus", f"must be at least {least} per joint (flexors and extensors"
                 + (" on both sides of both axes of a universal joint" if self.universal else "")
                 + f"), got {self.mtus}")
        if self.universal < 0:
            fail("universal", "must be 0 (no universal joint) or a positive joint interval")
        if not 0.0 <= self.biarticular <= 1.0:
            fail("biarticular", f"must lie in [0, 1], got {self.biarticular}")
        for key in ("rate", "length", "mass", "strength"):
            if not getattr(self, key) > 0:
                fail(key, f"must be positive, got {getattr(self, key)}")
        if not 0.0 <= self.amplitude_deg <= 90.0:
            fail("amplitude_deg", f"must lie in [0, 90] degrees, got {self.amplitude_deg}")


def chain_case(bodies: int, mtus: int, seed: int = 0, **options: Any) -> Case:
    """A chain of ``bodies`` bodies with ``mtus`` MTUs per joint (see :class:`ChainOptions`)."""
    opts = ChainOptions(bodies, mtus, seed, **options)
    return parse_case(chain_document(opts), source=opts.name)


def parse_spec(spec: str) -> ChainOptions:
    """``chain:bodies=20,mtus=10[,key=value…]`` as options; ModelError for a bad spec."""
    if not spec.startswith(SPEC_PREFIX):
        raise ModelError(spec, "", f"a generated case starts with '{SPEC_PREFIX}'")
    kinds = {f.name: f.type for f in fields(ChainOptions)}
    values: dict[str, Any] = {}
    for item in filter(None, spec[len(SPEC_PREFIX):].split(",")):
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or key not in kinds:
            raise ModelError(spec, key or item, "expected key=value with key one of "
                             + ", ".join(kinds))
        try:
            values[key] = int(text) if kinds[key] == "int" else float(text)
        except ValueError:
            kind = "an integer" if kinds[key] == "int" else "a number"
            raise ModelError(spec, key, f"must be {kind}, got '{text}'") from None
    missing = [k for k in ("bodies", "mtus") if k not in values]
    if missing:
        raise ModelError(spec, missing[0], "missing; e.g. chain:bodies=20,mtus=10,seed=1")
    return ChainOptions(**values)


def load_spec(spec: str) -> Case:
    """The generated case a spec string names."""
    return parse_case(chain_document(parse_spec(spec), spec), source=spec)


def write_spec(spec: str, path: str | Path) -> Path:
    """The generated case ``spec`` as a case file at ``path`` (it loads to the same case)."""
    from ..io.version import __version__

    comments = (f"Generated by mskqp {__version__} from '{spec}' (mskqp.generate.chains).",
                f"Regenerate with: mskqp cases --write '{spec}' {Path(path).name}")
    return write_toml(chain_document(parse_spec(spec), spec), path, comments)


# -- the document -----------------------------------------------------------------
def chain_document(opts: ChainOptions, source: str | None = None) -> dict[str, Any]:
    """The case as a TOML document (the dict a case file parses to)."""
    opts.check(source or opts.name)
    rng = np.random.default_rng(opts.seed)
    N, ell = opts.bodies, opts.length / opts.bodies
    doc: dict[str, Any] = {
        "name": opts.name,
        "description": f"Generated chain: {N} bodies, {N * opts.mtus} MTUs "
                       f"({opts.mtus} per joint), seed {opts.seed}",
        "gravity": [0.0, 0.0, -9.81],
        "specific_tension": 0.6e6,
        "analysis": {"t_start": 0.0, "t_end": (opts.frames - 1) / opts.rate, "rate": opts.rate},
        "bodies": [_body(i, ell, opts.mass / N) for i in range(N)],
        "joints": [], "drivers": [],
    }
    amplitude = opts.amplitude_deg / N
    for i in range(N):
        universal = bool(opts.universal) and (i + 1) % opts.universal == 0
        doc["joints"].append(_joint(i, ell, universal))
        for axis in ("axis1", "axis2") if universal else ("axis1",):
            # the frontal angle of a universal joint sways half as much
            scale = 0.5 if universal and axis == "axis1" else 1.0
            amp = scale * amplitude * rng.uniform(0.5, 1.0)
            doc["drivers"].append({
                "name": f"{'phi' if universal and axis == 'axis1' else 'theta'}_J{i + 1}",
                "joint": f"J{i + 1}", "coordinate": axis, "law": "sine",
                "amplitude_deg": amp, "period": float(rng.uniform(1.5, 4.0)),
                "offset_deg": float(rng.uniform(-1.0, 1.0)) * amp,
                "phase_deg": float(rng.uniform(0.0, 360.0)),
            })
    skeleton = _skeleton(doc)
    tree = TreeKinematics.of(skeleton)
    start = tree.motion(skeleton.motion.times[:1])
    for body, Ri, pi in zip(doc["bodies"], start.A[0], start.r[0]):
        body["position"] = [float(v) for v in pi]
        body["orientation"] = [float(v) for v in euler_parameters_from_rotation(Ri)]
    doc["mtus"] = _mtus(opts, tree, rng, source or opts.name)
    return doc


def _skeleton(doc: dict[str, Any]) -> Case:
    """Bodies, joints and drivers of the document so far as a case, for its kinematics
    (the loader, which wants MTUs, reads the finished document)."""
    a = doc["analysis"]
    model = Model(
        doc["name"], doc["description"],
        bodies=tuple(Body(b["name"], b["mass"], tuple(b["inertia"]), length=b["length"])
                     for b in doc["bodies"]),
        joints=tuple(parse_joint(doc["name"], i, j, {b["name"] for b in doc["bodies"]})
                     for i, j in enumerate(doc["joints"])),
        drivers=tuple(Driver(d["name"], d["joint"], d["coordinate"]) for d in doc["drivers"]),
        forces=(), mtus=(), gravity=tuple(doc["gravity"]))
    laws = tuple(Sine(math.radians(d["amplitude_deg"]), d["period"], math.radians(d["offset_deg"]),
                      math.radians(d["phase_deg"])) for d in doc["drivers"])
    return Case(model, Motion(laws, Analysis(a["t_start"], a["t_end"], a["rate"])))


def _body(i: int, ell: float, mass: float) -> dict[str, Any]:
    radius = ell / 40.0  # the benchmark's aspect ratio
    across = mass * (3 * radius**2 + ell**2) / 12.0  # solid cylinder about a transverse axis
    return {"name": f"body{i + 1}", "mass": mass, "inertia": [across, across, mass * radius**2 / 2],
            "length": ell, "radius": radius}


def _joint(i: int, ell: float, universal: bool) -> dict[str, Any]:
    joint = {"name": f"J{i + 1}", "type": "universal" if universal else "revolute",
             "body1": GROUND if i == 0 else f"body{i}", "body2": f"body{i + 1}",
             "point1": [0.0, 0.0, 0.0 if i == 0 else -ell / 2], "point2": [0.0, 0.0, ell / 2]}
    if universal:
        joint.update(axis1=[1.0, 0.0, 0.0], axis2=[0.0, 1.0, 0.0])
    else:
        joint.update(axis1=[0.0, 1.0, 0.0], ref1=[0.0, 0.0, 1.0])
    return joint


# -- kinematics and dynamics of the chain ---------------------------------------------
def _lengths(case: Case, mtus: list[dict[str, Any]], bodies: BodyMotion) -> np.ndarray:
    """l_MT (T, nm) of MTUs given as documents, at the body poses of ``bodies``."""
    index = {b.name: i for i, b in enumerate(case.model.bodies)}
    R, p = bodies.A, bodies.r
    out = np.zeros((R.shape[0], len(mtus)))
    for m, mtu in enumerate(mtus):
        P = [np.broadcast_to(pt["local"], (R.shape[0], 3)) if pt["body"] == GROUND
             else p[:, index[pt["body"]]] + R[:, index[pt["body"]]] @ pt["local"]
             for pt in mtu["points"]]
        out[:, m] = sum(np.linalg.norm(b - a, axis=1) for a, b in zip(P, P[1:]))
    return out


def _joint_moments(case: Case, bodies: BodyMotion) -> np.ndarray:
    """(T, nd): the moment (N·m) each driven coordinate needs about its axis: gravity and
    inertia of the bodies its angle moves, Σ n·[(r - c) × m(a - g) + d/dt(I ω)] with
    I = A J Aᵀ the global inertia about the CoM, so that d/dt(I ω) = I α + ω × I ω."""
    model = case.model
    J = np.array([np.diag(b.inertia) for b in model.bodies])
    I = bodies.A @ J @ np.swapaxes(bodies.A, -1, -2)
    spin = (np.einsum("tnij,tnj->tni", I, bodies.alpha)
            + np.cross(bodies.omega, np.einsum("tnij,tnj->tni", I, bodies.omega)))
    mass = np.array([b.mass for b in model.bodies])[None, :, None]
    pull = mass * (bodies.a - np.asarray(model.gravity))
    lever = bodies.r[:, None] - bodies.centres[:, :, None]  # (T, nd, nb, 3)
    M = (np.cross(lever, pull[:, None]) + spin[:, None]) * bodies.distal[None, :, :, None]
    return np.einsum("tdk,tdk->td", M.sum(axis=2), bodies.axes)


# -- muscles --------------------------------------------------------------------------
def _sides(universal: bool) -> Iterator[tuple[float, float]]:
    """Sides (ξ sign, η sign) of successive MTUs: flexor/extensor, and medial/lateral
    at universal joints, so that every driven axis has muscles pulling both ways."""
    pattern = [(1, 1), (-1, 1), (1, -1), (-1, -1)] if universal else [(1, 1), (-1, -1)]
    while True:
        yield from pattern


def _mtus(opts: ChainOptions, tree: TreeKinematics, rng: np.random.Generator,
          source: str) -> list[dict[str, Any]]:
    case = tree.case
    N, ell = opts.bodies, float(case.model.bodies[0].length)
    u = lambda lo, hi: float(rng.uniform(lo, hi)) * ell  # noqa: E731 - a length in ℓ units

    def parent_point(j: int, xi: float, eta: float, above: float) -> dict[str, Any]:
        """A point ``above`` over joint j's centre, on its parent (or the ground)."""
        if j == 0:
            return {"body": GROUND, "local": [xi, eta, above]}
        return {"body": f"body{j}", "local": [xi, eta, -ell / 2 + above]}

    def on(i: int, xi: float, eta: float, zeta: float) -> dict[str, Any]:
        """A point of body i (1-based) at local (ξ, η, ζ)."""
        return {"body": f"body{i}", "local": [xi, eta, zeta]}

    # groups: per MTU, the joint it starts at and whether it is uniarticular
    mtus, groups = [], []
    for j, joint in enumerate(case.model.joints):
        universal = joint.type == "universal"
        n_bi = 0 if j == N - 1 else min(int(round(opts.biarticular * opts.mtus)),
                                        opts.mtus - (4 if universal else 2))
        sides = _sides(universal)
        for k in range(opts.mtus - n_bi):
            sx, se = next(sides)
            eta = se * u(0.02, 0.06)
            points = [parent_point(j, sx * u(0.06, 0.12), eta, u(0.6, 0.9)),
                      parent_point(j, sx * u(0.05, 0.1), eta, 0.0),
                      on(j + 1, sx * u(0.02, 0.06), eta, ell / 2 - u(0.1, 0.4))]
            mtus.append({"name": f"J{j + 1}_u{k}", "points": points})
            groups.append((j, True))
        for k in range(n_bi):
            sx, se = next(sides)
            eta = se * u(0.02, 0.06)
            points = [parent_point(j, sx * u(0.06, 0.12), eta, u(0.1, 0.3)),
                      on(j + 1, sx * u(0.06, 0.12), eta, 0.4 * ell),
                      on(j + 1, sx * u(0.05, 0.1), eta, -0.4 * ell),
                      on(j + 2, sx * u(0.02, 0.06), eta, ell / 2 - u(0.1, 0.4))]
            mtus.append({"name": f"J{j + 1}_J{j + 2}_b{k}", "points": points})
            groups.append((j, False))

    t = case.motion.times
    # pose 0 the mean pose, pose k + 1 driver k moved by _ARM_STEP: all in one batch
    nd = len(case.model.drivers)
    still = np.zeros(nd + 1)
    poses = [np.full(nd + 1, law.offset) for law in case.motion.laws]
    for k in range(nd):
        poses[k][k + 1] += _ARM_STEP
    L = _lengths(case, mtus, tree.compose([(th, still, still) for th in poses], nd + 1))
    l_ref = L[0]
    # driver -> moment arms -∂l_MT/∂θ (m) of every MTU at the mean pose
    arms = {d.name: -(L[k + 1] - l_ref) / _ARM_STEP for k, d in enumerate(case.model.drivers)}
    moving = tree.motion(t)
    need = dict(zip((d.name for d in case.model.drivers),
                    np.max(np.abs(_joint_moments(case, moving)), axis=0)))
    F0 = _peak_forces(opts, case, groups, arms, need)
    _check_lengths(source, case, _lengths(case, mtus, moving), mtus, l_ref)
    for mtu, f0, lr in zip(mtus, F0, l_ref):
        # F0 varies by ±20 % about the size needed; strength covers the weakest
        mtu.update(F0=float(f0 * rng.uniform(0.8, 1.2)), l_ref=float(lr),
                   alpha0_deg=float(rng.uniform(5.0, 15.0)))
    # the document's key order, as in the shipped case files
    return [{k: m[k] for k in ("name", "F0", "l_ref", "alpha0_deg", "points")} for m in mtus]


def _peak_forces(opts: ChainOptions, case: Case, groups: list[tuple[int, bool]],
                 arms: dict[str, np.ndarray], need: dict[str, float]) -> np.ndarray:
    """F0 (N) of every MTU: ``strength`` times the largest moment its joint's coordinates
    need (``need``, N·m) shared by the uniarticulars pulling the same way (moment arms
    ``arms``, m); a biarticular as strong as the uniarticulars of its first joint.
    ``groups``: per MTU, its first joint and whether it is uniarticular."""
    floor = 1e-3 * opts.mass * 9.81 * opts.length  # N·m: muscles of a joint at rest keep some size
    F0 = np.zeros(len(groups))
    for i, (j, uni) in enumerate(groups):
        if not uni:
            continue
        for d in case.model.drivers:
            if d.joint != case.model.joints[j].name or abs(arms[d.name][i]) == 0.0:
                continue
            same = [m for m, (jm, um) in enumerate(groups)
                    if jm == j and um and arms[d.name][m] * arms[d.name][i] > 0]
            F0[i] = max(F0[i], opts.strength * max(float(need[d.name]), floor)
                        / sum(abs(arms[d.name][m]) for m in same))
    for i, (j, uni) in enumerate(groups):
        if not uni:  # a biarticular is as strong as the uniarticulars of its first joint
            F0[i] = float(np.mean([F0[m] for m, (jm, um) in enumerate(groups) if jm == j and um]))
    return F0


def _check_lengths(source: str, case: Case, l_mt: np.ndarray, mtus: list[dict[str, Any]],
                   l_ref: np.ndarray) -> None:
    """Refuse a chain whose fibres (lengths ``l_mt`` over the motion) would leave 0.8..1.2
    of their optimal length (l0 = l_ref/4)."""
    stretch = (l_mt - 0.75 * l_ref) / (0.25 * l_ref)  # (l_MT - l_s)/l0
    worst = float(np.max(np.abs(stretch - 1.0)))
    if worst > 0.2:
        i = int(np.argmax(np.max(np.abs(stretch - 1.0), axis=0)))
        raise ModelError(source, "amplitude_deg",
                         f"MTU {mtus[i]['name']} changes its length by {worst:.0%} of l0: "
                         "reduce amplitude_deg")
