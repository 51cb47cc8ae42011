"""The compiled loop's programs filed on disk (fastloop/stored.py): a new process loads what an
earlier one recorded instead of recording it again.  The key must hold everything the recording
reads: a change in any of it files a new program, whose results are those of a run without the
cache, and a loaded program is the recorded one, bit for bit."""

from __future__ import annotations

import os
import pickle
import shutil
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cosim.simulation import algorithms, fastloop
from cosim.simulation import workspace as workspaces
from cosim.simulation.fastloop import stored
from cosim.simulation.simulate import simulate
from cosim.simulation.workspace import PROGRAMS, Workspace
from cosim.systems import build, load_system, resolve

ROOT = Path(__file__).resolve().parents[1]
QUARTER_CAR = ROOT / "systems" / "quarter_car.toml"
STOP = 0.05


@pytest.fixture(scope="module")
def rig(fmu_dir):
    return resolve(build(load_system(QUARTER_CAR), fmu_dir))


@pytest.fixture(scope="module")
def loop():
    """The compiled loop of the process's workspace, handed to each new workspace (no rebuild)."""
    return {fastloop.LIBRARY: fastloop.library_path(workspaces.default())}


@pytest.fixture(autouse=True)
def one_unpacked_folder(monkeypatch):
    """The programs are what these tests are about: every workspace here unpacks into the process's
    own folder (an absolute name wins over the cache folder), so the FMUs' libraries are not loaded
    again as a new copy for each cache folder (each copy takes the fault guard's trampolines)."""
    monkeypatch.setattr(workspaces, "UNPACKED", str(workspaces.default().settings.cache_dir / workspaces.UNPACKED))


def fresh(cache: Path, loop) -> Workspace:
    """A workspace as a new process has it: nothing in memory, the cache folder on disk."""
    return Workspace(workspaces.default().settings.but(cache_dir=cache), prebuilt=loop)


def run(system, cache, loop, algorithm=("gauss-seidel", 1e-3, True), record=("body.body.a", "car.travel")):
    ws = fresh(cache, loop)
    try:
        frame = simulate(system, algorithm=algorithms.make(*algorithm), record=list(record), stop_time=STOP,
                         workspace=ws)
        (flat,) = [p for p in ws.programs._programs.values()]
        return frame, flat
    finally:
        ws.close()


def filed(cache: Path) -> set[str]:
    folder = cache / PROGRAMS
    return {p.name for p in folder.glob("*.pickle")} if folder.is_dir() else set()


def test_a_program_filed_by_one_process_is_loaded_by_the_next_bit_for_bit(rig, loop, tmp_path, monkeypatch):
    recorded_frame, recorded = run(rig, tmp_path, loop)
    assert recorded is not None and len(filed(tmp_path)) == 1

    def no_recording(*_):
        raise AssertionError("recorded again")

    monkeypatch.setattr(fastloop, "compile_algorithm", no_recording)
    loaded_frame, loaded = run(rig, tmp_path, loop)
    assert bytes(loaded.table) == bytes(recorded.table) and len(loaded.table) == len(recorded.table)
    assert loaded[:2] == recorded[:2] and loaded[3:] == recorded[3:]
    assert np.array_equal(loaded_frame.values, recorded_frame.values)  # bit for bit


def _changed_archive(path: Path, to: Path) -> Path:
    """The same FMU with one more file in its archive: other bytes, the same model."""
    shutil.copy(path, to)
    with zipfile.ZipFile(to, "a") as zf:
        zf.writestr("documentation/changed.txt", "a change of the archive's content\n")
    return to


def test_a_change_in_each_input_of_the_recording_files_a_new_program_with_the_uncached_results(
        rig, loop, tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    base = ("gauss-seidel", 1e-3, True)
    multirate = load_system(QUARTER_CAR)
    multirate.components["body"].step_multiple = 2
    scaled = load_system(QUARTER_CAR)
    scaled.connections = [replace(c, factor=0.5) if c.end == "tire.hub.v" else c for c in scaled.connections]
    other_fmu = build(load_system(QUARTER_CAR), rig.fmus["tire"].parent)
    other_fmu.components["tire"].fmu = str(_changed_archive(rig.fmus["tire"], tmp_path / "Tire.fmu"))
    variants = {
        "the algorithm": {"algorithm": ("jacobi", 1e-3, True)},
        "its extrapolation": {"algorithm": ("gauss-seidel", 1e-3, False)},
        "the step": {"algorithm": ("gauss-seidel", 2e-3, True)},
        "the recorded components": {"record": ("tire.tire.F",)},
        "a step multiple": {"system": resolve(build(multirate, rig.fmus["car"].parent))},
        "a connection's factor": {"system": resolve(build(scaled, rig.fmus["car"].parent))},
        "an FMU's archive": {"system": resolve(other_fmu)},
    }
    run(rig, cache, loop, base)
    known = filed(cache)
    assert len(known) == 1
    run(rig, cache, loop, base)
    assert filed(cache) == known  # the same inputs: loaded, nothing new
    for what, change in variants.items():
        system = change.get("system", rig)
        algorithm, record = change.get("algorithm", base), change.get("record", ("body.body.a", "car.travel"))
        frame, _ = run(system, cache, loop, algorithm, record)
        new = filed(cache) - known
        assert len(new) == 1, what
        known |= new
        uncached, _ = run(system, tmp_path / f"empty-{len(known)}", loop, algorithm, record)
        assert np.array_equal(frame.values, uncached.values), what

    # the recorder's source: a file of it changed files a new program
    source = tmp_path / "recorder.py"
    source.write_text("# one version\n")
    monkeypatch.setattr(stored, "_SOURCES", (*stored._SOURCES, source))
    run(rig, cache, loop, base)
    new = filed(cache) - known
    assert len(new) == 1
    known |= new
    source.write_text("# another version\n")
    run(rig, cache, loop, base)
    assert len(filed(cache) - known) == 1


def test_a_damaged_program_file_is_recorded_again_and_written_anew(rig, loop, tmp_path):
    reference, _ = run(rig, tmp_path, loop)
    (file,) = (tmp_path / PROGRAMS).glob("*.pickle")
    whole = file.read_bytes()
    file.write_bytes(whole[: len(whole) // 2])  # cut short
    frame, _ = run(rig, tmp_path, loop)
    assert np.array_equal(frame.values, reference.values)
    assert file.read_bytes() == whole  # filed again, as recorded the first time
    # a whole file of another key under this name (a truncated-name clash, a copied cache)
    _, other = pickle.loads(whole)
    file.write_bytes(pickle.dumps(("another key", other)))
    frame, _ = run(rig, tmp_path, loop)
    assert np.array_equal(frame.values, reference.values) and file.read_bytes() == whole


def test_a_cache_folder_that_cannot_be_written_costs_the_recording_only(rig, loop, tmp_path):
    reference, _ = run(rig, tmp_path / "cache", loop)
    blocked = tmp_path / "a-file"
    blocked.write_text("not a folder\n")
    frame, flat = run(rig, blocked, loop)
    assert flat is not None and np.array_equal(frame.values, reference.values)


def test_the_least_recently_used_programs_beyond_the_kept_number_are_removed(rig, loop, tmp_path, monkeypatch):
    monkeypatch.setattr(stored, "KEPT", 2)
    folder = tmp_path / PROGRAMS
    run(rig, tmp_path, loop, ("gauss-seidel", 1e-3, True))
    (a,) = filed(tmp_path)
    run(rig, tmp_path, loop, ("gauss-seidel", 2e-3, True))
    (b,) = filed(tmp_path) - {a}
    os.utime(folder / a, ns=(1, 1))
    os.utime(folder / b, ns=(2, 2))
    run(rig, tmp_path, loop, ("gauss-seidel", 1e-3, True))  # a loaded: used now, b the oldest
    run(rig, tmp_path, loop, ("gauss-seidel", 5e-3, True))  # a third program filed
    (c,) = filed(tmp_path) - {a, b}
    assert filed(tmp_path) == {a, c}
