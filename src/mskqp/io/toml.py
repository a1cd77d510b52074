"""A case document (the dict a case file parses to) written back as TOML text.

Enough TOML for case files: top-level keys, tables, arrays of tables whose arrays of
tables (MTU points) are written inline. Floats are written by ``repr``, which reads
back to the same float, so ``tomllib.loads(toml_text(doc)) == doc``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from .files import atomic_write


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"a case file holds finite numbers only, got {v}")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # JSON's escapes are TOML's
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, (list, tuple)):
        if v and all(isinstance(x, dict) for x in v):
            return "[\n" + "".join(f"  {_value(x)},\n" for x in v) + "]"
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to a case file")


def _is_table_list(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def toml_text(doc: dict[str, Any], comments: tuple[str, ...] = ()) -> str:
    """``doc`` as TOML, led by ``comments`` (one ``#`` line each)."""
    lines = [f"# {c}" for c in comments]
    lines += [f"{k} = {_value(v)}" for k, v in doc.items()
              if not isinstance(v, dict) and not _is_table_list(v)]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines += ["", f"[{k}]"] + [f"{kk} = {_value(x)}" for kk, x in v.items()]
    for k, v in doc.items():
        if _is_table_list(v):
            for item in v:
                lines += ["", f"[[{k}]]"] + [f"{kk} = {_value(x)}" for kk, x in item.items()]
    return "\n".join(lines) + "\n"


def write_toml(doc: dict[str, Any], path: str | Path, comments: tuple[str, ...] = ()) -> Path:
    path = Path(path)
    atomic_write(path, toml_text(doc, comments))
    return path
