"""The export cache by source: an FMU whose declaring sources did not change is found without
declaring the model; a changed declaration, helper module or framework runtime rebuilds it."""

import subprocess
import sys
import textwrap

import pytest
from fmpy import read_model_description

from cosim.modeling import fmu_build, registry, source_key

MODEL = """
import sys
from pathlib import Path

from cosim import Model

sys.path.insert(0, str(Path(__file__).parent))
from {helper} import STIFFNESS  # noqa: E402

# every declaration leaves a line here, so a test can count them
with open(Path(__file__).with_suffix(".declared"), "a") as log:
    log.write("declared\\n")

model = Model("CachedOsc", "unit mass on a spring")
k = model.parameter("k", STIFFNESS, unit="N/m", min=0.0, description="spring rate")
x = model.state("x", 0.1, unit="m", output=True, description="position")
v = model.state("v", unit="m/s", output=True, description="velocity")
model.derivative(x, v)
model.derivative(v, -k * x)
"""


def _user_model(tmp_path, stiffness=4.0):
    helper = f"osc_helper_{tmp_path.name}"  # a module name of its own in every test
    (tmp_path / f"{helper}.py").write_text(f"STIFFNESS = {stiffness}\n")
    (tmp_path / "osc.py").write_text(textwrap.dedent(MODEL.format(helper=helper)))
    return "osc.py:model", tmp_path / f"{helper}.py"


def _forget(*files):
    """Drop imported copies, so the process declares from the files as they are now."""
    for f in files:
        sys.modules.pop(f.stem, None)
    for name in [n for n in sys.modules if n.startswith("cosim_user_model_")]:
        del sys.modules[name]


def _declarations(tmp_path):
    log = tmp_path / "osc.declared"
    return len(log.read_text().splitlines()) if log.exists() else 0


def test_unchanged_sources_are_not_declared_again(tmp_path):
    spec, _ = _user_model(tmp_path)
    out = tmp_path / "fmus"
    first = registry.export_model(spec, tmp_path, out)
    again = registry.export_model(spec, tmp_path, out)
    assert first.rebuilt is True and again.rebuilt is False
    assert again.path == first.path and again.guid == first.guid
    assert _declarations(tmp_path) == 1  # the second call never ran the model file


def test_a_changed_declaration_or_helper_module_rebuilds(tmp_path):
    spec, helper_file = _user_model(tmp_path)
    out = tmp_path / "fmus"
    first = registry.export_model(spec, tmp_path, out)
    model_file = tmp_path / "osc.py"
    model_file.write_text(model_file.read_text().replace('"unit mass on a spring"', '"a unit mass on a spring"'))
    _forget(helper_file)
    edited = registry.export_model(spec, tmp_path, out)
    assert edited.rebuilt is True and edited.guid != first.guid
    helper_file.write_text("STIFFNESS = 5.0\n")  # only the imported helper changes
    _forget(helper_file)
    helper = registry.export_model(spec, tmp_path, out)
    assert helper.rebuilt is True and helper.guid not in (first.guid, edited.guid)
    assert _declarations(tmp_path) == 3


def _runtime_copy(folder, changed_byte=False):
    """A checkout's C runtime: a byte-for-byte copy of this one, or one differing in one byte."""
    folder.mkdir()
    for f in fmu_build.RUNTIME_DIR.iterdir():
        if f.suffix in (".c", ".h"):
            (folder / f.name).write_bytes(f.read_bytes())
    if changed_byte:
        c_file = folder / "fmi2_runtime.c"
        data = bytearray(c_file.read_bytes())
        data[-1:] = b" " if data[-1:] != b" " else b"\n"  # the last byte: white space either way
        c_file.write_bytes(bytes(data))
    return folder


def test_two_checkouts_with_runtimes_one_byte_apart_get_two_keys(tmp_path):
    # the toolchain part of an FMU's key covers every byte of the runtime the exporter compiles in
    same = fmu_build.toolchain(2, sanitize=False).digest
    assert fmu_build.toolchain(2, sanitize=False).digest == same  # the same checkout, the same key
    here = fmu_build.toolchain(2, sanitize=False, runtime_dir=_runtime_copy(tmp_path / "a")).digest
    other = fmu_build.toolchain(2, sanitize=False, runtime_dir=_runtime_copy(tmp_path / "b", True)).digest
    assert here == same  # a copy elsewhere on disk: the key holds no path
    assert other != same
    assert fmu_build.toolchain(2, sanitize=True).digest != same  # the flags are in the key
    assert fmu_build.toolchain(3, sanitize=False).digest != same  # and the FMI version's adapter
    declaration = "0" * 64
    assert fmu_build.fmu_key(other, declaration) != fmu_build.fmu_key(same, declaration)


def test_checkouts_with_different_runtimes_share_the_cache_safely(tmp_path, monkeypatch):
    # two checkouts, one shared cache (COSIM_FMU_DIR): each finds its own FMU, neither overwrites the other's
    monkeypatch.setenv("COSIM_FMU_DIR", str(tmp_path / "cache"))
    spec, helper_file = _user_model(tmp_path)
    checkouts = {"a": _runtime_copy(tmp_path / "a"), "b": _runtime_copy(tmp_path / "b", True)}
    results = {}
    for name, runtime in checkouts.items():
        monkeypatch.setattr(fmu_build, "RUNTIME_DIR", runtime)
        _forget(helper_file)  # a model loaded again is declared again, and counted
        results[name] = registry.export_model(spec, tmp_path)
    a, b = results["a"], results["b"]
    assert a.rebuilt and b.rebuilt and a.path != b.path and a.guid != b.guid
    assert _declarations(tmp_path) == 2  # b's runtime needs a build of its own
    for name, runtime in checkouts.items():  # both FMUs still there, each found again as built
        monkeypatch.setattr(fmu_build, "RUNTIME_DIR", runtime)
        _forget(helper_file)
        again = registry.export_model(spec, tmp_path)
        assert again.rebuilt is False and again.path == results[name].path
        assert read_model_description(str(again.path)).guid == results[name].guid
    assert _declarations(tmp_path) == 2  # found by the record of their sources, not declared


def test_the_source_key_holds_no_path(tmp_path):
    (tmp_path / "one").mkdir()
    (tmp_path / "two").mkdir()
    _user_model(tmp_path / "one")
    for f in (tmp_path / "one").iterdir():
        (tmp_path / "two" / f.name).write_bytes(f.read_bytes())
    one = source_key.of_file(tmp_path / "one" / "osc.py", "model")
    assert source_key.of_file(tmp_path / "two" / "osc.py", "model") == one
    (tmp_path / "two" / "osc.py").write_text((tmp_path / "two" / "osc.py").read_text() + "\n")
    assert source_key.of_file(tmp_path / "two" / "osc.py", "model") != one


def test_parsed_imports_are_kept_across_processes_only_for_the_same_content(tmp_path, monkeypatch):
    """The imports a key follows are parsed once per module content and kept in the cache folder: a
    fresh process (here: the in-process memos cleared) gets the same key without parsing, and a
    file edited to import one more helper is parsed anew, the helper then in its key."""
    monkeypatch.setenv("COSIM_CACHE", str(tmp_path / "cache"))

    def fresh_process():
        source_key._store.cache_clear()
        source_key._parsed_imports.cache_clear()

    fresh_process()
    try:
        _, helper = _user_model(tmp_path)
        model = tmp_path / "osc.py"
        cold = source_key.of_file(model, "model")
        assert (tmp_path / "cache" / "source_imports.pickle").is_file()
        fresh_process()
        parse = source_key._parse_imports
        monkeypatch.setattr(source_key, "_parse_imports", lambda *a: pytest.fail(f"parsed {a[1]} again"))
        assert source_key.of_file(model, "model") == cold
        monkeypatch.setattr(source_key, "_parse_imports", parse)
        (tmp_path / "extra_helper.py").write_text("DAMPING = 0.1\n")
        helper.write_text(helper.read_text() + "import extra_helper  # noqa: F401\n")
        fresh_process()
        assert tmp_path / "extra_helper.py" in source_key.file_closure(model)
        assert source_key.of_file(model, "model") != cold
    finally:
        fresh_process()  # the other tests' processes keep their own cache folder


def test_a_registered_model_in_its_cache_needs_no_sympy(fmu_dir, core_fmus):
    registry.export_model("Tire", out_dir=fmu_dir)  # leaves the record of its sources
    code = ("import sys; from cosim.modeling import registry; "
            f"r = registry.export_model('Tire', out_dir={str(fmu_dir)!r}); "
            "print(r.rebuilt, 'sympy' in sys.modules, 'fmus.tire' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False", "False"]
