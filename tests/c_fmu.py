"""Hand-written C test FMUs (FMI 2.0 Co-Simulation): what they leave out and how they are built.

A test FMU's source defines the calls its test needs; ``build`` appends ``COMMON``, the calls
every such FMU answers alike, and ``NOT_PROVIDED``, which answers every other FMI 2.0
Co-Simulation call with fmi2Error.  A test fixture, not a model."""

from __future__ import annotations

import os
import shutil
import subprocess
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


def build(folder: Path, name: str, model_description: str, source: str) -> Path:
    """``name``.fmu in ``folder`` from its modelDescription and C source (skips the test without
    a C compiler)."""
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        pytest.skip(f"building the test FMU needs a C compiler ('{cc}')")
    c_file, lib = folder / f"{name.lower()}.c", folder / f"{name}.so"
    c_file.write_text(source + COMMON + NOT_PROVIDED)
    subprocess.run([cc, "-shared", "-fPIC", "-O1", f"-I{Path(fmpy.__file__).parent / 'c-code'}", str(c_file),
                    "-o", str(lib)], check=True, capture_output=True)
    fmu = folder / f"{name}.fmu"
    with zipfile.ZipFile(fmu, "w") as zf:
        zf.writestr("modelDescription.xml", model_description)
        zf.write(lib, f"binaries/{fmpy.platform}/{name}{fmpy.sharedLibraryExtension}")
    return fmu
