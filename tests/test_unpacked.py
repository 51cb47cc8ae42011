"""FMU archives are unpacked once per machine, into a folder of the cache named by the archive's
content, and nothing is left in the temporary directory: a run of many points must not leave a
folder per instance behind (it once filled the temporary directory), and a new process must not
unpack again what the last one did."""

import multiprocessing
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.simulation import unpacked

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = """
import os, sys
from pathlib import Path
from cosim.simulation.simulate import simulate
from cosim.systems import build, load_system, resolve
resolved = resolve(build(load_system(sys.argv[1])))
for _ in range(3):
    frame = simulate(resolved, stop_time=0.01, record=["body.body.a"])
folders = sorted(p.name for p in Path(os.environ["TMPDIR"]).iterdir() if p.name.startswith("cosim-fmu-"))
print(repr(float(frame["body.body.a"].iloc[-1])), len(folders), len(resolved.fmus), len(set(resolved.fmus.values())))
"""


def _run(tmp_path, fmu_dir):
    tmp = tmp_path / "tmp"
    tmp.mkdir(exist_ok=True)
    env = dict(os.environ, TMPDIR=str(tmp), COSIM_FMU_DIR=str(fmu_dir), COSIM_CACHE=str(tmp_path / "cache"))
    proc = subprocess.run([sys.executable, "-c", SCRIPT, str(ROOT / "systems" / "quarter_car.toml")],
                          capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    last, temporary, instances, archives = proc.stdout.split()[-4:]
    assert not [p for p in tmp.iterdir() if p.name.startswith("cosim-fmu-")]  # nothing left behind
    return float(last), int(temporary), int(instances), int(archives)


def _shared(tmp_path) -> dict[str, tuple]:
    """Folder name -> (inode, a file's modification time): what a new unpacking changes."""
    return {p.name: (p.stat().st_ino, (p / "modelDescription.xml").stat().st_mtime_ns)
            for p in (tmp_path / "cache" / "unpacked").iterdir() if not p.name.startswith(".")}


@pytest.fixture(scope="module")
def first_process(tmp_path_factory, fmu_dir):
    """A folder whose cache one process filled, and what that process printed. The damage test
    starts from a copy of it instead of running that process again (1.5-2 s a run)."""
    folder = tmp_path_factory.mktemp("first_process")
    return folder, _run(folder, fmu_dir)


def test_runs_in_two_processes_unpack_each_archive_once_and_leave_nothing_behind(first_process, fmu_dir):
    folder, (last, temporary, instances, archives) = first_process
    # three runs of every instance, yet one folder per distinct archive, none temporary
    assert instances >= archives >= 2 and temporary == 0
    first = _shared(folder)
    assert len(first) == archives
    again = _run(folder, fmu_dir)
    assert again[0] == last  # the same result, bit for bit
    assert _shared(folder) == first  # the second process unpacked nothing


def test_a_damaged_folder_is_unpacked_again_and_a_deleted_cache_is_made_again(first_process, tmp_path, fmu_dir):
    folder, (last, *_) = first_process
    # a copy keeps sizes and modification times (copy2): the folders are intact as that process left them
    shutil.copytree(folder / "cache", tmp_path / "cache", symlinks=True)
    folders = sorted(p for p in (tmp_path / "cache" / "unpacked").iterdir() if not p.name.startswith("."))
    assert len(folders) >= 2 and all(unpacked.intact(f) for f in folders)
    binary = next(folders[0].glob("binaries/*/*"))
    binary.write_bytes(binary.read_bytes()[:100])  # cut short, as a full disk or a user may leave it
    (next(folders[1].glob("binaries/*/*"))).unlink()  # deleted
    assert not unpacked.intact(folders[0]) and not unpacked.intact(folders[1])
    assert _run(tmp_path, fmu_dir)[0] == last
    assert all(unpacked.intact(f) for f in folders)
    assert not [p for p in (tmp_path / "cache" / "unpacked").iterdir() if p.name.startswith(".")]  # no leftovers
    shutil.rmtree(tmp_path / "cache")
    assert _run(tmp_path, fmu_dir)[0] == last
    assert all(unpacked.intact(f) for f in folders)


def test_a_cache_deleted_while_a_process_runs_is_made_again_and_the_runs_agree(tmp_path, fmu_dir):
    from cosim.simulation.simulate import simulate
    from cosim.simulation.workspace import Workspace, default
    from cosim.systems import build, load_system, resolve

    resolved = resolve(build(load_system(ROOT / "systems" / "quarter_car.toml"), fmu_dir))
    from cosim.simulation import fastloop

    ws = Workspace(default().settings.but(cache_dir=tmp_path / "cache"),
                   prebuilt={fastloop.LIBRARY: fastloop.library_path(default())})
    try:
        first = simulate(resolved, stop_time=0.05, record=["body.body.a"], workspace=ws, fast=False)
        shutil.rmtree(tmp_path / "cache")
        second = simulate(resolved, stop_time=0.05, record=["body.body.a"], workspace=ws, fast=False)
        assert np.array_equal(first.values, second.values)
        assert all(unpacked.intact(Path(f)) for f in ws.unpacked.folders())
    finally:
        ws.close()


def _unpack(path, key, root, barrier, out):
    barrier.wait()
    out.put(unpacked.stored(path, key, Path(root)))


def test_processes_unpacking_one_archive_at_once_all_get_the_whole_folder(tmp_path, core_fmus):
    path = core_fmus["Tire"]
    key, root = unpacked.digest(path), tmp_path / "unpacked"
    context = multiprocessing.get_context("fork")
    barrier, out = context.Barrier(4), context.Queue()
    workers = [context.Process(target=_unpack, args=(path, key, root, barrier, out)) for _ in range(4)]
    for w in workers:
        w.start()
    got = [out.get(timeout=120) for _ in workers]
    for w in workers:
        w.join(timeout=120)
    assert all(w.exitcode == 0 for w in workers)
    assert got == [str(root / key)] * 4 and unpacked.intact(root / key)
    assert sorted(p.name for p in root.iterdir()) == [key]  # no half folder, no leftover


def test_an_instance_after_a_freed_one_reuses_its_loaded_library_and_runs_the_same(fmu_dir):
    # FMPy's wrapper looks every FMI function up when it is made; a second run of the same system
    # in one process takes the wrappers the first one freed, and must not notice it
    from cosim.simulation import workspace
    from cosim.simulation.simulate import simulate
    from cosim.systems import build, load_system, resolve

    resolved = resolve(build(load_system(ROOT / "systems" / "quarter_car.toml"), fmu_dir))
    first = simulate(resolved, stop_time=0.05, fast=False)
    idle = {id(w) for w in workspace.default().wrappers.idle()}
    assert len(idle) >= len(resolved.fmus)  # every freed instance left its wrapper
    second = simulate(resolved, stop_time=0.05, fast=False)
    # taken, used and given back: no new wrapper was made
    assert {id(w) for w in workspace.default().wrappers.idle()} == idle
    assert first.equals(second)  # bit for bit


def _variant(path: Path, to: Path, n: int) -> Path:
    """The archive with one more member: other bytes (another folder), the same FMU."""
    import zipfile

    shutil.copy(path, to)
    with zipfile.ZipFile(to, "a") as zf:
        zf.writestr("documentation/variant.txt", f"variant {n}\n")
    return to


def test_the_least_recently_used_archives_beyond_the_kept_number_are_removed(tmp_path, core_fmus, monkeypatch):
    monkeypatch.setattr(unpacked, "KEPT", 2)
    root = tmp_path / "unpacked"
    archives = [_variant(core_fmus["Tire"], tmp_path / f"t{n}.fmu", n) for n in range(3)]
    keys = [unpacked.digest(a) for a in archives]
    first = unpacked.stored(archives[0], keys[0], root)
    unpacked.stored(archives[1], keys[1], root)
    # used again before the third is made: the second is now the least recently used
    manifest = Path(first) / unpacked.MANIFEST
    os.utime(Path(root / keys[1]) / unpacked.MANIFEST, ns=(1, 1))
    assert unpacked.stored(archives[0], keys[0], root) == first and manifest.stat().st_mtime_ns > 1
    unpacked.stored(archives[2], keys[2], root)
    assert sorted(p.name for p in root.iterdir()) == sorted([keys[0], keys[2]])  # nothing else, no leftovers
    assert unpacked.intact(root / keys[0]) and unpacked.intact(root / keys[2])
    # the removed one is unpacked again when it is needed
    assert unpacked.intact(Path(unpacked.stored(archives[1], keys[1], root)))
