"""Argument types the commands share."""

from __future__ import annotations

import argparse
from pathlib import Path


def output_folder(text: str) -> Path:
    """``--out``: a folder; an empty path would write into the current folder unasked."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path; give the output folder, e.g. "
                                         "--out results")
    return Path(text)
