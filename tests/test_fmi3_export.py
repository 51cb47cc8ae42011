"""FMI 3.0 export: every model validates, simulates in FMPy (CS and ME) exactly as its FMI 2.0
twin, has exact directional and adjoint derivatives, restores a serialized state bit for bit,
declares its connectors as terminals and refuses bad calls as the FMI 2.0 FMUs do."""

import subprocess
import zipfile
from ctypes import byref, c_double, c_int, c_size_t, c_uint
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmi_helpers import Instance, Instance3, without_binaries
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from shared_fmus import fmu

import fmus
from cosim import export
from cosim.errors import FMUError

ALL = tuple(fmus.names())
STOP = 0.3  # [s] long enough for every model's outputs to move, short enough to run all of them


@pytest.fixture(scope="session")
def twins():
    """name -> (FMI 2.0 path, FMI 3.0 path), from the shared export cache (shared_fmus.py) on first use."""

    class Lazy(dict):
        def __missing__(self, name):
            self[name] = (fmu(name), fmu(name, 3))
            return self[name]

    return Lazy()


@pytest.mark.parametrize("name", ALL)
def test_every_model_validates_as_fmi3(twins, name, tmp_path):
    path = twins[name][1]
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert md.fmiVersion == "3.0" and md.coSimulation and md.modelExchange
    with zipfile.ZipFile(path) as zf:
        names = zf.namelist()
    assert f"binaries/{fmpy.platform_tuple}/{name}.so" in names
    with zipfile.ZipFile(path) as zf:
        so = zf.extract(f"binaries/{fmpy.platform_tuple}/{name}.so", tmp_path)
    needed = subprocess.run(["readelf", "-d", so], capture_output=True, text=True, check=True).stdout
    assert "(NEEDED)" in needed and "python" not in needed.lower()  # a native FMU: no libpython
    for f in ("sources/buildDescription.xml", "sources/fmi3_runtime.c", "sources/cosim_runtime.c",
              "sources/model_fmi3.c", "sources/fmi3Functions.h", "documentation/index.html"):
        assert f in names


def _input_signal(md, t):
    """A sine around each input's start value, every input at its own frequency."""
    inputs = [v for v in md.modelVariables if v.causality == "input" and not v.name.startswith("der(")]
    signal = np.zeros(len(t), dtype=[("time", float)] + [(v.name, float) for v in inputs])
    signal["time"] = t
    for k, v in enumerate(inputs):
        start = float(v.start or 0.0)
        amplitude = 0.1 * abs(start) if start else 0.005
        signal[v.name] = start + amplitude * np.sin(2 * np.pi * (1.0 + k) * t)
    return signal if inputs else None


@pytest.mark.parametrize("interface", ["CoSimulation", "ModelExchange"])
@pytest.mark.parametrize("name", ALL)
def test_fmi3_equals_its_fmi2_twin(twins, name, interface):
    p2, p3 = twins[name]
    md = read_model_description(str(p2))
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    t = np.linspace(0.0, STOP + 0.01, 3101)
    kw = dict(stop_time=STOP, fmi_type=interface, output=outputs, output_interval=1e-3, input=_input_signal(md, t))
    if interface == "ModelExchange":
        kw.update(solver="Euler", step_size=1e-4)  # the same fixed-step integrator for both
    a, b = simulate_fmu(str(p2), **kw), simulate_fmu(str(p3), **kw)
    assert len(a) == len(b) and np.array_equal(a["time"], b["time"])
    moved = False
    for out in outputs:
        x, y = a[out].astype(float), b[out].astype(float)
        scale = max(1.0, float(np.max(np.abs(x))))
        assert np.max(np.abs(x - y)) <= 1e-12 * scale, out
        moved |= bool(np.ptp(x) > 0)
    assert moved, f"{name}: no output moved, the comparison would prove nothing"


DYNAMIC = ("Tire", "QuarterCar", "QuarterBody", "SplitCarrier", "LeafEquivalent", "VehicleBody", "AntiRollBar")


def _structure(md):
    """States (in ME order), real inputs, derivatives and real outputs as variables."""
    derivatives = [d.variable for d in md.derivatives]
    states = [d.derivative for d in derivatives]
    inputs = [v for v in md.modelVariables if v.causality == "input" and v.type == "Float64"
              and not v.name.startswith("der(")]
    outputs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Float64"
               and v.variability == "continuous"]
    return states, inputs, derivatives, outputs


@pytest.mark.parametrize("name", DYNAMIC)
def test_directional_and_adjoint_derivatives_equal_central_differences(twins, name):
    inst = Instance3(twins[name][1], "ME").start()
    md = inst.md
    states, inputs, derivatives, outputs = _structure(md)
    unknowns = [v.valueReference for v in derivatives + outputs]
    # off the rest point, so no switch sits exactly on its kink
    x0 = np.array([float(s.start or 0.0) + 0.1 * float(s.nominal or 1.0) for s in states])
    u0 = np.array([float(u.start or 0.0) * 1.05 + 1e-3 for u in inputs])

    def evaluate(x, u):
        if len(x):
            inst.fmu.setContinuousStates((c_double * len(x))(*x), len(x))
        if len(u):
            inst.fmu.setFloat64([v.valueReference for v in inputs], list(u))
        return np.array(inst.fmu.getFloat64(unknowns))

    evaluate(x0, u0)
    knowns = states + inputs
    fd = np.zeros((len(unknowns), len(knowns)))
    for j, var in enumerate(knowns):
        base = np.concatenate([x0, u0])
        h = 1e-6 * max(1.0, abs(base[j]), float(var.nominal or 0.0) if j < len(x0) else 0.0)
        hi, lo = base.copy(), base.copy()
        hi[j] += h
        lo[j] -= h
        fd[:, j] = (evaluate(hi[:len(x0)], hi[len(x0):]) - evaluate(lo[:len(x0)], lo[len(x0):])) / (2 * h)
    evaluate(x0, u0)
    kvr = [v.valueReference for v in knowns]
    jac = np.column_stack([inst.fmu.getDirectionalDerivative(unknowns, [vr], [1.0]) for vr in kvr])
    scale = np.maximum(1.0, np.abs(fd))
    assert np.all(np.abs(jac - fd) <= 1e-6 * scale), np.max(np.abs(jac - fd) / scale)
    seed = np.random.default_rng(7).standard_normal(len(unknowns))
    adjoint = np.array(inst.fmu.getAdjointDerivative(unknowns, kvr, list(seed), nSensitivity=len(kvr)))
    expected = fd.T @ seed
    assert np.all(np.abs(adjoint - expected) <= 1e-6 * np.maximum(1.0, np.abs(fd.T) @ np.abs(seed)))
    inst.free()


def _drive(inst, k, dt):
    """Inputs of step k of a QuarterCar run: a bump on the mount and a varying tire force."""
    t = k * dt
    inst.set("mount.z", 0.01 * np.sin(2 * np.pi * 1.5 * t))
    inst.set("mount.v", 0.01 * 2 * np.pi * 1.5 * np.cos(2 * np.pi * 1.5 * t))
    inst.set("tire.F", 4314.926 + 900 * np.sin(2 * np.pi * 7 * t))


@pytest.mark.parametrize("method", [1, 2])
def test_serialized_state_restores_a_run_bit_for_bit(twins, method):
    path, dt, n = twins["QuarterCar"][1], 1e-3, 120
    outs = ["hub.z", "hub.v", "mount.F", "travel"]
    first = Instance3(path, "CS", start_values={"solver.method": method}, tolerance=1e-8).start()
    for k in range(n // 2):
        _drive(first, k, dt)
        first.fmu.doStep(k * dt, dt)
    state = first.fmu.getFMUState()
    blob = first.fmu.serializeFMUState(state)
    tail = []
    for k in range(n // 2, n):
        _drive(first, k, dt)
        first.fmu.doStep(k * dt, dt)
        tail.append([first.get(o) for o in outs])
    first.fmu.freeFMUState(state)
    first.free()

    second = Instance3(path, "CS", name="second").start()  # a fresh instance: the state comes from the bytes
    restored = second.fmu.deserializeFMUState(blob)
    second.fmu.setFMUState(restored)
    again = []
    for k in range(n // 2, n):
        _drive(second, k, dt)
        second.fmu.doStep(k * dt, dt)
        again.append([second.get(o) for o in outs])
    assert np.array_equal(np.array(tail), np.array(again))
    assert np.ptp(np.array(tail)[:, 0]) > 0
    second.fmu.freeFMUState(restored)
    second.free()


def test_output_and_input_derivatives_match_fmi2(twins):
    p2, p3 = twins["QuarterCar"]
    two, three = Instance(p2, "CS").start(), Instance3(p3, "CS").start()
    inputs, outs, dt = ["mount.z", "mount.v", "tire.F"], ["hub.z", "hub.v", "mount.F", "travel"], 1e-3
    for k in range(50):
        t = k * dt
        values = [0.01 * np.sin(9 * t), 0.09 * np.cos(9 * t), 4314.926 + 500 * np.sin(20 * t)]
        rates = [0.09 * np.cos(9 * t), -0.81 * np.sin(9 * t), 1e4 * np.cos(20 * t)]
        for inp, value, rate in zip(inputs, values, rates):
            two.set(inp, value)
            three.set(inp, value)
            three.set(f"der({inp})", rate)
        two.fmu.setRealInputDerivatives([two.vr[i] for i in inputs], [1] * 3, rates)
        two.fmu.doStep(t, dt)
        three.fmu.doStep(t, dt)
        assert [two.get(o) for o in outs] == [three.get(o) for o in outs]
        d2 = two.fmu.getRealOutputDerivatives([two.vr[o] for o in outs], [1] * 4)
        d3 = three.fmu.getOutputDerivatives([three.vr[o] for o in outs], [1] * 4)
        assert list(d2) == list(d3)
    assert any(d != 0 for d in d3)
    two.free()
    three.free()


def test_event_indicators_are_variables_and_match_fmi2(twins):
    p2, p3 = twins["QuarterCar"]
    two, three = Instance(p2, "ME").start(), Instance3(p3, "ME").start()
    n = three.fmu.getNumberOfEventIndicators()
    assert n == read_model_description(str(p2)).numberOfEventIndicators > 0
    for inst in (two, three):
        inst.set("mount.z", 0.09)  # past the bump stop: some switches change sign
    z2, z3 = (c_double * n)(), (c_double * n)()
    two.fmu.getEventIndicators(z2, n)
    three.fmu.getEventIndicators(z3, n)
    as_variables = three.fmu.getFloat64([three.vr[f"event.indicator_{k + 1}"] for k in range(n)])
    assert list(z2) == list(z3) == as_variables
    two.free()
    three.free()


def test_model_structure_lists_exact_dependencies(twins):
    md = read_model_description(str(twins["QuarterCar"][1]))
    deps = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
    assert deps["travel"] == ["hub.z", "mount.z"]
    assert deps["hub.z"] == ["hub.z"]
    der = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.derivatives}
    assert der["der(hub.z)"] == ["hub.v"]
    assert "tire.F" in der["der(hub.v)"] and "arb.F" in der["der(hub.v)"]
    for u in md.eventIndicators:
        assert {d.name for d in u.dependencies} <= {"mount.z", "mount.v", "hub.z", "hub.v", "tire.F", "arb.F"}


@pytest.mark.parametrize("name", ["QuarterCar", "VehicleBody", "Tire"])
def test_variable_dependencies_at_run_time_are_the_model_structure(twins, name):
    inst = Instance3(twins[name][1], "CS")
    md = inst.md

    def listed(unknowns):
        return {u.variable.valueReference: sorted(d.valueReference for d in (u.dependencies or [])) for u in unknowns}

    def dependencies_of(vr):
        # the raw calls: FMPy 0.3's getVariableDependencies passes a type where an instance belongs
        n = c_size_t()
        inst.fmu.fmi3GetNumberOfVariableDependencies(inst.fmu.component, vr, byref(n))
        arrays = [(c_size_t * n.value)(), (c_uint * n.value)(), (c_size_t * n.value)(), (c_int * n.value)()]
        inst.fmu.fmi3GetVariableDependencies(inst.fmu.component, vr, *arrays, n.value)
        assert set(arrays[3]) <= {5}  # fmi3Dependent, as ModelStructure says by default
        return sorted(arrays[1])

    def asked(expected):
        return {vr: dependencies_of(vr) for vr in expected}

    initial = listed(md.initialUnknowns)
    assert initial and asked(initial) == initial
    inst.start()
    running = listed(md.outputs) | listed(md.derivatives) | listed(md.eventIndicators)
    assert asked(running) == running
    with pytest.raises(FMICallException):
        dependencies_of(md.modelVariables[1].valueReference)  # a parameter
    assert "is not an unknown of" in inst.log
    inst.free()


def _terminals(path):
    """The terminals of an FMU: path (FL.mount) -> {member name: variable name}."""
    import xml.etree.ElementTree as ET

    with zipfile.ZipFile(path) as zf:
        text = zf.read("terminalsAndIcons/terminalsAndIcons.xml")
    found = {}

    def walk(terminal, prefix):
        name = prefix + terminal.get("name")
        found[name] = {m.get("memberName"): m.get("variableName") for m in terminal.findall("TerminalMemberVariable")}
        for sub in terminal.findall("Terminal"):
            walk(sub, name + ".")

    for terminal in ET.fromstring(text).findall("Terminals/Terminal"):
        walk(terminal, "")
    return text, found


@pytest.mark.parametrize("name, expected", [
    ("QuarterCar", {"mount": ["F", "v", "z"], "tire": ["F"], "arb": ["F"], "hub": ["v", "z"]}),
    ("VehicleBody", {f"{c}.mount": ["F", "v", "z"] for c in ("FL", "FR", "RL", "RR")}),
    ("Road", {c: ["dz", "z"] for c in ("FL", "FR", "RL", "RR")}),
    ("AntiRollBar", {"left": ["F", "travel"], "right": ["F", "travel"]}),
    ("EvaluationQuarter", {"tire": ["F", "dynamic_ratio"]}),
])
def test_connectors_are_terminals(twins, name, expected):
    from lxml import etree

    text, terminals = _terminals(twins[name][1])
    for key, members in expected.items():
        assert sorted(terminals[key]) == members
    schema = etree.XMLSchema(file=str(Path(fmpy.__file__).parent / "schema" / "fmi3" / "fmi3TerminalsAndIcons.xsd"))
    assert schema.validate(etree.fromstring(text)), schema.error_log
    variables = {v.name: v for v in read_model_description(str(twins[name][1])).modelVariables}
    for members in terminals.values():
        assert all(variables[v].causality in ("input", "output") for v in members.values())


def test_terminals_plug_into_each_other_by_member_name(twins):
    """A corner's mount is each of the body's four mounts, a road track is a tire's road: same members,
    opposite directions."""
    causality = {}
    for name in ("QuarterCar", "VehicleBody", "Road", "Tire", "QuarterBody", "EvaluationQuarter"):
        for v in read_model_description(str(twins[name][1])).modelVariables:
            causality[name, v.name] = v.causality
    terminals = {name: _terminals(twins[name][1])[1]
                 for name in ("QuarterCar", "VehicleBody", "Road", "Tire", "QuarterBody", "EvaluationQuarter")}
    pairs = [(("QuarterCar", "mount"), ("VehicleBody", f"{c}.mount")) for c in ("FL", "FR", "RL", "RR")]
    pairs += [(("Road", c), ("Tire", "road")) for c in ("FL", "FR", "RL", "RR")]
    pairs += [(("QuarterCar", "hub"), ("Tire", "hub")), (("QuarterCar", "mount"), ("QuarterBody", "mount")),
              (("QuarterBody", "body"), ("EvaluationQuarter", "body"))]
    for (ma, ta), (mb, tb) in pairs:
        a, b = terminals[ma][ta], terminals[mb][tb]
        common = set(a) & set(b)
        assert common, (ta, tb)
        for member in common:
            assert {causality[ma, a[member]], causality[mb, b[member]]} == {"input", "output"}, (ta, tb, member)


def test_evaluation_inputs_are_terminals(twins):
    _, terminals = _terminals(twins["EvaluationQuarter"][1])
    assert terminals["body"]["a"] == "body.a" and terminals["tire"]["F"] == "tire.F"


def _refused_in_initialization_mode(inst, prefix):
    """A step and an out-of-range parameter in initialization mode, refused in the FMU's own function names."""
    with pytest.raises(FMICallException):
        inst.fmu.doStep(0.0, 1e-3)
    assert f"{prefix}DoStep may not be called in state 'initialization mode'" in inst.log
    with pytest.raises(FMUError):
        inst.set("m_w", -1.0)
    assert "QuarterCar: 'm_w' = -1 kg is outside its allowed range [0.01, 10000]" in inst.log


def test_errors_are_those_of_the_fmi2_fmus(twins):
    p2, p3 = twins["QuarterCar"]
    three = Instance3(p3, "CS")
    _refused_in_initialization_mode(three, "fmi3")
    three.start()
    for name, value, message in [
        ("c_bw", 3e4, "parameter 'c_bw' is fixed once initialization has ended"),
        ("mount.F", 1.0, "'mount.F' is computed by the model and cannot be set"),
        ("tire.F", float("nan"), "'tire.F' may not be set to NaN"),
        ("time", 1.0, "'time' is computed by the model and cannot be set"),
    ]:
        with pytest.raises(FMUError):
            three.set(name, value)
        assert message in three.log
    with pytest.raises(FMICallException):
        three.fmu.getFloat64([10_000])
    assert "value reference 10000 is not a Float64 variable of QuarterCar" in three.log
    with pytest.raises(FMICallException):
        three.fmu.doStep(0.5, 1e-3)
    assert "fmi3DoStep: step starts at t = 0.5 s but the FMU is at t = 0" in three.log
    three.fmu.doStep(0.0, 1e-3)  # and the instance goes on
    three.free()
    # the FMI 2.0 twin says the same, in its own function names
    two = Instance(p2, "CS")
    _refused_in_initialization_mode(two, "fmi2")
    two.free()


def test_wrong_instantiation_token_is_refused(twins):
    from fmpy import extract
    from fmpy.fmi3 import FMU3Slave

    messages = []
    fmu = FMU3Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=extract(str(twins["Tire"][1])),
                    modelIdentifier="Tire", instanceName="x")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(logMessage=lambda env, status, cat, msg: messages.append(msg.decode()))
    assert any("instantiation token '{00000000-0000-0000-0000-000000000000}' does not match" in m for m in messages)


def test_event_mode_in_cosimulation_is_refused_with_a_message(twins):
    from fmpy import extract
    from fmpy.fmi3 import FMU3Slave

    path = twins["Tire"][1]
    messages = []
    fmu = FMU3Slave(guid=read_model_description(str(path)).guid, unzipDirectory=extract(str(path)),
                    modelIdentifier="Tire", instanceName="x")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(eventModeUsed=True, logMessage=lambda env, status, cat, msg: messages.append(msg.decode()))
    assert any("no event mode in Co-Simulation" in m for m in messages)


def test_cli_exports_both_versions_and_shows_fmi3(tmp_path, capsys):
    from orchestrator.cli import main

    assert main(["export", "Tire", "-o", str(tmp_path), "--fmi", "2,3"]) == 0
    assert (tmp_path / "Tire.fmu").is_file() and (tmp_path / "fmi3" / "Tire.fmu").is_file()
    assert read_model_description(str(tmp_path / "fmi3" / "Tire.fmu")).fmiVersion == "3.0"
    capsys.readouterr()
    assert main(["info", str(tmp_path / "fmi3" / "Tire.fmu")]) == 0
    out = capsys.readouterr().out
    assert "FMI 3.0" in out and "adjoint derivatives True" in out and "terminals: hub (hub.z, hub.v)" in out
    assert main(["validate", str(tmp_path / "fmi3" / "Tire.fmu")]) == 0
    assert main(["export", "Tire", "-o", str(tmp_path), "--fmi", "4"]) == 2
    assert "--fmi '4': give 2, 3 or 2,3" in capsys.readouterr().err


def test_fmpy_rebuilds_the_binary_from_the_build_description(twins, tmp_path):
    import shutil

    from cosim.systems.build import compile_binary

    if shutil.which("cmake") is None:
        pytest.fail("FMPy builds sources with CMake: install cmake (.ci/run does)")
    rebuilt = without_binaries(twins["QuarterCar"][1], tmp_path / "QuarterCar-rebuilt.fmu")
    compile_binary(rebuilt)  # FMPy's build from sources/buildDescription.xml, added to the archive
    assert validate_fmu(str(rebuilt)) == []
    kw = dict(stop_time=0.5, output_interval=1e-3, start_values={"mount.z": 0.01}, output=["hub.z", "mount.F"])
    a, b = simulate_fmu(str(twins["QuarterCar"][1]), **kw), simulate_fmu(str(rebuilt), **kw)
    assert np.allclose(a["hub.z"], b["hub.z"], rtol=1e-12, atol=1e-15)


def test_fmi3_export_is_cached_and_has_its_own_token(twins):
    p2, p3 = twins["Tire"]
    again = export(fmus.get("Tire"), fmi_version=3)  # declared again: the key its sources recorded
    assert again.rebuilt is False and again.path == p3
    token = read_model_description(str(p3)).guid
    assert again.guid == token != read_model_description(str(p2)).guid
    with pytest.raises(Exception, match=r"FMI version 4 is not one of 2, 3"):
        export(fmus.get("Tire"), fmi_version=4)


def test_an_export_into_a_folder_is_copied_from_the_shared_cache(twins, tmp_path, monkeypatch):
    """A registered model exported into a folder (by its declaration or by the record of its sources) when
    the shared cache holds its FMU of the same key: those bytes, copied, nothing compiled."""
    from cosim.modeling import exporter, registry
    from cosim.modeling.fmu_cache import fmu_path

    def no_compiler(*args, **kwargs):
        raise AssertionError("compiled although the shared cache holds this FMU")

    monkeypatch.setattr(exporter, "compile_library", no_compiler)
    for version, shared in zip((2, 3), twins["Tire"]):
        declared = export(fmus.get("Tire"), tmp_path / "declared", fmi_version=version)
        by_sources = registry.export_model("Tire", out_dir=tmp_path / "by_sources", fmi_version=version)
        for result, folder in ((declared, "declared"), (by_sources, "by_sources")):
            assert result.rebuilt is False and result.path == fmu_path("Tire", tmp_path / folder, version)
            assert result.path.read_bytes() == shared.read_bytes()
        again = registry.export_model("Tire", out_dir=tmp_path / "by_sources", fmi_version=version)
        assert again.path == by_sources.path and again.guid == by_sources.guid  # the folder's own copy now
