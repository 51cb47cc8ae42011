"""Spectral RMS on ISO 8608 roads against time-domain runs on the Road FMU's realisation of the same spectrum,
and the frequency-domain commands as a user types them.

A time-domain RMS over T seconds is an estimate: for a Gaussian process with one-sided PSD S the
mean square over T has the relative standard deviation sqrt(integral S^2 df / T) / integral S df
(Bendat & Piersol, Random Data, 4th ed., eq. 8.119), the RMS half of it.  The suite runs short
records and allows four of these standard deviations plus 1 % (the transient start and the
harmonic road's finite number of lines); bench/linearize.py runs 400 s against 3 %."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import trapezoid
from test_orchestrator_cli import cosim, cosim_here

from cosim.analysis import linearize
from cosim.analysis.road_spectrum import RoadSpectrum, class_gd_n0
from cosim.analysis.spectral import road_level_for, spectral
from cosim.simulation.simulate import simulate
from cosim.systems import build, resolve
from fmus.vehicles import lev
from orchestrator.studies import lev_vehicle
from orchestrator.systems import vehicle_system

ROOT = Path(__file__).resolve().parent.parent
SPEED = 70 / 3.6
SETTLE = 3.0  # [s] the start from rest on a road that is not flat at s = 0 has died out (body mode zeta 0.26)


def relative_std_of_rms(f, S, T):
    return 0.5 * np.sqrt(trapezoid(S**2, f) / T) / trapezoid(S, f)


def compare(system, lin, road, outputs, T, fmu_dir):
    res = spectral(lin, road, outputs)
    frame = simulate(resolve(build(system, fmu_dir)), record=outputs, output_interval=0.002)
    kept = frame[frame["time"] >= SETTLE]
    for name in outputs:
        x = kept[name].to_numpy()
        measured = np.std(x - x.mean())
        tol = 4 * relative_std_of_rms(res.frequencies, res.psd[name], T - SETTLE) + 0.01
        assert measured == pytest.approx(res.rms[name], rel=tol), (name, measured, res.rms[name], tol)
        print(f"{name}: spectral {res.rms[name]:.5g}, time domain {measured:.5g} over {T - SETTLE:g} s, "
              f"{100 * (measured / res.rms[name] - 1):+.2f} % (allowed {100 * tol:.1f} %)")


def test_iso_classes_and_band_variance():
    assert class_gd_n0("A") == 16e-6 and class_gd_n0("D") == 1024e-6 and class_gd_n0(8) == 262144e-6
    road = RoadSpectrum.iso_class("C", 20.0)
    f = np.geomspace(*road.band_hz, 20001)
    # the height variance from the temporal PSD equals the closed-form integral of G_d over the band
    assert trapezoid(road.psd(f), f) == pytest.approx(road.variance(), rel=1e-6)
    assert road.track_coherence(np.array([1e-6]))[0] == pytest.approx(1.0, abs=1e-6)


def test_quarter_car_spectral_rms_equals_the_time_domain_run(fmu_dir):
    """Class B (linear range: no lift-off, no stop), body acceleration, dynamic tire load, travel."""
    T = 40.0
    road = {"profile": "iso8608", "iso.class": 2, "speed": SPEED, "random.seed": 3}
    system = vehicle_system(lev.vehicle("2M"), road=road, evaluation=False, stop_time=T)
    lin = linearize(resolve(build(system, fmu_dir)))
    compare(system, lin, RoadSpectrum.iso_class("B", SPEED), ["body.body.a", "tire.tire.F", "car.travel"], T,
            fmu_dir)


def test_full_vehicle_spectral_rms_with_axle_delay_and_track_coherence(fmu_dir):
    T = 25.0
    veh = lev_vehicle.vehicle("2M")
    wheelbase = veh.parameters["body.a"] + veh.parameters["body.b"]
    track = veh.parameters["body.track.front"]
    road = {"profile": "iso8608", "iso.class": 2, "speed": SPEED, "random.seed": 5, "random.tracks": "isotropic"}
    system = vehicle_system(veh, road=road, evaluation=False, stop_time=T)
    lin = linearize(resolve(build(system, fmu_dir)))
    spectrum = RoadSpectrum.iso_class("B", SPEED, wheelbase=wheelbase, track_width=track, coherence="isotropic")
    outputs = ["body.middle.a", "body.pitch.a", "body.roll.a", "FL_tire.tire.F", "RL.travel"]
    compare(system, lin, spectrum, outputs, T, fmu_dir)
    # the coherence and the delay matter: identical tracks give no roll, independent ones more than isotropic
    base = spectral(lin, spectrum, outputs)
    rms = {c: spectral(lin, RoadSpectrum.iso_class("B", SPEED, wheelbase=wheelbase, track_width=track,
                                                   coherence=c), outputs).rms["body.roll.a"]
           for c in ("identical", "independent")}
    assert rms["identical"] < 1e-6 * base.rms["body.roll.a"]
    assert rms["independent"] > 1.05 * base.rms["body.roll.a"]
    no_delay = spectral(lin, RoadSpectrum.iso_class("B", SPEED, wheelbase=1e-9, track_width=track), outputs)
    assert no_delay.rms["body.pitch.a"] < 0.5 * base.rms["body.pitch.a"]


def test_road_level_root_find_reproduces_a_target_rms(fmu_dir):
    system = vehicle_system(lev.vehicle("2M"), evaluation=False, stop_time=1.0)
    lin = linearize(resolve(build(system, fmu_dir)))
    road = RoadSpectrum.iso_class("D", SPEED)
    rms_d = spectral(lin, road, ["body.body.a"]).rms["body.body.a"]
    # a linear system: a quarter of the RMS needs a sixteenth of the road level
    assert road_level_for(lin, road, "body.body.a", rms_d / 4) == pytest.approx(road.gd_n0 / 16, rel=1e-9)


# ------------------------------------------------------------------ commands


def test_modes_json_and_spectral_json_and_bode_csv(tmp_path):
    res = cosim("modes", "systems/lev_quarter.toml", "--json")
    assert res.returncode == 0, res.stderr
    found = json.loads(res.stdout)["modes"]
    assert [set(m) for m in found] == [{"frequency_hz", "damping_ratio", "undamped_hz", "dominant"}] * 2
    assert found[0]["dominant"] == ["body heave"] and 1.0 < found[0]["frequency_hz"] < 1.5
    res = cosim("spectral", "systems/lev_quarter.toml", "--road-class", "B", "--json")
    assert res.returncode == 0, res.stderr
    rms = json.loads(res.stdout)["rms"]
    assert {"body.body.a", "tire.tire.F", "car.travel", "body.body.a (W_k)"} == set(rms)
    # on class B no element is reached (stops 80 mm away, tire far from lift-off): the tangent system; class D
    # is four times the G_d(n0) of class B... twice: sixteen, so four times the RMS of the tangent system
    # the other road and linearization in this process (`cosim spectral` ran as typed just above)
    res_d = json.loads(cosim_here("spectral", "systems/lev_quarter.toml", "--road-class", "D", "--json",
                                  "--linearization", "tangent").stdout)["rms"]
    assert res_d["tire.tire.F"] == pytest.approx(4 * rms["tire.tire.F"], rel=1e-9)
    # statistically the tire lifts off now and then on class D (dynamic load RMS about 0.4 of the static), so
    # its force grows less than the road
    res_d = json.loads(cosim_here("spectral", "systems/lev_quarter.toml", "--road-class", "D", "--json").stdout)
    lift_off = next(e for e in res_d["linearization"]["elements"] if e["element"] == "tire.lift_off")
    assert 0.95 < lift_off["coefficient"] < 0.999 and res_d["rms"]["tire.tire.F"] < 0.995 * 4 * rms["tire.tire.F"]
    csv = tmp_path / "bode.csv"
    res = cosim("bode", "systems/quarter_car.toml", "--input", "road.FL", "--output", "body.body.a",
                "--vary", "car.d_bw=1000,2000", "--csv", csv, "-o", tmp_path / "bode.png")
    assert res.returncode == 0, res.stderr
    import pandas as pd

    frame = pd.read_csv(csv)
    assert list(frame.columns) == ["frequency_Hz", "magnitude [car.d_bw = 1000]", "phase_deg [car.d_bw = 1000]",
                                   "magnitude [car.d_bw = 2000]", "phase_deg [car.d_bw = 2000]"]
    assert (tmp_path / "bode.png").stat().st_size > 10_000
    res = cosim("linearize", "systems/quarter_car.toml", "-o", tmp_path / "lin.npz", "-p", "car.c_bw=25000")
    assert res.returncode == 0, res.stderr
    data = np.load(tmp_path / "lin.npz")
    assert data["A"].shape == (4, 4) and list(data["states"])[0] == "car.hub.z"


@pytest.mark.parametrize("args, message", [
    (("bode", "systems/quarter_car.toml", "--input", "road.XX", "--output", "body.body.a"), "road.XX"),
    (("spectral", "systems/quarter_car.toml", "--road-class", "Q"), "road class 'Q'"),
    (("modes", "systems/quarter_car.toml", "-p", "nobody.m=1"), "nobody"),
    (("bode", "systems/quarter_car.toml", "--input", "road.FL", "--output", "body.body.a", "--vary", "car.c_bw="),
     "--vary"),
])
def test_user_errors_exit_2_with_one_line(args, message):
    res = cosim_here(*args)  # in this process: each command runs as typed in the test above
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1 and message in res.stderr
