"""`cosim sweep --scheduler-file` against a real cluster: a `dask scheduler` and two `dask worker`
processes, each in its own working directory with its own HOME and TMPDIR, no C compiler on
their PATH, and a system whose FMUs and measured road exist only in a client-side temporary
folder (deleted as soon as the client has packed them). Every point succeeds and the results
equal `cosim run` of each point on the client bit for bit."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import process_support
import pytest

import shared_fmus
from orchestrator import cli, run, shipping, sweep_file, sweep_store

BIN = Path(sys.executable).parent
# the sweep settings both sweeps of this file run with
SETTINGS = """
[sweep]
mode = "grid"
stop_time = 1.0
output_interval = 0.01
record = ["body.body.a", "tire.tire.F"]
"""
SWEEP = SETTINGS + """[parameters]
"car.d_bw" = [800.0, 1300.0, 1800.0]
[variants.corner]
2M = {}
3M = { "car.model" = "SplitCarrier", "car.m_b" = 189.0, "car.m_w" = 23.0, "car.m_a" = 11.0, "car.k" = 1.0, "car.c_t" = 120000.0, "car.d_aw" = 150.0, "body.m" = 189.0, "tire.F_static" = 2186.88295, "eval.F_static" = 2186.88295 }
"""


def client_system(folder: Path, fmi_version: int = 2) -> Path:
    """The LEV quarter car with FMU files (of ``fmi_version``) in ``folder`` and a measured road (CSV) there too.

    The FMUs are copies of the exports all test processes share (tests/shared_fmus.py): compiling
    five of them again here cost 8-16 s of this file's set-up, and the copies in ``folder`` are
    what the sweep ships and then deletes."""
    files = {}
    for model in ("QuarterBody", "QuarterCar", "Tire", "Road", "EvaluationQuarter"):
        built = shared_fmus.fmu(model, fmi_version)
        copy = folder / "fmus" / f"{model}.fmu"
        copy.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(built, copy)
        files[model] = copy.relative_to(folder)
    x = np.linspace(0.0, 100.0, 2001)
    rng = np.random.default_rng(3)
    left = 0.01 * np.sin(2 * np.pi * x / 7.0) + 0.002 * np.convolve(rng.standard_normal(x.size), np.ones(9) / 9, "same")
    road = folder / "measured_road.csv"
    pd.DataFrame({"distance": x, "left": left, "right": left[::-1]}).to_csv(road, index=False)
    text = (Path(__file__).resolve().parent.parent / "systems" / "lev_quarter.toml").read_text()
    for comp, model in (("body", "QuarterBody"), ("car", "QuarterCar"), ("tire", "Tire"), ("road", "Road"),
                        ("eval", "EvaluationQuarter")):
        text = text.replace(f'[components.{comp}]\nmodel = "{model}"', f'[components.{comp}]\nfmu = "{files[model]}"')
    text = text.replace('profile = "iso8608"', f'profile = "measured"\n"measured.file" = "{road}"')
    path = folder / "system.toml"
    path.write_text(text)
    return path


def _start(args, home: Path, log: Path):
    (home / "home").mkdir(parents=True, exist_ok=True)
    (home / "tmp").mkdir(exist_ok=True)
    env = {"HOME": str(home / "home"), "TMPDIR": str(home / "tmp"), "PATH": str(BIN), "CC": "no-compiler-here",
           "LANG": "C.UTF-8"}
    return subprocess.Popen([str(BIN / args[0]), *args[1:]], cwd=home, env=env, stdout=log.open("w"),
                            stderr=subprocess.STDOUT, start_new_session=True)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    root = tmp_path_factory.mktemp("cluster")
    procs = []
    try:
        (root / "scheduler").mkdir()
        # --no-dashboard leaves Dask's HTTP server on, at 0.0.0.0:8787 (a worker's at 0.0.0.0, any
        # port): --dashboard-address puts it on 127.0.0.1, at a port the system picks
        procs.append(_start(["dask", "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                             "--dashboard-address", "127.0.0.1:0",
                             "--scheduler-file", str(root / "scheduler" / "scheduler.json")],
                            root / "scheduler", root / "scheduler.log"))
        # the file is the scheduler saying it is up
        address = process_support.scheduler_address(root / "scheduler" / "scheduler.json", procs[0],
                                                     root / "scheduler.log")
        for k in (1, 2):
            folder = root / f"worker{k}"
            folder.mkdir()
            procs.append(_start(["dask", "worker", address, "--host", "127.0.0.1", "--nthreads", "1",
                                 "--nworkers", "1", "--no-dashboard", "--dashboard-address", "127.0.0.1:0",
                                 "--local-directory", str(folder / "tmp")],
                                folder, root / f"worker{k}.log"))
        from dask.distributed import Client

        with Client(address, timeout="300s") as client:
            client.wait_for_workers(2, timeout=600)  # a guard: the workers say when they joined
        yield address, root
    finally:
        process_support.stop(procs, timeout=20)  # what this fixture started


@pytest.fixture(scope="module")
def swept(cluster, tmp_path_factory, monkeypatch_module):
    address, root = cluster
    client_dir = tmp_path_factory.mktemp("client")
    system = client_system(client_dir)
    (client_dir / "sweep.toml").write_text(SWEEP)
    plan = sweep_file.read(client_dir / "sweep.toml")
    fresh = {p.id: run.run(system, overrides=p.overrides, stop_time=1.0, output_interval=0.01, progress=False)
             for p in plan.points}
    packed = {}
    original = shipping.pack

    def pack_then_delete(*args, **kwargs):
        job, blobs = original(*args, **kwargs)
        if "job" in packed:  # a later sweep of this module's (its client files stay)
            return job, blobs
        packed["job"] = job
        for path in [*(client_dir / "fmus").iterdir(), client_dir / "measured_road.csv"]:
            path.unlink()  # from here on only the shipped copies exist
        return job, blobs

    monkeypatch_module.setattr(shipping, "pack", pack_then_delete)
    out = tmp_path_factory.mktemp("results") / "sweep"
    code = cli.main(["sweep", str(system), str(client_dir / "sweep.toml"), "-o", str(out),
                     "--scheduler-file", str(root / "scheduler" / "scheduler.json")])
    return code, out, plan, fresh, packed["job"], root, client_dir


@pytest.fixture(scope="module")
def monkeypatch_module():
    mp = pytest.MonkeyPatch()
    yield mp
    mp.undo()


def test_every_point_succeeds_on_the_cluster(swept):
    code, out, plan, *_ = swept
    table = pd.read_csv(out / "criteria.csv")
    assert code == 0, table[["point", "error"]]
    assert len(table) == 6 and (table["status"] == "ok").all()
    assert table["worker"].nunique() == 2  # both workers took points


def test_cluster_results_equal_a_local_run_bit_for_bit(swept):
    _, out, plan, fresh, *_ = swept
    signals = sweep_store.read_signals(out)
    table = pd.read_parquet(out / "criteria.parquet").set_index("point")
    for point in plan.points:
        mine = signals[signals["point"] == point.id].drop(columns="point").reset_index(drop=True)
        local = fresh[point.id].frame[mine.columns]
        assert len(mine) == 101
        pd.testing.assert_frame_equal(mine, local, check_exact=True)
        crit = {k: v for k, v in fresh[point.id].criteria.items() if k in table.columns}
        assert {"body.rms", "body.weighted_rms", "tire.dynamic.rms"} <= set(crit)
        assert all(table.loc[point.id, k] == v for k, v in crit.items())


def test_the_measured_road_is_what_the_workers_ran(swept):
    """The shipped CSV reached the road: the recorded tire force moves (a flat road would not)."""
    _, out, *_ = swept
    signals = sweep_store.read_signals(out)
    assert signals.groupby("point")["tire.tire.F"].std().min() > 10.0  # N


def test_the_workers_got_everything_by_hash_and_built_nothing(swept):
    _, _, _, _, job, root, client_dir = swept
    assert str(client_dir / "fmus") not in repr(job)  # FMUs travel by hash only
    system = {c["fmu"] for c in job.components.values()}
    swapped = job.models["SplitCarrier"]
    seen = set()
    for k in (1, 2):
        folder = root / f"worker{k}"
        cached = {p.name.split(".")[0] for p in folder.rglob("cosim-shipped/*")}
        assert system <= cached  # each worker wrote the system's FMUs into its own cache
        seen |= cached
        assert not (folder / "home" / ".cache" / "cosim" / "fmus").exists()  # no export on a worker
    assert swapped in seen  # the swapped-in corner, where a 3M point ran


SWEEP_FMI3 = SETTINGS + """[parameters]
"car.d_bw" = [800.0, 1800.0]
"""


@pytest.fixture(scope="module")
def swept_fmi3(cluster, tmp_path_factory):
    """The same cluster (no C compiler on the workers' PATH) sweeping a system of FMI 3.0 FMUs."""
    address, _ = cluster
    client_dir = tmp_path_factory.mktemp("client_fmi3")
    system = client_system(client_dir, fmi_version=3)
    (client_dir / "sweep.toml").write_text(SWEEP_FMI3)
    plan = sweep_file.read(client_dir / "sweep.toml")
    fresh = {p.id: run.run(system, overrides=p.overrides, stop_time=1.0, output_interval=0.01, progress=False)
             for p in plan.points}
    out = tmp_path_factory.mktemp("results_fmi3") / "sweep"
    code = cli.main(["sweep", str(system), str(client_dir / "sweep.toml"), "-o", str(out), "--scheduler", address])
    return code, out, plan, fresh, client_dir


def test_fmi3_systems_run_on_workers_without_a_compiler_as_here(swept_fmi3):
    from fmpy import read_model_description

    code, out, plan, fresh, client_dir = swept_fmi3
    assert shutil.which("cc", path=str(BIN)) is None and shutil.which("gcc", path=str(BIN)) is None
    versions = {read_model_description(str(f)).fmiVersion for f in (client_dir / "fmus").rglob("*.fmu")}
    assert versions == {"3.0"}  # every component an FMI 3.0 FMU
    table = pd.read_csv(out / "criteria.csv")
    assert code == 0, table[["point", "error"]]
    assert len(table) == 2 and (table["status"] == "ok").all()
    signals = sweep_store.read_signals(out)
    for point in plan.points:
        mine = signals[signals["point"] == point.id].drop(columns="point").reset_index(drop=True)
        pd.testing.assert_frame_equal(mine, fresh[point.id].frame[mine.columns], check_exact=True)
