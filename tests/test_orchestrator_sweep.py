"""`cosim sweep` on a real Dask LocalCluster with 2 workers: a corner swap as a dimension, one
bad point per corner recorded with its error while the others finish, resume without recomputing."""

from __future__ import annotations

import json

import pandas as pd
import pytest
from test_orchestrator_cli import ROOT, cosim

from orchestrator import sweep_file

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
    folder = tmp_path_factory.mktemp("sweep")
    (folder / "sweep.toml").write_text(SWEEP)
    res = cosim("sweep", ROOT / "systems" / "lev_quarter.toml", folder / "sweep.toml", "-o", folder / "out",
                "--workers", "2")
    return folder, res


def test_a_failed_point_is_recorded_and_the_others_complete(swept):
    folder, res = swept
    assert res.returncode == 3, res.stderr  # the sweep ran; 3 says some points failed
    table = pd.read_csv(folder / "out" / "criteria.csv")
    assert len(table) == 6 and set(table["corner"]) == {"2M", "3M"}
    failed = table[table["status"] == "failed"]
    assert list(failed["car.d_bw"]) == [-1.0, -1.0]
    assert failed["error"].str.contains("'d_bw' = -1.0 is outside its allowed range").all()
    ok = table[table["status"] == "ok"]
    assert len(ok) == 4 and (ok["tire.dynamic.rms"] > 0).all()
    assert pd.read_parquet(folder / "out" / "criteria.parquet").shape == table.shape
    for point in ok["point"]:
        assert "body.body.a" in pd.read_parquet(folder / "out" / "points" / f"{point}.parquet")


def test_the_swapped_corner_changes_the_result(swept):
    folder, _ = swept
    ok = pd.read_csv(folder / "out" / "criteria.csv").query("status == 'ok'")
    by = ok.set_index(["corner", "car.d_bw"])["tire.dynamic.rms"]
    assert by[("3M", 800.0)] < by[("2M", 800.0)]  # seed 002: the split carrier lowers the tire load


def test_a_resumed_sweep_computes_only_the_missing_points(swept):
    folder, _ = swept
    points = folder / "out" / "points"
    plan = sweep_file.read(folder / "sweep.toml")
    lost = next(p.id for p in plan.points if p.values["car.d_bw"] == 1300.0)
    (points / f"{lost}.json").unlink()  # as if the sweep had been interrupted before this point
    before = {p.name: p.stat().st_mtime_ns for p in points.glob("*.json")}
    res = cosim("sweep", ROOT / "systems" / "lev_quarter.toml", folder / "sweep.toml", "-o", folder / "out",
                "--workers", "2")
    assert res.returncode == 3, res.stderr
    after = {p.name: p.stat().st_mtime_ns for p in points.glob("*.json")}
    assert set(after) == set(before) | {f"{lost}.json"}
    assert all(after[name] == t for name, t in before.items())  # finished points not recomputed
    assert json.loads((points / f"{lost}.json").read_text())["status"] == "ok"
    assert len(pd.read_csv(folder / "out" / "criteria.csv")) == 6


def test_report_of_a_sweep(swept):
    folder, _ = swept
    res = cosim("report", folder / "out")
    assert res.returncode == 0, res.stderr
    files = {p.name for p in (folder / "out" / "report").iterdir()}
    assert {"index.html", "criteria_vs_car_d_bw.png", "bars_corner.png", "time_series.png", "psd.png"} <= files


@pytest.mark.parametrize("text, message", [
    ('[sweep]\nmode = "zigzag"', "mode 'zigzag'"),
    ('[parameters]\n"d_bw" = [1.0]', "must be 'component.variable'"),
    ('[sweep]\nmode = "list"\n[parameters]\n"car.d_bw" = [1.0, 2.0]\n"car.c_bw" = [1.0]', "lists of one length"),
    ('[sweep]\nmode = "random"\n[parameters]\n"car.d_bw" = {min = 1.0, max = 2.0}', "needs samples"),
    ('[sweep]\nspeed = 3', "unknown key(s) speed"),
])
def test_bad_sweep_files_are_named(tmp_path, text, message):
    (tmp_path / "s.toml").write_text(text)
    res = cosim("sweep", ROOT / "systems" / "lev_quarter.toml", tmp_path / "s.toml", "-o", tmp_path / "out")
    assert res.returncode == 2 and message in res.stderr and "Traceback" not in res.stderr, res.stderr


def test_random_points_are_reproducible_from_the_seed():
    data = {"sweep": {"mode": "random", "samples": 5, "seed": 7},
            "parameters": {"car.d_bw": {"min": 500.0, "max": 2000.0}, "road.random.seed": [1, 2, 3]}}
    a, b = sweep_file.expand(data), sweep_file.expand(data)
    assert [p.overrides for p in a.points] == [p.overrides for p in b.points]
    assert all(500.0 <= p.overrides["car.d_bw"] <= 2000.0 for p in a.points)
    assert len({p.id for p in a.points}) == 5
