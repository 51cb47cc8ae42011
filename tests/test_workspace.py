"""What runs keep is one object, passed where it is needed: a Workspace's unpacked FMUs, loaded
libraries and compiled programs are its own (on disk in its own cache folder), closing it removes
its temporary folders, and the environment is read in one place (cosim.settings)."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim.errors import ExportError
from cosim.settings import Settings
from cosim.simulation import fastloop, unpacked, workspace
from cosim.simulation.simulate import simulate
from cosim.simulation.workspace import PROGRAMS, UNPACKED, Workspace
from cosim.systems import build, load_system, resolve

ROOT = Path(__file__).resolve().parents[1]
PROBES = ["body.body.a", "tire.tire.F"]


@pytest.fixture(scope="module")
def quarter_car(fmu_dir):
    return resolve(build(load_system(ROOT / "systems" / "quarter_car.toml"), fmu_dir))


def test_settings_are_read_from_the_environment_in_one_place(tmp_path):
    given = Settings.from_environment({"CC": "gcc-12", "COSIM_CACHE": str(tmp_path / "c"),
                                       "COSIM_FMU_DIR": str(tmp_path / "f"), "COSIM_SANITIZE": "1",
                                       "COSIM_SSP_MAX_BYTES": "4096"})
    assert given == Settings("gcc-12", tmp_path / "c", tmp_path / "f", True, 4096)
    default = Settings.from_environment({})
    assert default.cc == "cc" and default.cache_dir == Path.home() / ".cache" / "cosim"
    assert default.fmu_dir == default.cache_dir / "fmus" and not default.sanitize and default.ssp_max_bytes is None
    assert not Settings.from_environment({"COSIM_SANITIZE": "0"}).sanitize


def test_a_run_in_its_own_workspace_keeps_its_state_there(quarter_car, tmp_path):
    shared = workspace.default()
    reference = simulate(quarter_car, stop_time=0.05, record=PROBES)
    idle_before = {id(w) for w in shared.wrappers.idle()}
    programs_before = len(shared.programs)

    cache = tmp_path / "cache"
    own = Workspace(shared.settings.but(cache_dir=cache), prebuilt={fastloop.LIBRARY: fastloop.library_path(shared)})
    mine = simulate(quarter_car, stop_time=0.05, record=PROBES, workspace=own)
    assert mine.equals(reference)  # bit for bit
    folders = own.unpacked.folders()
    # one folder per archive, in its own cache folder, named by the archive's content
    assert sorted(folders) == sorted(str(cache / UNPACKED / unpacked.digest(p)) for p in set(quarter_car.fmus.values()))
    assert len(own.wrappers.idle()) == len(quarter_car.fmus)  # every freed instance left its wrapper here
    assert len(own.programs) == 1 and fastloop.LIBRARY in own.libraries
    assert len(list((cache / PROGRAMS).glob("*.pickle"))) == 1
    # nothing of it went to the process's own workspace
    assert {id(w) for w in shared.wrappers.idle()} == idle_before and len(shared.programs) == programs_before
    assert not set(folders) & set(shared.unpacked.folders())
    own.close()
    # the shared folders stay, whole, for the next process
    assert all(unpacked.intact(Path(f)) for f in folders) and not own.wrappers.idle()


def test_without_a_cache_folder_to_write_a_workspace_unpacks_into_temporary_folders_and_removes_them(
        quarter_car, tmp_path):
    reference = simulate(quarter_car, stop_time=0.05, record=PROBES)
    blocked = tmp_path / "a-file"
    blocked.write_text("not a folder\n")  # as a read-only or full disk: nothing can be made under it
    own = Workspace(workspace.default().settings.but(cache_dir=blocked),
                    prebuilt={fastloop.LIBRARY: fastloop.library_path(workspace.default())})
    assert simulate(quarter_car, stop_time=0.05, record=PROBES, workspace=own).equals(reference)
    folders = own.unpacked.folders()
    assert len(folders) == len(set(quarter_car.fmus.values())) and all(Path(f).is_dir() for f in folders)
    own.close()
    assert not any(Path(f).exists() for f in folders)


def test_a_workspace_without_a_compiler_runs_the_compiled_loop_it_is_given(quarter_car, tmp_path):
    """As a sweep worker does: no C compiler, the client's compiled loop handed over."""
    reference = simulate(quarter_car, stop_time=0.05, record=PROBES)
    no_compiler = Settings.from_environment().but(cc="no-such-cc", cache_dir=tmp_path / "cache")
    with pytest.raises(ExportError, match="no C compiler 'no-such-cc' on PATH"):
        simulate(quarter_car, stop_time=0.05, record=PROBES, workspace=Workspace(no_compiler))
    given = Workspace(no_compiler, prebuilt={fastloop.LIBRARY: fastloop.library_path(workspace.default())})
    assert simulate(quarter_car, stop_time=0.05, record=PROBES, workspace=given).equals(reference)
    given.close()


def test_instances_of_one_archive_share_its_described_functions_and_stay_independent(core_fmus, tmp_path):
    """The second instance's FMPy wrapper is a copy of the first's as it was made (the FMI
    functions described once) with its own handle on the library and its own table of functions:
    each instance keeps its own inputs and its own guarded calls, and one abandoned after a crash
    (every call refused) or with its library handle closed leaves the other running.  The tire's
    force is F_static + c_t (road.z - hub.z) in contact (fmus/tire.py), so 1 mm and 2 mm of
    deflection differ by c_t * 1 mm = 200 N."""
    from fmpy import read_model_description

    from cosim.simulation.instance import open_instance

    path = core_fmus["Tire"]
    md = read_model_description(str(path))
    own = Workspace(workspace.default().settings.but(cache_dir=tmp_path / "cache"),
                    prebuilt=dict(workspace.default().prebuilt))
    a = open_instance("a", path, md, workspace=own)
    b = open_instance("b", path, md, workspace=own)
    c = open_instance("c", path, md, workspace=own)
    try:
        assert len({id(i.fmu) for i in (a, b, c)}) == 3 and len({id(i.fmu._functions) for i in (a, b, c)}) == 3
        assert b.fmu.dll is not a.fmu.dll
        assert getattr(a.fmu, "_cosim_guarded", 0) == getattr(b.fmu, "_cosim_guarded", 0)  # each guarded alike
        vr = {v.name: v.valueReference for v in md.modelVariables}
        for inst, deflection in ((a, 1e-3), (b, 2e-3), (c, 3e-3)):
            inst.set_float64([vr["hub.z"], vr["road.z"]], [-deflection, 0.0])
            inst.exit_initialization_mode()
        f_static = float(next(v.start for v in md.modelVariables if v.name == "F_static"))
        (fa,), (fb,) = a.get_float64([vr["tire.F"]]), b.get_float64([vr["tire.F"]])
        assert fa == pytest.approx(f_static + 200.0, rel=1e-12) and fb == pytest.approx(f_static + 400.0, rel=1e-12)
        b.fmu.freeLibrary()  # b's handle only
        c.abandon(11)  # as after a crash: every call of c's wrapper refused
        a.step(0.0, 1e-3)
        assert a.get_float64([vr["tire.F"]])[0] == pytest.approx(f_static + 200.0, rel=1e-9)  # at rest: unchanged
    finally:
        a.free()
        c.free()
        own.close()


def test_a_cache_folder_that_cannot_be_made_is_named_in_one_error(quarter_car, tmp_path):
    """The engine's native library (compiled loop, fault guard) is built in the cache folder: a
    file where that folder should be is one ExportError naming it, not an OSError from deep
    inside (`cosim run` prints it as its one line)."""
    blocked = tmp_path / "a-file"
    blocked.write_text("not a folder\n")
    own = Workspace(workspace.default().settings.but(cache_dir=blocked))
    with pytest.raises(ExportError, match=f"cannot write to the cache folder '{blocked}' \\(COSIM_CACHE\\)"):
        fastloop.library_path(own)  # what a run builds first in its cache folder
    own.close()
