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
