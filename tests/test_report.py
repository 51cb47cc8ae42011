"""The run report's spectra, checked on the frames they plot (the CSV written beside each PNG).

The 5 s swept-sine run of systems/quarter_car.toml: its |H(f)| of the body acceleration against
the road covers the whole sweep, 0.5-20 Hz, equals the two-mass corner's analytic response
within 10 % from 1 to 20 Hz (below, the sweep's first period and its 3.9 Hz/s passage of the body
mode are transient) and peaks within 0.1 Hz of the 1.07 Hz body mode (at 16 Hz a 4 s Welch segment of the acceleration PSD used to lose the
sweep's last second: 4.4e-5 plotted against 2.1e-2).  The PSD of white noise of variance s^2 sampled
at fs is 2 s^2 / fs (one-sided), the level the Welch settings must reproduce."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from test_orchestrator_cli import SYSTEM, cosim

from orchestrator import figures
from orchestrator.studies.quarter_car import default_parameters, two_mass_response


@pytest.fixture(scope="module")
def swept_sine_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    res = cosim("run", SYSTEM, "-o", out / "qc.parquet")
    assert res.returncode == 0, res.stderr
    res = cosim("report", out / "qc.parquet", "-o", out / "rep")
    assert res.returncode == 0, res.stderr
    return out / "rep"


def test_swept_sine_response_covers_the_sweep_and_matches_the_two_mass_theory(swept_sine_report):
    data = pd.read_csv(swept_sine_report / "response.csv")
    body = data[data["signal"] == "body.body.a"]
    df = np.diff(body["frequency_Hz"]).min()  # within half a bin of each end of the sweep
    assert body["frequency_Hz"].min() <= 0.5 + df / 2 and body["frequency_Hz"].max() >= 20.0 - df / 2
    band = body[(body["frequency_Hz"] >= 1.0) & (body["frequency_Hz"] <= 20.0)]
    theory = np.abs([two_mass_response(f, default_parameters())[0] for f in band["frequency_Hz"]])
    error = band["gain"].to_numpy() / theory - 1
    assert np.max(np.abs(error)) < 0.10, band.iloc[int(np.argmax(np.abs(error)))]
    low = body[body["frequency_Hz"] < 3.0]
    assert low["frequency_Hz"].iloc[int(np.argmax(low["gain"]))] == pytest.approx(1.07, abs=0.1)


def test_report_page_has_units_and_a_short_header(swept_sine_report):
    page = (swept_sine_report / "index.html").read_text()
    assert "swept sine 5 mm, 0.5-20 Hz" in page and "1 ms, gauss-seidel" in page and "commit" in page
    assert "fmu_guids" not in page  # metadata is linked, not dumped


@pytest.mark.parametrize("seconds, segment, averages", [(200.0, 16.0, 24), (60.0, 60.0 * 2 / 9, 8), (4.0, 2.0, 3)])
def test_welch_segments_follow_the_record_length(seconds, segment, averages):
    nperseg, k = figures.segments(int(seconds * 200), 200.0)
    assert nperseg / 200.0 == pytest.approx(segment, rel=1e-3) and k == averages


def test_psd_level_of_white_noise():
    fs, sigma = 200.0, 0.3
    x = np.random.default_rng(1).normal(0.0, sigma, int(120 * fs))
    frame, _ = figures.psd_frame({"noise": pd.DataFrame({"time": np.arange(len(x)) / fs, "a": x})}, ["a"])
    band = frame[(frame["frequency_Hz"] >= 0.5) & (frame["frequency_Hz"] <= 30)]
    assert band["psd"].mean() == pytest.approx(2 * sigma**2 / fs, rel=0.05)
