"""Processes a test starts in their own session (dask schedulers and workers), stopped by process group."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path


def stop(procs, timeout: float) -> None:
    """SIGTERM every process group, then wait ``timeout`` s for each before SIGKILL."""
    for proc in procs:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
    for proc in procs:
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def scheduler_address(file: Path, proc: subprocess.Popen, log: Path) -> str:
    """The address in the scheduler file that ``proc`` (a `dask scheduler`) writes once it is up.
    Dask writes the file in place (open, json.dump), so it can be there empty or half written:
    read until it parses (a test once read it empty: JSONDecodeError)."""
    deadline = time.monotonic() + 600  # a guard against a scheduler that never comes up, not a timing
    while True:
        assert proc.poll() is None and time.monotonic() < deadline, log.read_text()
        try:
            return json.loads(file.read_text())["address"]
        except (OSError, ValueError, KeyError):
            time.sleep(0.05)
