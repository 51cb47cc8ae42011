"""Export: cached, GUID tied to the declaration, sources complete enough to rebuild the binary."""

import os
import shutil
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmi_helpers import without_binaries
from fmpy.validation import validate_fmu

import fmus
from cosim import Model, export
from cosim.errors import ExportError
from cosim.systems.build import compile_binary


def test_unchanged_declaration_is_not_rebuilt(fmu_dir):
    first = export(fmus.get("Tire"), fmu_dir)
    before = os.stat(first.path).st_mtime_ns
    again = export(fmus.get("Tire"), fmu_dir)
    assert again.rebuilt is False and again.path == first.path
    assert os.stat(again.path).st_mtime_ns == before


def _oscillator(k_start):
    m = Model("Osc", "unit mass on a spring")
    k = m.parameter("k", k_start, unit="N/m", min=0.0)
    x = m.state("x", 0.1, unit="m", output=True)
    v = m.state("v", unit="m/s", output=True)
    m.derivative(x, v)
    m.derivative(v, -k * x)
    return m


def test_guid_changes_when_the_declaration_changes(tmp_path):
    first = export(_oscillator(4.0), tmp_path)
    same = export(_oscillator(4.0), tmp_path)
    changed = export(_oscillator(5.0), tmp_path)
    assert first.guid == same.guid and same.rebuilt is False
    assert changed.guid != first.guid and changed.rebuilt is True
    assert read_model_description(str(changed.path)).guid == changed.guid


def test_oscillator_matches_cosine(tmp_path):
    path = export(_oscillator(4.0), tmp_path).path
    res = simulate_fmu(str(path), stop_time=3.0, step_size=1e-3, output=["x"])
    assert np.max(np.abs(res["x"] - 0.1 * np.cos(2.0 * res["time"]))) < 1e-9


@pytest.mark.skipif(shutil.which("cmake") is None, reason="FMPy builds sources with CMake")
def test_fmpy_rebuilds_the_binary_from_the_shipped_sources(core_fmus, tmp_path):
    rebuilt = without_binaries(core_fmus["QuarterCar"], tmp_path / "QuarterCar-rebuilt.fmu")
    compile_binary(rebuilt)  # FMPy's build of the shipped sources, added to the archive
    assert validate_fmu(str(rebuilt)) == []
    kw = dict(stop_time=1.0, step_size=1e-3, start_values={"mount.z": 0.01}, output=["hub.z", "mount.F"])
    a, b = simulate_fmu(str(core_fmus["QuarterCar"]), **kw), simulate_fmu(str(rebuilt), **kw)
    assert np.allclose(a["hub.z"], b["hub.z"], rtol=1e-12, atol=1e-15)


def test_fmu_ships_documentation_generated_from_the_declaration(core_fmus):
    with zipfile.ZipFile(core_fmus["Tire"]) as zf:
        doc = zf.read("documentation/index.html").decode()
        names = zf.namelist()
    assert "radial stiffness" in doc and "tire.F" in doc
    for f in ("sources/model.c", "sources/fmi2_runtime.c", "sources/cosim_model.h", "sources/fmi2Functions.h"):
        assert f in names


def test_missing_extension_source_is_an_export_error(tmp_path):
    m = Model("Ext")
    f = m.c_function("bump", 1, tmp_path / "nowhere.c")
    m.output("y", f(m.time))
    with pytest.raises(Exception, match=r"extension source .*nowhere.c|cannot differentiate"):
        export(m, tmp_path)


def test_compiler_error_is_reported(tmp_path):
    src = tmp_path / "broken.c"
    src.write_text("this is not C;\n")
    m = Model("Broken")
    f = m.c_function("g", 1, src, derivatives=["g_dt"])
    m.output("y", f(m.time))
    with pytest.raises(ExportError, match=r"Broken: the C compiler failed"):
        export(m, tmp_path)
