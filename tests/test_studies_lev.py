"""`cosim study lev` (seed 002) shortened to 20 s quarter car / 10 s full vehicle: the split
carrier lowers the RMS tire load, by several percent (seed 002: -17 % quarter car, -38 % full
vehicle on its own vehicle data, most of which the seed does not give), and every figure exists."""

from __future__ import annotations

import pandas as pd
import pytest
from test_orchestrator_cli import cosim


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("lev")
    res = cosim("study", "lev", "--duration", "20", "-o", out)
    assert res.returncode == 0, res.stderr
    return out, res


def test_split_carrier_lowers_rms_tire_load_quarter_and_full(study):
    out, res = study
    q = pd.read_csv(out / "table2_quarter.csv").set_index("criterion")
    f = pd.read_csv(out / "table3_full.csv").set_index("criterion")
    assert -30 < q.loc["RMS tire load (dynamic)", "difference_%"] < -3
    assert -50 < f.loc["RMS tire load (dynamic, mean of 4)", "difference_%"] < -3
    assert q.loc["K_ges", "difference_%"] < 0 and f.loc["K_ges", "difference_%"] < 0
    assert {"RMS pitch acceleration", "RMS roll acceleration"} <= set(f.index)
    assert "RMS tire load" in res.stdout and "difference_%" in res.stdout


def test_every_figure_and_the_report_page(study):
    out, _ = study
    figures = ["bars_quarter.png", "bars_full.png", "time_series_quarter.png", "psd_quarter.png", "psd_full.png"]
    for name in figures:
        assert (out / name).stat().st_size > 5000, name
    page = (out / "index.html").read_text()
    assert all(name in page for name in figures) and "quarter_2M.meta.json" in page  # linked, not dumped
    assert "seed 2M" in page and "ours 3M" in page and "gap explained" in page  # the paper's values beside ours
    for run in ("quarter_2M", "quarter_3M", "full_2M", "full_3M"):
        assert (out / f"{run}.parquet").is_file() and (out / f"{run}.meta.json").is_file()
