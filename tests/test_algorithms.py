"""Master algorithms on the quarter-car rig against the monolithic scipy reference, Ecos, and each other."""

import zipfile
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from ecos_support import require_ecospy

import fmus
from cosim.errors import AlgebraicLoopError, CosimError
from cosim.modeling.reference import Monolithic
from cosim.simulation import algorithms
from cosim.simulation.execution import Execution
from cosim.simulation.simulate import simulate, write_results
from cosim.systems import System, build, load_system, resolve, write_toml
from fmus.constants import G

ROOT = Path(__file__).resolve().parents[1]
QUARTER_CAR = ROOT / "systems" / "quarter_car.toml"
A, F0, F1, T = 0.005, 0.5, 20.0, 5.0  # the road of systems/quarter_car.toml: a swept sine under the wheel


@pytest.fixture(scope="module")
def rig():
    # every model of a system is built into the export cache the whole suite shares (shared_fmus.py)
    return resolve(build(load_system(QUARTER_CAR)))


@pytest.fixture(scope="module")
def reference(rig):
    t = sp.Symbol("t", real=True)
    z = A * sp.sin(2 * sp.pi * (F0 * t + (F1 - F0) / T * t**2 / 2))
    conns = [(c.start, c.end) for c in rig.system.connections if not c.start.startswith("road.")]
    ref = Monolithic({"body": fmus.get("QuarterBody"), "car": fmus.get("QuarterCar"), "tire": fmus.get("Tire")},
                     conns, external={"tire.road.z": z, "tire.road.dz": sp.diff(z, t)})
    ts = np.arange(501) * 0.01
    sol = ref.simulate(T, t_eval=ts, outputs=["body.body.a"], rtol=1e-10, atol=1e-13)
    return ts, sol.outputs["body.body.a"]


def rms(x):
    return float(np.sqrt(np.mean(np.asarray(x) ** 2)))


STEPS = (0.5e-3, 1e-3, 2e-3, 5e-3)
EXTRAPOLATIONS = (("inputs held", "none"), ("output derivatives", "output-derivatives"),
                  ("past outputs", "past-outputs"))


def test_error_table_against_the_monolithic_reference(rig, reference, capsys):
    ts, acc = reference
    table = {}
    for h in STEPS:
        for name in ("jacobi", "gauss-seidel"):
            for _, extrapolation in EXTRAPOLATIONS:
                df = simulate(rig, algorithm=algorithms.make(name, h, extrapolation), record=["body.body.a"],
                              output_interval=0.01)
                assert np.allclose(df["time"], ts)
                table[(name, h, extrapolation)] = abs(rms(df["body.body.a"]) / rms(acc) - 1)
    with capsys.disabled():
        print("\nRMS body acceleration error against the monolithic reference (rtol 1e-10), by input extrapolation:")
        print(f"{'algorithm':14s}{'step':>8s}" + "".join(f"{label:>20s}" for label, _ in EXTRAPOLATIONS))
        for name in ("jacobi", "gauss-seidel"):
            for h in STEPS:
                print(f"{name:14s}{h * 1e3:>5.1f} ms" + "".join(f"{100 * table[(name, h, e)]:>18.4f} %"
                                                          for _, e in EXTRAPOLATIONS))
    assert table[("jacobi", 1e-3, "output-derivatives")] < 5e-3  # the default Jacobi
    assert table[("gauss-seidel", 1e-3, "output-derivatives")] < 1e-3
    # the error falls with the step: a master that ignored the step size could not do that
    assert table[("gauss-seidel", 0.5e-3, "output-derivatives")] < table[("gauss-seidel", 5e-3, "output-derivatives")] / 10
    # held inputs are a zeroth-order hold, the error O(h); a first-order extrapolation, from the
    # sources' derivatives or from their past outputs, makes it O(h^2): halving the step from 1 ms
    # halves the Jacobi error held and quarters it extrapolated (within 12 %)
    order = {e: table[("jacobi", 1e-3, e)] / table[("jacobi", 0.5e-3, e)] for _, e in EXTRAPOLATIONS}
    assert 2 / 1.12 < order["none"] < 2 * 1.12
    assert 4 / 1.12 < order["output-derivatives"] < 4 * 1.12 and 4 / 1.12 < order["past-outputs"] < 4 * 1.12
    for name in ("jacobi", "gauss-seidel"):
        for h in STEPS:  # and past outputs beat holding at every step
            assert table[(name, h, "past-outputs")] < table[(name, h, "none")] / 2, (name, h)


@pytest.mark.parametrize("name, extrapolate", [("jacobi", True), ("jacobi", False), ("gauss-seidel", True),
                                               ("gauss-seidel", False), ("jacobi-simultaneous", False),
                                               ("jacobi", "past-outputs"), ("gauss-seidel", "past-outputs"),
                                               ("jacobi-simultaneous", "past-outputs")])
def test_compiled_loop_equals_the_python_loop_bit_for_bit(rig, name, extrapolate):
    record = ["body.body.a", "car.hub.z", "tire.tire.F", "car.travel"]
    slow = simulate(rig, algorithm=algorithms.make(name, 1e-3, extrapolate), record=record, fast=False,
                    stop_time=1.0)
    fast = simulate(rig, algorithm=algorithms.make(name, 1e-3, extrapolate), record=record, fast=True,
                    stop_time=1.0)
    assert np.array_equal(slow.values, fast.values)


@pytest.mark.parametrize("name", ["jacobi", "jacobi-simultaneous", "gauss-seidel"])
@pytest.mark.parametrize("extrapolation", ["none", "output-derivatives", "past-outputs"])
def test_the_compiled_loop_takes_every_fixed_step_algorithm_and_extrapolation(rig, name, extrapolation):
    # the bit-for-bit tests compare the compiled loop with the Python loop: they say something
    # only if the compiled loop ran, which it does for what it can record
    from cosim.simulation.fastloop import record

    ex = Execution.create(rig)
    try:
        algorithm = algorithms.make(name, 1e-3, extrapolation)
        algorithm.prepare(ex)
        compiled = record.compile_algorithm(ex, algorithm, [0], {})
        assert compiled is not None and len(compiled.period) == 1
    finally:
        ex.free()


@pytest.mark.parametrize("name, extrapolate", [("gauss-seidel", True), ("gauss-seidel", False), ("jacobi", True),
                                               ("gauss-seidel", "past-outputs")])
def test_compiled_loop_equals_the_python_loop_bit_for_bit_in_multirate(rig, name, extrapolate):
    # values written to a slave that does not step this time wait in the compiled loop until
    # it steps or is read; the Python loop sets them at once
    system = load_system(QUARTER_CAR)
    system.components["body"].step_multiple = 2
    system.components["car"].step_multiple = 3
    multirate = resolve(build(system))
    record = ["body.body.a", "car.hub.z", "tire.tire.F", "car.travel"]
    slow, fast = (simulate(multirate, algorithm=algorithms.make(name, 1e-3, extrapolate), record=record,
                           fast=fast, stop_time=0.5) for fast in (False, True))
    assert np.abs(slow["tire.tire.F"].diff()).max() > 0  # the road moves the tire
    assert np.array_equal(slow.values, fast.values)


def test_step_multiples_of_a_long_common_period_run_in_the_python_loop(rig):
    # the compiled loop repeats one program per period of the step multiples; 7 and 11 repeat
    # only every 77 steps, more than it compiles (program.MAX_PERIOD), so the Python loop runs
    from cosim.simulation.fastloop import program, run_fixed_step

    system = load_system(QUARTER_CAR)
    system.components["body"].step_multiple = 7
    system.components["car"].step_multiple = 11
    multirate = resolve(build(system))
    assert 7 * 11 > program.MAX_PERIOD
    ex = Execution.create(multirate)
    try:
        gs = algorithms.make("gauss-seidel", 1e-3, True)
        gs.prepare(ex)
        assert run_fixed_step(ex, gs, 10, 1, 0.0, [], np.empty((11, 0), order="F")) is None
    finally:
        ex.free()
    record = ["body.body.a", "tire.tire.F"]
    slow, fast = (simulate(multirate, record=record, fast=fast, stop_time=0.2) for fast in (False, True))
    assert np.abs(slow["tire.tire.F"].diff()).max() > 0
    assert np.array_equal(slow.values, fast.values)


def test_same_ssp_in_ecos_and_here_agrees_to_1e9(rig, tmp_path):
    ecospy = require_ecospy()
    from cosim.systems.ssp import write_ssp

    ssp = write_ssp(rig.system, tmp_path / "qc.ssp")
    ours = simulate(load_system(ssp), algorithm=algorithms.make("jacobi-simultaneous", 1e-3, False),
                    record=["body.mount.z", "car.hub.z"])
    theirs = {"body.mount.z": [], "car.hub.z": []}
    with ecospy.EcosSimulation(ssp_path=str(ssp), step_size=1e-3) as sim:
        sim.init(parameter_set="initialValues")
        for _ in range(5000):
            sim.step(1)
            for key in theirs:
                comp, var = key.split(".", 1)
                theirs[key].append(sim.get_real(f"{comp}::{var}"))
    for key, values in theirs.items():
        values = np.array(values)
        assert np.max(np.abs(ours[key].values[1:] - values)) <= 1e-9 * np.max(np.abs(values)), key


def test_multirate_slow_body_stays_close_and_differs_from_single_rate(rig, reference):
    ts, acc = reference
    system = load_system(QUARTER_CAR)
    system.components["body"].step_multiple = 2
    slow_body = resolve(build(system))
    df = simulate(slow_body, algorithm=algorithms.make("jacobi", 1e-3, True), record=["body.body.a"],
                  output_interval=0.01)
    base = simulate(rig, algorithm=algorithms.make("jacobi", 1e-3, True), record=["body.body.a"],
                    output_interval=0.01)
    assert not np.array_equal(df.values, base.values)
    assert abs(rms(df["body.body.a"]) / rms(acc) - 1) < 2e-2  # a 2 ms body step on a 1 ms rig


def test_adaptive_step_meets_its_tolerance_and_rolls_back(rig, reference):
    ts, acc = reference
    alg = algorithms.Adaptive(1e-3, extrapolate=True, tolerance=1e-4)
    df = simulate(rig, algorithm=alg, record=["body.body.a"], output_interval=0.01, stop_time=2.0)
    n = len(df)
    assert abs(rms(df["body.body.a"]) / rms(acc[:n]) - 1) < 2e-3
    assert alg.accepted > 0 and alg.rejected > 0  # the 20 Hz end of the sweep forces smaller steps


def test_adaptive_refuses_fmus_without_fmu_state(rig, tmp_path):
    system = load_system(QUARTER_CAR)
    src = rig.fmus["tire"]
    dst = tmp_path / "Tire.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'canGetAndSetFMUstate="true"', b'canGetAndSetFMUstate="false"')
            zout.writestr(item, data)
    system.components["tire"].model, system.components["tire"].fmu = None, str(dst)
    with pytest.raises(CosimError, match=r"adaptive stepping rolls back through fmi2GetFMUstate/fmi2SetFMUstate, "
                                         r"which tire cannot do"):
        simulate(resolve(build(system)), algorithm="adaptive", stop_time=0.1)


def test_algebraic_loop_is_reported_with_its_cycle(tmp_path):
    from cosim import Model, export

    m = Model("Gain", "y = 2 u, direct feedthrough")
    u = m.input("u", unit="m", description="input")
    m.output("y", 2 * u, unit="m", description="output")
    gain = export(m, tmp_path).path
    path = write_toml(System.of({"a": str(gain), "b": str(gain)}, [("a.y", "b.u"), ("b.y", "a.u")], stop_time=1.0),
                      tmp_path / "loop.toml")
    with pytest.raises(AlgebraicLoopError, match=r"algebraic loop through direct feedthrough: "
                                                 r"(a\.u -> b\.u -> a\.u|b\.u -> a\.u -> b\.u)"):
        Execution.create(resolve(build(load_system(path))))


def test_rig_starts_at_rest_and_an_inconsistent_corner_is_named(rig):
    system = load_system(QUARTER_CAR)
    system.components["road"].parameters["profile"] = "flat"
    ex = Execution.create(resolve(build(system)))
    assert ex.check_at_rest(tol=1e-9) == []
    ex.free()
    system.components["car"].parameters["m_b"] = 450.0  # body is 400 kg: the preload is 50 kg g too high
    ex = Execution.create(resolve(build(system)))
    moving = ex.check_at_rest(tol=1e-9)
    ex.free()
    assert {c for c, _, _ in moving} == {"body", "car"}
    assert any(der == "der(mount.v)" and value == pytest.approx(50 * G / 400, rel=1e-9)
               for c, der, value in moving)


def test_results_round_trip_through_parquet_and_csv(rig, tmp_path):
    import pandas as pd

    df = simulate(rig, record=["body.body.a", "car.travel"], stop_time=0.5, output_interval=0.01)
    assert list(df.columns) == ["time", "body.body.a", "car.travel"]
    assert df["time"].iloc[-1] == 0.5 and len(df) == 51
    for suffix in (".parquet", ".csv"):
        back = pd.read_parquet(write_results(df, tmp_path / f"r{suffix}")) if suffix == ".parquet" else \
            pd.read_csv(write_results(df, tmp_path / f"r{suffix}"))
        assert np.allclose(back.values, df.values, rtol=1e-15 if suffix == ".parquet" else 1e-12)


def test_equilibrium_check_names_the_component_that_does_not_start_at_rest():
    from cosim.errors import NotAtRestError
    from cosim.simulation.equilibrium import check_at_rest

    system = load_system(QUARTER_CAR)  # a swept-sine road: only flat roads are at rest
    check_at_rest(system, tol=1e-9)
    system.components["tire"].parameters["F_static"] = 4000.0  # the corner weighs 4315 N
    with pytest.raises(NotAtRestError, match=r"quarter_car.toml: the system does not start at rest on a flat "
                                             r"road \(car: der\(hub.v\) = -7.87"):
        check_at_rest(system, tol=1e-9)


def test_compiled_loop_records_integer_and_boolean_outputs_like_the_python_loop(rig):
    record = ["tire.contact", "tire.tire.F"]  # contact is Boolean
    slow = simulate(rig, record=record, fast=False, stop_time=0.5)
    fast = simulate(rig, record=record, fast=True, stop_time=0.5)
    assert np.array_equal(slow.values, fast.values)
    assert set(np.unique(fast["tire.contact"])) == {1.0}


@pytest.mark.parametrize("name, extrapolate", [("gauss-seidel", True), ("jacobi", True), ("gauss-seidel", False),
                                               ("jacobi-simultaneous", True), ("gauss-seidel", "past-outputs"),
                                               ("jacobi", "past-outputs")])
def test_compiled_loop_equals_the_python_loop_on_a_full_vehicle(name, extrapolate):
    # 10 FMUs with feedthrough between body and corners: the plans the algorithms build
    # (step order, refreshed and end-of-step inputs) reach every branch of the compiled loop
    from fmus.vehicles import layout
    from orchestrator.systems import vehicle_system

    system = vehicle_system(layout.full_vehicle("QuarterCar"), road={"iso.class": 4, "speed": 20.0}, stop_time=0.2)
    resolved = resolve(build(system))
    # every output of every component, the evaluation's (a sink fed by all corners) included
    slow = simulate(resolved, algorithm=algorithms.make(name, 1e-3, extrapolate), fast=False)
    fast = simulate(resolved, algorithm=algorithms.make(name, 1e-3, extrapolate), fast=True)
    assert np.abs(slow["body.heave.a"]).max() > 1e-3  # the road moves the body
    assert any(c.startswith("eval.") for c in slow.columns)
    assert slow.shape == fast.shape and np.array_equal(slow.values, fast.values, equal_nan=True)


def test_gauss_seidel_steps_every_slave_after_those_that_feed_it_outside_a_cycle():
    from fmus.vehicles import layout
    from orchestrator.systems import vehicle_system

    resolved = resolve(build(vehicle_system(layout.full_vehicle("QuarterCar"), stop_time=0.01)))
    ex = Execution.create(resolved)
    try:
        order = [s.name for s in algorithms.step_order(ex)]
        feeds = {(l.src.name, l.dst.name) for l in ex.links if l.src is not l.dst}
        reach = {(a, b) for a, b in feeds}
        while True:  # transitive closure: who reaches whom
            more = {(a, d) for a, b in reach for c, d in reach if b == c} - reach
            if not more:
                break
            reach |= more
        for a, b in feeds:
            if (b, a) not in reach:  # a feeds b and b does not feed back: a steps first
                assert order.index(a) < order.index(b), (a, b, order)
        # the evaluation, fed by the whole vehicle and feeding nothing, steps last: every
        # input it takes is at t + h (a depth-first order had put it among the corners)
        assert order[-1] == "eval" and order[0] == "road" and sorted(order) == sorted(ex.slaves)
    finally:
        ex.free()


@pytest.mark.parametrize("name, extrapolate", [("gauss-seidel", True), ("gauss-seidel", False), ("jacobi", True)])
def test_the_compiled_program_moves_no_more_than_the_python_loop_and_steps_in_its_order(name, extrapolate):
    # the compiled loop's program is recorded from the algorithm's own code (fastloop/record.py)
    # and optimized (fastloop/program.py): every call it makes is one the Python loop makes too, so
    # per step it moves at most as many values each way and steps every slave once, in the
    # algorithm's order
    from cosim.simulation import fastloop
    from cosim.simulation.fastloop import program, record
    from fmus.vehicles import layout
    from orchestrator.systems import vehicle_system

    resolved = resolve(build(vehicle_system(layout.full_vehicle("QuarterCar"), road={"iso.class": 4}, stop_time=0.01)))
    ex = Execution.create(resolved)
    try:
        algorithm = algorithms.make(name, 1e-3, extrapolate)
        algorithm.prepare(ex)
        slaves = list(ex.slaves.values())
        compiled = record.compile_algorithm(ex, algorithm, [], {})
        assert len(compiled.period) == 1  # every slave steps every base step: one program repeats

        calls = {}  # what one step of the Python loop calls, by FMI function: values moved

        def counting(slave, method):
            call = getattr(slave.fmu, method)

            def counted(*args):
                calls.setdefault(method, []).append((slave.name, len(args[0]) if method != "step" else 1))
                return call(*args)
            return counted

        for slave in slaves:
            for method in ("get_float64", "set_float64", "get_output_derivatives", "set_input_derivatives", "step"):
                setattr(slave.fmu, method, counting(slave, method))
        algorithm.exchange(ex, 0, 0.0)
        algorithm.step(ex, 0, 0.0)
        python = {m: sum(n for _, n in c) for m, c in calls.items()}

        ops = compiled.period[0].ops
        moved = {kind: sum(len(o.vrs) for o in ops if o.kind == kind) for kind in program.CALLS}
        assert moved[program.GET] <= python["get_float64"] and moved[program.SET] <= python["set_float64"]
        assert moved[program.GET_RATES] <= python.get("get_output_derivatives", 0)
        assert moved[program.SET_RATES] <= python.get("set_input_derivatives", 0)
        # and in fewer calls: the Python loop makes one per value
        assert sum(1 for o in ops if o.kind in program.CALLS) < sum(len(c) for m, c in calls.items() if m != "step")
        steps = [slaves[o.slave].name for o in ops if o.kind == program.STEP]
        assert steps == [s for s, _ in calls["step"]]
        assert steps == ([s.name for s in algorithm.order] if name == "gauss-seidel" else list(ex.slaves))
        # the FMU reads and writes a call's values in place, side by side in the values array: the
        # slots are renumbered (0, the constant 0.0, kept) so that copies into or out of a scratch
        # row are needed for at most one value in ten the calls move
        number = fastloop._slot_layout(compiled)
        assert number[0] == 0 and sorted(number) == list(range(compiled.n_slots))
        table, _, parts, _, _ = fastloop._flatten(compiled)
        kinds = [table[i].kind for i in range(parts[-1][0], parts[-1][2])]
        added = kinds.count(program.COPY) - sum(1 for o in ops if o.kind == program.COPY)
        assert 0 <= added <= 0.1 * sum(moved.values())
    finally:
        ex.free()


def test_the_compiled_program_reads_an_output_without_declared_dependencies_again_after_any_set():
    # FMI: an output whose dependencies the model description leaves out may depend on every
    # input, so the compiled loop may not keep a value read before an input of its slave was set.
    # The events of a Jacobi exchange between a and b (a.y -> b.u, b.y -> a.u), then the steps
    from types import SimpleNamespace

    from cosim.simulation.fastloop import compiler as events
    from cosim.simulation.fastloop import program

    a = SimpleNamespace(may_depend={"y": set()}, inputs={"u"})
    b = SimpleNamespace(may_depend={"y": {"u"}}, inputs={"u"})

    def ops_of_one_step():
        compiler = events.Compiler([a, b], {}, [], 1)
        compiler.begin(0)
        compiler.set(1, 0, "u", compiler.get(0, 1, "y"))
        compiler.set(0, 0, "u", compiler.get(1, 1, "y"))
        compiler.sample()
        compiler.step(0, 1e-3)
        compiler.step(1, 1e-3)
        return compiler.ops

    def gets_of_b_after_its_set(may_depend):
        b.may_depend = {"y": may_depend}
        ops = ops_of_one_step()
        sets = [i for i, o in enumerate(ops) if o.kind == program.SET and o.slave == 1]
        return [i for i, o in enumerate(ops) if o.kind == program.GET and o.slave == 1 and i > sets[0]]

    assert gets_of_b_after_its_set({"u"})  # declared: b.y depends on b.u and is read after it is set
    assert not gets_of_b_after_its_set(set())  # declared independent: read once, before
    b.may_depend = {}  # undeclared: the compiler takes every input, as the model description means
    ops = ops_of_one_step()
    first_set = next(i for i, o in enumerate(ops) if o.kind == program.SET and o.slave == 1)
    assert any(o.kind == program.GET and o.slave == 1 for o in ops[first_set:])


def test_extrapolation_from_the_system_file_the_ssp_archive_and_the_default(rig, tmp_path):
    # [experiment] extrapolation in the TOML file runs the algorithm of that name, survives an SSP
    # archive, and when unset picks output derivatives if every source FMU gives them, else past outputs
    from cosim.systems.ssp import write_ssp
    from cosim.systems.toml_file import read_toml

    text = QUARTER_CAR.read_text().replace('algorithm = "gauss-seidel"',
                                           'algorithm = "jacobi"\nextrapolation = "past-outputs"')
    path = tmp_path / "past.toml"
    path.write_text(text)
    system = read_toml(path)
    system.base_dir = QUARTER_CAR.parent
    assert system.experiment.extrapolation == "past-outputs"
    record = ["body.body.a"]
    from_file = simulate(resolve(build(system)), record=record, stop_time=0.5)
    named = simulate(rig, algorithm=algorithms.make("jacobi", 1e-3, "past-outputs"), record=record, stop_time=0.5)
    derivatives = simulate(rig, algorithm=algorithms.make("jacobi", 1e-3, True), record=record, stop_time=0.5)
    assert np.array_equal(from_file.values, named.values) and not np.array_equal(named.values, derivatives.values)
    assert load_system(write_ssp(system, tmp_path / "past.ssp")).experiment.extrapolation == "past-outputs"

    path.write_text(text.replace('"past-outputs"', '"second-order"'))
    with pytest.raises(CosimError, match=r"past.toml.*unknown extrapolation 'second-order'.*past-outputs"):
        resolve(build(read_toml(path)))

    ex = Execution.create(rig)
    try:
        assert isinstance(algorithms.default_extrapolation(ex), algorithms.OutputDerivatives)
        ex.slaves["road"].output_derivatives = False  # as a third-party road FMU might
        assert isinstance(algorithms.default_extrapolation(ex), algorithms.PastOutputs)
        default = algorithms.make("gauss-seidel", 1e-3, None)
        default.prepare(ex)
        assert isinstance(default.extrapolation, algorithms.PastOutputs)
    finally:
        ex.free()
