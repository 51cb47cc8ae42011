"""Sweeps under faults, on a real Dask LocalCluster bound to 127.0.0.1: an FMU that segfaults in
one point, one that aborts its process, a worker killed with SIGKILL mid-point, a point that hangs,
`cosim sweep` interrupted with SIGINT and run again, a leftover temporary and a damaged part in the
results. Every other point completes, a segfault is that point's failure (the compiled loop catches
it), a point whose worker died runs once more and is then recorded failed with its error, a rerun
computes only what is missing, and no partial file is read as a result.

The points run the hand-written test FMU of fault_fmu.py: its output y is the time, so every
point that completes has y.peak = stop time and y.rms = the RMS of the sampled time ramp. A test
that acts while a point runs holds that point with the FMU's hold file and acts when the point
announces its start (a Dask event), so no sleep decides whether the point is still running."""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import psutil
import pytest
from fault_fmu import build, hold_file, system_file

from cosim.errors import ResultFileError
from orchestrator import sweep, sweep_file, sweep_store
from orchestrator.cluster import local_cluster
from orchestrator.sweep_faults import TOPIC
from orchestrator.sweep_file import SweepFileError

ROOT = Path(__file__).resolve().parents[1]
STOP = 0.1  # s, 10 steps of 0.01 s
RAMP_RMS = float(np.sqrt(np.mean((0.01 * np.arange(11)) ** 2)))  # y = t sampled at 0, 0.01, ... 0.1 s


@pytest.fixture(scope="module")
def faulty(tmp_path_factory):
    folder = tmp_path_factory.mktemp("faulty")
    return system_file(folder, build(folder), stop_time=STOP)


@pytest.fixture(scope="module")
def cluster_client():
    """The sweep's own kind of cluster (two single-thread worker processes), stopped at the end."""
    client, cluster = sweep.start_client(workers=2)
    try:
        yield client, cluster
    finally:
        client.close()
        cluster.close()


@pytest.fixture
def client(cluster_client):
    """The shared cluster, for tests whose workers all live (a segfault is caught in the worker)."""
    client, _ = cluster_client
    client.wait_for_workers(2, timeout=600)  # a guard: the workers say when they are up
    return client


@pytest.fixture
def own_client():
    """A cluster of its own for a test that ends workers. A shared one is not reliably whole
    again after that (a loaded full run once had 1 of 2 workers after 600 s): SpecCluster.scale(n)
    opens only the names of its spec missing from ``cluster.workers``, and a nanny that failed or
    timed out starting its worker again can stay listed there, so scale adds nothing. Starting
    and stopping one costs 8-10 s on a loaded machine (stress-ng --cpu 2 on the 2 cores)."""
    client, cluster = sweep.start_client(workers=2)
    try:
        client.wait_for_workers(2, timeout=600)  # a guard: the workers say when they are up
        yield client
    finally:
        client.close()
        cluster.close()


def plan(crash=(), delay=0.0, n=8, held=(), aborts=(), options=None):
    """``n`` points; those in ``crash`` segfault at 0.05 s, those in ``aborts`` call abort() there,
    those in ``held`` wait while the hold file exists."""
    return sweep_file.expand({"sweep": {"mode": "list", **(options or {})}, "parameters": {
        "f.crash_at": [0.05 if k in crash else 1e9 for k in range(n)],
        "f.abort_at": [0.05 if k in aborts else 1e9 for k in range(n)],
        "f.hold": [1.0 if k in held else 0.0 for k in range(n)],
        "f.step_delay": [delay + 1e-4 * k for k in range(n)]}})


@pytest.fixture
def hold(faulty):
    """The hold file, made for the test and removed after it (points with hold = 1 wait while it exists)."""
    path = hold_file(faulty.parent)
    path.write_text("held")
    try:
        yield path
    finally:
        path.unlink(missing_ok=True)


def first_start(client, point_id):
    """The start event of ``point_id``, waited for (a held point cannot finish before it is seen)."""
    deadline = time.monotonic() + 600  # a guard against a test that never starts the point, not a timing
    while time.monotonic() < deadline:
        for _, msg in client.get_events(TOPIC):
            if isinstance(msg, dict) and msg.get("point") == point_id and "timeout" not in msg:
                return msg
        time.sleep(0.02)
    raise AssertionError(f"point {point_id} never started")


def runs(client, point_id) -> int:
    """How often a worker started ``point_id`` (the workers announce every point they start)."""
    return sum(1 for _, msg in client.get_events(TOPIC) if isinstance(msg, dict) and msg.get("point") == point_id)


def assert_completed(table, ok_ids):
    ok = table.set_index("point").loc[list(ok_ids)]
    assert (ok["status"] == "ok").all(), ok[["status", "error"]]
    assert np.allclose(ok["f.y.peak"], STOP, rtol=0, atol=1e-12)
    assert np.allclose(ok["f.y.rms"], RAMP_RMS, rtol=0, atol=1e-12)


def test_a_segfaulting_point_is_recorded_failed_naming_component_and_time_and_its_rows_are_kept(faulty, client,
                                                                                                tmp_path):
    """The compiled loop catches the segfault: the point fails at once (it would crash again), its
    worker lives on to run the next points, and the rows before the crash are its signals."""
    points = plan(crash=[3], delay=0.001)
    crasher = points.points[3].id
    table = sweep.run_sweep(faulty, points, tmp_path, client=client, progress=False, chunk=4)
    assert_completed(table, [p.id for p in points.points if p.id != crasher])
    failed = table.set_index("point").loc[crasher]
    assert failed["status"] == "failed"
    assert failed["error"] == ("SimulationStopped: component 'f': fmi2DoStep from t = 0.05 s crashed with signal 11 "
                               "(SIGSEGV) (the run stopped at t = 0.05 s; results kept up to t = 0.05 s)")
    assert runs(client, crasher) == 1  # not retried: its worker did not die
    assert table["worker"].nunique() <= 2  # no worker was restarted
    signals = sweep_store.read_signals(tmp_path)
    kept = signals[signals["point"] == crasher]
    assert np.allclose(kept["time"], 0.01 * np.arange(6), rtol=0, atol=1e-12)  # sampled at 0 .. 0.05 s
    assert np.array_equal(kept["f.y"].to_numpy(), kept["time"].to_numpy())


@pytest.mark.parametrize("chunk", [1, 4], ids=["one point per task", "four points per task"])
def test_a_point_whose_worker_dies_is_retried_once_then_recorded_failed_and_the_others_complete(faulty, own_client,
                                                                                                tmp_path, chunk, caplog):
    """abort() in the FMU (a failed assert) ends the worker's process: the death is the point's."""
    client = own_client
    points = plan(aborts=[3], delay=0.001 * chunk)
    crasher = points.points[3].id
    with caplog.at_level(logging.WARNING, logger="cosim"):
        table = sweep.run_sweep(faulty, points, tmp_path, client=client, progress=False, chunk=chunk)
    csv = pd.read_csv(tmp_path / "criteria.csv")
    assert sorted(csv["point"]) == sorted(p.id for p in points.points)  # every point, once
    assert_completed(table, [p.id for p in points.points if p.id != crasher])
    failed = table.set_index("point").loc[crasher]
    assert failed["status"] == "failed"
    for text in (f"point {crasher}", "the worker running it died in each of 2 attempts",
                 "killed by signal 6 (SIGABRT)"):
        assert text in csv.set_index("point").loc[crasher, "error"]
    assert runs(client, crasher) == 2  # the first crash is retried once, the second is final
    warnings = [r.getMessage() for r in caplog.records if r.name.startswith("cosim") and r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "running it again, attempt 2 of 2" in warnings[0], warnings
    assert client.submit(sum, [1, 2], pure=False).result(timeout=60) == 3  # the cluster still works

    if chunk == 1:  # --retry-failed runs the failed point again (and it fails again), nothing else
        kept = {p: p.stat().st_mtime_ns for p in sweep_store.parts(tmp_path, "points")}
        before = {p.id: runs(client, p.id) for p in points.points}
        again = sweep.run_sweep(faulty, points, tmp_path, client=client, progress=False, retry_failed=True)
        assert {p.id: runs(client, p.id) for p in points.points} == {**before, crasher: 4}
        assert {p: p.stat().st_mtime_ns for p in kept} == kept
        new = set(sweep_store.parts(tmp_path, "points")) - set(kept)
        assert [list(pd.read_parquet(p)["point"]) for p in new] == [[crasher]]
        assert list(again["point"]) == [p.id for p in points.points]
        assert again.set_index("point").loc[crasher, "status"] == "failed"


def test_on_a_scheduler_that_retries_by_itself_the_crashing_point_still_ends_failed_and_the_others_complete(faulty,
                                                                                                          tmp_path):
    """An external scheduler keeps its own ``allowed-failures`` (Dask's default, 3): the client's
    count comes on top, and the sweep still ends with every other point done once."""
    import dask
    from dask.distributed import Client

    points = plan(aborts=[3], delay=0.002)
    crasher = points.points[3].id
    with dask.config.set({"distributed.scheduler.allowed-failures": 3}), \
            local_cluster(2, silence_logs=logging.CRITICAL) as cluster, Client(cluster) as client:
        table = sweep.run_sweep(faulty, points, tmp_path, client=client, progress=False, chunk=4)
        crashed = runs(client, crasher)
    assert sorted(pd.read_csv(tmp_path / "criteria.csv")["point"]) == sorted(p.id for p in points.points)
    assert_completed(table, [p.id for p in points.points if p.id != crasher])
    error = table.set_index("point").loc[crasher, "error"]
    assert error.startswith(f"WorkerDied: point {crasher}: ") and "killed by signal 6 (SIGABRT)" in error
    assert crashed >= 2


def test_a_worker_killed_mid_point_is_not_the_points_fault_it_runs_again_and_completes(faulty, own_client, tmp_path,
                                                                                        hold, caplog):
    client = own_client
    points = plan(n=6, held=[2])  # the held point runs until the hold file goes
    slow = points.points[2].id
    killed = {}

    def kill_when_running():
        msg = first_start(client, slow)  # it started and is held: it cannot have finished
        os.kill(msg["pid"], signal.SIGKILL)
        killed["pid"] = msg["pid"]
        hold.unlink()  # its second run (on another worker, later) goes through

    killer = threading.Thread(target=kill_when_running)
    killer.start()
    try:
        with caplog.at_level(logging.WARNING, logger="cosim"):
            table = sweep.run_sweep(faulty, points, tmp_path, client=client, progress=False)
    finally:
        killer.join()
    assert killed, "the slow point never started"
    assert_completed(table, [p.id for p in points.points])
    assert sorted(pd.read_csv(tmp_path / "criteria.csv")["point"]) == sorted(p.id for p in points.points)
    assert runs(client, slow) == 2  # killed once, run once more
    assert int(table.set_index("point").loc[slow, "worker"]) != killed["pid"]
    warnings = [r.getMessage() for r in caplog.records if r.name.startswith("cosim") and r.levelno == logging.WARNING]
    assert len(warnings) == 1 and f"point {slow}" in warnings[0] and "killed by signal 9 (SIGKILL)" in warnings[0]
    assert client.submit(sum, [1, 2], pure=False).result(timeout=60) == 3


def measured_point_s(faulty, client, folder) -> float:
    """The longest of four ordinary points on this machine now, each timed by its worker, on the
    workers of ``client`` that ran nothing yet (own_client's, started for the test): a worker's
    first point imports the simulation and loads the FMU (0.06 to 0.08 s against 0.016 s for the
    next ones; 0.5 s when the binary's first load check runs too, measured on a lightly loaded
    machine), and in a test that ends a worker a point may run on the one that replaces it."""
    # a guard that the workers are that new (client.restart here cost 2-5 s a test)
    assert set(client.run(lambda dask_worker: dask_worker.state.executed_count).values()) == {0}
    table = sweep.run_sweep(faulty, plan(n=4, delay=1e-3), folder, client=client, progress=False, chunk=1)
    assert (table["status"] == "ok").all()
    return float(table["elapsed_s"].max())


def test_a_point_that_hangs_is_stopped_at_the_point_timeout_recorded_failed_and_the_others_complete(faulty, own_client,
                                                                                                    tmp_path, hold,
                                                                                                    caplog):
    client = own_client
    # the hung point waits in its FMU's native code, where Python cannot stop it, until the hold
    # file goes (after the test); the others must finish well inside the timeout: 10 x the
    # longest ordinary point measured now on new workers (a first point's cost included), at least 1 s
    timeout = max(1.0, round(10 * measured_point_s(faulty, client, tmp_path / "measure"), 1))
    points = plan(n=4, held=[1], delay=1e-3, options={"point_timeout": timeout})
    hung = points.points[1].id
    with caplog.at_level(logging.WARNING, logger="cosim"):
        table = sweep.run_sweep(faulty, points, tmp_path / "out", client=client, progress=False, chunk=1)
    rows = table.set_index("point")
    assert rows.loc[hung, "status"] == "failed"
    assert rows.loc[hung, "error"].startswith(f"PointTimeout: point {hung} ran longer than point_timeout = {timeout:g} s")
    assert_completed(table, [p.id for p in points.points if p.id != hung])
    starts = [msg for _, msg in client.get_events(TOPIC) if isinstance(msg, dict) and msg.get("point") == hung]
    assert sum("timeout" not in m for m in starts) == 1  # run once: a hang is not retried
    warnings = [r.getMessage() for r in caplog.records if r.name.startswith("cosim") and r.levelno == logging.WARNING]
    assert any(f"point {hung}: stopped after point_timeout = {timeout:g} s" in w for w in warnings), warnings
    assert client.submit(sum, [1, 2], pure=False).result(timeout=60) == 3  # the worker was restarted


@pytest.mark.parametrize("value", [0, -1.0, "soon", True])
def test_a_bad_point_timeout_is_named(value):
    with pytest.raises(SweepFileError, match=r"\[sweep\] point_timeout = .*: a time in seconds > 0"):
        sweep_file.expand({"sweep": {"point_timeout": value}, "parameters": {"f.step_delay": [0.0]}})


def left_running(pids, timeout: float) -> list[int]:
    """Those of ``pids`` still running after ``timeout`` s (a zombie has ended: it only waits to be reaped)."""
    deadline = time.monotonic() + timeout
    while True:
        alive = []
        for pid in pids:
            try:
                if psutil.Process(pid).status() != psutil.STATUS_ZOMBIE:
                    alive.append(pid)
            except psutil.NoSuchProcess:
                pass
        if not alive or time.monotonic() > deadline:
            return alive
        time.sleep(0.1)


def cosim(*args):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    # Ctrl-C's default action in the child even when the suite itself was started in the
    # background of a script, where SIGINT is ignored and the child would inherit that
    return subprocess.Popen([sys.executable, "-m", "orchestrator.cli", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


INTERRUPTED = """[sweep]
mode = "list"
[parameters]
"f.step_delay" = [{delays}]
"f.hold" = [{holds}]
"""


def test_an_interrupted_sweep_keeps_every_finished_point_and_the_rerun_computes_only_the_rest(faulty, tmp_path,
                                                                                              hold):
    """`cosim sweep` stopped with Ctrl-C (SIGINT to its process group) once some points finished."""
    n, free = 20, 8
    # the points after the first 8 are held, so the sweep is still running when the interrupt
    # arrives however fast or slow the machine (a held point is submitted only after three
    # others finished: six tasks of one point are in flight, and Dask runs them in the order
    # they came, so no held point takes a worker a free one waits for); the rerun goes with the
    # hold file gone. The first point sleeps 10 x 0.55 s: it ends more than 5 s after the
    # progress started, so a progress line says it (lines come every 5 s, at a point's end).
    # The others sleep 0.1 to 2 ms a step: a sweep of 1.5 s points (6 s of them on two workers,
    # half of them computed again by the rerun) cost 9 s more and showed nothing more.
    delays = [(0.55 if k == 0 else 0.0) + 1e-4 * k for k in range(n)]
    (tmp_path / "sweep.toml").write_text(INTERRUPTED.format(delays=", ".join(f"{d:.4f}" for d in delays),
                                                            holds=", ".join("0.0" if k < free else "1.0"
                                                                            for k in range(n))))
    out = tmp_path / "out"
    args = ("sweep", faulty, tmp_path / "sweep.toml", "-o", out, "--workers", "2")
    first = cosim(*args)
    workers, done = set(), 0
    # a guard, not a timing: a sweep that never printed a progress line is ended, and the assert below says so
    guard = threading.Timer(600, os.killpg, (first.pid, signal.SIGKILL))
    guard.start()
    try:
        for line in first.stderr:  # without a terminal, a progress line every 5 s: "...: 9/20 pt (45 %), ..."
            workers |= {c.pid for c in psutil.Process(first.pid).children(recursive=True)}
            if " pt (" in line:
                done = int(line.split(": ")[1].split("/")[0])
                if done > 0:
                    break
    finally:
        guard.cancel()
    assert 0 < done <= free, f"the progress lines ended at {done} of {n}"
    os.killpg(first.pid, signal.SIGINT)  # Ctrl-C in a terminal: the client and its workers get it
    rest = first.stderr.read()
    first.wait(timeout=600)  # guards against a hang, sized far above any machine's time
    assert first.returncode == 130
    assert rest.strip().splitlines()[-1] == "cosim: interrupted (a sweep resumes where it stopped when run again)"
    assert "Traceback" not in rest, rest
    assert workers, "the sweep started no worker process"
    assert not left_running(workers, timeout=120), "worker processes left behind"
    kept = sweep_store.finished(out)
    assert len(kept) >= done and set(kept.values()) == {"ok"}  # what finished was written on the way out
    parts = {p: p.stat().st_mtime_ns for p in sweep_store.parts(out, "points")}

    hold.unlink()
    second = cosim(*args)
    stdout, stderr = second.communicate(timeout=600)
    assert second.returncode == 0, stderr
    assert {p: p.stat().st_mtime_ns for p in parts} == parts  # finished parts untouched
    new = [p for p in sweep_store.parts(out, "points") if p not in parts]
    recomputed = [pid for p in new for pid in pd.read_parquet(p)["point"]]
    every = [p.id for p in sweep_file.read(tmp_path / "sweep.toml").points]
    assert sorted(recomputed) == sorted(set(every) - set(kept))  # only the missing points, once each
    table = pd.read_csv(out / "criteria.csv")
    assert list(table["point"]) == every and (table["status"] == "ok").all()
    assert np.allclose(table["f.y.peak"], STOP, rtol=0, atol=1e-12)


def small_sweep(faulty, client, out):
    """Four points in two parts of two points each."""
    points = plan(n=4)
    sweep.run_sweep(faulty, points, out, client=client, progress=False, chunk=2, flush_points=2,
                    flush_seconds=float("inf"))
    assert len(sweep_store.parts(out, "points")) == 2
    return points


@pytest.mark.parametrize("kind", ["points", "signals"])
def test_a_damaged_part_is_never_read_as_a_result_and_its_points_run_again(faulty, client, tmp_path, kind, caplog):
    points = small_sweep(faulty, client, tmp_path)
    part = sweep_store.parts(tmp_path, kind)[1]
    lost = set(pd.read_parquet(tmp_path / "points" / part.name)["point"])
    data = part.read_bytes()
    part.write_bytes(data[: len(data) // 2])  # a disk that lost the end of the file
    for k in ("points", "signals"):  # what a client killed while writing leaves: never a part
        (tmp_path / k / f".part-000003.parquet.{os.getpid()}.tmp").write_bytes(b"PAR1 half a file")

    with pytest.raises(ResultFileError) as info:  # a reader names the file instead of a pyarrow traceback
        sweep_store.read_signals(tmp_path) if kind == "signals" else sweep_store.read_points(tmp_path)
    assert str(part) in str(info.value) and "not a readable Parquet file" in str(info.value)

    kept = sweep_store.parts(tmp_path, "points")[0]
    mtime = kept.stat().st_mtime_ns
    with caplog.at_level(logging.WARNING, logger="cosim"):
        table = sweep.run_sweep(faulty, points, tmp_path, client=client, progress=False)
    warnings = [r.getMessage() for r in caplog.records if r.name.startswith("cosim") and r.levelno == logging.WARNING]
    assert len(warnings) == 1 and str(part) in warnings[0] and "its points run again" in warnings[0]
    for k in ("points", "signals"):  # the pair moved aside, kept
        assert (tmp_path / k / (part.name + ".corrupt")).is_file() and not (tmp_path / k / part.name).exists()
    assert kept.stat().st_mtime_ns == mtime
    new = sweep_store.parts(tmp_path, "points")[1:]
    assert [set(pd.read_parquet(p)["point"]) for p in new] == [lost]  # exactly the damaged part's points again
    assert new[0].name == "part-000003.parquet"  # a new name, not the one moved aside
    assert_completed(table, [p.id for p in points.points])
    signals = sweep_store.read_signals(tmp_path)
    assert sorted(signals.groupby("point").size().index) == sorted(p.id for p in points.points)
    assert (signals.groupby("point").size() == 11).all()


def test_a_sweep_without_its_system_file_is_one_line_and_exit_2(tmp_path):
    (tmp_path / "sweep.toml").write_text(INTERRUPTED.format(delays="0.0", holds="0.0"))
    res = cosim("sweep", tmp_path / "nosuch.toml", tmp_path / "sweep.toml", "-o", tmp_path / "out")
    stdout, stderr = res.communicate(timeout=60)
    assert res.returncode == 2 and stderr.strip() == f"cosim: {tmp_path / 'nosuch.toml'}: no such system file"
    assert not (tmp_path / "out").exists()  # nothing started, nothing written
