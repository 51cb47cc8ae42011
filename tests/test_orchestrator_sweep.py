"""Sweeps on a real Dask LocalCluster with 2 workers: a corner swap as a dimension, one
bad point per corner recorded with its error while the others finish, resume without recomputing,
the results as one Parquet dataset; progress lines without a terminal; reset FMUs give the
results of fresh ones."""

from __future__ import annotations

import io
import math

import numpy as np
import pandas as pd
import pyarrow.dataset as ds
import pytest
from browser_support import browser, check_page  # noqa: F401  (browser: a fixture of this module)
from test_orchestrator_cli import ROOT, cosim_here

from orchestrator import progress, run, sweep, sweep_file, sweep_store
from orchestrator.cluster import local_cluster

SWEEP = """
[sweep]
mode = "list"
stop_time = 1.0
record = ["body.body.a"]
[parameters]
"car.d_bw" = [800.0, -1.0, 1300.0]
[variants.corner]
2M = { "car.model" = "QuarterCar" }
3M = { "car.model" = "SplitCarrier", "car.m_b" = 189.0, "car.m_w" = 23.0, "car.m_a" = 11.0, "car.k" = 1.0, "car.c_t" = 120000.0, "car.d_aw" = 150.0, "body.m" = 189.0, "tire.F_static" = 2186.88295, "eval.F_static" = 2186.88295 }
"""


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """The sweep run unchecked: run_sweep and `cosim sweep` refuse this file before it runs (its -1.0
    is outside d_bw's range; tests/test_study_check.py); with check=False the points run as given
    and the worker refuses the bad value as that point's failure."""
    folder = tmp_path_factory.mktemp("sweep")
    (folder / "sweep.toml").write_text(SWEEP)
    table = sweep.run_sweep(ROOT / "systems" / "lev_quarter.toml", sweep_file.read(folder / "sweep.toml"),
                            folder / "out", workers=2, progress=False, check=False)
    return folder, table


def test_a_failed_point_is_recorded_and_the_others_complete(swept):
    folder, _ = swept
    table = pd.read_csv(folder / "out" / "criteria.csv")
    assert len(table) == 6 and set(table["corner"]) == {"2M", "3M"}
    failed = table[table["status"] == "failed"]
    assert list(failed["car.d_bw"]) == [-1.0, -1.0]
    assert failed["error"].str.contains("'d_bw' = -1.0 is outside its allowed range").all()
    ok = table[table["status"] == "ok"]
    assert len(ok) == 4 and (ok["tire.dynamic.rms"] > 0).all()
    assert pd.read_parquet(folder / "out" / "criteria.parquet").shape == table.shape
    signals = sweep_store.read_signals(folder / "out")
    assert set(signals["point"]) == set(ok["point"])  # a failed point has no signals
    assert (signals.groupby("point").size() == 1001).all() and "body.body.a" in signals


def test_the_swapped_corner_changes_the_result(swept):
    folder, _ = swept
    ok = pd.read_csv(folder / "out" / "criteria.csv").query("status == 'ok'")
    by = ok.set_index(["corner", "car.d_bw"])["tire.dynamic.rms"]
    assert by[("3M", 800.0)] < by[("2M", 800.0)]  # seed 002: the split carrier lowers the tire load


def test_the_results_are_one_parquet_dataset_of_parts_not_files_per_point(swept):
    folder, _ = swept
    out = folder / "out"
    assert {p.name for p in out.iterdir()} - {"report"} == {"criteria.csv", "criteria.parquet", "points", "signals",
                                                            "sweep.json", "fingerprint.json"}
    assert all(p.name.startswith("part-") for kind in ("points", "signals") for p in (out / kind).iterdir())
    points = ds.dataset(out / "points", format="parquet").to_table().to_pandas()
    signals = ds.dataset(out / "signals", format="parquet").to_table().to_pandas()
    assert len(points) == 6 and len(sweep_store.parts(out, "points")) <= 6
    assert len(signals) == 4 * 1001 and set(signals.columns) >= {"point", "time", "body.body.a", "eval.body.rms"}
    table = pd.read_parquet(out / "criteria.parquet").set_index("point")
    for pid, rows in signals.groupby("point"):  # the criteria are the signals' last values and RMS
        assert table.loc[pid, "body.rms"] == rows["eval.body.rms"].iloc[-1]
        assert table.loc[pid, "body.body.a.rms"] == pytest.approx(np.sqrt(np.mean(rows["body.body.a"] ** 2)), rel=1e-12)


@pytest.fixture(scope="module")
def one_worker():
    """A client of one local worker, for the tests whose points must run one after another on one
    worker (one cluster for both: each started its own)."""
    from dask.distributed import Client

    with local_cluster(1) as cluster, Client(cluster) as client:
        yield client


RESUME = {"sweep": {"mode": "list", "stop_time": 0.2, "record": ["body.body.a"]},
          "parameters": {"car.d_bw": [700.0 + 100.0 * k for k in range(6)]}}


def test_a_resumed_sweep_computes_only_the_points_not_written(tmp_path, one_worker):
    """A client that died after writing two parts of two points: the rerun computes the last two only."""
    plan = sweep_file.expand(RESUME)
    system = ROOT / "systems" / "lev_quarter.toml"
    client = one_worker
    whole = sweep.run_sweep(system, plan, tmp_path / "a", client=client, progress=False, chunk=2,
                            flush_points=2, flush_seconds=math.inf)
    written = sweep_store.parts(tmp_path / "a", "points")
    assert [len(pd.read_parquet(p)) for p in written] == [2, 2, 2]  # parts of many points, not one per point
    for kind in ("points", "signals"):  # the last batch never reached the disk
        sweep_store.parts(tmp_path / "a", kind)[-1].unlink()
    kept = {p.name: p.stat().st_mtime_ns for p in sweep_store.parts(tmp_path / "a", "points")}
    lost = set(whole["point"]) - set(sweep_store.finished(tmp_path / "a"))
    assert len(lost) == 2
    again = sweep.run_sweep(system, plan, tmp_path / "a", client=client, progress=False, chunk=2)
    parts = sweep_store.parts(tmp_path / "a", "points")
    assert {p.name: p.stat().st_mtime_ns for p in parts[:-1]} == kept  # finished parts untouched
    assert set(pd.read_parquet(parts[-1])["point"]) == lost  # the new part: exactly the lost points
    assert list(again["point"]) == [p.id for p in plan.points] and (again["status"] == "ok").all()
    pd.testing.assert_frame_equal(again.drop(columns=["elapsed_s", "simulate_s", "worker"]),
                                  whole.drop(columns=["elapsed_s", "simulate_s", "worker"]))


def test_reset_fmus_give_the_results_of_fresh_ones(tmp_path, one_worker):
    """Points on one worker in a row (FMUs reset between them) equal `cosim run` of each point."""
    plan = sweep_file.expand(RESUME)
    system = ROOT / "systems" / "lev_quarter.toml"
    table = sweep.run_sweep(system, plan, tmp_path / "s", client=one_worker, progress=False)
    signals = sweep_store.read_signals(tmp_path / "s")
    assert (table["status"] == "ok").all(), table[["point", "status", "error"]].to_string()
    for point in (plan.points[0], plan.points[-1]):
        fresh = run.run(system, overrides=point.overrides, stop_time=0.2, progress=False,
                        record=list(signals.columns[2:])).frame
        mine = signals[signals["point"] == point.id].drop(columns="point").reset_index(drop=True)
        pd.testing.assert_frame_equal(mine, fresh[mine.columns], check_exact=True)


def test_progress_without_a_terminal_is_a_line_every_few_seconds(monkeypatch):
    clock = iter(float(t) for t in [0, *range(1, 31), 30])
    monkeypatch.setattr(progress.time, "monotonic", lambda: next(clock))
    stream = io.StringIO()
    with progress.Bar("sweep", total=30, unit="pt", stream=stream, interval=5.0) as bar:
        for _ in range(30):  # one point per second
            bar.advance()
    lines = stream.getvalue().splitlines()
    assert len(lines) == 7, lines  # at 5, 10, ... 30 s and the closing line
    assert lines[0].startswith("sweep: 5/30 pt (17 %), 1 pt/s") and lines[-1].startswith("sweep: 30/30 pt (100 %)")


def test_a_runs_progress_starts_when_its_stepping_starts(monkeypatch):
    """A run that fails before its first step (an algebraic loop found at initialization, after a
    slow build) prints no progress line, only its error; one that steps counts its time from the
    first step: built at 0 s, stepping from 10 s to 13 s is "0:00:03 elapsed"."""
    now = [0.0]
    monkeypatch.setattr(progress.time, "monotonic", lambda: now[0])
    stream = io.StringIO()
    with progress.Bar("loop to 5 s", stream=stream, start=False):
        now[0] = 3.0  # build, load and initialize take 3 s, then the loop is found
    assert stream.getvalue() == ""

    with progress.Bar("car to 5 s", stream=stream, start=False) as bar:
        now[0] = 10.0
        bar.fraction(0.0)  # the simulation's call when stepping starts
        now[0] = 13.0
        bar.fraction(1.0)
    assert stream.getvalue().splitlines() == ["car to 5 s: 100/100 % (100 %), 33.3 %/s, 0:00:03 elapsed, 0:00:00 left"]


@pytest.fixture(scope="module")
def sweep_report(swept):
    folder, _ = swept
    return folder, cosim_here("report", folder / "out")  # in this process: `cosim report` runs as typed in test_orchestrator_cli


def test_report_of_a_sweep(sweep_report):
    folder, res = sweep_report
    assert res.returncode == 0, res.stderr
    files = {p.name for p in (folder / "out" / "report").iterdir()}
    assert {"index.html", "criteria_vs_car_d_bw.png", "bars_corner.png", "time_series.png", "psd.png"} <= files
    page = (folder / "out" / "report" / "index.html").read_text()
    # every criterion with its unit, the failed points, the parameters that differ between points
    assert "liftoff.fraction [-]" in page and "body.vdv [m/s^1.75]" in page and "failed" in page
    assert "Parameters that differ" in page and "car.model" in page


@pytest.mark.parametrize("text, message", [
    ('[sweep]\nmode = "zigzag"', "mode 'zigzag'"),
    ('[parameters]\n"d_bw" = [1.0]', "must be 'component.variable'"),
    ('[sweep]\nmode = "list"\n[parameters]\n"car.d_bw" = [1.0, 2.0]\n"car.c_bw" = [1.0]', "lists of one length"),
    ('[sweep]\nmode = "random"\n[parameters]\n"car.d_bw" = {min = 1.0, max = 2.0}', "needs samples"),
    ('[sweep]\nspeed = 3', "unknown key(s) speed"),
])
def test_bad_sweep_files_are_named(tmp_path, text, message):
    (tmp_path / "s.toml").write_text(text)
    res = cosim_here("sweep", ROOT / "systems" / "lev_quarter.toml", tmp_path / "s.toml", "-o", tmp_path / "out")
    assert res.returncode == 2 and message in res.stderr and "Traceback" not in res.stderr, res.stderr


def test_random_points_are_reproducible_from_the_seed():
    data = {"sweep": {"mode": "random", "samples": 5, "seed": 7},
            "parameters": {"car.d_bw": {"min": 500.0, "max": 2000.0}, "road.random.seed": [1, 2, 3]}}
    a, b = sweep_file.expand(data), sweep_file.expand(data)
    assert [p.overrides for p in a.points] == [p.overrides for p in b.points]
    assert all(500.0 <= p.overrides["car.d_bw"] <= 2000.0 for p in a.points)
    assert len({p.id for p in a.points}) == 5


def test_the_sweep_report_loads_its_images_and_links_in_chromium(sweep_report, browser):  # noqa: F811
    """The page of a sweep with failed points (tests/test_report_browser.py checks the check)."""
    folder, res = sweep_report
    assert res.returncode == 0, res.stderr
    problems = check_page(browser, "sweep report", folder / "out" / "report" / "index.html", folder / "out")
    assert not problems, "\n".join(problems)


def test_a_swapped_model_keeps_the_parameters_its_fmu_has_on_the_client_and_the_workers():
    """One rule for both sides of a sweep (orchestrator.overrides.kept_parameters): a parameter the new
    model's FMU has is kept, an array parameter by its elements (FMI 2.0 names them k[1], k[2]), the
    others dropped; with the names unknown (a model the system check will name) all are kept."""
    from orchestrator.overrides import kept_parameters

    given = {"m_b": 400.0, "k": [1.0, 2.0], "d_bw": 1500.0}
    assert kept_parameters(given, {"m_b", "k[1]", "k[2]", "c_bw"}) == {"m_b": 400.0, "k": [1.0, 2.0]}
    assert kept_parameters(given, {"kx"}) == {}  # a name that only starts like k is not k
    assert kept_parameters(given, None) == given
