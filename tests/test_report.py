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
from test_orchestrator_cli import SYSTEM, cosim_here

from orchestrator import figures
from orchestrator.studies.quarter_car import default_parameters, two_mass_response


@pytest.fixture(scope="module")
def swept_sine_report(tmp_path_factory):
    """`cosim run` and `cosim report` in this process (they run as typed in test_orchestrator_cli): the
    whole 5 s sweep, which the response's band and its comparison with theory need."""
    out = tmp_path_factory.mktemp("report")
    res = cosim_here("run", SYSTEM, "-o", out / "qc.parquet")
    assert res.returncode == 0, res.stderr
    res = cosim_here("report", out / "qc.parquet", "-o", out / "rep")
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


# ------------------------------------------------------------------ criteria, marks (no simulation)

def test_criteria_table_holds_criteria_only_and_says_exceeded():
    from orchestrator.report import criteria_table

    values = {"body.weighted": -0.5665, "body.running_rms": 0.4, "evaluation.duration": 3.0, "K": 21.3,
              "K_ges": 21.3, "K_ges.running": 20.0, "body.weighted_rms": 0.9, "comfort.total": 0.9,
              "comfort.class": 3, "tire.liftoff.fraction": 0.01, "body.vdv": 2.0, "body.mtvv": 1.1}
    table, flags = criteria_table(values, {"eval.body.weighted_rms": "m/s2"})
    rows = dict(zip(table["criterion"], table["verdict"]))
    # instantaneous values and running means are not criteria; K_ges equal to K is one row (K)
    assert set(rows) == {"K", "body.weighted_rms", "comfort.total", "comfort.class", "tire.liftoff.fraction",
                         "body.vdv", "body.mtvv"}
    assert rows["tire.liftoff.fraction"] == "EXCEEDED: the tire lifts off"
    assert rows["body.vdv"] == "within"  # 2 < 8.5 m/s^1.75
    # 0.9 m/s2 is class 3 (0.8-1.6, uncomfortable): a failure, the limit states the passing class
    assert rows["body.weighted_rms"] == "EXCEEDED: ISO 2631-1 Annex C class 3 of 0-5: uncomfortable"
    limits = dict(zip(table["criterion"], table["limit"]))
    assert limits["body.weighted_rms"].startswith("class < 3 of 0-5 (below 0.8 m/s²")
    assert limits["tire.liftoff.fraction"].startswith("0: ")
    flagged = dict(zip(table["criterion"], flags["verdict"]))
    assert flagged["tire.liftoff.fraction"] and flagged["body.weighted_rms"] and not flagged["body.vdv"]


def test_notches_belong_to_their_quantity():
    from orchestrator import marks

    # lev full vehicle: 70 km/h = 19.44 m/s over a 1.9 m wheelbase (a + b)
    meta = {"models": {"body": "VehicleBody", "road": "Road"},
            "parameters": {"road.speed": 19.444, "body.a": 0.95, "body.b": 0.95, "road.wheelbase": 0.0}}
    v_over_l = 19.444 / 1.9
    assert marks.wheelbase_notches(meta) == pytest.approx([0.5 * v_over_l, 1.5 * v_over_l, 2.5 * v_over_l])
    assert marks.pitch_notches(meta) == pytest.approx([v_over_l, 2 * v_over_l])  # 3 V/L = 30.7 Hz is outside
    assert marks.belongs("wheelbase notch 1", "body.middle.a") and not marks.belongs("wheelbase notch 1", "body.pitch.a")
    assert marks.belongs("pitch notch 1", "body.pitch.a") and not marks.belongs("pitch notch 1", "body.roll.a")
    assert marks.belongs("roll mode", "body.roll.a") and not marks.belongs("roll mode", "body.middle.a")
    assert all(marks.belongs("wheel hop FL", s) for s in ("body.middle.a", "body.pitch.a", "body.roll.a"))


def test_mark_labels_do_not_overlap_and_stay_in_the_axes(tmp_path):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 2.7))
    ax.loglog([0.5, 30], [1, 10])
    ax.set_xlim(*figures.F_BAND)
    close = {"body FL": 1.23, "body RL": 1.28, "heave mode": 1.32, "wheel hop RL": 8.99, "wheel hop FL": 9.71,
             "wheelbase notch 2": 15.4, "carrier mode RL": 20.3, "carrier mode FL": 21.9, "wheelbase notch 3": 25.6}
    figures._marks(ax, close, "body.middle.a")
    fig.canvas.draw()
    boxes = [t.get_window_extent() for t in ax.texts]
    assert len(boxes) == len(close)
    frame = ax.get_window_extent()
    for i, a in enumerate(boxes):
        assert frame.x0 - 1 <= a.x0 and a.x1 <= frame.x1 + 1, ax.texts[i].get_text()
        for j in range(i):
            assert not a.overlaps(boxes[j]), (ax.texts[i].get_text(), ax.texts[j].get_text())
    plt.close(fig)


def test_one_mark_set_per_variant():
    flat, colors = figures._mark_sets({"800, 2M": {"body": 1.29}, "1000, 2M": {"body": 1.29},
                                       "800, 3M": {"body": 1.23}}, ["800, 2M", "1000, 2M", "800, 3M"])
    assert flat == {"body (2M)": 1.29, "body (800, 3M)": 1.23}
    assert colors == {"body (2M)": "C0", "body (800, 3M)": "C2"}  # the colour of the variant's first line


def test_psd_confidence_band_holds_the_true_level_95_percent_of_the_time():
    """White noise of a known level: over 5 records of 120 s (14 Welch averages each, 0.5-30 Hz),
    the true PSD 2 s^2 / fs lies inside the 95 % band at 95 +- 2.5 % of the frequencies (the
    bins are about 1900; binomial scatter 0.5 %, the rest for the overlap's approximate dof)."""
    fs, sigma = 200.0, 0.3
    hits = []
    for seed in range(5):
        x = np.random.default_rng(seed).normal(0.0, sigma, int(120 * fs))
        frame, _ = figures.psd_frame({"noise": pd.DataFrame({"time": np.arange(len(x)) / fs, "a": x})}, ["a"])
        band = frame[(frame["frequency_Hz"] >= 0.5) & (frame["frequency_Hz"] <= 30)]
        true = 2 * sigma**2 / fs
        hits += list((band["psd_low95"] <= true) & (true <= band["psd_high95"]))
    assert np.mean(hits) == pytest.approx(0.95, abs=0.025), (np.mean(hits), len(hits))


def test_road_psd_in_spatial_frequency_recovers_the_class_level():
    """A class D road synthesised from G_d(n) = 1024e-6 (n / 0.1)^-2 m^3 as cosines of random phase
    (amplitude sqrt(2 G_d dn)), driven at 20 m/s for 200 s: G_d(n) = V G(f) at n = f / V
    averages to the class level over 0.05-1 cycle/m within 15 % (14 Welch averages)."""
    from cosim.analysis.road_spectrum import class_gd_n0

    speed, fs, seconds = 20.0, 100.0, 200.0
    rng = np.random.default_rng(5)
    n = np.arange(0.01, 2.0, 0.0005)
    gd = class_gd_n0("D") * (n / 0.1) ** -2
    t = np.arange(int(seconds * fs)) / fs
    z = sum(np.sqrt(2 * g * 0.0005) * np.cos(2 * np.pi * k * speed * t + rng.uniform(0, 2 * np.pi))
            for k, g in zip(n, gd))
    frame = figures.road_psd_frame({"r": pd.DataFrame({"time": t, "road.FL.z": z})}, "road.FL.z", speed)
    band = frame[(frame["n_cycles_per_m"] >= 0.05) & (frame["n_cycles_per_m"] <= 1.0)]
    ratio = band["Gd"] / (class_gd_n0("D") * (band["n_cycles_per_m"] / 0.1) ** -2)
    assert ratio.mean() == pytest.approx(1.0, rel=0.15)


def test_exceedance_of_gaussian_noise_at_two_sigma(tmp_path):
    """|x| of Gaussian noise exceeds 2 sigma 4.55 % of the time (erfc(2 / sqrt 2)); a force taken about
    its mean (the dynamic tire load) the same with a 4000 N static load added."""
    import math

    n, sigma = 200_000, 0.01
    x = np.random.default_rng(2).normal(0.0, sigma, n)
    frame = pd.DataFrame({"time": np.arange(n) * 1e-3, "car.travel": x, "tire.tire.F": 4000.0 + 100.0 * x / sigma})
    figures.exceedance(frame, ["car.travel", "tire.tire.F"], tmp_path / "ex.png", units={"car.travel": "m",
                       "tire.tire.F": "N"}, about_mean=["tire.tire.F"])
    data = pd.read_csv(tmp_path / "ex.csv")
    for signal, level in (("car.travel", 2 * sigma), ("tire.tire.F", 200.0)):
        curve = data[data["signal"] == signal]
        at = np.interp(level, curve["level"], curve["fraction"])
        assert at == pytest.approx(math.erfc(2 / math.sqrt(2)), rel=0.05), signal


def test_third_octave_band_rms_of_a_weighted_sine():
    """A 5 Hz sine of amplitude 2 m/s2 over 64 s: the 5 Hz 1/3-octave band holds its W_k-weighted RMS
    2 / sqrt 2 |W_k(5 Hz)| within 2 % (the Hann window's leakage stays inside a 1.16 Hz wide band),
    every other band below 1 % of it."""
    from fmus.evaluation_filters import W_K, analog_magnitude

    fs = 200.0
    t = np.arange(int(64 * fs)) / fs
    bands = figures.weighted_bands({"s": pd.DataFrame({"time": t, "body.a": 2.0 * np.sin(2 * np.pi * 5.0 * t)})},
                                   ["body.a"])
    at5 = bands[np.isclose(bands["centre_Hz"], 10 ** 0.7)]  # the band named 5 Hz (5.01 exactly)
    expected = 2.0 / np.sqrt(2) * float(analog_magnitude(W_K, np.array([5.0]))[0])
    assert float(at5["rms"].iloc[0]) == pytest.approx(expected, rel=0.02)
    assert (bands.drop(at5.index)["rms"] < 0.01 * expected).all()


def test_the_same_mark_of_two_variants_is_drawn_once():
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.loglog([0.5, 30], [1, 10])
    figures._marks(ax, {"pitch notch 1 2M": 10.234, "pitch notch 1 3M": 10.234, "pitch mode 2M": 1.24,
                        "pitch mode 3M": 1.20}, "body.pitch.a")
    labels = sorted(t.get_text().strip() for t in ax.texts)
    assert labels == ["pitch mode 2M 1.24 Hz", "pitch mode 3M 1.2 Hz", "pitch notch 1 10.2 Hz"]  # 3 % apart: both
    plt.close(fig)
