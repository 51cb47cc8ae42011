"""Sweeps under faults, on a real Dask LocalCluster bound to 127.0.0.1: an FMU that segfaults in
one point, a worker killed with SIGKILL mid-point, `cosim sweep` interrupted with SIGINT and run
again, a leftover temporary and a damaged part in the results. Every other point completes, a
crashed point runs once more and is then recorded failed with its error, a rerun computes only
what is missing, and no partial file is read as a result.

The points run the hand-written test FMU of fault_fmu.py: its output y is the time, so every
point that completes has y.peak = stop time and y.rms = the RMS of the sampled time ramp."""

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
from fault_fmu import build, system_file

from cosim.errors import ResultFileError
from orchestrator import sweep, sweep_file, sweep_store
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
def client():
    """The sweep's own kind of cluster (two single-thread worker processes), stopped at the end."""
    client, cluster = sweep.start_client(workers=2)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def plan(crash=(), delay=0.0, n=8, slow=(), slow_delay=0.0):
    """``n`` points; those in ``crash`` segfault at 0.05 s, those in ``slow`` sleep per step."""
    return sweep_file.expand({"sweep": {"mode": "list"}, "parameters": {
        "f.crash_at": [0.05 if k in crash else 1e9 for k in range(n)],
        "f.step_delay": [slow_delay if k in slow else delay + 1e-4 * k for k in range(n)]}})


def runs(client, point_id) -> int:
    """How often a worker started ``point_id`` (the workers announce every point they start)."""
    return sum(1 for _, msg in client.get_events(TOPIC) if isinstance(msg, dict) and msg.get("point") == point_id)


def assert_completed(table, ok_ids):
    ok = table.set_index("point").loc[list(ok_ids)]
    assert (ok["status"] == "ok").all(), ok[["status", "error"]]
    assert np.allclose(ok["f.y.peak"], STOP, rtol=0, atol=1e-12)
    assert np.allclose(ok["f.y.rms"], RAMP_RMS, rtol=0, atol=1e-12)


@pytest.mark.parametrize("chunk", [1, 4], ids=["one point per task", "four points per task"])
def test_a_segfaulting_point_is_retried_once_then_recorded_failed_and_the_others_complete(faulty, client, tmp_path,
                                                                                          chunk, caplog):
    points = plan(crash=[3], delay=0.001 * chunk)
    crasher = points.points[3].id
    with caplog.at_level(logging.WARNING, logger="cosim"):
        table = sweep.run_sweep(faulty, points, tmp_path, client=client, progress=False, chunk=chunk)
    csv = pd.read_csv(tmp_path / "criteria.csv")
    assert sorted(csv["point"]) == sorted(p.id for p in points.points)  # every point, once
    assert_completed(table, [p.id for p in points.points if p.id != crasher])
    failed = table.set_index("point").loc[crasher]
    assert failed["status"] == "failed"
    for text in (f"point {crasher}", "the worker running it died in each of 2 attempts",
                 "killed by signal 11 (SIGSEGV)"):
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
    from dask.distributed import Client, LocalCluster

    points = plan(crash=[3], delay=0.002)
    crasher = points.points[3].id
    with dask.config.set({"distributed.scheduler.allowed-failures": 3}), \
            LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None, host="127.0.0.1",
                         silence_logs=logging.CRITICAL) as cluster, Client(cluster) as client:
        table = sweep.run_sweep(faulty, points, tmp_path, client=client, progress=False, chunk=4)
        crashed = runs(client, crasher)
    assert sorted(pd.read_csv(tmp_path / "criteria.csv")["point"]) == sorted(p.id for p in points.points)
    assert_completed(table, [p.id for p in points.points if p.id != crasher])
    error = table.set_index("point").loc[crasher, "error"]
    assert error.startswith(f"WorkerDied: point {crasher}: ") and "killed by signal 11 (SIGSEGV)" in error
    assert crashed >= 2


def test_a_worker_killed_mid_point_is_not_the_points_fault_it_runs_again_and_completes(faulty, client, tmp_path,
                                                                                        caplog):
    points = plan(n=6, slow=[2], slow_delay=0.1)  # the slow point takes 10 x 0.1 s
    slow = points.points[2].id
    killed = {}

    def kill_when_running():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not killed:
            for _, msg in client.get_events(TOPIC):
                if isinstance(msg, dict) and msg.get("point") == slow:
                    time.sleep(0.3)  # well inside its 1 s
                    os.kill(msg["pid"], signal.SIGKILL)
                    killed["pid"] = msg["pid"]
                    break
            time.sleep(0.05)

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


def test_a_point_that_hangs_is_stopped_at_the_point_timeout_recorded_failed_and_the_others_complete(faulty, client,
                                                                                                    tmp_path, caplog):
    # the hung point would sleep 10 x 60 s in its FMU's native code, where Python cannot stop it
    points = sweep_file.expand({"sweep": {"mode": "list", "point_timeout": 2.0}, "parameters": {
        "f.step_delay": [60.0 if k == 1 else 1e-4 * k for k in range(4)]}})
    hung = points.points[1].id
    with caplog.at_level(logging.WARNING, logger="cosim"):
        table = sweep.run_sweep(faulty, points, tmp_path, client=client, progress=False, chunk=1)
    rows = table.set_index("point")
    assert rows.loc[hung, "status"] == "failed"
    assert rows.loc[hung, "error"].startswith(f"PointTimeout: point {hung} ran longer than point_timeout = 2 s")
    assert_completed(table, [p.id for p in points.points if p.id != hung])
    starts = [msg for _, msg in client.get_events(TOPIC) if isinstance(msg, dict) and msg.get("point") == hung]
    assert sum("timeout" not in m for m in starts) == 1  # run once: a hang is not retried
    warnings = [r.getMessage() for r in caplog.records if r.name.startswith("cosim") and r.levelno == logging.WARNING]
    assert any(f"point {hung}: stopped after point_timeout = 2 s" in w for w in warnings), warnings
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
"""


def test_an_interrupted_sweep_keeps_every_finished_point_and_the_rerun_computes_only_the_rest(faulty, tmp_path):
    """`cosim sweep` stopped with Ctrl-C (SIGINT to its process group) once some points finished."""
    n = 20
    # the later points are slower, so the sweep is still running well after the first progress
    # line (5 s) however fast the machine: else it may finish before the interrupt arrives
    delays = [0.06 + 1e-4 * k if k < 8 else 0.15 + 1e-4 * k for k in range(n)]
    (tmp_path / "sweep.toml").write_text(INTERRUPTED.format(delays=", ".join(f"{d:.4f}" for d in delays)))
    out = tmp_path / "out"
    args = ("sweep", faulty, tmp_path / "sweep.toml", "-o", out, "--workers", "2")
    first = cosim(*args)
    workers, done = set(), 0
    for line in first.stderr:  # without a terminal, a progress line every 5 s: "...: 9/20 pt (45 %), ..."
        workers |= {c.pid for c in psutil.Process(first.pid).children(recursive=True)}
        if " pt (" in line:
            done = int(line.split(": ")[1].split("/")[0])
            break
    assert 0 < done < n, f"no progress line before the end ({done} of {n})"
    os.killpg(first.pid, signal.SIGINT)  # Ctrl-C in a terminal: the client and its workers get it
    rest = first.stderr.read()
    first.wait(timeout=60)
    assert first.returncode == 130
    assert rest.strip().splitlines()[-1] == "cosim: interrupted (a sweep resumes where it stopped when run again)"
    assert "Traceback" not in rest, rest
    assert workers, "the sweep started no worker process"
    assert not left_running(workers, timeout=10), "worker processes left behind"
    kept = sweep_store.finished(out)
    assert len(kept) >= done and set(kept.values()) == {"ok"}  # what finished was written on the way out
    parts = {p: p.stat().st_mtime_ns for p in sweep_store.parts(out, "points")}

    second = cosim(*args)
    stdout, stderr = second.communicate(timeout=120)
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
    (tmp_path / "sweep.toml").write_text(INTERRUPTED.format(delays="0.0"))
    res = cosim("sweep", tmp_path / "nosuch.toml", tmp_path / "sweep.toml", "-o", tmp_path / "out")
    stdout, stderr = res.communicate(timeout=60)
    assert res.returncode == 2 and stderr.strip() == f"cosim: {tmp_path / 'nosuch.toml'}: no such system file"
    assert not (tmp_path / "out").exists()  # nothing started, nothing written
