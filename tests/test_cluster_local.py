"""The local cluster a sweep or an optimization starts (orchestrator.cluster.local_cluster) has
no dashboard and listens on 127.0.0.1 only, on ports the system picks: never on the dashboard's
8787, which two clusters started side by side (parallel tests, two sweeps) would compete for."""

from __future__ import annotations

import os
import urllib.error
import urllib.request
import warnings

import psutil

from orchestrator import sweep

DASHBOARD_PORT = 8787  # Dask's default dashboard port


def _listening(pid: int) -> set[tuple[str, int]]:
    return {(c.laddr.ip, c.laddr.port) for c in psutil.Process(pid).net_connections("tcp")
            if c.status == psutil.CONN_LISTEN}


def _get(url: str) -> int:
    try:
        with urllib.request.urlopen(url, timeout=60) as reply:  # a guard: a local server answers at once
            return reply.status
    except urllib.error.HTTPError as exc:
        return exc.code


def test_a_local_cluster_has_no_dashboard_and_listens_on_no_port_8787():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        client, cluster = sweep.start_client(workers=1)
    try:
        # were 8787 taken, Dask would say so as it moved elsewhere ("Port 8787 is already in use")
        assert not [w for w in caught if str(DASHBOARD_PORT) in str(w.message)], [str(w.message) for w in caught]
        info = client.scheduler_info()
        http = info["services"]["dashboard"]  # Dask's name for the scheduler's HTTP server, dashboard or not
        assert http != DASHBOARD_PORT
        assert ("127.0.0.1", http) in _listening(os.getpid())
        base = f"http://127.0.0.1:{http}"
        assert _get(f"{base}/health") == 200  # the HTTP server Dask always runs
        assert _get(f"{base}/status") == 404  # the dashboard's page: not served
        for pid in client.run(os.getpid).values():  # the worker processes
            ports = _listening(pid)
            assert ports and all(ip == "127.0.0.1" and port != DASHBOARD_PORT for ip, port in ports), ports
    finally:
        client.close()
        cluster.close()


def test_a_scheduler_file_being_written_is_read_once_whole_and_a_broken_one_is_named(tmp_path, monkeypatch):
    """Dask writes its scheduler file in place: a `cosim` started beside a starting scheduler can read
    it half written. The address is taken once the file parses; a file that never does is one error
    naming it, after SCHEDULER_FILE_WAIT s."""
    import threading

    import pytest

    from cosim.errors import CosimError
    from orchestrator import cluster

    path = tmp_path / "scheduler.json"
    path.write_text('{"type": "Scheduler", "addr')  # the scheduler is still writing
    done = threading.Timer(0.3, lambda: path.write_text('{"type": "Scheduler", "address": "tcp://127.0.0.1:8786"}'))
    done.start()
    try:
        assert cluster.Scheduler(file=path).target() == "tcp://127.0.0.1:8786"
    finally:
        done.cancel()
    monkeypatch.setattr(cluster, "SCHEDULER_FILE_WAIT", 0.2)
    path.write_text("[1, 2")
    with pytest.raises(CosimError, match=f"{path}: not a Dask scheduler file"):
        cluster.Scheduler(file=path).target()
    path.write_text("[1, 2]")  # JSON, but not a scheduler's
    with pytest.raises(CosimError, match="not a Dask scheduler file"):
        cluster.Scheduler(file=path).target()
