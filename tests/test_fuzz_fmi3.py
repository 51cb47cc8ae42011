"""FMI 3.0 call fuzzing of every exported FMU, Co-Simulation and Model Exchange, each outside
the test process (tests/fuzz_client.py).

bench/fuzz_fmi3.py drives a fuzzed and a shadow instance with hypothesis state machines over the raw
FMI 3.0 functions; a longer campaign is `python bench/fuzz_fmi3.py FMU --kind ME --examples 2000 --random`."""

from __future__ import annotations

import ctypes
import math

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Model, FMU3Slave
from test_fuzz_fmi import HANG_S, ROOT

import fmus
import shared_fmus

FUZZ3 = ROOT / "bench" / "fuzz_fmi3.py"
EXAMPLES = 8
ERROR = 3  # fmi3Error


@pytest.mark.parametrize("kind", ["CS", "ME"])
@pytest.mark.parametrize("name", fmus.names())
def test_fmi3_calls_in_any_order_never_crash_hang_or_return_nan(name, kind, fuzzers):
    path = shared_fmus.fmu(name, 3)
    code, summary, stderr = fuzzers[FUZZ3].run(path, kind, EXAMPLES, HANG_S, timeout=HANG_S * EXAMPLES + 300)
    assert summary is not None, f"the fuzzer died (exit {code}): {stderr[-3000:]}"
    assert summary["failure"] is None, stderr[-6000:]
    assert code == 0
    # it did explore: illegal calls were made and the instance was rolled back after them
    assert summary["sequences"] >= EXAMPLES and summary["illegal_calls"] > 40
    assert summary["recoveries"] >= summary["illegal_calls"] // 2


def _instance(path, kind):
    md = read_model_description(str(path))
    ident = (md.coSimulation if kind == "CS" else md.modelExchange).modelIdentifier
    fmu = (FMU3Slave if kind == "CS" else FMU3Model)(guid=md.guid, unzipDirectory=extract(str(path)),
                                                      modelIdentifier=ident, instanceName="regression")
    log = []
    fmu.instantiate(logMessage=lambda env, status, category, msg: log.append((status, msg.decode())))
    return md, fmu, fmu._functions, log


def test_a_step_from_a_nan_communication_point_is_refused():
    """fmi3DoStep(NaN, h) once passed the check of the step's start time and left the FMU at t = NaN."""
    path = shared_fmus.fmu("Tire", 3)
    md, fmu, f, log = _instance(path, "CS")
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    flags, last = [ctypes.c_bool() for _ in range(3)], ctypes.c_double()
    status = f["fmi3DoStep"](fmu.component, math.nan, 1e-3, False, *map(ctypes.byref, flags), ctypes.byref(last))
    assert status == ERROR and "step starts at t = nan" in log[-1][1]
    fmu.freeInstance()


def test_an_overflowing_event_indicator_is_an_error_not_inf():
    """A legal but huge start value (hub.z has no bounds) once made fmi3GetFloat64 of an event indicator
    return inf with fmi3OK; now the FMU refuses with a reason, as it does for an overflowing output."""
    path = shared_fmus.fmu("Tire", 3)
    md, fmu, f, log = _instance(path, "CS")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu.enterInitializationMode()
    fmu.setFloat64([vr["hub.z"]], [8.98846567431158e302])
    out = (ctypes.c_double * 1)()
    status = f["fmi3GetFloat64"](fmu.component, (ctypes.c_uint * 1)(vr["event.indicator_1"]), 1, out, 1)
    assert status == ERROR and "event indicator 1 is infinite" in log[-1][1]
    fmu.freeInstance()


def test_an_adjoint_derivative_with_a_nan_seed_is_refused():
    """fmi3GetAdjointDerivative once multiplied a NaN seed into the sensitivities and returned them with fmi3OK."""
    path = shared_fmus.fmu("QuarterCar", 3)
    md, fmu, f, log = _instance(path, "CS")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    out = (ctypes.c_double * 1)()
    status = f["fmi3GetAdjointDerivative"](fmu.component, (ctypes.c_uint * 1)(vr["mount.F"]), 1,
                                           (ctypes.c_uint * 1)(vr["tire.F"]), 1, (ctypes.c_double * 1)(math.nan), 1,
                                           out, 1)
    assert status == ERROR and "seed of 'mount.F' is not finite" in log[-1][1]
    # a finite seed still gives J^T seed: mount.F does not depend on tire.F directly (ModelStructure)
    status = f["fmi3GetAdjointDerivative"](fmu.component, (ctypes.c_uint * 1)(vr["mount.F"]), 1,
                                           (ctypes.c_uint * 1)(vr["tire.F"]), 1, (ctypes.c_double * 1)(2.0), 1, out, 1)
    assert status == 0 and out[0] == 0.0
    fmu.freeInstance()
