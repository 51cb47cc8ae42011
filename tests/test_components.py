"""Component library FMUs (issue 3): validation, CS vs ME, Ecos, regression CSVs, refused parameters."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from ecos_support import require_ecospy
from fmi_helpers import Instance
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from shared_fmus import fmus_of

from cosim.errors import FMUError
from fmus import damper, static_loads
from fmus.constants import G
from fmus.errors import ParameterError
from fmus.vehicles import bus, van

ROOT = Path(__file__).resolve().parents[1]
NEW = ("SplitCarrier", "LeafEquivalent", "VehicleBody", "AntiRollBar")
# FMPy 0.3.x CVode stops with "mxstep steps taken" on large input swings at 1e-8 (also the
# committed QuarterCar with a 3 kN tire-force swing); 1e-6 is ample against the 1 % test
RTOL_ME = 1e-6


@pytest.fixture(scope="module")
def paths():
    """name -> FMU of each model, from the shared export cache (shared_fmus.py)."""
    return fmus_of(NEW)


def _reference():
    spec = importlib.util.spec_from_file_location("components_reference", ROOT / "bench" / "components_reference.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("name", NEW)
def test_validates_without_a_single_problem(paths, name):
    assert validate_fmu(str(paths[name])) == []


@pytest.mark.parametrize("name", NEW)
def test_matches_its_regression_csv(paths, name):
    """The bench case rerun now equals the stored CSV to 1e-7 of each column's range; any
    change of stiffness, damping, stop, friction or kinematics moves it by far more."""
    columns, data = _reference().simulate(paths[name], name)
    stored = np.genfromtxt(ROOT / "tests" / "reference" / f"components_{name}.csv", delimiter=",", skip_header=1)
    assert stored.shape == data.shape
    for k, col in enumerate(columns):
        scale = max(np.ptp(stored[:, k]), 1e-12)
        assert np.max(np.abs(data[:, k] - stored[:, k])) / scale < 1e-7, col


def test_regression_csv_fails_when_physics_changes(paths):
    """The same comparison with the LeafEquivalent friction 5 % higher is far outside its tolerance."""
    ref = _reference()
    start, inputs, outputs = ref.CASES["LeafEquivalent"]
    ref.CASES["LeafEquivalent"] = ({**start, "friction.F_c": start["friction.F_c"] * 1.05}, inputs, outputs)
    try:
        _, data = ref.simulate(paths["LeafEquivalent"], "LeafEquivalent")
    finally:
        ref.CASES["LeafEquivalent"] = (start, inputs, outputs)
    stored = np.genfromtxt(ROOT / "tests" / "reference" / "components_LeafEquivalent.csv", delimiter=",", skip_header=1)
    assert np.max(np.abs(data[:, 1] - stored[:, 1])) / np.ptp(stored[:, 1]) > 1e-4


@pytest.mark.parametrize("name", NEW)
def test_cosimulation_and_model_exchange_agree(paths, name):
    """The regression case run as ME (CVode, interpolated inputs) and CS (0.1 ms, held inputs):
    outputs without feedthrough within 1 % of their range, feedthrough outputs within 5 %
    (a held mount.v times the 6 kN s/m low-speed damper slope on the 11 kg carrier)."""
    ref = _reference()
    start, inputs, outputs = ref.CASES[name]
    t = np.arange(0.0, 1.0 + 1e-4 / 2, 1e-4)
    signal = np.zeros(len(t), dtype=[("time", float)] + [(k, float) for k in inputs])
    signal["time"] = t
    for key, fn in inputs.items():
        signal[key] = fn(t)
    common = dict(stop_time=1.0, start_values=start, input=signal, output=outputs, output_interval=1e-4)
    cs = simulate_fmu(str(paths[name]), fmi_type="CoSimulation", step_size=1e-4, **common)
    me = simulate_fmu(str(paths[name]), fmi_type="ModelExchange", solver="CVode", relative_tolerance=RTOL_ME, **common)
    md = read_model_description(str(paths[name]))
    feedthrough = {u.variable.name for u in md.outputs if any(d.causality == "input" for d in u.dependencies)}
    for out in outputs:
        scale = max(np.ptp(cs[out]), 1e-9)
        me_out, cs_out = np.interp(cs["time"], me["time"], me[out]), cs[out]
        tolerance = 1e-2
        if out in feedthrough:  # FMPy's CS loop records a feedthrough output before applying u(t + h)
            me_out, cs_out, tolerance = me_out[:-1], cs_out[1:], 5e-2
        assert np.max(np.abs(me_out - cs_out)) / scale < tolerance, out


@pytest.mark.parametrize("name, probe, expected", [
    ("SplitCarrier", "mount.F", 189 * G), ("LeafEquivalent", "mount.F", 483.5 * G),
    ("VehicleBody", "heave.a", 0.0), ("AntiRollBar", "left.F", 0.0)])
def test_steps_in_ecos_and_stays_at_rest(paths, name, probe, expected):
    ecospy = require_ecospy()
    with ecospy.EcosSimulationStructure() as ss:
        ss.add_model("m", str(paths[name]))
        with ecospy.EcosSimulation(structure=ss, step_size=1e-3) as sim:
            sim.init()
            sim.step(200)
            value = sim.get_real(f"m::{probe}")
            assert sim.get_time() == pytest.approx(0.2, abs=1e-9)
    assert value == pytest.approx(expected, abs=1e-9 * max(1.0, expected))


# ---------------------------------------------------------------- refused parameters

@pytest.mark.parametrize("name, parameter, value", [
    ("SplitCarrier", "c_bw", -1.0), ("SplitCarrier", "k", -0.5), ("LeafEquivalent", "leaf.rate", -278e3),
    ("LeafEquivalent", "damper.rebound.d_low", -100.0), ("AntiRollBar", "d", -0.02), ("VehicleBody", "I_yy", 0.0)])
def test_fmu_refuses_a_negative_stiffness_or_slope_naming_it(paths, name, parameter, value):
    inst = Instance(paths[name], "CS")
    with pytest.raises(FMUError):
        inst.set(parameter, value)
    assert f"'{parameter}' = " in inst.log and "outside its allowed range" in inst.log
    inst.free()


def test_non_monotonic_damper_map_is_refused_naming_the_slope():
    with pytest.raises(ParameterError, match=r"'damper.rebound.d_mid'.*must not fall"):
        damper.from_points(rebound=[(0.1, 600.0), (0.3, 500.0)], compression=[(0.1, 300.0)])
    with pytest.raises(ParameterError, match=r"'damper.compression.v_knee2'.*>= damper.compression.v_knee1"):
        damper.check({"damper.compression.v_knee1": 0.3, "damper.compression.v_knee2": 0.1})
    with pytest.raises(ParameterError, match=r"'damper.rebound.d_low'"):
        damper.check({"damper.rebound.d_low": -5.0})


def test_damper_map_from_points_reproduces_the_points():
    params = damper.from_points(rebound=[(0.1, 700.0), (0.3, 1000.0)], compression=[(0.1, 350.0), (0.5, 550.0)])
    v = np.array([-0.3, -0.1, 0.0, 0.1, 0.5, 1.0])
    f = damper.force(v, params)
    assert f == pytest.approx([-1000.0, -700.0, 0.0, 350.0, 550.0, 550.0 + 0.5 * 500.0], rel=1e-12)


def test_corner_loads_that_do_not_match_the_body_are_refused_naming_them():
    good = van.parameters()
    static_loads.check(good)
    static_loads.check(bus.parameters())
    with pytest.raises(ParameterError, match=r"'RL.m_b'.*share of body.m"):
        static_loads.check({**good, "RL.m_b": good["RL.m_b"] + 20.0})
    with pytest.raises(ParameterError, match=r"'FR_tire.F_static'"):
        static_loads.check({**good, "FR_tire.F_static": good["FR_tire.F_static"] * 0.9})
    with pytest.raises(ParameterError, match=r"'FL_tire.c_t'.*stiffness must be >= 0"):
        static_loads.check({**good, "FL_tire.c_t": -250e3})
