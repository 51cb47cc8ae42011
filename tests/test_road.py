"""Road FMUs (issue 4): ISO 8608 spectra, axles and tracks, exact dz, determinism,
deterministic inputs against regression CSVs, measured profiles, bad parameters."""

from __future__ import annotations

import ctypes
import importlib.util
import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu
from scipy.signal import csd, welch
from scipy.special import k1

from fmi_helpers import Instance
from shared_fmus import fmus_of

from fmus.constants import CORNERS

ROOT = Path(__file__).resolve().parents[1]
ISO_GD = {"A": 16e-6, "B": 64e-6, "C": 256e-6, "D": 1024e-6}
N0, N_MIN, N_MAX = 0.1, 0.011, 2.83


def _reference_module():
    spec = importlib.util.spec_from_file_location("road_reference", ROOT / "bench" / "road_reference.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def fmus():
    """name -> FMU of both roads, from the shared export cache (shared_fmus.py)."""
    return fmus_of(("Road", "RoadVariableSpeed"))


# ------------------------------------------------------------------ runners

def reals(inst, names):
    """The Real values ``names`` of an instance, as an array."""
    return np.array(inst.fmu.getReal([inst.vr[n] for n in names]))


def steps(inst, n_steps, h, names):
    """Outputs of a started instance at t_k = k h, k = 0..n_steps (time never accumulated)."""
    out = np.empty((n_steps + 1, len(names)))
    out[0] = reals(inst, names)
    for k in range(n_steps):
        inst.fmu.doStep(k * h, h)
        out[k + 1] = reals(inst, names)
    return out


def run_cs(path, values, n_steps, h, names):
    """Outputs of a new instance with ``values`` at t_k = k h, k = 0..n_steps."""
    inst = Instance(path, name="road")
    try:
        inst.start(values)
        return steps(inst, n_steps, h, names)
    finally:
        inst.free()


# Spectra are measured over 8 km, sampled every 125 mm (Nyquist 4 cycle/m > n_max), with
# Welch segments of 2 km: the lowest octave (0.011-0.022 cycle/m) then spans 22 Welch bins.
LENGTH, DX, NPERSEG = 8000.0, 0.125, 16384


def random_road(path, values, length=LENGTH, dx=DX, speed=20.0, names=("FL.z", "FR.z")):
    """A random road sampled every dx metres over exactly ``length`` (one period)."""
    h = dx / speed
    n = int(round(length / dx))
    start = {"speed": speed, "random.period": length, **values}
    return run_cs(path, start, n - 1, h, list(names))


def octaves():
    edges = N_MIN * 2.0 ** np.arange(9)
    edges[-1] = N_MAX
    return list(zip(edges[:-1], edges[1:]))


def iso_band_power(gd, a, b, w=2.0):
    return gd * N0**w * (b ** (1 - w) - a ** (1 - w)) / (1 - w)


def octave_table(z, dx, gd):
    """(n_lo, n_hi, measured dB - target dB) per octave, Welch with a Hann window."""
    f, p = welch(z, fs=1.0 / dx, nperseg=NPERSEG)
    df = f[1] - f[0]
    rows = []
    for a, b in octaves():
        sel = (f >= a) & (f < b)
        measured = p[sel].sum() * df
        rows.append((a, b, 10 * np.log10(measured / iso_band_power(gd, a, b))))
    return rows


# ------------------------------------------------------------------- checks

def test_validates_without_problems(fmus):
    for path in fmus.values():
        assert validate_fmu(str(path)) == []


def test_runs_in_fmpy_as_cs_and_me(fmus):
    start = {"profile": "bump", "obstacle.position": 1.0, "obstacle.length": 1.0, "speed": 10.0}
    cs = fmpy.simulate_fmu(str(fmus["Road"]), fmi_type="CoSimulation", stop_time=0.5, step_size=1e-3,
                           output_interval=1e-3, start_values=start, output=["FL.z", "RR.dz"])
    me = fmpy.simulate_fmu(str(fmus["Road"]), fmi_type="ModelExchange", stop_time=0.5, step_size=1e-3,
                           output_interval=1e-3, start_values=start, output=["FL.z", "RR.dz"])
    assert cs["FL.z"].max() == pytest.approx(0.09, rel=1e-6)  # 90 mm bump at 1.5 m, reached at 0.15 s
    t = me["time"]
    np.testing.assert_allclose(me["FL.z"], np.interp(t, cs["time"], cs["FL.z"]), atol=1e-12)
    vs = fmpy.simulate_fmu(str(fmus["RoadVariableSpeed"]), fmi_type="ModelExchange", stop_time=0.5,
                           output_interval=1e-3, start_values={"profile": "bump", "obstacle.position": 1.0,
                                                               "obstacle.length": 1.0, "speed": 10.0},
                           output=["FL.z", "distance"])
    assert vs["distance"][-1] == pytest.approx(5.0, rel=1e-9)
    assert vs["FL.z"].max() == pytest.approx(0.09, rel=1e-4)


@pytest.mark.parametrize("cls,seed", [("C", 1), ("D", 2)])
def test_iso_psd_within_1_dB_per_octave_and_variance_within_3_percent(fmus, cls, seed):
    gd = ISO_GD[cls]
    z = random_road(fmus["Road"], {"iso.class": "ABCDEFGH".index(cls) + 1, "random.seed": seed})
    for track in range(2):
        for a, b, err_db in octave_table(z[:, track], DX, gd):
            assert abs(err_db) <= 1.0, f"class {cls} octave [{a:.4g}, {b:.4g}] 1/m: {err_db:+.2f} dB"
        target = gd * N0**2 * (1 / N_MIN - 1 / N_MAX)
        assert abs(z[:, track].var() / target - 1) <= 0.03


def test_power_law_road_is_seed_001_class_b_and_has_its_spectrum(fmus):
    c_sp, n_exp = 4.8e-7, 2.1  # defaults (smooth highway)
    s_n0 = c_sp * N0**-n_exp
    assert 32e-6 < s_n0 < 128e-6  # ISO 8608 class B limits, as seed 001 reports
    z = random_road(fmus["Road"], {"profile": "power_law", "random.seed": 3}, names=("FL.z",))[:, 0]
    target = c_sp * (N_MIN ** (1 - n_exp) - N_MAX ** (1 - n_exp)) / (n_exp - 1)
    assert abs(z.var() / target - 1) <= 0.03
    f, p = welch(z, fs=1 / DX, nperseg=NPERSEG)
    for a, b in octaves():
        sel = (f >= a) & (f < b)
        want = c_sp * (a ** (1 - n_exp) - b ** (1 - n_exp)) / (n_exp - 1)
        assert abs(10 * np.log10(p[sel].sum() * (f[1] - f[0]) / want)) <= 1.0


def test_rear_is_front_delayed_by_wheelbase_over_speed_exactly(fmus):
    # dyadic speed, wheelbase and step: s = V k h is exact, so the delay of 128 steps is exact
    h, speed, wheelbase = 1 / 1024, 16.0, 2.0
    delay = int(wheelbase / speed / h)
    out = run_cs(fmus["Road"], {"speed": speed, "wheelbase": wheelbase}, 1024, h, list(
        f"{c}.{q}" for c in CORNERS for q in ("z", "dz")))
    front, rear = out[:, :4], out[:, 4:]
    np.testing.assert_array_equal(rear[delay:], front[:-delay])
    assert np.std(front[:, 0]) > 1e-4  # a real road, not a flat one


def test_variable_speed_follows_the_integrated_distance(fmus):
    names = ["FL.z", "RR.z", "FL.dz"]
    h, n = 1 / 1024, 512
    fixed = run_cs(fmus["Road"], {"speed": 20.0}, n, h, names)
    moving = run_cs(fmus["RoadVariableSpeed"], {"speed": 20.0}, n, h, names)
    np.testing.assert_allclose(moving, fixed, rtol=0, atol=1e-9 * np.abs(fixed).max())
    # accelerating: speed 10 + 5 t given with its derivative, distance 10 t + 2.5 t^2
    inst = Instance(fmus["RoadVariableSpeed"], name="road")
    try:
        inst.start({"speed": 10.0})
        speed_vr, dist = inst.vr["speed"], []
        for k in range(200):
            t = k * 0.01
            inst.fmu.setReal([speed_vr], [10.0 + 5.0 * t])
            inst.fmu.setRealInputDerivatives([speed_vr], [1], [5.0])
            inst.fmu.doStep(t, 0.01)
            dist.append(reals(inst, ["distance"])[0])
        t = 0.01 * np.arange(1, 201)
        np.testing.assert_allclose(dist, 10 * t + 2.5 * t**2, rtol=1e-12)
    finally:
        inst.free()


def _band_rho(a, b, track_width):
    n = np.geomspace(a, b, 2000)
    x = 2 * np.pi * n * track_width
    g = n**-2.0
    return np.trapezoid(x * k1(x) * g, n) / np.trapezoid(g, n)


def test_left_right_coherence_matches_the_chosen_model(fmus):
    track_width = 1.5
    base = {"random.seed": 5, "track_width": track_width}
    z = random_road(fmus["Road"], {**base, "random.tracks": "isotropic"})
    f, pxy = csd(z[:, 0], z[:, 1], fs=1 / DX, nperseg=NPERSEG)
    _, pxx = welch(z[:, 0], fs=1 / DX, nperseg=NPERSEG)
    _, pyy = welch(z[:, 1], fs=1 / DX, nperseg=NPERSEG)
    for a, b in octaves()[:6]:  # above ~0.7 1/m the isotropic coherence is below 1e-3
        sel = (f >= a) & (f < b)
        rho = pxy[sel].real.sum() / np.sqrt(pxx[sel].sum() * pyy[sel].sum())
        assert abs(rho - _band_rho(a, b, track_width)) <= 0.05, f"octave [{a:.3g}, {b:.3g}]"

    same = random_road(fmus["Road"], {**base, "random.tracks": "identical"}, length=400.0)
    np.testing.assert_array_equal(same[:, 0], same[:, 1])

    free = random_road(fmus["Road"], {**base, "random.tracks": "independent"})
    f, pxy = csd(free[:, 0], free[:, 1], fs=1 / DX, nperseg=NPERSEG)
    _, pxx = welch(free[:, 0], fs=1 / DX, nperseg=NPERSEG)
    _, pyy = welch(free[:, 1], fs=1 / DX, nperseg=NPERSEG)
    for a, b in octaves()[2:]:  # enough harmonics per octave for the phases to average out
        sel = (f >= a) & (f < b)
        assert abs(pxy[sel].real.sum() / np.sqrt(pxx[sel].sum() * pyy[sel].sum())) <= 0.2
    # the left track is the same road whatever the right one does
    np.testing.assert_array_equal(free[:, 0], z[:, 0])


def test_bessel_k1_matches_scipy(tmp_path):
    lib = tmp_path / "k1.so"
    subprocess.run(["cc", "-O2", "-shared", "-fPIC", str(ROOT / "road_fmu" / "bessel_k1.c"), "-o", str(lib), "-lm"],
                   check=True)
    f = ctypes.CDLL(str(lib)).bessel_k1
    f.restype, f.argtypes = ctypes.c_double, [ctypes.c_double]
    x = np.geomspace(1e-4, 50, 400)
    np.testing.assert_allclose([f(v) for v in x], k1(x), rtol=1e-6)


DZ_CASES = {
    "iso8608": ({}, (0.0, 3.0)),
    "power_law": ({"profile": "power_law"}, (0.0, 3.0)),
    "brick": ({"profile": "brick", "speed": 2.0, "obstacle.position": 0.5}, (0.2, 0.4)),
    "step": ({"profile": "step", "obstacle.edge_length": 0.1}, (0.45, 0.65)),
    "bump": ({"profile": "bump", "obstacle.length": 1.0}, (0.45, 0.75)),
    "pothole": ({"profile": "pothole", "speed": 2.0, "obstacle.position": 0.5}, (0.2, 0.4)),
    "sine_sweep": ({"profile": "sine_sweep", "sweep.duration": 2.0}, (0.2, 2.6)),
}


def _measured_csv(path: Path) -> Path:
    x = np.arange(0.0, 60.0, 0.25)
    rng = np.random.default_rng(4)
    left, right = 0.01 * rng.standard_normal(x.size), 0.01 * rng.standard_normal(x.size)
    np.savetxt(path, np.column_stack([x, left, right]), delimiter=",", header="distance,left,right", comments="")
    return path


@pytest.mark.parametrize("case", [*DZ_CASES, "measured"])
def test_dz_is_the_time_derivative_of_z(fmus, case, tmp_path):
    if case == "measured":
        values, (t0, t1) = {"profile": "measured", "measured.file": str(_measured_csv(tmp_path / "m.csv"))}, (0, 2.5)
    else:
        values, (t0, t1) = DZ_CASES[case]
    inst = Instance(fmus["Road"], kind="ME", name="road")
    eps = 1e-6
    names = [f"{c}.{q}" for c in CORNERS for q in ("z", "dz")]
    try:
        inst.start({"speed": 10.0, "wheelbase": 0.9, **values})  # ME: into continuous-time mode
        rows = []
        for t in np.linspace(t0, t1, 301)[1:] + 1e-4 * np.sqrt(2):  # off the edges of the piecewise shapes
            inst.fmu.setTime(t - eps)
            lo = reals(inst, names)
            inst.fmu.setTime(t + eps)
            hi = reals(inst, names)
            inst.fmu.setTime(t)
            rows.append(np.concatenate([(hi - lo)[0::2] / (2 * eps), reals(inst, names)[1::2]]))
        rows = np.array(rows)
        fd, dz = rows[:, :4], rows[:, 4:]
        scale = np.sqrt(np.mean(dz**2))
        assert scale > 1e-3  # the window does contain motion
        np.testing.assert_allclose(fd, dz, rtol=1e-6, atol=1e-6 * scale)
    finally:
        inst.free()


def test_output_derivatives_are_dz(fmus):
    inst = Instance(fmus["Road"], name="road")
    try:
        inst.start({"speed": 25.0})
        z_vr = [inst.vr[f"{c}.z"] for c in CORNERS]
        for k in range(50):
            inst.fmu.doStep(k * 0.01, 0.01)
            der = np.array(inst.fmu.getRealOutputDerivatives(z_vr, [1] * 4))
            np.testing.assert_allclose(der, reals(inst, [f"{c}.dz" for c in CORNERS]), rtol=1e-13, atol=0)
    finally:
        inst.free()


def test_same_seed_same_road_bit_for_bit_other_seed_other_road(fmus):
    names = ["FL.z", "FR.z", "RL.z", "RR.z"]
    a = run_cs(fmus["Road"], {"random.seed": 42}, 2000, 1e-3, names)
    b = run_cs(fmus["Road"], {"random.seed": 42}, 2000, 1e-3, names)
    c = run_cs(fmus["Road"], {"random.seed": 43}, 2000, 1e-3, names)
    assert a.tobytes() == b.tobytes()
    # 40 m of two independent roads: the difference is as large as the roads themselves
    assert np.sqrt(np.mean((a - c) ** 2)) > 0.5 * np.sqrt(np.mean(a**2))


def test_a_reset_or_restored_road_is_the_road_of_its_parameters(fmus):
    # the runtime keeps a road's grid across fmi2Reset while the parameters stay the same
    # (sweeps reset between points); each of a real, an integer and a string changed after
    # a reset, and an FMU state (also serialized) taken under other parameters, strings
    # included, must give that road exactly
    names, n, h = ["FL.z", "RR.z", "FL.dz"], 400, 1e-3
    base = {"random.seed": 42, "random.period": 500.0, "random.harmonics": 200}
    cases = [base, base, {**base, "random.seed": 43}, {**base, "iso.Gd_n0": 1e-4, "iso.class": 0},
             {**base, "profile": "power_law"}, {**base, "random.tracks": "independent"}]
    fresh = [run_cs(fmus["Road"], values, n, h, names) for values in cases]
    assert all(f.tobytes() != fresh[0].tobytes() for f in fresh[2:])  # each change is another road
    inst = Instance(fmus["Road"], name="road")
    try:
        inst.start(base)
        saved = inst.fmu.getFMUstate()
        for values, expected in zip(cases, fresh):
            inst.reset()
            inst.start(values)
            assert steps(inst, n, h, names).tobytes() == expected.tobytes(), values
        blob = inst.fmu.serializeFMUstate(saved)
        inst.fmu.setFMUstate(saved)  # taken under ``base``; the instance last ran independent tracks
        assert steps(inst, n, h, names).tobytes() == fresh[0].tobytes()
        inst.fmu.freeFMUstate(saved)
        inst.reset()
        inst.start(cases[-1])
        restored = inst.fmu.deSerializeFMUstate(blob)  # the strings travel with the state too
        inst.fmu.setFMUstate(restored)
        assert steps(inst, n, h, names).tobytes() == fresh[0].tobytes()
        inst.fmu.freeFMUstate(restored)
    finally:
        inst.free()


@pytest.mark.parametrize("case", list(_reference_module().CASES))
def test_deterministic_inputs_match_regression_csv(fmus, case):
    ref_mod = _reference_module()
    got = ref_mod.simulate(fmus["Road"], case)
    ref = np.loadtxt(ROOT / "tests" / "reference" / f"road_{case}.csv", delimiter=",", skiprows=1)
    assert got.shape == ref.shape
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-12)


def test_deterministic_inputs_have_the_shape_asked_for(fmus):
    ref_mod = _reference_module()
    t, fl, fr, rl, rr, _ = ref_mod.simulate(fmus["Road"], "brick_sharp").T
    on = t[fl > 0]
    assert fl.max() == 0.09 and fr.max() == 0.09  # 90 mm, both wheels of the axle
    assert (on[-1] - on[0] + 1e-3) * 2.0 == pytest.approx(0.2, abs=2.1e-3)  # 200 mm at 2 m/s
    np.testing.assert_array_equal(rl[1500:], fl[:-1500])  # rear 3 m = 1.5 s later
    t, fl, fr, rl, rr, _ = ref_mod.simulate(fmus["Road"], "bump").T
    assert fl.max() == pytest.approx(0.05, rel=1e-6) and t[np.argmax(fl)] == pytest.approx(0.55, abs=1e-3)
    t, fl, fr, rl, rr, _ = ref_mod.simulate(fmus["Road"], "pothole").T
    assert fl.min() == pytest.approx(-0.05) and fr.min() == 0.0  # left only
    t, fl, *_ = ref_mod.simulate(fmus["Road"], "step").T
    assert fl[-1] == 0.05 and fl[t < 0.5].max() == 0.0
    t, fl, *_ = ref_mod.simulate(fmus["Road"], "sine_sweep").T
    assert np.abs(fl).max() == pytest.approx(0.005, rel=1e-4)
    # instantaneous frequency from zero crossings: 1 Hz at the start, 20 Hz at the end
    sweep = (t > 0.1) & (t < 2.1)
    up = t[sweep][1:][np.diff(np.sign(fl[sweep])) > 0]
    periods = np.diff(up)
    assert 1 / periods[0] == pytest.approx(1.0 + 19.0 * (up[0] + up[1] - 0.2) / 4, rel=0.05)
    assert 1 / periods[-1] == pytest.approx(20.0, rel=0.05)


def test_measured_profile_from_file_and_from_resources(fmus, tmp_path):
    csv = _measured_csv(tmp_path / "profile.csv")
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    out = run_cs(fmus["Road"], {"profile": "measured", "measured.file": str(csv), "speed": 1.0, "wheelbase": 0.5},
                 40, 0.25, ["FL.z", "FR.z", "RL.z"])
    # at the measured points the interpolant is the data itself
    np.testing.assert_allclose(out[:, 0], data[:41, 1], atol=1e-15)
    np.testing.assert_allclose(out[:, 1], data[:41, 2], atol=1e-15)
    np.testing.assert_allclose(out[2:, 2], data[:39, 1], atol=1e-15)
    shipped = tmp_path / "Road_with_profile.fmu"
    shutil.copy(fmus["Road"], shipped)
    with zipfile.ZipFile(shipped, "a") as zf:
        zf.write(csv, "resources/profile.csv")
    out2 = run_cs(shipped, {"profile": "measured", "measured.file": "profile.csv", "speed": 1.0, "wheelbase": 0.5},
                  40, 0.25, ["FL.z", "FR.z", "RL.z"])
    np.testing.assert_array_equal(out2, out)


def _failure(path, values):
    """Set values and initialize; return the log if the FMU refused, else None."""
    inst = Instance(path, name="road")
    try:
        try:
            inst.start(values)
        except Exception:
            return inst.log.replace("\n", " ")
        return None
    finally:
        inst.free()


BAD = [
    ({"iso.class": 9}, "iso.class"),
    ({"band.n_min": 3.0}, "band.n_min"),
    ({"band.n_min": 0.5, "band.n_max": 0.5}, "band.n_min"),
    ({"speed": 0.0}, "speed"),
    ({"speed": -5.0}, "speed"),
    ({"random.harmonics": 0}, "random.harmonics"),
    ({"random.harmonics": 50000, "random.period": 100.0}, "random.harmonics"),
    ({"profile": "gravel"}, "profile"),
    ({"random.tracks": "parallel"}, "random.tracks"),
    ({"random.grid_step": 0.2}, "random.grid_step"),
    ({"random.grid_step": 1e-4, "random.period": 1e6}, "random.grid_step"),
    ({"obstacle.sides": "middle"}, "obstacle.sides"),
    ({"profile": "brick", "obstacle.edge_length": 0.15}, "obstacle.edge_length"),
    ({"profile": "measured"}, "measured.file"),
]


@pytest.mark.parametrize("values,name", BAD, ids=[b[1] + "-" + str(i) for i, b in enumerate(BAD)])
def test_bad_parameters_give_an_error_naming_the_parameter(fmus, values, name):
    log = _failure(fmus["Road"], values)
    assert log is not None, f"{values} was accepted"
    assert f"'{name}'" in log


def test_bad_measured_files_name_the_file_and_line(fmus, tmp_path):
    missing = tmp_path / "nowhere.csv"
    log = _failure(fmus["Road"], {"profile": "measured", "measured.file": str(missing)})
    assert log is not None and "nowhere.csv" in log and "measured.file" in log
    bad = tmp_path / "bad.csv"
    bad.write_text("distance,left,right\n0,0,0\n1,0.01\n")
    log = _failure(fmus["Road"], {"profile": "measured", "measured.file": str(bad)})
    assert log is not None and "bad.csv" in log and "line 3" in log
    backwards = tmp_path / "backwards.csv"
    backwards.write_text("0,0,0\n1,0,0\n0.5,0,0\n")
    log = _failure(fmus["Road"], {"profile": "measured", "measured.file": str(backwards)})
    assert log is not None and "backwards.csv" in log and "line 3" in log


def test_random_road_grid_converges_to_the_harmonic_sum(fmus):
    # the same harmonics on grids 2x and 4x finer: the quintic interpolation error falls as step^6,
    # so the default grid is within 1e-5 of the road's RMS of the (nearly exact) fine one
    names = ["FL.z", "FR.z", "FL.dz"]
    speed = 20.0 * (1 + 1 / 7)  # samples between the grid points
    base = {"speed": speed, "random.period": 2000.0}
    coarse = run_cs(fmus["Road"], {**base, "random.grid_step": 0.08}, 4000, 1e-3, names)
    default = run_cs(fmus["Road"], base, 4000, 1e-3, names)
    fine = run_cs(fmus["Road"], {**base, "random.grid_step": 0.0125}, 4000, 1e-3, names)
    rms = np.sqrt(np.mean(fine**2, axis=0))
    err_default = np.abs(default - fine).max(axis=0) / rms
    err_coarse = np.abs(coarse - fine).max(axis=0) / rms
    assert (err_default < 1e-5).all()
    assert (err_coarse > 10 * err_default).all()  # the grid is really used: a coarser one is worse
