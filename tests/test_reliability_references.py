"""Every component FMU against its FMI Cross-Check reference (tests/reference/cross-check/<Model>/),
rerun with FMPy and with this engine from the files alone: <Model>.opt, <Model>_in.csv, default parameters."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import fmus
import shared_fmus
from cosim.simulation.simulate import simulate
from cosim.systems import System

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "tests" / "reference" / "cross-check"
# FMPy against its own reference: to rounding (room for an equivalent evaluation order in the generated code)
RTOL, ATOL_OF_RANGE = 1e-7, 1e-9
# this engine steps exactly t0 + n*h, FMPy by differences of its grid (0.0010000000000000009 s, ...); the
# evaluation FMUs' roots of small running integrals (VDV, RMS early in the run) lift that to ~5e-7
ENGINE_ATOL_OF_RANGE = 2e-6


def _generator():
    spec = importlib.util.spec_from_file_location("cross_check_reference", ROOT / "bench" / "cross_check_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


GEN = _generator()


def case(name):
    from fmpy.util import read_csv

    folder = REFERENCE / name
    opt = GEN.read_options(folder / f"{name}.opt")
    inputs = read_csv(folder / f"{name}_in.csv") if (folder / f"{name}_in.csv").exists() else None
    return opt, inputs, read_csv(folder / f"{name}_ref.csv")


def assert_matches(ref, got: dict, who: str, atol_of_range=ATOL_OF_RANGE):
    assert np.array_equal(got["time"], ref["time"]), f"{who}: output times differ"
    for col in ref.dtype.names[1:]:
        expected, actual = ref[col].astype(float), np.asarray(got[col], dtype=float)
        scale = max(1.0, float(np.max(np.abs(expected))))
        worst = np.max(np.abs(actual - expected) - RTOL * np.abs(expected))
        assert worst <= atol_of_range * scale, f"{who}: '{col}' off by {worst:.3g} (scale {scale:.3g})"


def test_every_component_model_has_a_cross_check_reference():
    assert set(fmus.names()) <= {p.name for p in REFERENCE.iterdir()}
    for name in fmus.names():
        opt, inputs, ref = case(name)
        assert opt == {"StartTime": 0.0, "StopTime": 2.0, "StepSize": 1e-3, "RelTol": 1e-4}
        assert ref["time"][0] == 0.0 and ref["time"][-1] == pytest.approx(2.0) and len(ref) == 201
        assert (inputs is None) == (not GEN.CASES[name])


@pytest.mark.parametrize("name", fmus.names())
def test_fmpy_reproduces_the_reference(name):
    opt, inputs, ref = case(name)
    got = GEN.simulate_fmpy(shared_fmus.fmu(name), name, opt, inputs)
    assert_matches(ref, {k: got[k] for k in got.dtype.names}, "FMPy")


@pytest.mark.parametrize("name", fmus.names())
def test_this_engine_reproduces_the_reference(name):
    """One component, its inputs driven from the _in.csv table (linear between rows, as FMPy does)."""
    opt, inputs, ref = case(name)
    fmu = shared_fmus.fmu(name)
    system = System.of({"m": str(fmu)}, [], stop_time=opt["StopTime"], step_size=opt["StepSize"],
                       algorithm="jacobi", extrapolate=False)
    system.experiment.start_time = opt["StartTime"]
    from fmpy.simulation import Input

    external = {}
    for col in (inputs.dtype.names[1:] if inputs is not None else ()):
        # FMPy's own interpolation, so both engines see the same inputs to the last bit
        external[f"m.{col}"] = (lambda t, x=inputs["time"], y=inputs[col].reshape(1, -1):
                                (float(Input.interpolate(t, x, y)[0][0]), 0.0))
    frame = simulate(system, record=[f"m.{c}" for c in ref.dtype.names[1:]], output_interval=GEN.OUTPUT_INTERVAL,
                     external=external or None)
    got = {"time": frame["time"].to_numpy(), **{c: frame[f"m.{c}"].to_numpy() for c in ref.dtype.names[1:]}}
    assert_matches(ref, got, "cosim", ENGINE_ATOL_OF_RANGE)
