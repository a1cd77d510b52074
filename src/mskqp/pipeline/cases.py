"""Where a case comes from: a shipped case name, a model file, or a generated chain."""

from __future__ import annotations

from pathlib import Path

from ..errors import ModelError
from ..io.data import data_dir
from ..model import Case, load_case_file
from .arguments import path as path_argument


def shipped_cases() -> list[str]:
    """Names of the case files shipped with mskqp, in order (``case1`` … ``case5``)."""
    return sorted(p.stem for p in data_dir("cases").glob("*.toml"))


def load_case(name_or_path: str | Path | Case) -> Case:
    """A case from a shipped case name (``"case3"``), a path to a case file, or a
    generated chain (``"chain:bodies=20,mtus=10,seed=1"``, :mod:`.generate`)."""
    if isinstance(name_or_path, Case):
        return name_or_path
    path_argument("name_or_path", name_or_path, "a shipped case name, a case file, a "
                  "generated chain's spec or a Case")
    if isinstance(name_or_path, str) and name_or_path.startswith("chain:"):
        from ..generate.chains import load_spec

        return load_spec(name_or_path)
    path = Path(name_or_path)
    if path.suffix == "" and not path.exists():
        shipped = data_dir("cases") / f"{name_or_path}.toml"
        if not shipped.exists():
            raise ModelError(str(name_or_path), "",
                             f"no such file and no shipped case of that name; shipped cases: "
                             f"{', '.join(shipped_cases())}")
        path = shipped
    return load_case_file(path)
