"""Run a sweep's points on Dask distributed, with no shared filesystem; write results; resume.

The client packs what the points need (orchestrator.shipping: FMUs, data files and the master
loop by sha256) and scatters it to the workers once. Points travel in tasks of several points
each (a few ids and overrides); a worker keeps its loaded FMUs between points and resets them
(orchestrator.sweep_worker). Results come back to the client, which writes them as one Parquet
dataset (orchestrator.sweep_store); a worker writes nothing the client reads. Only a window of
tasks is in flight, so the client's memory does not grow with the number of points.

    points/, signals/            the dataset (parts of many points each)
    criteria.parquet, criteria.csv   one row per point: swept values, status, scalar criteria
    sweep.json                   the sweep's points and options, the system hash, the shipped FMUs
    fingerprint.json             what determines the results (orchestrator.fingerprint): a rerun
                                 resumes only when its own fingerprint is the same
"""

from __future__ import annotations

import itertools
import json
import sys
import time
from collections import deque
from pathlib import Path

import pandas as pd

from . import fingerprint, metadata, shipping, study_check, sweep_faults, sweep_store
from .cluster import (
    ClusterError,
    Scheduler,
    close_local,
    connect,
    local_cluster,
    wait_for_workers,
)
from .progress import Bar
from .run import prepare
from .sweep_file import Sweep
from .sweep_worker import recorded, run_points


def record_list(job, describe, options: dict) -> list[str]:
    """The evaluation FMU's criteria outputs plus the sweep's ``record`` (criteria need only the
    end values, the signals are what the report plots); without either, every output.
    ``describe(sha)``: the model description of the shipped FMU ``sha``."""

    def outputs(name):
        return [v for v in describe(job.components[name]["fmu"]).modelVariables if v.causality == "output"]

    return recorded(list(job.components), outputs, options)


def start_client(scheduler=None, workers=2):
    """A client of ``scheduler`` (an address or an orchestrator.cluster.Scheduler: address or
    scheduler file, TLS), else of a new local cluster; (client, cluster)."""
    import dask
    from dask.distributed import Client

    if scheduler:
        return connect(Scheduler.of(scheduler)), None
    # the client runs a point again once when its worker died (orchestrator.sweep_faults); the
    # scheduler's own retries would let one segfaulting point kill several workers first
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        cluster = local_cluster(workers)
    client = Client(cluster)
    client.register_plugin(sweep_faults.IgnoreInterrupt())
    return client, cluster


SHIP_ATTEMPTS = 10  # each failed one is a death during the shipment; a crashing point causes a few, not ten


def chunk_size(n_points: int, n_workers: int) -> int:
    """Points per task: several, so Dask's per-task cost is shared, yet about twenty tasks per
    worker so the load stays balanced and progress is smooth."""
    return max(1, min(50, n_points // max(1, 20 * n_workers)))


class Evaluator:
    """Points of one system on a Dask client: pack once, then ``map`` batches of overrides."""

    def __init__(self, system, client, options: dict, swapped_models=(), override_values=()):
        self.client = client
        self.job, blobs = shipping.pack(system, swapped_models, override_values)
        self.blobs = blobs
        self._descriptions = {}
        self.options = dict(options)
        self.options["record"] = record_list(self.job, self.description, self.options)
        self.ship()
        self.columns = ["time", *self.options["record"]]

    def ship(self) -> None:
        """One copy of the job per worker, kept there for every task that names it. Shipped again
        after a worker died: workers that start later fetch it from others, so the copies of the
        first shipment may all be gone. Waits for a worker first: right after deaths every worker
        may be restarting, and a scatter to none fails. A worker that dies while it receives the
        shipment, or after the wait and before the scatter (a point retried and crashing again),
        fails the scatter (CommClosedError, "No valid workers found"): it goes again to the
        workers there then."""
        from distributed.comm.core import CommClosedError

        for attempt in range(1, SHIP_ATTEMPTS + 1):
            wait_for_workers(self.client)
            try:
                self.shipment = self.client.scatter((self.job, self.blobs), broadcast=True, hash=False)
                return
            except (CommClosedError, TimeoutError) as exc:
                if attempt == SHIP_ATTEMPTS:
                    raise ClusterError(f"a worker died during each of {SHIP_ATTEMPTS} shipments of the sweep's "
                                       f"system: {exc}") from None

    def description(self, sha: str):
        """The model description of the shipped FMU ``sha``, read once (corners share one FMU)."""
        if sha not in self._descriptions:
            import io

            from fmpy import read_model_description

            self._descriptions[sha] = read_model_description(io.BytesIO(self.blobs[sha]))
        return self._descriptions[sha]

    def workers(self) -> int:
        return max(1, len(self.client.scheduler_info().get("workers", {})))

    def units(self, overrides) -> dict:
        """'component.variable' -> unit from the model descriptions of the shipped FMUs, a model that
        ``overrides`` (dicts of values, 'comp.model' among them) swaps in for the variables its
        component's own FMU lacks: recorded in the folder's metadata so the report reads units
        instead of declaring every model (6.4 s of the lev corner sweep's 14 s report under load)."""
        def of(sha):
            return {v.name: metadata.unit_of(v) for v in self.description(sha).modelVariables}

        units = {f"{name}.{k}": u for name, comp in self.job.components.items() for k, u in of(comp["fmu"]).items()}
        swaps = {(k[:-len(".model")], str(v)) for over in overrides for k, v in over.items() if k.endswith(".model")}
        for comp, model in sorted(swaps):
            if isinstance(self.job.models.get(model), str):  # else the points that swap it in failed
                for k, u in of(self.job.models[model]).items():
                    units.setdefault(f"{comp}.{k}", u)
        return units

    def run(self, points, on_result, chunk=None, in_flight=None):
        """Run ``points`` = [(id, overrides)], calling ``on_result(result)`` once per point as each
        finishes. A point whose worker died is run again (orchestrator.sweep_faults)."""
        import uuid
        from concurrent.futures import CancelledError

        from dask.distributed import KilledWorker, as_completed

        n_workers = self.workers()
        chunk = chunk or chunk_size(len(points), n_workers)
        window = in_flight or 3 * n_workers
        batches = (points[i:i + chunk] for i in range(0, len(points), chunk))
        again = deque()  # points of lost tasks, one per task, before new batches
        running = as_completed()
        pending = {}
        tasks = itertools.count()
        tag = uuid.uuid4().hex
        dead = set()

        def submit():
            batch = [again.popleft()] if again else next(batches, None)
            if batch is None:
                return False
            task = next(tasks)
            future = self.client.submit(run_points, self.shipment, batch, self.options, (tag, task), pure=False)
            pending[future] = task, batch
            running.add(future)
            return True

        local = getattr(self.client, "cluster", None) is not None  # its nannies log here how workers died
        with sweep_faults.Deaths() as deaths:
            retries = sweep_faults.Retries(self.client, tag, deaths, local)
            try:
                while len(pending) < window and submit():
                    pass
                for future in running:
                    task, batch = pending.pop(future)
                    try:
                        results = future.result()
                    except (KilledWorker, CancelledError) as exc:
                        # its worker died (a crash in native code, killed), or the shipment it needed
                        # was lost with the workers that held it: find the point that was running
                        lost, results = retries.lost(task, batch)
                        again.extend(lost)
                        address = getattr(getattr(exc, "last_worker", None), "address", None)
                        if any(f.status != "finished" for f in self.shipment) or address not in dead:
                            dead.add(address)  # shipped again once per dead worker, not per task it held
                            self.ship()
                    except Exception as exc:  # the task itself failed outside a point: its points are recorded
                        results = [sweep_faults.failed_result(pid, f"{type(exc).__name__}: {exc}", None)
                                   for pid, _ in batch]
                    retries.done(task)
                    del future
                    while len(pending) < window and submit():
                        pass
                    for result in results:
                        on_result(result)
            finally:
                retries.close()


def row(point, swept, result) -> dict:
    entry = {"point": point.id, **{k: point.values.get(k) for k in swept}, "status": result["status"],
             "error": result.get("error", ""), "elapsed_s": round(result["elapsed_s"], 6),
             "simulate_s": round(result.get("simulate_s", 0.0), 6),
             "worker": str(result.get("worker"))}
    if result["status"] != "ok":
        entry["traceback"] = result.get("traceback", "")
    entry.update(result.get("criteria", {}))
    return entry


def write_table(out: Path, sweep: Sweep) -> pd.DataFrame:
    """criteria.parquet/.csv: every finished point, in the sweep's order."""
    frame = sweep_store.read_points(out)
    order = {p.id: k for k, p in enumerate(sweep.points)}
    frame = frame[frame["point"].isin(order)]
    frame = frame.iloc[frame["point"].map(order).argsort()].reset_index(drop=True)
    for suffix in ("parquet", "csv"):
        tmp = out / f".criteria.{suffix}.tmp"
        frame.to_parquet(tmp, index=False) if suffix == "parquet" else frame.to_csv(tmp, index=False)
        tmp.replace(out / f"criteria.{suffix}")
    return frame


def _describe(out: Path, system, source, sweep: Sweep, evaluator: Evaluator | None):
    info = {"system": system.name, "system_file": str(source) if source else None,
            "system_sha256": metadata.system_hash(system),
            "sweep_file": str(sweep.source) if sweep.source else None, "swept": sweep.swept,
            "options": evaluator.options if evaluator else dict(sweep.options), "n_points": len(sweep.points),
            "points": [{"id": p.id, "values": p.values, "overrides": p.overrides} for p in sweep.points],
            "versions": metadata.versions(), "command": sys.argv[:],
            "meta": metadata.describe(system)}  # parameters, models, experiment: what the report shows
    if evaluator is not None:
        info["meta"]["units"] = evaluator.units(p.overrides for p in sweep.points)
        info["fmus_sha256"] = {n: c["fmu"] for n, c in evaluator.job.components.items()}
        info["models_sha256"] = evaluator.job.models
        info["files_sha256"] = evaluator.job.files
    tmp = out / ".sweep.json.tmp"
    tmp.write_text(json.dumps(info, indent=1, default=str))
    tmp.replace(out / "sweep.json")


def run_sweep(system, sweep: Sweep, out: str | Path, *, workers: int = 2, scheduler=None,
              retry_failed: bool = False, progress: bool = True, client=None, chunk=None,
              flush_points: int = 1000, flush_seconds: float = 10.0, stats: dict | None = None,
              check: bool = True, restart: bool = False) -> pd.DataFrame:
    """Run the points not yet finished in ``out``; returns the criteria table of all points.

    The sweep is checked against the system first (orchestrator.study_check): a file that does
    not fit raises StudyCheckError naming every problem before a worker starts or ``out`` is
    made. ``check=False`` runs the points as given; a worker then refuses a bad value as that
    point's failure.

    A folder that holds results is resumed only when they are of this system and sweep (the same
    fingerprint, orchestrator.fingerprint); otherwise ResumeError names what differs, before
    anything in ``out`` is read, moved or written. ``restart=True`` removes the sweep's results
    from ``out`` (once the client is up) and computes every point again.

    ``stats``, when given, receives the client's own cost: ``points``, ``bookkeeping_s`` (time in
    writing and counting finished points), ``pack_s`` (export, hashing, scatter) and ``run_s``."""
    out = Path(out)
    system, source = prepare(system)
    if check:
        study_check.check_sweep(system, sweep)
    mark = fingerprint.of_sweep(system, sweep)
    if not restart:
        fingerprint.check(out, mark)
    done = {}
    if out.is_dir() and not restart:
        sweep_store.quarantine(out)  # a damaged part's points are not finished: they run again
        done = sweep_store.finished(out)
    todo = [p for p in sweep.points if p.id not in done or (retry_failed and done[p.id] != "ok")]
    if not todo:
        out.mkdir(parents=True, exist_ok=True)
        if not (out / "sweep.json").is_file():
            _describe(out, system, source, sweep, None)
        return write_table(out, sweep)
    own = client is None
    cluster = None
    if own:  # before the folder is made: a scheduler that cannot run the points leaves nothing behind
        client, cluster = start_client(scheduler, workers)
    ended = False
    try:
        if restart:
            fingerprint.clear(out)
        out.mkdir(parents=True, exist_ok=True)
        fingerprint.write(out, mark)  # before any result: a folder with results has its fingerprint
        models = {str(v) for p in todo for k, v in p.overrides.items() if k.endswith(".model")}
        values = {v for p in todo for v in p.overrides.values() if isinstance(v, str)}
        t_pack = time.perf_counter()
        evaluator = Evaluator(system, client, sweep.options, models, values)
        t_pack = time.perf_counter() - t_pack
        _describe(out, system, source, sweep, evaluator)
        writer = sweep_store.Writer(out, evaluator.options["record"], flush_points=flush_points,
                                    flush_seconds=flush_seconds)
        by_id = {p.id: p for p in todo}
        failed, bookkeeping = 0, 0.0
        t_run = time.perf_counter()
        with Bar(f"sweep {system.name} ({len(todo)} of {len(sweep.points)} points)", total=len(todo),
                 unit="pt", enabled=progress) as bar:
            def finished(result):
                nonlocal failed, bookkeeping
                t0 = time.perf_counter()
                point = by_id[result["point"]]
                writer.add(row(point, sweep.swept, result), result.get("signals"))
                if result["status"] != "ok":
                    failed += 1
                    bar.note(f"{failed} failed")
                bar.advance()
                bookkeeping += time.perf_counter() - t0

            try:
                evaluator.run([(p.id, p.overrides) for p in todo], finished, chunk=chunk)
            finally:
                t0 = time.perf_counter()
                writer.flush()  # what finished is kept, even when interrupted
                bookkeeping += time.perf_counter() - t0
        if stats is not None:
            stats.update(points=len(todo), bookkeeping_s=bookkeeping, pack_s=t_pack,
                         run_s=time.perf_counter() - t_run)
        ended = True
    finally:
        if own:
            client.close()
            if cluster is not None:
                close_local(cluster, abandoned=not ended)  # interrupted: its points in flight are given up
    return write_table(out, sweep)
