"""Parameter samples of a model: the dimensions a plan varies and the points drawn in them.

A dimension is one sampled number: one ``[[sample.vary]]`` table applied to one MTU
(``per_mtu = true``, the default: each matched MTU varies independently) or to all
the MTUs its glob matches at once. ``lhs`` draws a Latin hypercube (scipy.stats.qmc),
``random`` independent uniform numbers, both from a NumPy generator seeded with the
plan's seed, so a plan draws the same points on every run; ``grid`` takes every
combination of the levels of each dimension.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from fnmatch import fnmatchcase

import numpy as np

from .adapter import Setting
from .plan import Plan, Sample, Vary

MAX_TRIALS = 1_000_000  # a grid beyond this is a mistake, not a study


@dataclass(frozen=True)
class Dimension:
    """One sampled number: ``column`` of trials.csv, the table it comes from and the MTUs
    it is applied to (``(None,)`` for a parameter of the whole model)."""

    column: str
    vary: Vary
    mtus: tuple[str | None, ...]

    def settings(self, value: float) -> list[Setting]:
        return [Setting(m, self.vary.parameter, value, self.vary.kind == "scale")
                for m in self.mtus]


def dimensions(plan: Plan, model: str, names: list[str]) -> list[Dimension]:
    """The dimensions of the plan's sample for a model whose MTUs are ``names``."""
    assert plan.sample is not None
    out: list[Dimension] = []
    seen: dict[tuple[str | None, str], str] = {}
    for v in plan.sample.vary:
        suffix = "_scale" if v.kind == "scale" else ""
        if v.mtus is None:
            targets: list[tuple[str | None, ...]] = [(None,)]
            columns = [f"{v.parameter}{suffix}"]
        else:
            matched = [n for n in names if fnmatchcase(n, v.mtus)]
            if not matched:
                raise plan.error(f"{v.item}.mtus", f"'{v.mtus}' matches no MTU of {model}; "
                                                   f"its MTUs: {', '.join(names)}")
            targets = [(n,) for n in matched] if v.per_mtu else [tuple(matched)]
            columns = [f"{v.parameter}{suffix}[{t[0] if v.per_mtu else v.mtus}]"
                       for t in targets]
        for column, mtus in zip(columns, targets):
            for m in mtus:
                earlier = seen.setdefault((m, v.parameter), v.item)
                if earlier != v.item:
                    what = f"{v.parameter} of {m}" if m else v.parameter
                    raise plan.error(v.item, f"{what} ({model}) is varied by {earlier} already")
            out.append(Dimension(column, v, mtus))
    return out


def points(sample: Sample, dims: list[Dimension], model: str, plan: Plan) -> np.ndarray:
    """(trials, dimensions): the sampled number of every dimension in every trial, in plan
    units (factors for ``scale``)."""
    if sample.method == "grid":
        levels = [_levels(d.vary, sample.n) for d in dims]
        count = int(np.prod([len(lv) for lv in levels], dtype=float))
        if count > MAX_TRIALS:
            raise plan.error("sample", f"the grid has {count} trials of {model}, more than "
                                       f"{MAX_TRIALS}: use fewer levels or method = \"lhs\"")
        return np.array(list(itertools.product(*levels)), dtype=float).reshape(count, len(dims))
    rng = np.random.default_rng(sample.seed)
    if sample.method == "lhs":
        from scipy.stats import qmc

        unit = qmc.LatinHypercube(d=len(dims), rng=rng).random(sample.n)
    else:
        unit = rng.random((sample.n, len(dims)))
    return np.column_stack([_from_unit(d.vary, unit[:, j]) for j, d in enumerate(dims)])


def _levels(v: Vary, n: int | None) -> list[float]:
    if v.kind == "values":
        return list(v.values)
    assert n is not None  # the plan requires n for a grid over a scale or range
    lo, hi = v.bounds
    return [0.5 * (lo + hi)] if n == 1 else np.linspace(lo, hi, n).tolist()


def _from_unit(v: Vary, u: np.ndarray) -> np.ndarray:
    """Numbers in [0, 1) mapped onto a dimension: uniformly onto [lo, hi], or onto the
    listed values in equal shares."""
    if v.kind == "values":
        k = len(v.values)
        return np.asarray(v.values)[np.minimum((u * k).astype(int), k - 1)]
    lo, hi = v.bounds
    return lo + u * (hi - lo)
