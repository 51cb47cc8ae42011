"""Every exported FMU: validates, simulates as CS and ME with the same result, has no
libpython, exact ModelStructure, correct directional derivatives, FMU state."""

import subprocess
import zipfile

import numpy as np
import pytest
from fmi_helpers import Instance
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from shared_fmus import fmus_of

MODELS = ("Tire", "QuarterCar", "QuarterBody")


@pytest.fixture(scope="module")
def paths():
    """name -> FMU of each model, from the shared export cache (shared_fmus.py)."""
    return fmus_of(MODELS)


@pytest.mark.parametrize("name", MODELS)
def test_validates_without_a_single_problem(paths, name):
    assert validate_fmu(str(paths[name])) == []


@pytest.mark.parametrize("name", MODELS)
def test_binary_does_not_link_python(paths, name, tmp_path):
    with zipfile.ZipFile(paths[name]) as zf:
        so = zf.extract(f"binaries/linux64/{name}.so", tmp_path)
    needed = subprocess.run(["readelf", "-d", so], capture_output=True, text=True, check=True).stdout
    libs = [line.split("[")[1].rstrip("]") for line in needed.splitlines() if "(NEEDED)" in line]
    assert libs, "readelf found no NEEDED entries"
    assert not [lib for lib in libs if "python" in lib.lower()]


def sine_input(names, t_end=2.1, n=2101):
    t = np.linspace(0.0, t_end, n)
    dtype = [("time", float)] + [(name, float) for name in names]
    signal = np.zeros(n, dtype=dtype)
    signal["time"] = t
    return signal


W1, W3 = 2 * np.pi * 1.0, 2 * np.pi * 3.0
# every input of each model, velocities consistent with their positions
CASES = {
    "QuarterCar": ({"tire.F": lambda t: 4314.926 + 800 * np.sin(2 * W1 * t),
                    "mount.z": lambda t: 0.01 * np.sin(W1 * t),
                    "mount.v": lambda t: 0.01 * W1 * np.cos(W1 * t)},
                   ["hub.z", "hub.v", "mount.F", "travel"]),
    "QuarterBody": ({"mount.F": lambda t: 3922.66 + 500 * np.sin(1.5 * W1 * t)}, ["mount.z", "mount.v", "body.a"]),
    "Tire": ({"hub.z": lambda t: 0.01 * np.sin(W3 * t), "hub.v": lambda t: 0.01 * W3 * np.cos(W3 * t),
              "road.z": lambda t: 0.005 * np.sin(W1 * t), "road.dz": lambda t: 0.005 * W1 * np.cos(W1 * t)},
             ["tire.F", "tire.deflection"]),
}


@pytest.mark.parametrize("name", MODELS)
def test_cosimulation_and_model_exchange_agree(paths, name):
    inputs, outputs = CASES[name]
    signal = sine_input(list(inputs))
    for key, fn in inputs.items():
        signal[key] = fn(signal["time"])
    common = dict(stop_time=2.0, input=signal, output=outputs, output_interval=1e-4)
    md = read_model_description(str(paths[name]))
    # FMPy's CS loop holds inputs over a step (its set_input_derivatives option is broken in
    # 0.3.32 for other than 9 inputs), its ME loop interpolates them: at 0.1 ms the hold
    # costs ~5e-4 of the peak on the two-mass corner
    cs = simulate_fmu(str(paths[name]), fmi_type="CoSimulation", step_size=1e-4, **common)
    me = simulate_fmu(str(paths[name]), fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-9, **common)
    feedthrough = {u.variable.name for u in md.outputs if any(d.causality == "input" for d in u.dependencies)}
    for out in outputs:
        scale = max(np.max(np.abs(cs[out])), 1e-12)
        me_out = np.interp(cs["time"], me["time"], me[out])
        if out in feedthrough:
            # FMPy's CS loop samples after doStep(t, h), before applying u(t + h): a direct
            # feedthrough output recorded at t + h was computed from u(t)
            me_out, cs_out = me_out[:-1], cs[out][1:]
        else:
            cs_out = cs[out]
        assert np.max(np.abs(me_out - cs_out)) / scale < 1e-3, out


def test_tire_dependencies_are_exactly_its_four_inputs(paths):
    md = read_model_description(str(paths["Tire"]))
    outputs = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
    assert outputs["tire.F"] == ["hub.v", "hub.z", "road.dz", "road.z"]
    assert outputs["tire.deflection"] == ["hub.z", "road.z"]  # damping does not deflect
    assert outputs["contact"] == ["hub.v", "hub.z", "road.dz", "road.z"]


def test_quarter_car_structure_has_no_false_feedthrough(paths):
    md = read_model_description(str(paths["QuarterCar"]))
    outputs = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
    # hub states have no direct feedthrough: no algebraic loop through the tire
    assert outputs["hub.z"] == ["hub.z"] and outputs["hub.v"] == ["hub.v"]
    # not tire.F; arb.F is the anti-roll bar force acting in parallel with the spring
    assert outputs["mount.F"] == ["arb.F", "hub.v", "hub.z", "mount.v", "mount.z"]
    assert outputs["travel"] == ["hub.z", "mount.z"]
    derivatives = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.derivatives}
    assert derivatives["der(hub.z)"] == ["hub.v"]
    assert derivatives["der(hub.v)"] == ["arb.F", "hub.v", "hub.z", "mount.v", "mount.z", "tire.F"]


def test_body_acceleration_feeds_through_from_force_only(paths):
    md = read_model_description(str(paths["QuarterBody"]))
    outputs = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
    assert outputs["body.a"] == ["mount.F"]


@pytest.mark.parametrize("travel", [0.0, 0.1, -0.1])  # free, on the bump stop, on the rebound stop
def test_directional_derivatives_equal_central_differences(paths, travel):
    inst = Instance(paths["QuarterCar"], "ME").start()
    x0 = {"hub.z": travel + 0.003, "hub.v": 0.2}
    u0 = {"mount.z": 0.001, "mount.v": -0.1, "tire.F": 4000.0}
    knowns = list(x0) + list(u0)
    unknowns = ["der(hub.z)", "der(hub.v)", "mount.F", "travel"]

    def evaluate(values):
        inst.fmu.setContinuousStates(*_states(values["hub.z"], values["hub.v"]))
        inst.fmu.setReal([inst.vr[k] for k in u0], [values[k] for k in u0])
        return np.array(inst.fmu.getReal([inst.vr[k] for k in unknowns]))

    base = {**x0, **u0}
    evaluate(base)
    for known in knowns:
        analytic = np.array(inst.fmu.getDirectionalDerivative([inst.vr[k] for k in unknowns], [inst.vr[known]], [1.0]))
        step = 1e-6 * max(1.0, abs(base[known]))
        plus, minus = dict(base), dict(base)
        plus[known] += step
        minus[known] -= step
        numeric = (evaluate(plus) - evaluate(minus)) / (2 * step)
        evaluate(base)
        scale = np.maximum(np.abs(numeric), 1.0)
        assert np.all(np.abs(analytic - numeric) / scale < 1e-6), (known, analytic, numeric)
    inst.free()


def _states(*x):
    from ctypes import c_double

    arr = (c_double * len(x))(*x)
    return arr, len(x)


def test_fmu_state_round_trip_and_serialization_reproduce_the_run(paths):
    inst = Instance(paths["QuarterCar"], "CS").start()
    h = 1e-3

    def run(k0, k1):
        for k in range(k0, k1):
            inst.set("tire.F", 4314.926 + 1000 * np.sin(2 * np.pi * 5 * k * h))
            inst.fmu.doStep(k * h, h)
        return inst.get("hub.z"), inst.get("hub.v")

    run(0, 100)
    state = inst.fmu.getFMUState()
    blob = inst.fmu.serializeFMUstate(state)
    first = run(100, 300)
    inst.fmu.setFMUState(state)
    again = run(100, 300)
    restored = inst.fmu.deSerializeFMUstate(blob)
    inst.fmu.setFMUState(restored)
    third = run(100, 300)
    assert first == again == third  # bit for bit
    assert first[0] != 0.0
    inst.fmu.freeFMUState(state)
    inst.fmu.freeFMUState(restored)
    inst.free()


@pytest.mark.parametrize("method", [1, 2])  # RK4, Dormand-Prince
def test_reading_output_derivatives_before_a_step_leaves_the_step_bit_for_bit_unchanged(paths, method):
    # an extrapolating master reads output derivatives before each step; the step takes the state
    # derivatives that evaluated as its first stage, so it must be the step of a master that did not
    h, runs = 1e-3, []
    for read_rates in (False, True):
        inst = Instance(paths["QuarterCar"], "CS", start_values={"solver.method": method}).start()
        vr_force, outputs = inst.vr["tire.F"], [inst.vr["hub.z"], inst.vr["mount.F"]]
        for k in range(300):
            inst.set("tire.F", 4314.926 + 1000 * np.sin(2 * np.pi * 5 * k * h))
            inst.fmu.setRealInputDerivatives([vr_force], [1], [2 * np.pi * 5 * 1000 * np.cos(2 * np.pi * 5 * k * h)])
            if read_rates:
                inst.fmu.getRealOutputDerivatives(outputs, [1, 1])
            inst.fmu.doStep(k * h, h)
        runs.append((inst.get("hub.z"), inst.get("hub.v"), inst.get("mount.F")))
        inst.free()
    assert runs[0] == runs[1] and runs[0][0] != 0.0


def test_dormand_prince_and_rk4_agree(paths):
    results = []
    for method in (1, 2):
        inst = Instance(paths["QuarterCar"], "CS", start_values={"solver.method": method}, tolerance=1e-9).start()
        for k in range(500):
            inst.set("tire.F", 4314.926 + 1000 * np.sin(2 * np.pi * 5 * k * 1e-3))
            inst.fmu.doStep(k * 1e-3, 1e-3)
        results.append((inst.get("hub.z"), inst.get("hub.v")))
        inst.free()
    (z1, v1), (z2, v2) = results
    assert z1 == pytest.approx(z2, rel=1e-6) and v1 == pytest.approx(v2, rel=1e-6)


def test_output_derivatives_of_states_are_their_derivatives(paths):
    inst = Instance(paths["QuarterBody"], "CS").start()
    inst.set("mount.F", 3922.66 + 400.0)
    inst.fmu.doStep(0.0, 0.01)
    dz, dv = inst.fmu.getRealOutputDerivatives([inst.vr["mount.z"], inst.vr["mount.v"]], [1, 1])
    assert dz == pytest.approx(inst.get("mount.v"), rel=1e-12)
    assert dv == pytest.approx(400.0 / 400.0, rel=1e-9)
    inst.free()
