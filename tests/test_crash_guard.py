"""A segfault in an FMU's call during a run is one line naming the component, the call and the
time; the rows before it are kept, and the process goes on: on the compiled loop and on the
Python loop (the adaptive algorithm, a Model Exchange FMU's integrator, FMI 3.0), in `cosim run`
and in a sweep point. Each crash runs in a child process, so a guard that failed would end that
child, not the test session."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from ctypes import c_int
from functools import partial
from pathlib import Path

import fmpy
import me_fmus
import numpy as np
import pandas as pd
import pytest
from fault_fmu import CRASHING_CLOCK, build, build_fmi3, system_file

ROOT = Path(__file__).resolve().parents[1]
LINE = ("cosim: component 'f': fmi2DoStep from t = 0.05 s crashed with signal 11 (SIGSEGV) "
        "(the run stopped at t = 0.05 s; results kept up to t = 0.05 s)")


@pytest.fixture(scope="module")
def faulty(tmp_path_factory):
    folder = tmp_path_factory.mktemp("faulty")
    return system_file(folder, build(folder), stop_time=0.1, step_size=0.01)


@pytest.fixture(scope="module")
def crashing(tmp_path_factory, faulty):
    """The FMUs that segfault after crash_at: FMI 2.0 and 3.0 Co-Simulation (a step), FMI 2.0 and
    3.0 Model Exchange (the derivatives, in the engine's integrator)."""
    folder = tmp_path_factory.mktemp("crashing")
    return {"cs2": faulty.parent / "Faulty.fmu", "cs3": build_fmi3(folder),
            "me2": me_fmus.build(folder, CRASHING_CLOCK, 2), "me3": me_fmus.build(folder, CRASHING_CLOCK, 3)}


def python(code: str, *args, cwd=ROOT, timeout=600):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code), *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, env=env, timeout=timeout)


def test_cosim_run_names_the_component_and_time_and_keeps_the_rows_before(faulty, tmp_path):
    res = python("import sys; from orchestrator.cli import main; sys.exit(main(sys.argv[1:]))",
                 "run", faulty, "-p", "f.crash_at=0.05", "-o", tmp_path / "r.csv")
    assert res.returncode == 2, res.stderr
    # besides the progress lines a slow machine prints ("faulty to 0.1 s: 40/100 % ...")
    assert [line for line in res.stderr.splitlines() if not line.startswith("faulty to ")] == [LINE]
    rows = pd.read_csv(tmp_path / "r.csv")  # y is the time: the steps that finished, 0 .. 0.05 s
    assert np.allclose(rows["time"], 0.01 * np.arange(6), rtol=0, atol=1e-12)
    assert np.array_equal(rows["f.y"], rows["time"])


@pytest.mark.parametrize("algorithm", [None, "adaptive"])  # the compiled loop, the Python loop
def test_after_a_crash_the_same_fmu_runs_again_in_the_same_process_from_a_fresh_library(faulty, algorithm, tmp_path):
    """The crashed instance is abandoned (never called, not even freed) and the next instance of
    the archive loads a new copy of the library: the second run is the FMU's full result."""
    if algorithm:
        faulty = system_file(tmp_path, faulty.parent / "Faulty.fmu", algorithm=algorithm)
    res = python("""
        import sys
        from cosim.errors import SimulationStopped
        from orchestrator import run
        try:
            run.run(sys.argv[1], overrides={"f.crash_at": 0.05}, progress=False)
        except SimulationStopped as exc:
            print(len(exc.results), exc.time)
        frame = run.run(sys.argv[1], progress=False).frame
        print(len(frame), round(frame["f.y"].iloc[-1], 12))
    """, faulty)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["6", "0.05", "11", "0.1"]


@pytest.mark.parametrize("algorithm", [None, "adaptive"])
def test_a_fault_outside_the_loop_still_ends_the_process_as_before(faulty, algorithm, tmp_path):
    """The guard only takes faults raised while a loop or a guarded call runs: after a run, a
    segfault goes to Python's faulthandler (installed before the guard) and ends the process with SIGSEGV."""
    if algorithm:
        faulty = system_file(tmp_path, faulty.parent / "Faulty.fmu", algorithm=algorithm)
    res = python("""
        import ctypes, faulthandler, sys
        faulthandler.enable()
        from orchestrator import run
        run.run(sys.argv[1], progress=False)
        print("ran", flush=True)
        ctypes.string_at(0)
    """, faulty)
    assert res.returncode == -11, (res.returncode, res.stderr)
    assert res.stdout.strip() == "ran" and "Fatal Python error: Segmentation fault" in res.stderr


def test_cosim_sweep_records_the_crashed_point_and_the_others_complete(faulty, tmp_path):
    (tmp_path / "s.toml").write_text('[sweep]\nmode = "list"\n[parameters]\n"f.crash_at" = [1e9, 0.05, 2e9]\n')
    res = python("import sys; from orchestrator.cli import main; sys.exit(main(sys.argv[1:]))",
                 "sweep", faulty, tmp_path / "s.toml", "-o", tmp_path / "out", "--workers", "1")
    assert res.returncode == 3, res.stderr  # the sweep ran; some points failed
    table = pd.read_csv(tmp_path / "out" / "criteria.csv")
    assert list(table["status"]) == ["ok", "failed", "ok"]
    assert table["error"][1] == LINE.replace("cosim: ", "SimulationStopped: ")
    assert table["worker"].nunique() == 1  # one worker ran all three: the crash did not end it
    assert np.allclose(table["f.y.peak"][[0, 2]], 0.1, rtol=0, atol=1e-12)


# (FMU, algorithm, the call that crashes, its output): adaptive runs on the Python loop; a Model
# Exchange FMU's integrator is Python on either loop (the compiled loop calls it back for a step)
PYTHON_PATHS = [("cs2", "adaptive", "fmi2DoStep", "y"), ("cs3", "adaptive", "fmi3DoStep", "y"),
                ("me2", "jacobi", "fmi2GetDerivatives", "x"), ("me2", "adaptive", "fmi2GetDerivatives", "x"),
                ("me3", "jacobi", "fmi3GetContinuousStateDerivatives", "x"),
                ("me3", "adaptive", "fmi3GetContinuousStateDerivatives", "x")]


@pytest.mark.parametrize("kind, algorithm, call, output", PYTHON_PATHS)
def test_a_crash_on_the_python_path_is_the_compiled_loops_one_line(crashing, kind, algorithm, call, output, tmp_path):
    system = system_file(tmp_path, crashing[kind], algorithm=algorithm)
    res = python("import sys; from orchestrator.cli import main; sys.exit(main(sys.argv[1:]))",
                 "run", system, "-p", "f.crash_at=0.05", "-o", tmp_path / "r.csv")
    assert res.returncode == 2, res.stderr
    where = "from" if call.endswith("DoStep") else "at"
    line = (f"cosim: component 'f': {call} {where} t = 0.05 s crashed with signal 11 (SIGSEGV) "
            "(the run stopped at t = 0.05 s; results kept up to t = 0.05 s)")
    assert [line for line in res.stderr.splitlines() if not line.startswith("faulty to ")] == [line]
    rows = pd.read_csv(tmp_path / "r.csv")  # the output is the time: 0 .. 0.05 s, integrated or not
    assert np.allclose(rows["time"], 0.01 * np.arange(6), rtol=0, atol=1e-12)
    assert np.allclose(rows[f"f.{output}"], rows["time"], rtol=0, atol=1e-9)


def test_a_sweep_point_crashing_on_the_python_loop_is_recorded_failed_and_the_others_complete(faulty, tmp_path):
    system = system_file(tmp_path, faulty.parent / "Faulty.fmu", algorithm="adaptive")
    (tmp_path / "s.toml").write_text('[sweep]\nmode = "list"\n[parameters]\n"f.crash_at" = [1e9, 0.05, 2e9]\n')
    res = python("import sys; from orchestrator.cli import main; sys.exit(main(sys.argv[1:]))",
                 "sweep", system, tmp_path / "s.toml", "-o", tmp_path / "out", "--workers", "1")
    assert res.returncode == 3, res.stderr
    table = pd.read_csv(tmp_path / "out" / "criteria.csv")
    assert list(table["status"]) == ["ok", "failed", "ok"]
    assert table["error"][1] == LINE.replace("cosim: ", "SimulationStopped: ")
    assert table["worker"].nunique() == 1
    assert np.allclose(table["f.y.peak"][[0, 2]], 0.1, rtol=0, atol=1e-12)


def test_every_fmi_function_of_an_instance_goes_through_the_guard(crashing):
    """Every function FMPy binds (so every call the engine makes through it, the integrator's too)
    is a guarded C wrapper of its signature, for both standards and both interfaces; none
    crashes here, so this runs in the test process."""
    from ctypes import c_void_p, cast

    from cosim.simulation import guard, native, workspace
    from cosim.simulation.instance import open_instance
    from cosim.simulation.model_exchange import open_model_exchange

    lib = native.load(workspace.default())

    def address(fn):
        return cast(fn, c_void_p).value

    assert all(guard.signature(argtypes, restype) for _, argtypes, restype in guard._declared())
    for kind, path in crashing.items():
        md = fmpy.read_model_description(str(path))
        inst = (open_model_exchange if kind.startswith("me") else open_instance)(kind, path, md)
        try:
            functions = inst.fmu._functions
            assert len(functions) >= 30 and inst.fmu._cosim_guarded == len(functions), kind
            for name, f in functions.items():
                code, real = guard.signature(f.argtypes, f.restype), address(getattr(inst.fmu.dll, name))
                if name in guard.HOT and not isinstance(f, partial):  # a trampoline, the FMU's function in its slot
                    slots = (c_void_p * guard.SLOTS).in_dll(lib, f"cosim_slots_{code}")
                    k = next(k for k in range(guard.SLOTS) if address(getattr(lib, f"cosim_slot_{code}_{k}")) == address(f))
                    assert slots[k] == real, (kind, name)
                else:  # the wrapper of its signature, called with the FMU's function (a per-step
                    # call too once the slots are taken: the libraries loaded before, in a test session)
                    assert address(f.func) == address(getattr(lib, f"cosim_guarded_{code}"))
                    assert f.args[0].value == real, (kind, name)
        finally:
            inst.free()


def _instances(fmu, folders):
    """An instance of ``fmu`` from each folder it is unpacked into (a folder: a library loaded)."""
    from cosim.simulation.instance import open_instance

    md = fmpy.read_model_description(str(fmu))
    for folder in folders:
        if not folder.exists():
            fmpy.extract(str(fmu), str(folder))
    return [open_instance(f"f{k}", fmu, md, unzip_dir=folder) for k, folder in enumerate(folders)]


def _trampolined(inst, name):
    return not isinstance(inst.fmu._functions[name], partial)


def test_with_every_slot_taken_the_per_step_calls_are_guarded_and_give_the_unguarded_results(faulty, tmp_path):
    """More FMI 2.0 libraries in use than there are trampoline slots: the calls past them go
    through the wrapper of their signature (guarded all the same) and every instance steps as
    without the guard; freed, the instances give their slots back, and the next one takes them."""
    from cosim.settings import Settings
    from cosim.simulation import guard, native, workspace
    from cosim.simulation.simulate import simulate
    from cosim.simulation.workspace import Workspace

    lib, fmu = native.load(workspace.default()), faulty.parent / "Faulty.fmu"
    argtypes, restype = next((a, r) for name, a, r in guard._declared() if name == "fmi2GetReal")
    code = guard.signature(argtypes, restype)  # fmi2GetReal's and fmi2SetReal's: two slots a library
    free = guard.slots_free(lib, code)
    held = _instances(fmu, [tmp_path / f"u{k}" for k in range(free // 2 + 1)])
    try:
        assert guard.slots_free(lib, code) == 0
        assert _trampolined(held[0], "fmi2GetReal") and not _trampolined(held[-1], "fmi2GetReal")
        for inst in held:  # y is the time: 5 steps of 0.01 s, then back to the state after the third
            inst.exit_initialization_mode()
            for n in range(5):
                inst.do_step(0.01 * n, 0.01)
                if n == 2:
                    state = inst.get_state()
            inst.set_state(state)
            inst.free_state(state)
            assert inst.get_float64([0]) == [pytest.approx(0.03, rel=0, abs=1e-12)]
        system = system_file(tmp_path, fmu, algorithm="adaptive")  # the Python loop, FMU state included
        bare = Workspace(Settings.from_environment().but(cc="no-such-cc", cache_dir=tmp_path / "cache"))
        try:
            assert simulate(system, progress=False).equals(simulate(system, progress=False, workspace=bare))
        finally:
            bare.close()
    finally:
        for inst in held:
            inst.free()
    assert guard.slots_free(lib, code) == free
    again = _instances(fmu, [tmp_path / f"u{len(held) - 1}"])[0]  # the wrapper of one that had none
    try:
        assert _trampolined(again, "fmi2GetReal") and guard.slots_free(lib, code) == free - 2
        again.exit_initialization_mode()
        again.do_step(0.0, 0.01)
        assert again.get_float64([0]) == [0.01]
    finally:
        again.free()


def test_two_instances_of_one_library_share_its_slots_until_both_are_freed(faulty, tmp_path):
    from ctypes import c_void_p, cast

    from cosim.simulation import guard, native, workspace

    lib, fmu = native.load(workspace.default()), faulty.parent / "Faulty.fmu"
    a, b = _instances(fmu, [tmp_path / "u", tmp_path / "u"])
    code = guard.signature(a.fmu._functions["fmi2DoStep"].argtypes, c_int)
    free = guard.slots_free(lib, code)
    try:
        assert _trampolined(a, "fmi2DoStep") and _trampolined(b, "fmi2DoStep")
        assert cast(a.fmu._functions["fmi2DoStep"], c_void_p).value == cast(b.fmu._functions["fmi2DoStep"], c_void_p).value
        for inst in (a, b):
            inst.exit_initialization_mode()
        a.free()
        assert guard.slots_free(lib, code) == free  # b still uses it
        b.do_step(0.0, 0.01)
        assert b.get_float64([0]) == [0.01]
    finally:
        b.free()
    assert guard.slots_free(lib, code) == free + 1


def test_without_a_compiler_the_python_loop_runs_unguarded_as_before(faulty, tmp_path):
    """A sweep worker may have no C compiler (and no library shipped): the engine runs, unguarded."""
    from cosim.settings import Settings
    from cosim.simulation.instance import open_instance
    from cosim.simulation.simulate import simulate
    from cosim.simulation.workspace import Workspace

    bare = Workspace(Settings.from_environment().but(cc="no-such-cc", cache_dir=tmp_path / "cache"))
    try:
        frame = simulate(faulty, algorithm="adaptive", workspace=bare)
        assert np.allclose(frame["f.y"], 0.01 * np.arange(11), rtol=0, atol=1e-12)
        path = faulty.parent / "Faulty.fmu"
        inst = open_instance("f", path, fmpy.read_model_description(str(path)), workspace=bare)
        assert not getattr(inst.fmu, "_cosim_guarded", 0)
        inst.free()
    finally:
        bare.close()


def test_a_crashed_instance_is_never_called_again_and_its_siblings_are_untouched(faulty):
    """What the guard does once it caught a crash (here reported by hand, no fault raised): every
    FMI call of that instance fails as the crash did, without calling the FMU (not even to free
    it); another instance of the same library (made from the same FMPy wrapper's functions) goes on."""
    from cosim.errors import FMUCallError
    from cosim.simulation.instance import open_instance

    path = faulty.parent / "Faulty.fmu"
    md = fmpy.read_model_description(str(path))
    a, b = open_instance("a", path, md), open_instance("b", path, md)
    for inst in (a, b):
        inst.exit_initialization_mode()
    a.do_step(0.0, 0.01)
    a.crashed("fmi2DoStep", 11, 0.01)
    line = "component 'a': fmi2DoStep from t = 0.01 s crashed with signal 11 (SIGSEGV)"
    for call in (lambda: a.get_float64([0]), lambda: a.do_step(0.01, 0.01), lambda: a.set("crash_at", 1.0)):
        with pytest.raises(FMUCallError) as info:
            call()
        assert str(info.value) == line
    a.free()
    assert a.state == "freed"
    b.do_step(0.0, 0.01)
    assert b.get_float64([0]) == [0.01]
    b.free()


def test_a_fault_in_python_called_back_from_the_compiled_loop_is_not_taken_for_the_fmus(crashing, tmp_path):
    """The compiled loop steps a Model Exchange FMU through a callback into Python (CVODE over its
    calls): the loop's guard is lifted there, so a segfault in that Python code (here made on
    purpose in the integrator's step, the FMU itself sound) goes to faulthandler and ends the
    process, instead of being reported as a crash of the FMU with the interpreter jumped out of."""
    system = system_file(tmp_path, crashing["me2"], algorithm="jacobi")
    res = python("""
        import ctypes, faulthandler, sys
        faulthandler.enable()
        from cosim.simulation import model_exchange
        advance = model_exchange.MEIntegrator.advance
        def faulting(self, t, h):
            if t >= 0.05:
                ctypes.string_at(0)
            return advance(self, t, h)
        model_exchange.MEIntegrator.advance = faulting
        from cosim.simulation.simulate import simulate
        simulate(sys.argv[1])
    """, system)
    assert res.returncode == -11, (res.returncode, res.stderr)
    assert "Fatal Python error: Segmentation fault" in res.stderr and "faulting" in res.stderr


def test_the_built_native_library_is_found_without_the_compiler_and_not_for_another_machine(monkeypatch):
    """The library of the guard and the loop is found by what it is built from and for: a process
    where it is built loads it with no C compiler at hand (none is asked), and one on another
    machine needs its own build (here: no compiler, so the error naming it)."""
    import platform

    from cosim.errors import ExportError
    from cosim.simulation import native, workspace
    from cosim.simulation.workspace import Workspace

    built = native.library_path(workspace.default())
    no_compiler = Workspace(workspace.default().settings.but(cc="no-such-cc"))
    try:
        assert native.library_path(no_compiler) == built and built.exists()
        monkeypatch.setattr(platform, "machine", lambda: "riscv128")
        with pytest.raises(ExportError, match="no C compiler 'no-such-cc' on PATH"):
            native.library_path(no_compiler)
    finally:
        no_compiler.close()


def test_an_fmpy_without_function_tables_runs_unguarded_and_says_so_once(caplog):
    """FMPy before 0.3.26 calls the FMU's functions without a table the guard can point elsewhere:
    nothing is guarded, and the log says so once, not per instance."""
    import logging
    import types

    from cosim.simulation import guard, native, workspace

    lib = native.load(workspace.default())
    with caplog.at_level(logging.INFO, logger="cosim.guard"):
        assert [guard.protect(types.SimpleNamespace(dll=None), lib) for _ in range(3)] == [0, 0, 0]
    said = [r.getMessage() for r in caplog.records if r.name == "cosim.guard"]
    assert len(said) == 1 and said[0].startswith("FMI calls outside the compiled loop are not guarded")


def test_a_fault_in_python_handling_an_fmus_log_message_is_not_taken_for_the_fmus(core_fmus):
    """The FMU's log callback is Python running inside a guarded FMU call (here fmi2SetReal
    refusing a value out of range, which the runtime logs): the guard is lifted there, so a
    segfault in that Python (made on purpose in the engine's recording of the message) goes to
    faulthandler and ends the process. Jumped out of instead, the callback would keep the
    interpreter's lock for good, and the process hung."""
    path = core_fmus["Tire"]
    md = fmpy.read_model_description(str(path))
    var = next(v for v in md.modelVariables if v.causality == "parameter" and v.max is not None)
    res = python("""
        import ctypes, faulthandler, sys
        import fmpy
        faulthandler.enable()
        from cosim.simulation import instance_base
        from cosim.simulation.instance import open_instance
        name = instance_base.status_name
        def faulting(status):  # the name of the message's status, while recording it
            if status >= 3:
                ctypes.string_at(0)
            return name(status)
        instance_base.status_name = faulting
        inst = open_instance("t", sys.argv[1], fmpy.read_model_description(sys.argv[1]))
        try:
            inst.set(sys.argv[2], 2 * float(sys.argv[3]) + 1)
        except Exception as exc:
            print("caught", exc)
    """, path, var.name, var.max, timeout=60)
    assert res.returncode == -11, (res.returncode, res.stdout, res.stderr)
    assert "Fatal Python error: Segmentation fault" in res.stderr and "faulting" in res.stderr
