"""Run a sweep's points on Dask distributed; write each point as it completes; resume.

Each worker process builds, resolves and simulates its point itself (an FMU instance
cannot be pickled): what travels is the system as a dict and the point's overrides.
Layout of the output folder:

    points/<id>.parquet    recorded signals of a point
    points/<id>.json       its status (ok / failed + error), values, criteria, metadata
    criteria.parquet, criteria.csv   one row per point: swept values, status, scalar criteria
    sweep.json             the sweep's points and options, the system hash
"""

from __future__ import annotations

import json
import logging
import os
import time
import traceback
from pathlib import Path

import pandas as pd

from cosim.systems.toml_file import from_dict, to_dict

from . import metadata
from .progress import Bar
from .run import EVALUATION, criteria, prepare, run
from .sweep_file import Sweep


def run_point(system_dict: dict, source: str | None, overrides: dict, options: dict) -> dict:
    """On a worker: one point. Never raises, so one bad point cannot stop the sweep."""
    t0 = time.perf_counter()
    try:
        system = from_dict(system_dict, source=Path(source) if source else None)
        record = options.get("record")
        result = run(system, overrides=overrides, stop_time=options.get("stop_time"),
                     step_size=options.get("step_size"), algorithm=options.get("algorithm"),
                     output_interval=options.get("output_interval"), record=record, progress=False)
        scalars = criteria(result.frame)
        for key in result.frame.columns[1:]:
            if not key.startswith(EVALUATION + "."):
                signal = result.frame[key]
                scalars[f"{key}.rms"] = float((signal ** 2).mean() ** 0.5)
                scalars[f"{key}.peak"] = float(signal.abs().max())
        return {"status": "ok", "criteria": scalars, "frame": result.frame, "meta": result.meta,
                "elapsed_s": time.perf_counter() - t0, "worker_pid": os.getpid()}
    except Exception as exc:  # recorded with the point; the sweep goes on
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        return {"status": "failed", "error": f"{type(exc).__name__}: {message}",
                "traceback": traceback.format_exc(), "elapsed_s": time.perf_counter() - t0,
                "worker_pid": os.getpid()}


def record_list(system, options: dict) -> list[str] | None:
    """The evaluation FMU's outputs plus the sweep's `record` (criteria need only the end values,
    but the signals they come from are what the report plots)."""
    import fmus

    keep = list(options.get("record", []))
    spec = system.components.get(EVALUATION)
    if spec is not None and spec.model:
        keep += [f"{EVALUATION}.{v.name}" for v in fmus.get(spec.model).variables
                 if v.causality == "output" and v.type == "Real" and not v.name.endswith(("running_rms", "weighted", "running"))]
    return keep or None


def _start_client(scheduler, workers):
    from dask.distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler), None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
    return Client(cluster), cluster


def _pre_export(system, sweep: Sweep):
    """Export every model the points use once, here, so workers find the FMU cache warm."""
    import fmus
    from cosim.modeling.exporter import export

    names = {spec.model for spec in system.components.values() if spec.model and spec.fmu is None}
    names |= {str(v) for p in sweep.points for k, v in p.overrides.items() if k.endswith(".model")}
    for name in sorted(names):
        try:
            export(fmus.get(name))
        except Exception:  # the point that uses it will record the error
            pass


def _write_point(out: Path, point, result: dict) -> dict:
    entry = {"id": point.id, "values": point.values, "overrides": point.overrides, "status": result["status"],
             "elapsed_s": round(result["elapsed_s"], 3)}
    if result["status"] == "ok":
        frame_path = out / "points" / f"{point.id}.parquet"
        result["frame"].to_parquet(frame_path, index=False)
        entry.update(criteria=result["criteria"], meta=result["meta"], results=frame_path.name)
    else:
        entry.update(error=result["error"], traceback=result["traceback"])
    tmp = out / "points" / f".{point.id}.json.tmp"
    tmp.write_text(json.dumps(entry, indent=1, default=str))
    tmp.replace(out / "points" / f"{point.id}.json")  # a point is finished once its JSON exists
    return entry


def load_points(out: Path) -> dict[str, dict]:
    entries = {}
    for path in sorted((Path(out) / "points").glob("*.json")):
        entry = json.loads(path.read_text())
        entries[entry["id"]] = entry
    return entries


def table(entries, swept) -> pd.DataFrame:
    rows = []
    for e in entries:
        row = {"point": e["id"], **{k: e["values"].get(k) for k in swept}, "status": e["status"],
               "error": e.get("error", "")}
        row.update(e.get("criteria", {}))
        rows.append(row)
    return pd.DataFrame(rows)


def write_table(out: Path, sweep: Sweep) -> pd.DataFrame:
    done = load_points(out)
    frame = table([done[p.id] for p in sweep.points if p.id in done], sweep.swept)
    for suffix in ("parquet", "csv"):
        tmp = out / f".criteria.{suffix}.tmp"
        frame.to_parquet(tmp, index=False) if suffix == "parquet" else frame.to_csv(tmp, index=False)
        tmp.replace(out / f"criteria.{suffix}")
    return frame


def run_sweep(system, sweep: Sweep, out: str | Path, *, workers: int = 2, scheduler: str | None = None,
              retry_failed: bool = False, progress: bool = True, client=None) -> pd.DataFrame:
    """Run the points not yet finished in ``out``; returns the criteria table of all points."""
    out = Path(out)
    (out / "points").mkdir(parents=True, exist_ok=True)
    system, source = prepare(system)
    options = dict(sweep.options)
    options["record"] = record_list(system, options)
    done = load_points(out)
    todo = [p for p in sweep.points
            if p.id not in done or (retry_failed and done[p.id]["status"] != "ok")]
    (out / "sweep.json").write_text(json.dumps({
        "system": system.name, "system_file": str(source) if source else None,
        "system_sha256": metadata.system_hash(system),
        "sweep_file": str(sweep.source) if sweep.source else None, "swept": sweep.swept, "options": options,
        "points": [{"id": p.id, "values": p.values, "overrides": p.overrides} for p in sweep.points],
        "versions": metadata.versions(), "command": __import__("sys").argv[:]}, indent=1, default=str))
    if todo:
        _pre_export(system, sweep)
        system_dict = to_dict(system)
        own = client is None
        cluster = None
        if own:
            client, cluster = _start_client(scheduler, workers)
        try:
            from dask.distributed import as_completed

            futures = {client.submit(run_point, system_dict, str(source) if source else None, p.overrides, options,
                                     key=f"point-{p.id}", pure=False): p for p in todo}
            with Bar(f"sweep {system.name} ({len(todo)} of {len(sweep.points)} points)", total=len(todo),
                     unit="pt", enabled=progress) as bar:
                for future in as_completed(futures):
                    try:
                        result = future.result()
                    except Exception as exc:  # the worker itself died (a crash in native code, killed)
                        result = {"status": "failed", "error": f"{type(exc).__name__}: {exc}",
                                  "traceback": "", "elapsed_s": 0.0}
                    _write_point(out, futures[future], result)
                    write_table(out, sweep)
                    bar.advance()
        finally:
            if own:
                client.close()
                if cluster is not None:
                    cluster.close()
    return write_table(out, sweep)
