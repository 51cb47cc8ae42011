"""A tiny hand-written C test FMU ("Faulty", FMI 2.0 Co-Simulation) for sweeps under faults.

Its output y is the time; its FMU state can be got and set (the adaptive algorithm rolls back). ``crash_at`` makes the process segfault (a write through a null
pointer, as a broken native model does) in the step that passes it; ``abort_at`` makes it call
abort() there (a failed assert: the library ends its process); ``step_delay`` sleeps that many
seconds in every step; ``hold`` = 1 makes every step wait while the file ``HOLD`` beside the FMU
exists, so a test holds a point running for as long as it needs, with no guess of how long
that is, and lets it go by removing the file.

The same crash in an FMI 3.0 Co-Simulation FMU (``build_fmi3``: y the time, ``crash_at``) and
in a Model Exchange FMU's derivatives (``CRASHING_CLOCK``, FMI 2.0 and 3.0, tests/me_fmus.py: the
state x is the time). Test fixtures, not models."""

from __future__ import annotations

from pathlib import Path

import c_fmu
import fmpy
import me_fmus

MODEL_DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Faulty" guid="{5f0c2b8e-1d8e-4c1e-9a51-2f8d7c0e4a11}"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Faulty" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true"/>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="0" causality="output" variability="continuous" initial="exact"
      description="the time [s]"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="crash_at" valueReference="1" causality="parameter" variability="fixed"
      description="time [s] after which a step segfaults"><Real start="1e9"/></ScalarVariable>
    <ScalarVariable name="step_delay" valueReference="2" causality="parameter" variability="fixed"
      description="wall-clock time slept per step [s]"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="hold" valueReference="3" causality="parameter" variability="fixed"
      description="1: each step waits while the hold file exists"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="abort_at" valueReference="4" causality="parameter" variability="fixed"
      description="time [s] after which a step calls abort()"><Real start="1e9"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1" dependencies=""/></Outputs></ModelStructure>
</fmiModelDescription>
"""

SOURCE = r"""
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#include "fmi2Functions.h"

typedef struct { double time, r[5]; } S;

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    S *s = calloc(1, sizeof(S));
    s->r[1] = 1e9; s->r[4] = 1e9;
    return s;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0, fmi2Boolean sd, fmi2Real t1) {
    ((S *)c)->time = t0;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) {
    S *s = c;
    s->time = 0; s->r[1] = 1e9; s->r[2] = 0; s->r[3] = 0; s->r[4] = 1e9;
    return fmi2OK;
}
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    S *s = c;
    size_t k;
    for (k = 0; k < n; k++) v[k] = vr[k] == 0 ? s->time : s->r[vr[k] < 5 ? vr[k] : 0];
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    S *s = c;
    size_t k;
    for (k = 0; k < n; k++) if (vr[k] > 0 && vr[k] < 5) s->r[vr[k]] = v[k];
    return fmi2OK;
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_set) {
    S *s = c;
    if (s->r[2] > 0) {
        struct timespec d = { (time_t)s->r[2], (long)((s->r[2] - (time_t)s->r[2]) * 1e9) };
        nanosleep(&d, NULL);
    }
    while (s->r[3] > 0 && access(HOLD, F_OK) == 0) {
        struct timespec d = { 0, 2000000 };
        nanosleep(&d, NULL);
    }
    if (t + h > s->r[4] + 1e-9) abort();
    if (t + h > s->r[1] + 1e-9) *(volatile int *)0 = 1;  /* the fault under test */
    s->time = t + h;
    return fmi2OK;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) { *v = fmi2False; return fmi2OK; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) { *v = ((S *)c)->time; return fmi2OK; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { *v = fmi2OK; return fmi2OK; }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *st) {
    S *copy = *st ? *st : malloc(sizeof(S));
    memcpy(copy, c, sizeof(S));
    *st = copy;
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st) { memcpy(c, st, sizeof(S)); return fmi2OK; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *st) { free(*st); *st = NULL; return fmi2OK; }

"""


MODEL_DESCRIPTION_FMI3 = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Faulty3" instantiationToken="{9b7f3c1e-52a4-4f0e-8d61-0c2e7a9b4d53}">
  <CoSimulation modelIdentifier="Faulty3" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true"/>
  <ModelVariables>
    <Float64 name="time" valueReference="1000" causality="independent" variability="continuous"/>
    <Float64 name="y" valueReference="0" causality="output" variability="continuous" initial="exact" start="0"
      description="the time [s]"/>
    <Float64 name="crash_at" valueReference="1" causality="parameter" variability="fixed" start="1e9"
      description="time [s] after which a step segfaults"/>
  </ModelVariables>
  <ModelStructure><Output valueReference="0"/></ModelStructure>
</fmiModelDescription>
"""

SOURCE_FMI3 = r"""
#include <stdlib.h>
#include <string.h>
#include "fmi3Functions.h"

typedef struct { double time, crash_at; } S;

const char *fmi3GetVersion(void) { return fmi3Version; }
fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String cat[]) { return fmi3OK; }
fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible,
    fmi3Boolean logging, fmi3Boolean event_mode, fmi3Boolean early_return, const fmi3ValueReference req[], size_t n_req,
    fmi3InstanceEnvironment env, fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback update) {
    S *s = calloc(1, sizeof(S));
    s->crash_at = 1e9;
    return s;
}
void fmi3FreeInstance(fmi3Instance c) { free(c); }
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tol_defined, fmi3Float64 tol, fmi3Float64 start,
                                       fmi3Boolean stop_defined, fmi3Float64 stop) { ((S *)c)->time = start; return fmi3OK; }
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) { S *s = c; s->time = 0; s->crash_at = 1e9; return fmi3OK; }
fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 v[], size_t nv) {
    S *s = c;
    for (size_t k = 0; k < n; k++) v[k] = vr[k] == 1 ? s->crash_at : s->time;
    return fmi3OK;
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 v[], size_t nv) {
    S *s = c;
    for (size_t k = 0; k < n; k++) if (vr[k] == 1) s->crash_at = v[k];
    return fmi3OK;
}
fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean no_prior, fmi3Boolean *event,
                      fmi3Boolean *terminate, fmi3Boolean *early, fmi3Float64 *last) {
    S *s = c;
    *event = *terminate = *early = fmi3False;
    if (t + h > s->crash_at + 1e-9) *(volatile int *)0 = 1;  /* the fault under test */
    s->time = *last = t + h;
    return fmi3OK;
}
fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *st) {
    S *copy = *st ? *st : malloc(sizeof(S));
    memcpy(copy, c, sizeof(S));
    *st = copy;
    return fmi3OK;
}
fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState st) { memcpy(c, st, sizeof(S)); return fmi3OK; }
fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *st) { free(*st); *st = NULL; return fmi3OK; }
"""

# x = t (a state, integrated by the engine's CVODE); fmi2GetDerivatives / fmi3GetContinuousStateDerivatives
# (and every evaluation) segfault once t is past crash_at
CRASHING_CLOCK = me_fmus.MEModel(
    "CrashingClock", "x = t, crashing in its derivatives after crash_at",
    [me_fmus.Var("x", "x", "output", start=0.0, description="the time [s]"),
     me_fmus.Var("der(x)", "dx", derivative_of="x", description="[s/s]"),
     me_fmus.Var("crash_at", "crash_at", "parameter", "fixed", 1e9, "time [s] after which an evaluation segfaults")],
    eval="dx = 1; if (t > crash_at + 1e-9) *(volatile int *)0 = 1;", stop_time=0.1)


def build(folder: Path, source: str = SOURCE) -> Path:
    """Faulty.fmu in ``folder`` from ``source`` (a changed SOURCE: a damaged FMU) (skips the test
    without a C compiler); its hold file is ``hold_file(folder)``."""
    define = f'#define HOLD "{hold_file(folder)}"\n'
    return c_fmu.build(folder, "Faulty", MODEL_DESCRIPTION, define + source)


def build_fmi3(folder: Path) -> Path:
    """Faulty3.fmu (FMI 3.0 Co-Simulation) in ``folder``/fmi3 (skips the test without a C compiler)."""
    return me_fmus.compile_fmu(Path(folder) / "fmi3", "Faulty3", MODEL_DESCRIPTION_FMI3, SOURCE_FMI3,
                               me_fmus.FMI3_NAMES, fmpy.platform_tuple)


def hold_file(folder: Path) -> Path:
    """While this file exists, the steps of a point with ``hold`` = 1 wait."""
    return Path(folder).resolve() / "HOLD"


def system_file(folder: Path, fmu: Path, stop_time: float = 0.1, step_size: float = 0.01,
                algorithm: str | None = None) -> Path:
    """A system of the one test FMU (10 steps by default), on the system's default algorithm or ``algorithm``."""
    path = folder / "faulty.toml"
    chosen = f'algorithm = "{algorithm}"\n' if algorithm else ""
    path.write_text(f"""[experiment]
stop_time = {stop_time}
step_size = {step_size}
{chosen}[components.f]
fmu = "{fmu}"
""")
    return path
