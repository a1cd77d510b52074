"""Numeric comparison of two trees of mskqp data reports.

    python bench/numeric_diff.py BEFORE_DIR AFTER_DIR

For every file present in both trees (optimization.txt's timing columns and the model-path
lines excepted), the files are split into tokens; tokens that differ must both be numbers,
and their largest absolute difference is reported per file, with the largest over the
activation files (``*_StaticOptimization_activation.sto``) on its own line. Any other
difference (text, shape) is listed as such.
"""

from __future__ import annotations

import json
import math
import re
import sys
from pathlib import Path

SKIP = ("optimization.txt", "tidy.csv", ".tidy.csv.mskqp")
TOKEN = re.compile(r"[^\s,:;\[\]{}\"]+")


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def _lines(path: Path) -> list[str]:
    """A file's lines without its model-path lines; summary.json without its file list
    (which names the report's files, more of them as reports gain files)."""
    text = path.read_text()
    if path.name == "summary.json":
        data = json.loads(text)
        data.pop("files", None)
        text = json.dumps(data, indent=1)
    return [ln for ln in text.splitlines() if "model file" not in ln and "model_file" not in ln]


def compare(a: Path, b: Path) -> tuple[float, str | None]:
    """Largest absolute difference of the numbers of two files, and a text difference."""
    lines_a, lines_b = _lines(a), _lines(b)
    if len(lines_a) != len(lines_b):
        return math.nan, f"{len(lines_a)} lines against {len(lines_b)}"
    worst = 0.0
    for k, (la, lb) in enumerate(zip(lines_a, lines_b)):
        if la == lb:
            continue
        ta, tb = TOKEN.findall(la), TOKEN.findall(lb)
        if len(ta) != len(tb):
            return math.nan, f"line {k + 1}: {len(ta)} tokens against {len(tb)}"
        for x, y in zip(ta, tb):
            if x == y:
                continue
            u, v = _number(x), _number(y)
            if u is None or v is None:
                return math.nan, f"line {k + 1}: {x!r} against {y!r}"
            if math.isnan(u) != math.isnan(v):
                return math.nan, f"line {k + 1}: {x!r} against {y!r}"
            worst = max(worst, abs(u - v))
    return worst, None


def main(before: str, after: str) -> int:
    a, b = Path(before), Path(after)
    files = sorted(p.relative_to(a) for p in a.rglob("*")
                   if p.is_file() and p.name not in SKIP and (b / p.relative_to(a)).exists())
    activation, worst, same, bad = 0.0, 0.0, 0, 0
    for rel in files:
        diff, text = compare(a / rel, b / rel)
        if text:
            bad += 1
            print(f"TEXT {rel}: {text}")
        elif diff == 0.0:
            same += 1
        else:
            print(f"{rel}: max |diff| {diff:.3g}")
            worst = max(worst, diff)
            if rel.name.endswith("_StaticOptimization_activation.sto"):
                activation = max(activation, diff)
    print(f"{len(files)} files: {same} identical, {len(files) - same - bad} differ in numbers "
          f"only (max |diff| {worst:.3g}), {bad} differ otherwise; "
          f"max activation difference {activation:.3g}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
