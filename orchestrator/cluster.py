"""The Dask client of a sweep or an optimization: a local cluster, or a scheduler given by its
address or by the scheduler file a deployment wrote (dask-jobqueue, dask-mpi, `dask scheduler
--scheduler-file`), with TLS as Dask does it.

Security comes from Dask's configuration (``distributed.comm.tls.*`` in a file or in
``DASK_DISTRIBUTED__COMM__TLS__*`` variables), or from ``--tls-ca-file/--tls-cert/--tls-key``,
which set the client's CA, certificate and key and require TLS. Whatever stops the client from
using the scheduler (a TLS scheduler without usable certificates, a refused handshake, an address
nobody answers at, a scheduler no worker joined) is one line naming the address and the cause,
before anything is written."""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

from cosim.errors import CosimError

# how long a scheduler may take to answer: Dask's own distributed.comm.timeouts.connect (30 s);
# how long it may be without a worker before that is reported: cosim.worker-wait in Dask's
# configuration (DASK_COSIM__WORKER_WAIT=10s), 120 s by default
WORKER_WAIT = "120s"


class ClusterError(CosimError):
    """The Dask cluster cannot run the points: names the scheduler's address and the cause."""


@dataclass
class Scheduler:
    """Where the points run: ``address`` or ``file`` of a running scheduler; the client's TLS files."""

    address: str | None = None
    file: Path | None = None
    tls_ca_file: Path | None = None
    tls_cert: Path | None = None
    tls_key: Path | None = None

    @classmethod
    def of(cls, value) -> "Scheduler | None":
        """A Scheduler from what a caller gives: None (a local cluster), an address, a Scheduler."""
        if value is None or isinstance(value, Scheduler):
            return value
        return cls(address=str(value))

    def target(self) -> str:
        """The address, read from the scheduler file when there is one."""
        if self.address:
            return self.address
        path = Path(self.file)
        if not path.is_file():
            raise ClusterError(f"{path}: no such scheduler file")
        address = _read_scheduler_file(path).get("address")
        if not isinstance(address, str) or "://" not in address:
            raise ClusterError(f"{path}: not a Dask scheduler file (no 'address' like tls://HOST:PORT)")
        return address

    def security(self):
        """The client's Security: the TLS shortcut's files, else Dask's configuration."""
        from distributed.security import Security

        given = [f for f in (self.tls_ca_file, self.tls_cert, self.tls_key) if f is not None]
        if not given:
            return Security()  # distributed.comm.tls.* of Dask's configuration, if any
        if len(given) != 3:
            raise ClusterError("give --tls-ca-file, --tls-cert and --tls-key together (or none, and set them in "
                               "Dask's configuration)")
        for path in given:
            if not Path(path).is_file():
                raise ClusterError(f"{path}: no such certificate or key file")
        return Security(tls_ca_file=str(self.tls_ca_file), tls_client_cert=str(self.tls_cert),
                        tls_client_key=str(self.tls_key), require_encryption=True)


HOST = "127.0.0.1"  # a local cluster listens on this machine only
LOST_WORKER_WAIT = "600s"  # 40x Dask's 15 s, far above a restart (two workers started in 6-8 s under load)


def local_cluster(workers: int, **options) -> LocalCluster:  # noqa: F821
    """A LocalCluster of ``workers`` single-thread processes on 127.0.0.1 with no dashboard.

    Dask's scheduler always runs an HTTP server (health, Prometheus metrics, JSON info; the
    dashboard's pages too when bokeh is there and the dashboard is on). ``dashboard_address=None``
    turns the dashboard off but leaves that server on port 8787, where clusters started side by
    side compete for it and warn; here it listens on a port the system picks. ``options`` go to
    LocalCluster (``silence_logs``, ``processes``).

    A worker that dies (a point that crashes its process) is started again by its nanny; the
    cluster closes that nanny for good if no worker of its name is back within
    ``distributed.deploy.lost-worker-timeout`` (15 s), and nothing replaces it. On a loaded
    machine a restart took longer (a sweep lost both workers and ended "no worker joined"), so
    the wait is LOST_WORKER_WAIT here: a nanny whose restart fails closes itself anyway. The value
    is read when a worker is lost, so it is set for the process, not only around the start."""
    import dask
    from dask.distributed import LocalCluster

    dask.config.set({"distributed.deploy.lost-worker-timeout": LOST_WORKER_WAIT})
    options = {"threads_per_worker": 1, "processes": True, "silence_logs": logging.ERROR, **options}
    return LocalCluster(n_workers=workers, host=HOST, dashboard_address=None,
                        scheduler_kwargs={"dashboard_address": f"{HOST}:0"}, **options)


ABANDON_WAIT = 0.5  # s a worker whose points are given up gets to stop by itself (Dask's nanny: 0.8 x 5 s)


def close_local(cluster, abandoned: bool = False) -> None:
    """Close a local cluster. ``abandoned``: the run ends with points still running (Ctrl-C, an
    error), whose results nobody waits for. A worker held in an FMU's native code cannot stop by
    itself, and each nanny waited 4 s for it before killing it (`cosim sweep` took 4.5 s to end
    after Ctrl-C); now it waits ABANDON_WAIT s. A normal end leaves no task running, so every
    worker stops at once and Dask's own wait stays."""
    if abandoned:
        import asyncio
        import contextlib

        async def kill():
            await asyncio.gather(*(w.close(timeout=ABANDON_WAIT) for w in list(cluster.workers.values())),
                                 return_exceptions=True)

        with contextlib.suppress(Exception):  # the close below still ends every worker, only slower
            cluster.sync(kill)
    cluster.close()


SCHEDULER_FILE_WAIT = 2.0  # s: Dask writes its scheduler file in place, so a reader can see it half written


def _read_scheduler_file(path: Path) -> dict:
    """The scheduler file's JSON; read again while it does not parse for SCHEDULER_FILE_WAIT s, as a
    scheduler starting beside ``cosim`` may be writing it."""
    import time

    deadline = time.monotonic() + SCHEDULER_FILE_WAIT
    while True:
        try:
            found = json.loads(path.read_text())
            if not isinstance(found, dict):
                raise ValueError("not a JSON object")
            return found
        except OSError as exc:  # unreadable: waiting does not help
            raise ClusterError(f"{path}: cannot read the scheduler file ({exc})") from None
        except ValueError as exc:
            if time.monotonic() >= deadline:
                raise ClusterError(f"{path}: not a Dask scheduler file ({exc})") from None
            time.sleep(0.05)


def connect(scheduler: Scheduler) -> "Client":  # noqa: F821
    """A client of the running scheduler, with a worker joined; ClusterError naming the address
    and the cause otherwise."""
    import ssl

    from dask.distributed import Client

    address = scheduler.target()
    security = scheduler.security()
    if address.startswith("tls://") and not security.tls_client_cert and not security.tls_ca_file:
        raise ClusterError(f"scheduler {address}: a TLS scheduler needs the client's certificates: give "
                           "--tls-ca-file, --tls-cert and --tls-key, or set distributed.comm.tls.ca-file and "
                           "distributed.comm.tls.client.cert/key in Dask's configuration")
    if security.require_encryption and not address.startswith("tls://"):
        raise ClusterError(f"scheduler {address}: certificates were given, but the address is not tls://")
    quiet = logging.getLogger("distributed")
    level = quiet.level
    quiet.setLevel(logging.CRITICAL)  # the client's own retries and tracebacks: the one line below says it
    try:
        client = Client(address, security=security)
    except (OSError, TimeoutError) as exc:
        raise ClusterError(f"scheduler {address}: cannot connect: {_cause(exc)}") from None
    except (ssl.SSLError, TypeError, ValueError) as exc:
        raise ClusterError(f"scheduler {address}: TLS refused: {_cause(exc)}") from None
    finally:
        quiet.setLevel(level)
    try:
        wait_for_workers(client)
    except ClusterError:
        client.close()
        raise
    return client


def wait_for_workers(client, timeout: float | None = None) -> None:
    """Until a worker is there; ClusterError after ``timeout`` s (default: cosim.worker-wait)."""
    import dask
    from dask.utils import parse_timedelta

    if timeout is None:
        timeout = parse_timedelta(dask.config.get("cosim.worker-wait", WORKER_WAIT))
    try:
        client.wait_for_workers(1, timeout=timeout)
    except TimeoutError:
        raise ClusterError(f"scheduler {client.scheduler.address}: no worker joined within {timeout:g} s "
                           "(start workers with: dask worker ADDRESS)") from None


def _cause(exc: BaseException) -> str:
    """The innermost reason of a connection failure, one line (an SSL alert, a refused port)."""
    seen = exc
    while seen.__cause__ is not None or seen.__context__ is not None:
        seen = seen.__cause__ or seen.__context__
    text = str(seen).splitlines()[0] if str(seen) else type(seen).__name__
    outer = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return outer if seen is exc or text in outer else f"{outer} ({text})"
