"""The export cache by source: an FMU whose declaring sources did not change is found without
declaring the model; a changed declaration, helper module or framework runtime rebuilds it."""

import subprocess
import sys
import textwrap

from cosim.modeling import exporter, registry, source_key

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


def test_a_changed_framework_runtime_rebuilds(tmp_path, monkeypatch):
    # the key covers every file of the C runtime the exporter compiles in
    covered = [f for f in exporter.RUNTIME_DIR.iterdir() if f.suffix in (".c", ".h")]
    assert covered and all(any(f.is_relative_to(e) for e in source_key.FRAMEWORK if e.is_dir()) for f in covered)
    spec, _ = _user_model(tmp_path)
    out = tmp_path / "fmus"
    runtime = tmp_path / "runtime"
    runtime.mkdir()
    for f in covered:
        (runtime / f.name).write_bytes(f.read_bytes())
    monkeypatch.setattr(exporter, "RUNTIME_DIR", runtime)
    monkeypatch.setattr(source_key, "FRAMEWORK", [*source_key.FRAMEWORK, runtime])
    source_key._framework_digest.cache_clear()
    first = registry.export_model(spec, tmp_path, out)
    c_file = runtime / "fmi2_runtime.c"
    c_file.write_text(c_file.read_text() + "\n/* a changed runtime */\n")
    source_key._framework_digest.cache_clear()
    changed = registry.export_model(spec, tmp_path, out)
    assert first.rebuilt is True and changed.rebuilt is True and changed.guid != first.guid
    source_key._framework_digest.cache_clear()


def test_a_registered_model_in_its_cache_needs_no_sympy(fmu_dir, core_fmus):
    registry.export_model("Tire", out_dir=fmu_dir)  # leaves the record of its sources
    code = ("import sys; from cosim.modeling import registry; "
            f"r = registry.export_model('Tire', out_dir={str(fmu_dir)!r}); "
            "print(r.rebuilt, 'sympy' in sys.modules, 'fmus.tire' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False", "False"]
