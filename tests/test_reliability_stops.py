"""FMUs that end a run, warn or fail mid-run: the run stops there (or goes on), keeps every result computed
before, and says which component stopped it at which time, in Python, in the compiled loop and in `cosim run`.

The FMU under test is a tiny hand-written C FMU ("Stopper", Co-Simulation only): its output y is the time,
and three parameters make it end the simulation (fmi2Discard + fmi2Terminated), fail (fmi2Error) or warn
(fmi2Warning) once a step passes them, as FMUs from other tools do."""

from __future__ import annotations

import logging
from pathlib import Path

import c_fmu
import numpy as np
import pandas as pd
import pytest

from cosim.errors import FMUError, SimulationStopped
from cosim.simulation.simulate import simulate
from cosim.systems import System, write_toml
from terminating_fmus import stopped_in_both_loops
from test_orchestrator_cli import cosim

ROOT = Path(__file__).resolve().parents[1]

MODEL_DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Stopper" guid="{8c4e810f-3df3-4a00-8276-176fa3c9f000}"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Stopper" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="0" causality="output" variability="continuous" initial="exact">
      <Real start="0"/></ScalarVariable>
    <ScalarVariable name="stop_at" valueReference="1" causality="parameter" variability="fixed"><Real start="1e9"/>
    </ScalarVariable>
    <ScalarVariable name="fail_at" valueReference="2" causality="parameter" variability="fixed"><Real start="1e9"/>
    </ScalarVariable>
    <ScalarVariable name="warn_at" valueReference="3" causality="parameter" variability="fixed"><Real start="1e9"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1" dependencies=""/></Outputs></ModelStructure>
</fmiModelDescription>
"""

SOURCE = c_fmu.instance("double r[4]; int terminated, warned;", "s->r[1] = s->r[2] = s->r[3] = 1e9;") + r"""
static void say(S *s, fmi2Status st, const char *fmt, double t) {
    char buf[256];
    snprintf(buf, sizeof buf, fmt, t);
    if (s->cb.logger) s->cb.logger(s->cb.componentEnvironment, s->name, st, st == fmi2OK ? "logAll" : "logStatusError", buf);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    S *s = c;
    if (s->r[1] < 0) { say(s, fmi2Error, "Stopper: stop_at must be >= 0, got %g", s->r[1]); return fmi2Error; }
    s->init = 0;
    return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) {
    S *s = c;
    if (s->init) { say(s, fmi2Error, "fmi2Terminate may not be called in initialization mode (t = %g)", s->time); return fmi2Error; }
    return fmi2OK;
}
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    S *s = c;
    size_t k;
    for (k = 0; k < n; k++) v[k] = vr[k] == 0 ? s->time : s->r[vr[k]];
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    S *s = c;
    size_t k;
    for (k = 0; k < n; k++) if (vr[k] < 4) s->r[vr[k]] = v[k];
    return fmi2OK;
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_set) {
    S *s = c;
    if (s->terminated) { say(s, fmi2Error, "Stopper: doStep after the end at t = %g", t); return fmi2Error; }
    if (t + h > s->r[1] + 1e-9) {
        s->terminated = 1;
        say(s, fmi2OK, "Stopper: end of the track at t = %g", t);
        return fmi2Discard;
    }
    if (t + h > s->r[2] + 1e-9) { say(s, fmi2Error, "Stopper: fail_at passed in the step from t = %g s", t); return fmi2Error; }
    s->time = t + h;
    if (s->time > s->r[3] + 1e-9 && !s->warned) {
        s->warned = 1;
        say(s, fmi2Warning, "Stopper: warn_at passed at t = %g s", s->time);
        return fmi2Warning;
    }
    return fmi2OK;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    *v = k == fmi2Terminated && ((S *)c)->terminated;
    return fmi2OK;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) { *v = ((S *)c)->time; return fmi2OK; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { *v = fmi2OK; return fmi2OK; }

"""


@pytest.fixture(scope="module")
def stopper(tmp_path_factory):
    return c_fmu.build(tmp_path_factory.mktemp("stopper"), "Stopper", MODEL_DESCRIPTION, SOURCE)


def system(stopper, core_fmus, **parameters) -> System:
    """The stopper's time drives a tire's road height (so a real FMU's results are kept too)."""
    return System.of({"s": (str(stopper), parameters), "tire": str(core_fmus["Tire"])}, [("s.y", "tire.road.z")],
                     stop_time=1.0, step_size=1e-3, algorithm="jacobi")


@pytest.mark.parametrize("fast", [True, False], ids=["compiled loop", "python loop"])
def test_an_fmu_that_ends_the_simulation_stops_the_run_there_and_keeps_the_results(stopper, core_fmus, fast):
    full = simulate(system(stopper, core_fmus), fast=fast)
    ended = simulate(system(stopper, core_fmus, stop_at=0.2505), fast=fast)
    # the step from 0.250 s would pass 0.2505 s: 0.250 s is the last point every component reached
    assert len(full) == 1001 and len(ended) == 251 and ended["time"].iloc[-1] == pytest.approx(0.25, abs=1e-12)
    assert "component 's' ended the simulation" in ended.attrs["ended_by"]
    assert np.array_equal(ended.to_numpy(), full.to_numpy()[:251])
    assert ended["s.y"].iloc[-1] == pytest.approx(0.25, abs=1e-12)


@pytest.mark.parametrize("fast", [True, False], ids=["compiled loop", "python loop"])
def test_an_fmu_error_stops_the_run_naming_component_and_time_and_keeps_what_came_before(stopper, core_fmus, fast):
    full = simulate(system(stopper, core_fmus), fast=fast)
    with pytest.raises(SimulationStopped) as info:
        simulate(system(stopper, core_fmus, fail_at=0.3), fast=fast)
    message = str(info.value)
    assert "component 's'" in message and "fail_at passed in the step from t = 0.3 s" in message
    assert "the run stopped at t = 0.3 s; results kept up to t = 0.3 s" in message
    kept = info.value.results
    assert len(kept) == 301 and np.array_equal(kept.to_numpy(), full.to_numpy()[:301])
    assert isinstance(info.value, FMUError)  # callers that catch FMU errors still do


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_an_input_value_the_fmu_refuses_stops_both_loops_at_the_same_point(stopper, tmp_path, algorithm):
    # speed = 149.9 m/s + t passes the road's 150 m/s maximum after 0.1 s; the road is not
    # recorded, so in the compiled loop the refused value waits past the sample of that time
    from cosim import export
    from road_fmu.road_variable_speed import model as variable_speed_road

    road = export(variable_speed_road, tmp_path).path
    system = System.of({"s": str(stopper), "road": (str(road), {"random.harmonics": 10})}, [("s.y", "road.speed")],
                       stop_time=0.3, step_size=1e-3, algorithm=algorithm)
    system.connections[0].offset = 149.9
    python, compiled = stopped_in_both_loops(system, ["s.y"])
    assert "component 'road'" in str(python) and "'speed' = 150.001 m/s is outside its allowed range" in str(python)
    assert str(compiled) == str(python)
    assert len(python.results) == 101  # the last complete row is t = 0.100 s
    pd.testing.assert_frame_equal(compiled.results, python.results, check_exact=True)


def test_an_fmu_warning_is_logged_and_the_run_goes_on(stopper, core_fmus, caplog):
    with caplog.at_level(logging.WARNING, logger="cosim"):
        frame = simulate(system(stopper, core_fmus, warn_at=0.1))
    assert len(frame) == 1001
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert warnings == ["component 's': Stopper: warn_at passed at t = 0.101 s"]


def test_a_failure_in_initialization_frees_the_fmus_without_terminating_them(stopper, core_fmus):
    with pytest.raises(FMUError) as info:
        simulate(system(stopper, core_fmus, stop_at=-1.0))
    assert "stop_at must be >= 0, got -1" in str(info.value)
    assert "fmi2Terminate" not in str(info.value)


def test_cosim_run_keeps_the_results_of_a_run_an_fmu_ended_or_failed(stopper, core_fmus, tmp_path):
    toml = write_toml(System.of({"s": str(stopper), "tire": str(core_fmus["Tire"])}, [("s.y", "tire.road.z")],
                                stop_time=1.0, step_size=1e-3, algorithm="gauss-seidel"), tmp_path / "stopper.toml")
    ended = cosim("run", toml, "-p", "s.stop_at=0.5", "-o", tmp_path / "ended.csv")
    assert ended.returncode == 0, ended.stderr
    assert "component 's' ended the simulation" in ended.stdout
    assert len(pd.read_csv(tmp_path / "ended.csv")) == 501
    failed = cosim("run", toml, "-p", "s.fail_at=0.2", "-o", tmp_path / "failed.csv")
    assert failed.returncode == 2 and "Traceback" not in failed.stderr
    # it steps for 0.2 s of its 1 s before the failure: a loaded machine prints progress lines
    # ("script to 1 s: 19/100 % ...", seen at 3.5 %/s) before the one error line
    errors = [line for line in failed.stderr.strip().splitlines() if not line.startswith("script to ")]
    assert len(errors) == 1, failed.stderr
    assert "component 's'" in failed.stderr and "results kept up to t = 0.2 s" in failed.stderr
    assert len(pd.read_csv(tmp_path / "failed.csv")) == 201


@pytest.mark.parametrize("value, message", [
    ("nosuch", "parameter 'profile' = 'nosuch' is not one of flat, iso8608"),
    ("measured", "parameter 'measured.file' is empty"),
])
def test_a_road_profile_the_fmu_refuses_is_its_own_log_line_and_exit_2(value, message):
    res = cosim("run", ROOT / "systems" / "quarter_car.toml", "-p", f"road.profile={value}", "--stop-time", "0.1",
                "-o", "/nonexistent/never-written.csv")
    assert res.returncode == 2
    assert message in res.stderr and "component 'road'" in res.stderr
    assert "Traceback" not in res.stderr and "fmi2Terminate" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1, res.stderr
