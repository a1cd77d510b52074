"""mskqp batch: sampling, trial names, the tables, and bit-identical results on every engine.

The engines are real: joblib's loky processes and a Dask LocalCluster on the loopback
interface. The values a batch stores are checked against direct solves of the same
models, built here without the batch layer.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mskqp
import mskqp.batch
from mskqp.cli import main
from mskqp.batch import figures
from mskqp.batch.engines import chunks
from mskqp.batch.store import RECORD
from mskqp.io.storage import Storage, write_storage

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

N = 8


def f0_plan(name: str = "f0-sweep", n: int = N, seed: int = 7, lo: float = 0.9,
            hi: float = 1.1) -> str:
    """A plan of ``n`` trials of case 5: a Latin hypercube over F0 of every MTU."""
    return f"""
name = "{name}"
models = ["case5"]

[sample]
method = "lhs"
n = {n}
seed = {seed}

[[sample.vary]]
mtus = "*"
parameter = "F0"
scale = [{lo}, {hi}]
"""


F0_PLAN = f0_plan()
RUN_RECORD = "optimization.txt"  # the one report file holding wall times (see output-files.md)
TIMING_KEYS = ("wall_s", "solve_s", "cpu_s", "solve_cpu_s")


def write_plan(folder: Path, text: str, name: str = "plan.toml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def rows(out: Path) -> list[dict[str, str]]:
    with open(out / "trials.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def without_timings(out: Path) -> str:
    """trials.csv without its wall_s column: everything that must be bit-identical."""
    with open(out / "trials.csv", newline="") as fh:
        table = list(csv.reader(fh))
    k = table[0].index("wall_s")
    return "\n".join(",".join(r[:k] + r[k + 1:]) for r in table)


def trial_contents(out: Path) -> dict[str, bytes]:
    """Every file of every trial folder except the run record and the timings."""
    found = {}
    for path in sorted((out / "trials").rglob("*")):
        if not path.is_file() or path.name == RUN_RECORD:
            continue
        data = path.read_bytes()
        if path.name == RECORD:
            record = json.loads(data)
            for key in TIMING_KEYS:
                record.pop(key)
            data = json.dumps(record, sort_keys=True).encode()
        found[path.relative_to(out).as_posix()] = data
    return found


def assert_same_results(a: Path, b: Path) -> None:
    assert (a / "results.parquet").read_bytes() == (b / "results.parquet").read_bytes()
    assert without_timings(a) == without_timings(b)
    assert trial_contents(a) == trial_contents(b)


@pytest.fixture(scope="module")
def f0(tmp_path_factory):
    """The F0 plan run once in this process (--jobs 1): (plan path, batch folder, summary)."""
    folder = tmp_path_factory.mktemp("f0")
    plan = write_plan(folder, F0_PLAN)
    summary = mskqp.batch.run(plan, out=folder / "jobs1", jobs=1)
    return plan, folder / "jobs1", summary


def test_every_trial_holds_what_a_direct_solve_of_its_model_gives(f0):
    _, out, summary = f0
    assert (summary.trials, summary.ran, summary.reused, summary.failed) == (N, N, 0, [])
    base = mskqp.load_case("case5")
    names = [m.name for m in base.model.mtus]
    table = pq.read_table(out / "results.parquet").to_pandas()
    listed = rows(out)
    assert len(listed) == N and len({r["id"] for r in listed}) == N
    assert len(table) == N * 201 * len(names) * 4  # trials × frames × MTUs × quantities
    for row in listed:
        # the model rebuilt here from the factors trials.csv lists
        mtus = tuple(dataclasses.replace(m, F0=m.F0 * float(row[f"F0_scale[{m.name}]"]))
                     for m in base.model.mtus)
        model = dataclasses.replace(base.model, mtus=mtus)
        direct = mskqp.solve(dataclasses.replace(base, model=model))
        assert direct.ok and row["status"] == "ok" and row["certified"] == "201"
        mine = table[table.trial == row["id"]]
        for quantity, expected in (("a", direct.a), ("F_MT", direct.F_mt),
                                   ("F_CE", direct.F_ce), ("F_PE", direct.F_pe)):
            got = mine[mine.quantity == quantity].pivot(index="frame", columns="mtu",
                                                       values="value")[names].to_numpy()
            np.testing.assert_array_equal(got, expected)  # bit-identical
        for j, name in enumerate(names):
            assert float(row[f"peak_a[{name}]"]) == np.max(direct.a[:, j])
        # the stress objective Σ ((F_CE + F_PE)·σ/F0)² of the reported forces, and the
        # backend's own (to its accuracy)
        F0 = np.array([m.F0 for m in mtus])
        stress = np.sum(((direct.F_ce + direct.F_pe) * model.specific_tension / F0) ** 2, axis=1)
        backend = max(m.objective for m in direct.metrics)
        assert (row["objective"], row["objective_unit"]) == ("stress", "Pa^2")
        assert float(row["objective_max"]) == pytest.approx(stress.max(), rel=1e-12)
        assert float(row["objective_max"]) == pytest.approx(backend, rel=1e-9)
        np.testing.assert_array_equal(mine[mine.quantity == "a"].t.unique(), direct.t)
        # the trial's data report is the model's own report
        report = out / "trials" / row["id"]
        assert json.loads((report / "summary.json").read_text())["case"] == "case5"
        for name in names:
            assert (report / f"{name}.txt").is_file()


def test_latin_hypercube_puts_one_sample_in_each_stratum_of_every_parameter(f0):
    listed = rows(f0[1])
    for name in ("F1", "E1", "F2", "E2", "E12"):
        factors = np.array([float(r[f"F0_scale[{name}]"]) for r in listed])
        assert np.all((factors >= 0.9) & (factors <= 1.1))
        strata = np.floor((factors - 0.9) / 0.2 * N).astype(int)
        assert sorted(strata) == list(range(N))


def test_sampling_is_reproducible_from_the_seed_and_changes_with_it(tmp_path, f0):
    again = mskqp.batch.expand(mskqp.batch.load_plan(f0[0]))
    assert [t.id for t in again] == [r["id"] for r in rows(f0[1])]
    other = mskqp.batch.expand(mskqp.batch.load_plan(
        write_plan(tmp_path, F0_PLAN.replace("seed = 7", "seed = 8"))))
    assert not {t.id for t in other} & {t.id for t in again}


def test_trial_ids_are_the_same_in_every_process(f0):
    # str hashes differ between processes with different PYTHONHASHSEED; the ids must not
    program = ("import sys, mskqp.batch; print(' '.join(t.id for t in "
               "mskqp.batch.expand(mskqp.batch.load_plan(sys.argv[1]))))")
    seed = "1" if os.environ.get("PYTHONHASHSEED") != "1" else "2"
    ids = subprocess.run([sys.executable, "-c", program, str(f0[0])], check=True, text=True,
                         capture_output=True, env={**os.environ, "PYTHONHASHSEED": seed}
                         ).stdout.split()
    assert ids == [r["id"] for r in rows(f0[1])]


def test_a_trial_id_changes_with_every_input(tmp_path):
    plan = mskqp.batch.parse_plan({"models": ["case5"]}, "p.toml", tmp_path)
    (base,) = mskqp.batch.expand(plan)
    changed = [
        mskqp.batch.parse_plan({"models": ["case5"], "formulation": "euler"}, "p.toml",
                               tmp_path),
        mskqp.batch.parse_plan({"models": ["case5"], "reserves": 1.0}, "p.toml", tmp_path),
        mskqp.batch.parse_plan({"models": ["case4"]}, "p.toml", tmp_path),
        mskqp.batch.parse_plan({"models": ["case5"], "sample": {
            "method": "grid", "vary": [{"parameter": "specific_tension",
                                        "values": [0.6e6 * (1 + 2**-52)]}]}}, "p.toml",
                               tmp_path),
    ]
    ids = {mskqp.batch.expand(p)[0].id for p in changed}
    assert len(ids) == len(changed) and base.id not in ids
    # a default written out names the same trial
    explicit = mskqp.batch.parse_plan({"models": ["case5"], "solver": "exact",
                                       "form": "reduced"}, "p.toml", tmp_path)
    assert mskqp.batch.expand(explicit)[0].id == base.id


@pytest.mark.parametrize("backend, shares_files", [("loky", True), ("threading", True),
                                                    ("elsewhere", False)])
def test_two_local_workers_give_bit_identical_results(f0, tmp_path, backend, shares_files):
    # loky: the default worker processes; threading: another of joblib's own backends;
    # elsewhere: a backend of another package, chosen as Ray's would be, whose workers may
    # not see this machine's files (they send the trials' files back, the batch writes them)
    joblib = pytest.importorskip("joblib")
    from joblib._parallel_backends import ThreadingBackend

    from mskqp.batch.engines import local

    class Elsewhere(ThreadingBackend):
        pass

    joblib.register_parallel_backend("elsewhere", Elsewhere)
    plan, jobs1, _ = f0
    with joblib.parallel_config(backend=backend):
        assert local(2).shares_files is shares_files
        summary = mskqp.batch.run(plan, out=tmp_path / backend, jobs=2)
    assert summary.workers == 2 and summary.ran == N
    assert_same_results(jobs1, tmp_path / backend)


def _children() -> set[int]:
    """The pids of this process's child processes (Linux lists them per thread)."""
    return {int(pid) for task in Path("/proc/self/task").iterdir()
            for pid in (task / "children").read_text().split()}


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="Linux's /proc lists children")
def test_a_backend_the_caller_chose_runs_every_chunk_and_no_loky_worker_starts(f0, tmp_path):
    # the workers' head start runs in a thread of its own, where the caller's
    # parallel_config (held per thread by joblib) does not hold: it is loky's alone
    joblib = pytest.importorskip("joblib")
    from joblib._parallel_backends import ThreadingBackend
    from joblib.externals.loky import get_reusable_executor

    from mskqp.batch.engines import chunks

    class Counting(ThreadingBackend):
        submitted = 0

        def submit(self, func, callback=None):
            type(self).submitted += 1
            return super().submit(func, callback)

    joblib.register_parallel_backend("counting", Counting)
    get_reusable_executor().shutdown(wait=True)  # no loky worker kept from earlier tests
    before = _children()
    plan, jobs1, _ = f0
    with joblib.parallel_config(backend="counting"):
        mskqp.batch.run(plan, out=tmp_path / "out", jobs=2)
    assert Counting.submitted == len(chunks(list(range(N)), 2))
    assert _children() <= before
    assert_same_results(jobs1, tmp_path / "out")


def test_workers_kept_from_an_earlier_batch_write_where_this_one_is_told(f0, tmp_path,
                                                                         monkeypatch):
    # the workers joblib keeps started in one folder; the next batch, run from another with
    # a relative --out, must land under the folder it was run from
    plan, jobs1, _ = f0
    (tmp_path / "first").mkdir()
    (tmp_path / "second").mkdir()
    monkeypatch.chdir(tmp_path / "first")
    mskqp.batch.run(plan, out="study", jobs=2)
    monkeypatch.chdir(tmp_path / "second")
    summary = mskqp.batch.run(plan, out="study", jobs=2)
    assert summary.ran == N
    assert_same_results(jobs1, tmp_path / "second" / "study")


def test_a_dask_cluster_gives_bit_identical_results(f0, tmp_path):
    distributed = pytest.importorskip("distributed")
    plan, jobs1, _ = f0
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address="127.0.0.1:0") as cluster:
        summary = mskqp.batch.run(plan, out=tmp_path / "dask", dask=cluster.scheduler_address)
    assert summary.workers == 2 and summary.ran == N
    assert_same_results(jobs1, tmp_path / "dask")


def test_a_finished_plan_is_not_run_again_and_nothing_is_rewritten(f0, capsys):
    plan, out, _ = f0
    before = {p: (p.stat().st_ino, p.stat().st_mtime_ns, p.read_bytes())
              for p in out.rglob("*") if p.is_file()}
    assert main(["batch", str(plan), "--out", str(out), "--jobs", "2"]) == 0
    assert "all 8 trials are done" in capsys.readouterr().out
    after = {p: (p.stat().st_ino, p.stat().st_mtime_ns, p.read_bytes())
             for p in out.rglob("*") if p.is_file()}
    assert after == before


def test_failing_trials_are_listed_and_do_not_stop_the_batch(tmp_path, capsys):
    # case 1's muscles at 1 % of F0 cannot hold the motion (frames fail certification);
    # doubling l_s puts it above the MTU length (the model is refused); the rest solve
    plan = write_plan(tmp_path, """
models = ["case1"]
[sample]
method = "grid"
[[sample.vary]]
mtus = "F"
parameter = "F0"
values = [1.0, 100.0]
[[sample.vary]]
mtus = "E"
parameter = "l_s"
values = [0.825, 1.65]
""")
    code = main(["batch", str(plan), "--out", str(tmp_path / "out"), "--jobs", "1"])
    err = capsys.readouterr().err
    assert code == 1
    by = {(r["F0[F]"], r["l_s[E]"]): r for r in rows(tmp_path / "out")}
    assert len(by) == 4
    assert by["100.0", "0.825"]["status"] == "ok" and by["100.0", "0.825"]["reason"] == ""
    weak = by["1.0", "0.825"]
    assert weak["status"] == "failed" and int(weak["failed"]) > 0
    assert int(weak["certified"]) + int(weak["failed"]) == 201
    assert "frames failed certification" in weak["reason"] and "infeasible" in weak["reason"]
    for F0 in ("1.0", "100.0"):
        refused = by[F0, "1.65"]
        assert refused["status"] == "error" and "tendon slack length" in refused["reason"]
        assert refused["frames"] == refused["peak_a[F]"] == ""
        assert f"FAILED trial {refused['id']}" in err
    assert f"FAILED trial {weak['id']}" in err
    assert "3 of 4 trial(s) failed" in err
    # only trials with answers have values; the refused ones have none
    table = pq.read_table(tmp_path / "out" / "results.parquet")
    assert set(table.column("trial").to_pylist()) == {by["100.0", "0.825"]["id"], weak["id"]}
    assert (tmp_path / "out" / "figures" / "case1-activation.png").is_file()


@pytest.mark.parametrize("tasks, workers, sizes", [
    (64, 2, [8] * 8),  # four chunks per worker
    (1000, 2, [16] * 62 + [8]),  # at most 16 trials a chunk
    (3, 2, [1, 1, 1]),
    (10, 1, [3, 3, 3, 1]),
])
def test_trials_travel_in_chunks_in_plan_order(tasks, workers, sizes):
    parts = chunks(list(range(tasks)), workers)
    assert [len(p) for p in parts] == sizes
    assert [t for p in parts for t in p] == list(range(tasks))


def test_bands_are_the_5th_50th_and_95th_percentiles_over_trials():
    # 101 trials with values 0, 0.01, …, 1 in shuffled order: the percentiles are exact
    values = np.random.default_rng(3).permutation(np.linspace(0.0, 1.0, 101))
    a = np.broadcast_to(values[:, None, None], (101, 4, 2)).copy()
    a[:50, 3, 1] = np.nan  # a frame certified by half the trials: NaN left out
    a[:, 2, 0] = np.nan  # a frame no trial certified: a gap
    p5, p50, p95 = figures.bands(a)
    assert p5[0, 0] == pytest.approx(0.05) and p50[1, 1] == pytest.approx(0.5)
    assert p95[3, 0] == pytest.approx(0.95)
    kept = np.sort(values[50:])
    assert p50[3, 1] == pytest.approx(np.median(kept))
    assert math.isnan(p50[2, 0]) and math.isnan(p95[2, 0])
    # without NaN (one sort for all frames): the same bits as the NaN-aware percentiles
    b = np.random.default_rng(4).random((64, 201, 5))
    assert np.array_equal(figures.bands(b), np.nanpercentile(b, figures.PERCENTILES, axis=0))


def test_progress_bar_with_eta_only_on_a_terminal(tmp_path, capsys, monkeypatch):
    plan = write_plan(tmp_path, F0_PLAN.replace(f"n = {N}", "n = 3"))
    assert main(["batch", str(plan), "--out", str(tmp_path / "a"), "--jobs", "1"]) == 0
    assert "mskqp batch" not in capsys.readouterr().err  # captured stderr is no terminal
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    # every update drawn (no minimum interval between draws): what the bar shows does not
    # depend on how fast the three trials run
    tqdm = pytest.importorskip("tqdm")
    monkeypatch.setattr(tqdm, "tqdm", functools.partial(tqdm.tqdm, mininterval=0))
    assert main(["batch", str(plan), "--out", str(tmp_path / "b"), "--jobs", "1"]) == 0
    err = capsys.readouterr().err
    assert "mskqp batch" in err and "/3 [" in err and "trial/s" in err
    assert "<00:" in err  # the time left
    assert main(["batch", str(plan), "--out", str(tmp_path / "c"), "--jobs", "1", "-q"]) == 0
    captured = capsys.readouterr()
    assert captured.err == captured.out == ""


def test_motions_and_run_options_reach_every_trial(tmp_path):
    # case 1 driven by two recorded motions of its own law (sampled at 100 Hz, one of them
    # slowed down) with two low-pass cut-offs, the activation objective and a later start
    # of the window for every trial: each trial holds what load_case and solve give for
    # the same inputs directly
    case = mskqp.load_case("case1")
    t = np.linspace(-0.1, 2.1, 221)
    theta = np.column_stack([law.angles(t)[0] for law in case.motion.laws])
    names = [d.name for d in case.model.drivers]
    for name, factor in (("fast.mot", 1.0), ("slow.mot", 0.5)):
        write_storage(tmp_path / name, Storage("m", names, t, np.degrees(theta * factor),
                                               in_degrees=True))
    plan = write_plan(tmp_path, """
models = ["case1"]
motions = ["fast.mot", "slow.mot"]
objective = "activation"
start = 0.5
[sample]
method = "grid"
[[sample.vary]]
parameter = "lowpass"
values = [6.0, 10.0]
""")
    summary = mskqp.batch.run(plan, out=tmp_path / "out", jobs=1)
    assert (summary.trials, summary.ran, summary.failed) == (4, 4, [])
    listed = rows(tmp_path / "out")
    assert [(r["motion"], r["lowpass"]) for r in listed] == [
        ("fast.mot", "6.0"), ("fast.mot", "10.0"), ("slow.mot", "6.0"), ("slow.mot", "10.0")]
    assert {r["objective"] for r in listed} == {"activation"}
    table = pq.read_table(tmp_path / "out" / "results.parquet").to_pandas()
    for row in listed:
        direct = mskqp.solve(mskqp.load_case("case1", motion=tmp_path / row["motion"],
                                             lowpass=float(row["lowpass"]), start=0.5),
                             objective="activation")
        assert direct.t[0] == 0.5
        mine = table[(table.trial == row["id"]) & (table.quantity == "a")]
        got = mine.pivot(index="frame", columns="mtu", values="value")[direct.mtu_names]
        np.testing.assert_array_equal(got.to_numpy(), direct.a)
        assert float(row["objective_max"]) == np.max(np.sum(direct.a ** 2, axis=1))
    assert len({r["id"] for r in listed}) == 4


def test_several_cases_of_mskqp_run_on_two_workers_write_the_same_reports(tmp_path, capsys):
    # the batch's engine under mskqp run: every report file but the run record (wall times)
    # bit-identical to the cases solved one after the other in this process
    cases = ["case1", "case3", "case5"]
    assert main(["run", *cases, "--out", str(tmp_path / "one"), "-q"]) == 0
    assert main(["run", *cases, "--out", str(tmp_path / "two"), "--jobs", "2", "-q"]) == 0
    one, two = ({p.relative_to(tmp_path / d): p.read_bytes()
                 for p in sorted((tmp_path / d).rglob("*"))
                 if p.is_file() and p.name != RUN_RECORD} for d in ("one", "two"))
    assert sorted({p.parts[0] for p in one}) == cases and one == two
    assert main(["run", "case1", "--out", str(tmp_path / "x"), "--jobs", "0"]) == 2
    assert "--jobs must be at least 1, got 0" in capsys.readouterr().err


def test_a_pennation_angle_in_rad_reaches_the_model_as_given(tmp_path):
    # alpha0 takes the schema's own unit (rad); alpha0_deg the model file's (degrees)
    plan = write_plan(tmp_path, """
name = "pennation"
models = ["case5"]

[sample]
method = "grid"

[[sample.vary]]
mtus = "E1"
parameter = "alpha0"
values = [0.1, 0.3]
""")
    summary = mskqp.batch.run(plan, out=tmp_path / "out", jobs=1)
    assert (summary.trials, summary.failed) == (2, [])
    base = mskqp.load_case("case5")
    names = [m.name for m in base.model.mtus]
    table = pq.read_table(tmp_path / "out" / "results.parquet").to_pandas()
    angles = set()
    for row in rows(tmp_path / "out"):
        alpha0 = float(row["alpha0[E1]"])
        angles.add(alpha0)
        mtus = tuple(dataclasses.replace(m, alpha0=alpha0) if m.name == "E1" else m
                     for m in base.model.mtus)
        direct = mskqp.solve(dataclasses.replace(
            base, model=dataclasses.replace(base.model, mtus=mtus)))
        mine = table[(table.trial == row["id"]) & (table.quantity == "a")]
        got = mine.pivot(index="frame", columns="mtu", values="value")[names].to_numpy()
        np.testing.assert_array_equal(got, direct.a)
    assert angles == {0.1, 0.3}
    assert main(["batch", str(write_plan(tmp_path, """
models = ["case5"]
[[sample.vary]]
parameter = "alpha0"
values = [1.6]
""", "wide.toml")), "--out", str(tmp_path / "wide")]) == 2  # above π/2 rad


@pytest.mark.parametrize("string_bytes", [None, 20], ids=["one array", "chunks of 20 bytes"])
def test_a_trials_values_are_the_table_pyarrow_makes_of_them_and_read_back_whole(
        tmp_path, monkeypatch, string_bytes):
    # the columns are built from buffers (no pandas); pyarrow's own converter is the
    # independent reference, on names of several bytes per character too, and with text
    # columns split into chunks (as a trial with more than 2 GiB of text would be)
    pa = pytest.importorskip("pyarrow")
    from mskqp.batch import values as batch_values
    from mskqp.batch.values import QUANTITIES, activations, read_values, table_bytes, \
        values_table

    if string_bytes is not None:
        monkeypatch.setattr(batch_values, "STRING_BYTES", string_bytes)

    rng = np.random.default_rng(3)
    t, mtus = np.linspace(0.0, 0.2, 7), ("F1", "bíceps_ü", "Δ")
    values = {q: rng.standard_normal((7, 3)) for q in QUANTITIES}
    values["a"][2, 1] = np.nan  # a failed frame
    table = values_table("trial-é", t, mtus, values)
    assert (table.column("mtu").num_chunks > 1) == (string_bytes is not None)
    n = 7 * 3 * len(QUANTITIES)
    reference = {
        "trial": ["trial-é"] * n,
        "frame": np.tile(np.arange(7, dtype=np.int32), 3 * len(QUANTITIES)),
        "t": np.tile(t, 3 * len(QUANTITIES)),
        "mtu": [m for _ in QUANTITIES for m in mtus for _ in range(7)],
        "quantity": [q for q in QUANTITIES for _ in range(21)],
        "unit": [u for u in QUANTITIES.values() for _ in range(21)],
        "value": np.concatenate([values[q].T.ravel() for q in QUANTITIES]),
    }
    expected = pa.table(reference, schema=table.schema)
    assert table.schema.equals(expected.schema)
    for name in expected.column_names:  # Arrow's equality holds NaN unequal to itself
        if name == "value":
            assert np.array_equal(np.asarray(table.column(name)), reference[name], equal_nan=True)
        else:
            assert table.column(name).equals(expected.column(name)), name
    path = tmp_path / "values.parquet"
    path.write_bytes(table_bytes(table))
    back_t, back_a = activations(read_values(path), mtus)
    assert np.array_equal(back_t, t)
    assert np.array_equal(back_a, values["a"], equal_nan=True)
