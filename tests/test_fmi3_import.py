"""FMI 3.0 FMUs in this engine, alone or mixed with FMI 2.0 ones: the quarter car with an FMI 3.0
corner equals the all-FMI-2.0 quarter car for every algorithm, in the compiled loop and in Python,
from TOML and from SSP."""

import copy
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from shared_fmus import fmu

from cosim import simulate
from cosim.errors import FMUError
from cosim.simulation import instance_fmi3
from cosim.simulation.instance import open_instance
from cosim.systems import load_system
from cosim.systems.ssp import read_ssp, write_ssp

ROOT = Path(__file__).resolve().parents[1]
PROBES = ["car.hub.z", "car.mount.F", "body.body.a", "tire.tire.F"]
STOP = 0.3  # [s] of the quarter-car sweep: the road has moved the car by then


def _quarter_car(versions, algorithm="gauss-seidel"):
    """systems/quarter_car.toml with the components named in ``versions`` exported as that FMI version."""
    system = copy.deepcopy(load_system(ROOT / "systems" / "quarter_car.toml"))
    system.experiment.stop_time = STOP
    system.experiment.algorithm = algorithm
    for name, comp in system.components.items():
        comp.fmu = str(fmu(comp.model, versions.get(name, 2)))
    return system


def _assert_same(a, b):
    a, b = a[PROBES].to_numpy(), b[PROBES].to_numpy()
    scale = np.maximum(1.0, np.max(np.abs(a), axis=0))
    assert np.all(np.ptp(a, axis=0) > 0), "nothing moved: the comparison would prove nothing"
    assert np.all(np.max(np.abs(a - b), axis=0) <= 1e-12 * scale)


@pytest.fixture(scope="module")
def reference():
    """The all-FMI-2.0 quarter car, per algorithm."""
    return {alg: simulate(_quarter_car({}, alg), record=PROBES)
            for alg in ("gauss-seidel", "jacobi", "jacobi-simultaneous", "adaptive")}


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi", "jacobi-simultaneous", "adaptive"])
def test_fmi3_corner_among_fmi2_components_equals_all_fmi2(reference, algorithm):
    mixed = _quarter_car({"car": 3}, algorithm)
    _assert_same(reference[algorithm], simulate(mixed, record=PROBES))


def test_python_loop_equals_compiled_loop_with_fmi3(reference):
    mixed = _quarter_car({"car": 3})
    _assert_same(reference["gauss-seidel"], simulate(mixed, record=PROBES, fast=False))


def test_compiled_loop_calls_the_fmi3_functions_themselves(monkeypatch):
    """The compiled loop calls an FMI 3.0 FMU's own functions (its table of FMI 3.0 signatures),
    not FMI 2.0-signature stand-ins."""
    asked = []
    original = instance_fmi3.FMI3Instance.function_address

    def spy(self, name):
        asked.append(name)
        return original(self, name)

    monkeypatch.setattr(instance_fmi3.FMI3Instance, "function_address", spy)
    simulate(_quarter_car({"car": 3}), record=PROBES, stop_time=0.01)
    assert {"fmi3DoStep", "fmi3GetFloat64", "fmi3SetFloat64", "fmi3GetOutputDerivatives"} <= set(asked)
    assert not [name for name in asked if not name.startswith("fmi3")]


def test_all_fmi3_system_equals_all_fmi2(reference):
    every = {"road": 3, "tire": 3, "car": 3, "body": 3}
    _assert_same(reference["gauss-seidel"], simulate(_quarter_car(every), record=PROBES))


def test_toml_names_an_fmi3_fmu(reference, tmp_path):
    corner = fmu("QuarterCar", 3)
    text = (ROOT / "systems" / "quarter_car.toml").read_text().replace(
        'model = "QuarterCar"', f'model = "QuarterCar"\nfmu = "{corner}"')
    text = text.replace("stop_time = 5.0", f"stop_time = {STOP}")
    path = tmp_path / "mixed.toml"
    path.write_text(text)
    system = load_system(path)
    assert system.components["car"].fmu == str(corner)
    _assert_same(reference["gauss-seidel"], simulate(system, record=PROBES))


def test_ssp_with_fmi3_and_fmi2_components_round_trips(reference, tmp_path):
    ssp = write_ssp(_quarter_car({"car": 3, "road": 3}), tmp_path / "mixed.ssp")
    back = read_ssp(ssp)
    versions = {name: read_model_description(str(Path(c.fmu) if Path(c.fmu).is_absolute() else back.base_dir / c.fmu))
                .fmiVersion for name, c in back.components.items()}
    assert versions == {"road": "3.0", "tire": "2.0", "car": "3.0", "body": "2.0"}
    _assert_same(reference["gauss-seidel"], simulate(back, record=PROBES))


def test_fmi3_component_errors_name_the_fmi3_call_and_the_fmus_message():
    path = fmu("QuarterCar", 3)
    inst = open_instance("car", path, read_model_description(str(path)))
    with pytest.raises(FMUError, match=r"component 'car': setting 'm_w' = -1.0 failed \(error\): "
                                       r"QuarterCar: 'm_w' = -1 kg is outside its allowed range"):
        inst.set("m_w", -1.0)
    inst.exit_initialization_mode()
    with pytest.raises(FMUError, match=r"fmi3DoStep from t = 0.5 s failed \(error\): fmi3DoStep: step starts at "
                                       r"t = 0.5 s but the FMU is at t = 0"):
        inst.do_step(0.5, 1e-3)
    inst.free()


def test_rates_go_to_the_derivative_inputs():
    path = fmu("QuarterCar", 3)
    inst = open_instance("car", path, read_model_description(str(path)))
    assert inst.can_interpolate_inputs
    mount_z = inst.vars["mount.z"].valueReference
    inst.set_input_derivatives([mount_z], [1], [0.25])
    assert inst.get("der(mount.z)") == 0.25
    with pytest.raises(FMUError, match=r"FMI 3.0 inputs take first derivatives only here, asked for orders \[2\]"):
        inst.set_input_derivatives([mount_z], [2], [1.0])
    inst.free()


def test_a_reset_fmi3_component_runs_as_new(reference):
    """A sweep reuses loaded FMUs: reset (fmi3Reset) and run again gives the first run's results."""
    from cosim.simulation.execution import Execution
    from cosim.systems import build, resolve

    resolved = resolve(build(_quarter_car({"car": 3})))
    ex = Execution.create(resolved)
    try:
        first = simulate(resolved, record=PROBES, execution=ex)
        ex.reset({name: dict(comp.parameters) for name, comp in resolved.system.components.items()})
        again = simulate(resolved, record=PROBES, execution=ex)
    finally:
        ex.free()
    _assert_same(first, again)
    _assert_same(reference["gauss-seidel"], first)


def test_typed_values_by_fmi3_type_and_arrays_whole(tmp_path):
    """The interface's get_values reads a variable by its own type's call, arrays with all their
    values (tests/fmi3_type_fmus.py's ArrayAffine: n = 3, c = [2, 0.5], u = [1, 2, 3] at start)."""
    import fmi3_type_fmus

    path = fmi3_type_fmus.build(tmp_path, fmi3_type_fmus.ARRAY)
    inst = open_instance("affine", path, read_model_description(str(path)))
    assert inst.get_values("UInt64", [1]) == [3]
    assert inst.get_values("Float64", [2], n_values=2) == [2.0, 0.5]
    assert inst.get_values("Float64", [2, 3], n_values=5) == [2.0, 0.5, 1.0, 2.0, 3.0]
    with pytest.raises(FMUError, match=r"component 'affine': fmi3GetFloat64 failed \(error\)"):
        inst.get_values("Float64", [2])  # one value asked of a pair: the FMU refuses, named by its call
    inst.free()
    two = fmu("QuarterCar")
    inst = open_instance("car", two, read_model_description(str(two)))
    with pytest.raises(FMUError, match="FMI 2.0 has no array variables"):
        inst.get_values("Float64", [0], n_values=2)
    with pytest.raises(FMUError, match="FMI 2.0 has no Float32 values"):
        inst.get_values("Float32", [0])
    inst.free()


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_a_value_an_fmi3_fmu_refuses_names_fmi3SetFloat64_in_both_loops(tmp_path, algorithm):
    """speed = 149.9 m/s + t (from a falling mass's velocity, v = -g t) passes the FMI 3.0 road's
    150 m/s maximum after 0.1 s: both loops stop there, saying fmi3SetFloat64 (never an FMI 2.0 name)."""
    import terminating_fmus as drop

    from cosim.systems import System

    road = fmu("RoadVariableSpeed", 3)
    mass = drop.build2(tmp_path / "drop")
    system = System.of({"drop": (str(mass), {"z0": 100.0}), "road": (str(road), {"random.harmonics": 10})},
                       [("drop.v", "road.speed")], stop_time=0.3, step_size=1e-3, algorithm=algorithm)
    system.connections[0].factor, system.connections[0].offset = -1.0 / drop.G, 149.9
    python, compiled = drop.stopped_in_both_loops(system, ["drop.z"])
    assert "component 'road': fmi3SetFloat64 failed (error)" in str(python) and "fmi2" not in str(python)
    assert "'speed' = 150.001 m/s is outside its allowed range" in str(python)
    assert str(compiled) == str(python)
    assert compiled.failure.call == python.failure.call == "fmi3SetFloat64"
    assert compiled.failure.component == "road" and compiled.failure.status == "error"
    assert len(python.results) == 101  # the last complete row is t = 0.100 s
    assert compiled.results.equals(python.results)
