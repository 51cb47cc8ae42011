"""Points whose worker died while running them: found, run once more, then recorded failed.
A point that ran longer than the sweep's ``point_timeout`` had its worker end itself; it is
recorded failed at once.

A worker announces each point as it starts it (a Dask event, sent without waiting for an
answer, so a point costs some ten microseconds more); the client listens. When a task is lost because its worker died
(Dask's ``KilledWorker``, or the task is cancelled because the job it needed was lost with the
last workers holding it), the last point the task announced was running: that point is charged
one crash. The task's other points did nothing wrong and run again, one point per task, so a
second crash can be charged to one point only. A point that crashed ``ATTEMPTS`` times is
recorded failed with an error naming it, how its worker died and the attempts. A point lost
``LOSSES`` times in all (queued on workers that others crashed) is recorded failed too, so a
cluster whose workers keep dying ends the sweep instead of running forever.

The sweep's own local cluster has the scheduler give up on a task at its first worker death
(``allowed-failures`` 0), so the count here is the whole story: a point that segfaults kills one
worker per attempt. An external scheduler first retries a task on other workers as often as its
own ``distributed.scheduler.allowed-failures`` says; the count here then comes on top."""

from __future__ import annotations

import logging
import re
import signal
import threading
import time

from distributed.diagnostics.plugin import WorkerPlugin

TOPIC = "cosim-sweep-point"  # the workers' start-of-point events
ATTEMPTS = 2  # runs of a point whose worker died running it: the first crash is retried once
LOSSES = 6  # times a point may be lost in all (a worker died, the shipment was lost) before it is failed

_log = logging.getLogger("cosim.sweep")


class Deaths(logging.Handler):
    """How the worker processes of a cluster whose nannies run in this process ended: pid -> text.

    A worker that dies cannot say why; its nanny sees the exit status and logs it (a local
    cluster's nannies run in the client process). For an external cluster this stays empty and
    the error says to look in the worker's log."""

    PATTERN = re.compile(r"Worker process (\d+) (was killed by signal (\d+)|exited with status (-?\d+)"
                         r"|was killed by unknown signal)")

    def __init__(self):
        super().__init__(logging.INFO)
        self.seen: dict[int, str] = {}
        self._logger = logging.getLogger("distributed.nanny")

    def emit(self, record):
        match = self.PATTERN.search(record.getMessage())
        if match is None:
            return
        pid, _, number, status = match.groups()
        if number is not None:
            try:
                name = f" ({signal.Signals(int(number)).name})"
            except ValueError:
                name = ""
            self.seen[int(pid)] = f"killed by signal {number}{name}"
        elif status is not None:
            self.seen[int(pid)] = f"exited with status {status}"
        else:
            self.seen[int(pid)] = "killed by an unknown signal"

    def how(self, pid, wait: float) -> str:
        """How process ``pid`` ended, waiting up to ``wait`` s for its nanny to notice."""
        deadline = time.monotonic() + wait
        while pid not in self.seen and time.monotonic() < deadline:
            time.sleep(0.02)
        return self.seen.get(pid, "its process ended; the worker's log says how")

    def __enter__(self):
        self._logger.addHandler(self)
        logging.getLogger("distributed.scheduler").addFilter(_handled)
        return self

    def __exit__(self, *exc):
        self._logger.removeHandler(self)
        logging.getLogger("distributed.scheduler").removeFilter(_handled)


def _handled(record) -> bool:
    """False for a local scheduler's lines about what the client handles here (a task lost with
    its worker, the shipment lost with the last worker holding it): one line per crash says it."""
    text = record.getMessage()
    return not ("workers died while trying to run it" in text or "caused the cluster to lose scattered data" in text)


class IgnoreInterrupt(WorkerPlugin):
    """Workers of the sweep's own cluster ignore SIGINT: Ctrl-C in a terminal reaches the whole
    process group, and the client, not its workers, stops the sweep (it keeps what finished and
    closes the cluster). Registered on the client, so workers a nanny restarts get it too."""

    name = "cosim-ignore-interrupt"

    def setup(self, worker):
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)


class Retries:
    """The client's account of lost tasks for one ``Evaluator.run`` (``run`` tags its events).

    The client subscribes to the workers' announcements and keeps the last one of each task in
    flight: the scheduler sends an event to the client before it reports the task lost (both on
    the client's one stream, in order), and the log the scheduler keeps of a topic is short
    (1000 events), so a busy cluster could push it out before the client asked."""

    def __init__(self, client, run: str, deaths: Deaths, local: bool):
        self.client, self.run, self.deaths, self.local = client, run, deaths, local
        self.crashes: dict[str, int] = {}
        self.losses: dict[str, int] = {}
        self.started: dict[int, dict] = {}  # task in flight -> the last point it announced
        self.latest: dict = {}  # worker process -> the task it announced last
        client.subscribe_topic(TOPIC, self._announced)

    def _announced(self, event) -> None:  # on the client's event loop
        msg = event[1]
        if isinstance(msg, dict) and msg.get("run") == self.run:
            self.started[msg["task"]] = msg  # a timed-out point's second event replaces its first
            self.latest[msg.get("pid")] = msg["task"]

    def done(self, task: int) -> None:
        self.started.pop(task, None)

    def close(self) -> None:
        self.client.unsubscribe_topic(TOPIC)

    def lost(self, task: int, batch: list) -> tuple[list, list[dict]]:
        """A task of ``batch`` = [(id, overrides)] lost with its worker: (points to run again, one
        per task; results of points given up). A task that started no point charges none."""
        running = self.started.pop(task, None)
        if running is not None and self.latest.get(running.get("pid")) != task:
            running = None  # its worker went on to another task: this one had finished, its result was lost
        again, given_up = [], []
        for pid, overrides in batch:
            if running is not None and running["point"] == pid and "timeout" in running:
                # it would hang again: recorded at once, not run a second time
                given_up.append(failed_result(pid, f"PointTimeout: point {pid} ran longer than point_timeout = "
                                             f"{running['timeout']:g} s; its worker (pid {running.get('pid', '?')}) "
                                             f"was stopped", running.get("pid")))
                _log.warning("point %s: stopped after point_timeout = %g s; recorded failed", pid, running["timeout"])
                continue
            if running is not None and running["point"] == pid:
                self.crashes[pid] = self.crashes.get(pid, 0) + 1
                how = self.deaths.how(running.get("pid"), 2.0 if self.local else 0.0)
                where = f"worker {running.get('worker', '?')}, pid {running.get('pid', '?')}"
                if self.crashes[pid] >= ATTEMPTS:
                    given_up.append(failed_result(pid, f"WorkerDied: point {pid}: the worker running it died in each of "
                                                 f"{self.crashes[pid]} attempts ({how}; last on {where})",
                                            running.get("pid")))
                    continue
                _log.warning("point %s: the worker running it died (%s; %s); running it again, attempt %d of %d",
                             pid, how, where, self.crashes[pid] + 1, ATTEMPTS)
            self._again(pid, overrides, again, given_up)
        return again, given_up

    def _again(self, pid, overrides, again, given_up):
        self.losses[pid] = self.losses.get(pid, 0) + 1
        if self.losses[pid] >= LOSSES:
            given_up.append(failed_result(pid, f"WorkerDied: point {pid}: lost {self.losses[pid]} times with workers that "
                                         f"died before it finished (it crashed {self.crashes.get(pid, 0)} of them)",
                                    None))
        else:
            again.append((pid, overrides))


def failed_result(pid: str, error: str, worker) -> dict:
    """The row of a point that ran no further than ``error`` says (no traceback, no time)."""
    return {"point": pid, "status": "failed", "error": error, "traceback": "", "elapsed_s": 0.0, "worker": worker}
