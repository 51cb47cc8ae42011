"""`cosim study van` (seed 000) and `cosim study bus` (seed 001), shortened random-road runs.

Van: the roll-off drop gives body frequencies within 0.1 Hz of seed 000's 1.56 / 1.95 Hz
(FFT resolution with padding is far finer; the tolerance covers the damped shift), RMS body
acceleration rises with speed.  Bus: the middle (passenger A) has the lowest weighted RMS,
below driver and rear, as seed 001 reports, and a 10 % softer spring lowers all three; no tire
of the bus lifts off on class B at 20 m/s (the smallest force of each wheel after the settling
time stays above zero in every variant); the report has the seed's modes beside the bus's."""

from __future__ import annotations

import pandas as pd
import pytest
from test_orchestrator_cli import cosim


@pytest.fixture(scope="module")
def van(tmp_path_factory):
    out = tmp_path_factory.mktemp("van")
    res = cosim("study", "van", "--duration", "2", "-o", out)
    assert res.returncode == 0, res.stderr
    return out


@pytest.fixture(scope="module")
def bus(tmp_path_factory):
    out = tmp_path_factory.mktemp("bus")
    res = cosim("study", "bus", "--duration", "6", "-o", out)
    assert res.returncode == 0, res.stderr
    return out


def test_van_drop_test_frequencies_are_seed_000s(van):
    f = pd.read_csv(van / "drop_test_frequencies.csv").set_index("axle")["simulated_Hz"]
    assert f["front"] == pytest.approx(1.56, abs=0.1) and f["rear"] == pytest.approx(1.95, abs=0.1)


def test_van_rms_rises_with_speed_and_the_coil_corner_matches_the_equivalent(van):
    rms = pd.read_csv(van / "rms_vs_speed.csv").sort_values("speed_kmh")
    assert list(rms["speed_kmh"]) == [10, 20, 30, 40, 50, 60, 70, 80, 90]
    assert rms["leaf equivalent"].iloc[-1] > rms["leaf equivalent"].iloc[0]
    assert rms["difference_%"].abs().max() < 12.06  # seed 000's largest LS vs CS difference


def test_van_figures(van):
    for name in ("drop_test.png", "swept_sine_psd.png", "rms_vs_speed.png", "index.html"):
        assert (van / name).stat().st_size > 1000, name


def test_bus_weighted_rms_ordering_is_seed_001s(bus):
    t = pd.read_csv(bus / "weighted_rms.csv").set_index("variant")
    base = t.loc["baseline"]
    assert base["middle.weighted_rms"] < base["driver.weighted_rms"]
    assert base["middle.weighted_rms"] < base["rear.weighted_rms"]
    soft = t.loc["stiffness -10%"]
    for p in ("driver", "middle", "rear"):  # seed 001: -10 % stiffness improves all three
        assert soft[f"{p}.weighted_rms"] < base[f"{p}.weighted_rms"]
    assert set(t.index) == {"baseline", "stiffness +10%", "stiffness -10%", "damping x1.5", "damping x0.67"}


def test_bus_tires_never_lift_off_on_class_b(bus):
    tires = pd.read_csv(bus / "min_tire_force.csv").set_index("variant")
    for wheel in ("FL", "FR", "RL", "RR"):
        assert (tires[f"min {wheel} [kN]"] > 0).all(), wheel


def test_bus_modes_table_has_the_seeds_five(bus):
    modes = pd.read_csv(bus / "modes.csv").set_index("mode")
    assert modes["seed 001 [Hz]"].to_dict() == {"roll": 2.37, "heave": 2.85, "pitch": 4.99, "rear hop": 9.77,
                                                 "front hop": 11.44}
    fitted = modes[modes["how"] == "fitted"]
    assert set(fitted.index) == {"roll", "rear hop", "front hop"}
    assert (fitted["difference [%]"].abs() < 0.5).all()


def test_bus_figures(bus):
    for name in ("weighted_rms_bars.png", "psd.png", "index.html"):
        assert (bus / name).stat().st_size > 1000, name
    page = (bus / "index.html").read_text()
    assert "Modes: seed 001 beside this bus" in page and "Smallest tire force" in page
