"""Seed 000 (docs/studies/seed_000_van.md): the van on its leaf springs against the same van on their
equivalent coil springs (systems/van_vehicle.toml, systems/van_vehicle_coil.toml).

1. Roll-off drop test: all four wheels roll off a 90 mm ledge (seed 000: a 90 mm x 200 mm
   brick platform) at 2 m/s; the body height above each axle after the drop, by a
   zero-padded FFT, gives the front and rear body natural frequencies (seed: 1.56 / 1.95 Hz),
   for both vans.  (The FFT is of the height, not the acceleration: an acceleration spectrum
   of a damped oscillation peaks above the natural frequency.)
2. Swept sine, 5 and 10 mm, 0.5 to 20 Hz: PSD of the body acceleration over each axle (as the
   seed shows it) and its |H(f)| against the road under that axle, leaf against coil.
3. RMS body acceleration at the body centre against speed, 10-90 km/h, ISO 8608 class A, leaf
   against coil: two Dask sweeps over the speed, one per system file, on the same seeded road."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from fmus.vehicles import van

from .. import figures, marks, metadata, report, systems
from . import frequency
from .common import (FIDELITY_HEADING, FIDELITY_NOTE, Headline, fidelity_images, fidelity_table, format_table,
                     run_into, shared_client, sweep)

DROP_SPEED, DROP_HEIGHT = 2.0, 0.09  # [m/s], [m]
DROP_AT = 1.0  # [m] the front wheels leave the ledge here
DROP_DURATION = 9.0  # [s] the drop test: both axles leave the ledge and ring out
SPEEDS = [10, 20, 30, 40, 50, 60, 70, 80, 90]  # [km/h] seed 000 Fig. 14(b)
RANDOM_DURATION = 60.0  # [s] per speed (seed 000 gives none)
SWEEP_DURATION = 40.0  # [s] 0.5 -> 20 Hz
VANS = {"leaf": systems.van_vehicle, "coil": systems.van_vehicle_coil}
SEED_LARGEST = (-12.06, 60)  # [%, km/h] seed 000: the coil's largest RMS difference from the leaf, and where
# what "reproduced" means, each with its basis (never the paper's own difference)
FREQUENCY_TOLERANCE = 0.05  # [Hz] the drop test's FFT peak is the damped frequency, 1-2 % below the undamped
DIFFERENCE_TOLERANCE = 3.0  # [percentage points] a difference of two RMS on the same 60 s road realisation
SPEED_TOLERANCE = 10  # [km/h] one step of the speed grid
# [1] the smallest change of a swept-sine RMS that counts as "the coil lowers it": halving the 1 ms step moves
# the leaf van's front RMS by 0.14 % (5 mm; the Gauss-Seidel order steps FL before FR, and the front leaf's roll
# coupling turns that into a roll the same sweep under both wheels does not have), the coil van's by 0.03 %
SWEEP_RMS_RESOLUTION = 0.005
FREQUENCY_CAUSE = {  # when a drop-test frequency misses the paper's: measured by the other van beside it
    "leaf": "the leaves' interleaf friction locks the rear springs in the decay's small strokes (the coil van, the "
            "same rates without friction, gives the paper's frequency)",
    "coil": "the fitted rates do not give the paper's frequency on this van"}


def axle_points():
    """The evaluation points over the axles (van.parameters sets them): driver.a / rear.a are the body
    accelerations over the front / rear suspension, where seed 000's accelerometers sit."""
    p = van.parameters()
    return {k: p[k] for k in ("body.driver.x", "body.driver.y", "body.rear.x", "body.rear.y")}


def peak_frequency(t, z, t_from, pad=2**17):
    keep = t >= t_from
    x = z[keep] - z[keep][-1]  # about the new rest height
    dt = t[1] - t[0]
    spectrum = np.abs(np.fft.rfft(x, pad))
    f = np.fft.rfftfreq(pad, dt)
    band = (f > 0.5) & (f < 5.0)
    return float(f[band][np.argmax(spectrum[band])])


def drop_test(out: Path, step_size=None):
    road = {"profile": "pothole", "obstacle.position": DROP_AT, "obstacle.height": DROP_HEIGHT,
            "obstacle.length": 1000.0, "obstacle.edge_length": 0.04, "speed": DROP_SPEED}
    wheelbase = van.ASSUMED["a"] + van.ASSUMED["b"]
    t_front = DROP_AT / DROP_SPEED
    t_rear = (DROP_AT + wheelbase) / DROP_SPEED
    freqs, frames = {}, {}
    for name, build in VANS.items():
        system = build(road=road, stop_time=DROP_DURATION)
        frame, _, _ = run_into(system, out, f"drop_test_{name}", ["body.FL.mount.z", "body.RL.mount.z",
                                                                   "body.driver.a", "body.rear.a"], step_size)
        t = frame["time"].to_numpy()
        # from 0.5 s after each drop: the wheel-hop transient (about 10 Hz) has died out
        freqs[name] = {"front": peak_frequency(t, frame["body.FL.mount.z"].to_numpy(), t_front + 0.5),
                       "rear": peak_frequency(t, frame["body.RL.mount.z"].to_numpy(), t_rear + 0.5)}
        frames[name] = frame
    return freqs, frames


def swept_sine(out: Path, duration=None, step_size=None):
    frames = {}
    for amplitude in (0.005, 0.010):
        road = {"profile": "sine_sweep", "obstacle.position": 0.0, "speed": 10.0, "sweep.amplitude": amplitude,
                "sweep.f_start": 0.5, "sweep.f_end": 20.0, "sweep.duration": duration or SWEEP_DURATION}
        for name, build in VANS.items():
            system = build(road=road, stop_time=duration or SWEEP_DURATION)
            label = f"{name} {amplitude * 1e3:.0f} mm"
            frames[label], _, _ = run_into(system, out, f"swept_sine_{name}_{amplitude * 1e3:.0f}mm",
                                           ["body.driver.a", "body.rear.a", "road.FL.z", "road.RL.z"], step_size)
    return frames


def speed_sweep(out: Path, workers=None, duration=None, step_size=None):
    tables = []
    with shared_client(workers) as client:
        for name, build in VANS.items():
            system = build(stop_time=duration or RANDOM_DURATION)
            tables.append(sweep(system, out / f"speed_sweep_{name}", workers, variants={name: {}},
                                parameters={"road.speed": [v / 3.6 for v in SPEEDS]}, record=["body.middle.a"],
                                step_size=step_size, client=client))
    table = pd.concat(tables, ignore_index=True)
    table["speed_kmh"] = (table["road.speed"] * 3.6).round(1)
    return table


def sweep_peaks(frames) -> pd.DataFrame:
    """The body resonance over each axle in the swept sine: the peak (0.5-5 Hz) of the transmissibility
    |z_body / z_road| = |H(f)| / (2 pi f)^2, H the Welch estimate (csd / psd) from the road height under
    that axle to the body acceleration over it; its frequency and height, leaf and coil.  (The
    acceleration PSD itself of a constant-amplitude sweep rises to the band edge.)"""
    from scipy.signal import csd, welch

    rows = []
    for label, frame in frames.items():
        name, amplitude = label.split(" ", 1)
        t = frame["time"].to_numpy()
        fs = 1 / (t[1] - t[0])
        for axle, signal, road in (("front", "body.driver.a", "road.FL.z"), ("rear", "body.rear.a", "road.RL.z")):
            x, y = frame[road].to_numpy(), frame[signal].to_numpy()
            n = min(len(t), 2**12)
            f, Pxy = csd(x, y, fs=fs, nperseg=n)
            _, Pxx = welch(x, fs=fs, nperseg=n)
            band = (f > 0.5) & (f < 5.0)
            T = np.abs(Pxy[band] / Pxx[band]) / (2 * np.pi * f[band]) ** 2
            k = int(np.argmax(T))
            rows.append({"van": name, "amplitude": amplitude, "axle": axle, "peak_Hz": float(f[band][k]),
                         "transmissibility_peak": float(T[k]), "resolution_Hz": float(f[1] - f[0]),
                         "body_a_rms_m/s2": float(np.sqrt(np.mean(y**2)))})
    return pd.DataFrame(rows)


def modes_table() -> pd.DataFrame:
    """The modes of both vans, their friction, dampers and stops statistically linearized on class A at
    60 km/h (what `cosim modes systems/van_vehicle.toml` prints); the oscillating ones only (the friction
    states add overdamped and zero-frequency ones)."""
    from cosim.analysis.road_spectrum import RoadSpectrum

    p = van.ASSUMED
    road = RoadSpectrum.iso_class(1, systems.VAN_SPEED, track_width=p["track_front"], wheelbase=p["a"] + p["b"])
    rows = []
    for name, vehicle in (("leaf", van.leaf_vehicle()), ("coil", van.equivalent_coil_vehicle())):
        for m in frequency.vehicle_modes(vehicle, road):
            if m.frequency_hz > 0.05:  # oscillating (friction states also give overdamped pairs)
                rows.append({"van": name, "frequency [Hz]": m.frequency_hz, "undamped [Hz]": m.undamped_hz,
                             "damping ratio [-]": m.damping_ratio, "dominant": ", ".join(m.dominant)})
    return pd.DataFrame(rows)


def psd_bands(out: Path, speeds: pd.DataFrame, speed_kmh=40) -> pd.DataFrame:
    """RMS of the body-centre acceleration below and above 2 Hz at ``speed_kmh`` (from the sweep's recorded
    signals), leaf and coil: seed 000 Fig. 14 a says the coil's PSD is higher up to 2 Hz and lower above."""
    from scipy.signal import welch

    from ..sweep_store import point_frame

    rows = {}
    for name in VANS:
        point = speeds[(speeds["variant"] == name) & (speeds["speed_kmh"] == speed_kmh)]["point"].iloc[0]
        frame = point_frame(out / f"speed_sweep_{name}", point)
        t = frame["time"].to_numpy()
        keep = t >= min(5.0, t[-1] / 2)  # past the start transient
        f, S = welch(frame["body.middle.a"].to_numpy()[keep], fs=1 / (t[1] - t[0]), nperseg=min(keep.sum(), 2**11))
        df = f[1] - f[0]
        rows[name] = {"below 2 Hz": float(np.sqrt(S[(f > 0) & (f <= 2.0)].sum() * df)),
                      "above 2 Hz": float(np.sqrt(S[f > 2.0].sum() * df))}
    return pd.DataFrame(rows)


def headlines(freqs, peaks, rms, bands) -> list[Headline]:
    """Every headline number of seed 000 beside ours."""
    out = []
    for name in VANS:
        for axle in ("front", "rear"):
            f_seed = van.SEED[f"f_{axle}"]
            out.append(Headline(f"{axle} body frequency, roll-off drop test, {name} van", "Hz", f_seed,
                                freqs[name][axle], FREQUENCY_TOLERANCE,
                                "0.05 Hz (the FFT peak of a damped decay lies 1-2 % below the undamped frequency)",
                                FREQUENCY_CAUSE[name]))
    by = peaks.set_index(["van", "amplitude", "axle"])
    for amplitude in ("5 mm", "10 mm"):
        for axle in ("front", "rear"):
            leaf, coil = by.loc[("leaf", amplitude, axle)], by.loc[("coil", amplitude, axle)]
            out.append(Headline(f"swept sine {amplitude}: {axle} body frequency, coil minus leaf", "Hz", 0.0,
                                coil["peak_Hz"] - leaf["peak_Hz"], leaf["resolution_Hz"],
                                "one PSD bin (Welch, 4096 points at 200 Hz)",
                                f"the leaf van resonates at {leaf['peak_Hz']:.2f} Hz, the coil van at "
                                f"{coil['peak_Hz']:.2f} Hz: the leaves' friction stiffens the suspension at small "
                                "strokes"))
            ratio = coil["body_a_rms_m/s2"] / leaf["body_a_rms_m/s2"]
            why = (f"coil / leaf = {ratio:.4f}: the front transverse leaf is a single leaf (no interleaf friction) of "
                   f"{van.LEAF_MASS['front']:g} kg, and its roll coupling is idle under a sweep that is the same under "
                   "both wheels, so leaf and coil are nearly the same front suspension"
                   if axle == "front" else f"coil / leaf = {ratio:.4f}")
            out.append(Headline(f"swept sine {amplitude}: the coil lowers the {axle} body acceleration by more than "
                                f"{100 * SWEEP_RMS_RESOLUTION:g} % (RMS over the sweep; 1 yes, 0 no)", "-", 1.0,
                                float(ratio < 1 - SWEEP_RMS_RESOLUTION), 0.0,
                                f"exact; {100 * SWEEP_RMS_RESOLUTION:g} %: what the 1 ms step resolves (halving it moves "
                                "the leaf van's front RMS by 0.14 %)", why))
    at = rms.set_index("speed_kmh")
    seed_diff, seed_speed = SEED_LARGEST
    ours = float(at.loc[seed_speed, "difference_%"])
    out.append(Headline(f"class A, {seed_speed} km/h: RMS body acceleration, coil vs leaf (friction F_c fitted to it)",
                        "%", seed_diff, ours, DIFFERENCE_TOLERANCE,
                        "3 percentage points (on road seeds 1-4 the fitted van gives -12.06 .. -10.87 %, sd 0.50 pp)",
                        van.LEAF_VS_COIL_CAUSE))
    # where the difference is largest means something only when there is one
    largest = float(at["difference_%"].abs().idxmax()) if at["difference_%"].abs().max() > 0.1 else float("nan")
    out.append(Headline("speed of the largest coil vs leaf difference", "km/h", seed_speed, largest, SPEED_TOLERANCE,
                        "one step of the 10 km/h speed grid",
                        "no difference above 0.1 % to locate" if largest != largest else
                        f"ours is largest at {largest:g} km/h ({at.loc[largest, 'difference_%']:+.1f} %) and shrinks with "
                        "speed: the smaller the strokes, the more of them the leaves' friction locks"))
    for band, paper, word in (("below 2 Hz", 1.0, "raises"), ("above 2 Hz", 0.0, "raises")):
        ours_band = float(bands.loc[band, "coil"] > bands.loc[band, "leaf"])
        out.append(Headline(f"class A, 40 km/h: the coil {word} the body-acceleration PSD {band} (1 yes, 0 no)", "-",
                            paper, ours_band, 0.0, "exact",
                            f"coil / leaf band RMS = {bands.loc[band, 'coil'] / bands.loc[band, 'leaf']:.3f}: the "
                            "leaves' friction raises the leaf van's whole spectrum (the paper puts its low-band "
                            "difference down to the leaf model's mass)"))
    rises = float(all(np.corrcoef(at.index, at[c])[0, 1] > 0.9 for c in ("leaf", "coil")))
    out.append(Headline("RMS rises with speed for both vans (1 yes, 0 no)", "-", 1.0, rises, 0.0, "exact",
                        "ours is not monotonic"))
    return out


def runs(duration=None) -> dict[str, float]:
    """The study's runs and their lengths [s]."""
    return {"drop test": DROP_DURATION, "swept-sine run": duration or SWEEP_DURATION,
            "random-road run": duration or RANDOM_DURATION}


def main(out: Path, duration=None, step_size=None, workers=None) -> str:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    freq, drops = drop_test(out, step_size)
    sweeps = swept_sine(out, duration, step_size)
    speeds = speed_sweep(out, workers, duration, step_size)
    failed = speeds[speeds["status"] != "ok"]
    if len(failed):
        raise RuntimeError(f"speed sweep: {len(failed)} point(s) failed: {failed['error'].iloc[0]}")
    rms = speeds.pivot(index="speed_kmh", columns="variant", values="middle.rms").reset_index()
    rms["difference_%"] = 100 * (rms["coil"] / rms["leaf"] - 1)
    rms.to_csv(out / "rms_vs_speed.csv", index=False)
    freqs = pd.DataFrame([{"van": name, "axle": k, "simulated_Hz": v, "seed_000_Hz": van.SEED[f"f_{k}"],
                           "difference_%": 100 * (v / van.SEED[f"f_{k}"] - 1)}
                          for name, f in freq.items() for k, v in f.items()])
    freqs.to_csv(out / "drop_test_frequencies.csv", index=False)
    peaks = sweep_peaks(sweeps)
    peaks.to_csv(out / "swept_sine_peaks.csv", index=False)
    bands = psd_bands(out, speeds)
    bands.rename_axis("band").reset_index().to_csv(out / "psd_bands_40kmh.csv", index=False)
    fidelity = fidelity_table(headlines(freq, peaks, rms, bands), out)
    modal = frequency.seed_000(van.vehicle(), freq["leaf"], {k: van.SEED[f"f_{k}"] for k in ("front", "rear")},
                               axle_points())
    modal.to_csv(out / "body_frequencies_modes.csv", index=False)
    every_mode = modes_table()
    every_mode.to_csv(out / "modes.csv", index=False)
    metas = {p.stem: metadata.read(p) for p in sorted(out.glob("*.parquet"))}
    units = report.units_for(metas["drop_test_leaf"], drops["leaf"].columns)
    sweep_meta = metas.get("swept_sine_leaf_5mm", {})
    images = [
        (figures.time_series(drops, ["body.FL.mount.z", "body.RL.mount.z", "body.driver.a", "body.rear.a"],
                             out / "drop_test.png", title="roll-off drop test from 90 mm", units=units).name,
         "roll-off drop test: body height and acceleration over the front and rear axle, leaf and coil van"),
        (figures.psd(sweeps, ["body.driver.a", "body.rear.a"], out / "swept_sine_psd.png", units=units,
                     marks=marks.frequencies(sweep_meta),
                     title="swept sine 0.5-20 Hz: body acceleration at front / rear axle").name,
         "swept sine, 5 and 10 mm: PSD of the body acceleration over the front and rear axle, leaf and coil (the "
         f"seed's Fig. 13; {figures.psd_caption(sweeps, ['body.driver.a'])}); dashed: W_k; marked: corner estimates"),
    ]
    for axle, signal, road in (("front", "body.driver.a", "road.FL.z"), ("rear", "body.rear.a", "road.RL.z")):
        if all(road in f for f in sweeps.values()):
            images.append((figures.response(sweeps, [signal], road, out / f"swept_sine_response_{axle}.png",
                                            title=f"swept sine: {axle} body acceleration against the road",
                                            units=units, marks=marks.frequencies(sweep_meta), band=(0.5, 20.0)).name,
                           f"|H(f)| of the {axle} body acceleration against {road}, leaf and coil "
                           f"({figures.response_frame(sweeps, [signal], road, (0.5, 20.0))[1]})"))
    images.append((figures.criteria_against(speeds, "speed_kmh", ["middle.rms"], out / "rms_vs_speed.png",
                                            group="variant", title="RMS body acceleration, ISO 8608 class A",
                                            units={"middle.rms": "m/s2", "speed_kmh": "km/h"}).name,
                   "RMS body acceleration at the body centre against speed: leaf van and equivalent coil van "
                   f"(the seed's Fig. 14 b; its largest difference {SEED_LARGEST[0]:g} % at {SEED_LARGEST[1]} km/h, "
                   "in the table above)"))
    header = report.summary(metas["drop_test_leaf"])
    for key in ("system", "road", "duration", "run time"):
        header.pop(key, None)
    header = {"source": "seed 000: equivalent coil spring for leaf-spring suspensions of a van "
                        "(docs/studies/seed_000_van.md)",
              "vans": "systems/van_vehicle.toml (leaf) and systems/van_vehicle_coil.toml (equivalent coil)",
              "runs": f"drop test 9 s on a 90 mm ledge at {DROP_SPEED:g} m/s; swept sine {duration or SWEEP_DURATION:g} s; "
                      f"class A {duration or RANDOM_DURATION:g} s per speed" + (" (shortened by --duration)" if duration else ""),
              **header}
    rms_table = rms.rename(columns={"leaf": "leaf [m/s²]", "coil": "coil [m/s²]", "speed_kmh": "speed [km/h]",
                                    "difference_%": "coil vs leaf [%]"})
    point_metas = {"leaf": metas["drop_test_leaf"], "coil": metas["drop_test_coil"]}
    tables = [(FIDELITY_HEADING, fidelity, None, FIDELITY_NOTE),
              ("Drop test: body natural frequency (FFT), seed values beside ours",
               freqs.rename(columns={"simulated_Hz": "ours [Hz]", "seed_000_Hz": "seed 000 [Hz]",
                                     "difference_%": "difference [%]"})),
              ("Modes of both vans, linearized statistically on class A at 60 km/h", every_mode),
              ("Swept sine: body resonance over each axle (peak of |z_body / z_road|)", peaks),
              ("RMS body acceleration against speed, class A", rms_table, None,
               f"Seed 000: the coil van's RMS is at most {SEED_LARGEST[0]:g} % from the leaf van's (at "
               f"{SEED_LARGEST[1]} km/h); here {rms.set_index('speed_kmh').loc[SEED_LARGEST[1], 'difference_%']:+.2f} % "
               f"at {SEED_LARGEST[1]} km/h."),
              ("Parameters that differ: leaf van vs coil van", report.parameter_table(point_metas))]
    links = [(f"{name} results", out / f"{name}.parquet") for name in metas] + \
        [(f"speed sweep criteria, {name} van (CSV)", out / f"speed_sweep_{name}" / "criteria.csv") for name in VANS] + \
        [(p.stem.replace("_", " ") + " (CSV)", p) for p in sorted(out.glob("*.csv"))]
    images = fidelity_images(fidelity, out) + images
    report.page(out, "Seed 000: van on leaf springs vs equivalent coil springs", images, header=header, links=links,
                tables=tables)
    return "\n\n".join([format_table(freqs, "Roll-off drop test from 90 mm: body natural frequency by FFT"),
                        format_table(rms, "RMS body acceleration [m/s2] at the body centre, class A"),
                        format_table(fidelity[["quantity", "paper", "ours", "difference", "verdict"]],
                                     FIDELITY_HEADING)])
