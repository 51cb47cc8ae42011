"""Hand-written C test FMUs (FMI 2.0 Co-Simulation): what they leave out and how they are built.

A test FMU's source defines the calls its test needs; ``build`` appends ``COMMON``, the calls
every such FMU answers alike, and ``NOT_PROVIDED``, which answers every other FMI 2.0
Co-Simulation call (every one the source does not define) with fmi2Error.  A test fixture, not a model."""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

import fmpy
import pytest

COMMON = r"""
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }
"""

NOT_PROVIDED = r"""
#define NOT_PROVIDED(decl) decl { return fmi2Error; }
NOT_PROVIDED(fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]))
NOT_PROVIDED(fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]))
NOT_PROVIDED(fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]))
NOT_PROVIDED(fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]))
NOT_PROVIDED(fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]))
NOT_PROVIDED(fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]))
NOT_PROVIDED(fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *st))
NOT_PROVIDED(fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st))
NOT_PROVIDED(fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *st))
NOT_PROVIDED(fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate st, size_t *n))
NOT_PROVIDED(fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate st, fmi2Byte b[], size_t n))
NOT_PROVIDED(fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *st))
NOT_PROVIDED(fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
             const fmi2ValueReference k[], size_t nk, const fmi2Real dk[], fmi2Real du[]))
NOT_PROVIDED(fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
             const fmi2Integer o[], const fmi2Real v[]))
NOT_PROVIDED(fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
             const fmi2Integer o[], fmi2Real v[]))
NOT_PROVIDED(fmi2Status fmi2CancelStep(fmi2Component c))
NOT_PROVIDED(fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v))
NOT_PROVIDED(fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v))
"""


def not_provided(source: str) -> str:
    """NOT_PROVIDED without the calls ``source`` defines itself."""
    head, *entries = NOT_PROVIDED.split("\nNOT_PROVIDED(")
    kept = [e for e in entries if re.search(r"\b(fmi2\w+)\(", e).group(1) + "(" not in source]
    text = head + "".join("\nNOT_PROVIDED(" + e for e in kept)
    return text if text.endswith("\n") else text + "\n"


def instance(fields: str, start: str = "") -> str:
    """The instance of a test FMU and the calls that make and free it, alike in every such FMU:
    ``S`` holds the callbacks, the instance name, the time and whether it is initializing, then
    ``fields`` (C declarations); fmi2Instantiate runs ``start`` (C statements on ``s``) for the
    start values; fmi2SetupExperiment sets the time, fmi2EnterInitializationMode the flag."""
    return rf"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

typedef struct {{ fmi2CallbackFunctions cb; char name[64]; double time; int init; {fields} }} S;

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {{
    S *s = calloc(1, sizeof(S));
    s->cb = *cb;
    strncpy(s->name, name, sizeof s->name - 1);
    {start}
    return s;
}}
void fmi2FreeInstance(fmi2Component c) {{ free(c); }}
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0, fmi2Boolean sd, fmi2Real t1) {{
    ((S *)c)->time = t0;
    return fmi2OK;
}}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) {{ ((S *)c)->init = 1; return fmi2OK; }}
"""


def build(folder: Path, name: str, model_description: str, source: str) -> Path:
    """``name``.fmu in ``folder`` from its modelDescription and C source, compiled by the
    framework's build helper (skips the test without a C compiler)."""
    from cosim.errors import ExportError
    from cosim.modeling.compiler import compile_library, find_compiler

    try:
        compiler = find_compiler()
    except ExportError as exc:
        pytest.skip(f"building the test FMU needs a C compiler: {exc}")
    headers = Path(fmpy.__file__).parent / "c-code"
    files = {f"{name.lower()}.c": source + COMMON + not_provided(source)}
    files.update({h.name: h.read_text() for h in headers.glob("fmi2*.h")})
    lib = compile_library(files, [f"{name.lower()}.c"], ("-shared", "-fPIC", "-O1"), folder, name,
                          compiler=compiler, what=f"test FMU {name}")
    fmu = folder / f"{name}.fmu"
    with zipfile.ZipFile(fmu, "w") as zf:
        zf.writestr("modelDescription.xml", model_description)
        zf.write(lib, f"binaries/{fmpy.platform}/{name}{fmpy.sharedLibraryExtension}")
    return fmu
