"""mskqp.kernels: the choice of numpy or compiled kernels, and its errors."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from mskqp import kernels
from mskqp.errors import MskqpError


def test_numpy_unless_chosen_and_a_block_restores_the_choice(monkeypatch):
    monkeypatch.delenv(kernels.ENVIRONMENT, raising=False)
    monkeypatch.setattr(kernels, "_active", [None])
    assert kernels.active() == "numpy" and not kernels.compiled()
    pytest.importorskip("numba")
    with kernels.use("numba"):
        assert kernels.compiled()
        with kernels.use("numpy"):
            assert kernels.active() == "numpy"
        assert kernels.active() == "numba"
    assert kernels.active() == "numpy"
    kernels.use("numba")  # for the process
    assert kernels.compiled()


def test_an_unknown_name_is_refused_and_changes_nothing(monkeypatch):
    monkeypatch.setattr(kernels, "_active", ["numpy"])
    with pytest.raises(MskqpError, match="kernels 'fortran': unknown kernels; choose one of "
                                         "numpy, numba"):
        kernels.use("fortran")
    assert kernels.active() == "numpy"


def test_numba_missing_says_what_to_install(monkeypatch):
    monkeypatch.setattr(kernels, "_active", ["numpy"])
    monkeypatch.setitem(sys.modules, "numba", None)  # a fault: numba cannot be imported
    with pytest.raises(MskqpError, match=r"pip install 'mskqp\[numba\]'"):
        kernels.use("numba")
    assert kernels.active() == "numpy"


def test_the_environment_chooses_and_a_bad_value_is_one_line_exit_2(tmp_path):
    env = dict(os.environ, MSKQP_KERNELS="bogus")
    program = "import sys; from mskqp.cli import console; sys.exit(console())"
    done = subprocess.run([sys.executable, "-c", program, "run", "case1", "--out",
                           str(tmp_path)], env=env, capture_output=True, text=True)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "mskqp: error: MSKQP_KERNELS=bogus: unknown kernels; choose one of numpy, numba"]
    assert not any(tmp_path.iterdir())
    if "numba" in kernels.available():
        env["MSKQP_KERNELS"] = "numba"
        code = "import mskqp.kernels as k; print(k.active())"
        chosen = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                                text=True, check=True)
        assert chosen.stdout.strip() == "numba"
