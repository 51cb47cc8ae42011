"""A sweep's results as one Parquet dataset, written by the client in parts of many points.

    points/part-000001.parquet ...   one row per finished point: point, status, error, elapsed_s,
                                     worker, the swept values, the criteria
    signals/part-000001.parquet ...  the recorded signals, long: point, time, one column per signal
    criteria.parquet, criteria.csv   every point of the sweep in its order (written at the end)
    sweep.json                       the sweep's options, swept names, system hash, shipped FMUs

Finished points are buffered and written together (every ``flush_points`` points or
``flush_seconds``), so bookkeeping per point is constant and the client holds at most one
part in memory. A part is written to a temporary name and renamed; the signals part of a batch
before its points part, so a point is finished once its row is in ``points/``. A client that
dies loses at most the unwritten batch; a rerun reads the ``point`` and ``status`` columns to
know what is done. A point run again (``--retry-failed``) is read from its newest part.

No partial file is read as a result: a temporary (``.part-*.tmp``, what a client killed while
writing leaves) is never a part, and a part that is not a readable Parquet file (truncated,
damaged on disk) stops a reader with an error naming it. A sweep run, which owns the folder,
moves such a part and its twin aside (``part-N.parquet.corrupt``, kept for a look, never deleted)
with a warning and computes its points again: they are then not finished, and nothing is lost
that the file still held in readable form, since it stays on disk."""

from __future__ import annotations

import logging
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from cosim.errors import ResultFileError

POINTS, SIGNALS = "points", "signals"
CORRUPT = ".corrupt"  # suffix of a part moved aside

_log = logging.getLogger("cosim.sweep")


def parts(folder: Path, kind: str) -> list[Path]:
    return sorted((Path(folder) / kind).glob("part-*.parquet"))


def _unreadable(exc: Exception) -> bool:
    """A file that is not valid Parquet (pyarrow says so with ArrowException or an OSError without
    an errno), as opposed to one the system cannot open (permissions, a vanished disk)."""
    return isinstance(exc, pa.ArrowException) or (isinstance(exc, OSError) and exc.errno is None)


def _read(path: Path, **kwargs) -> pa.Table:
    try:
        return pq.read_table(path, **kwargs)
    except Exception as exc:
        if not _unreadable(exc):
            raise
        raise ResultFileError(f"{path}: not a readable Parquet file ({str(exc).splitlines()[0]}); running the sweep "
                              "again moves it aside and computes its points again") from None


def quarantine(folder: Path) -> list[Path]:
    """Move every part that is not readable, and its twin in the other kind, aside; the moved paths.

    A points part is read whole in the columns a rerun uses; a signals part by its footer (a
    truncated file has none), so resuming a large sweep does not read all its signals."""
    folder = Path(folder)
    bad = set()
    for kind in (POINTS, SIGNALS):
        for path in parts(folder, kind):
            try:
                pq.read_table(path, columns=["point", "status"]) if kind == POINTS else pq.read_metadata(path)
            except Exception as exc:
                if not _unreadable(exc):
                    raise
                bad.add(path.name)
                _log.warning("%s: not a readable Parquet file (%s); moved aside to %s%s, its points run again",
                             path, str(exc).splitlines()[0], path.name, CORRUPT)
    moved = []
    for name in sorted(bad):
        for kind in (POINTS, SIGNALS):
            path = folder / kind / name
            if path.exists():
                path.replace(path.with_name(name + CORRUPT))
                moved.append(path)
    return moved


def finished(folder: Path) -> dict[str, str]:
    """point id -> status of every point in the dataset (the newest part wins)."""
    status = {}
    for path in parts(folder, POINTS):
        table = _read(path, columns=["point", "status"])
        status.update(zip(table.column("point").to_pylist(), table.column("status").to_pylist()))
    return status


def read_points(folder: Path) -> pd.DataFrame:
    """One row per point (the newest run of a point wins), in the order they finished."""
    frames = [_read(p).to_pandas() for p in parts(folder, POINTS)]
    if not frames:
        return pd.DataFrame(columns=["point", "status", "error"])
    frame = pd.concat(frames, ignore_index=True)
    return frame.drop_duplicates("point", keep="last").reset_index(drop=True)


def read_signals(folder: Path, points=None) -> pd.DataFrame:
    """The recorded signals of ``points`` (default all), long: point, time, signals.

    Only rows of the newest part that holds a point count (an earlier failed or orphaned run of
    it is skipped)."""
    wanted = None if points is None else set(points)
    newest = {}
    for k, path in enumerate(parts(folder, SIGNALS)):
        ids = _read(path, columns=["point"]).column("point").unique().to_pylist()
        for pid in ids:
            if wanted is None or pid in wanted:
                newest[pid] = k
    frames = []
    for k, path in enumerate(parts(folder, SIGNALS)):
        mine = [pid for pid, part in newest.items() if part == k]
        if mine:
            frames.append(_read(path, filters=[("point", "in", mine)]).to_pandas())
    if not frames:
        return pd.DataFrame(columns=["point", "time"])
    frame = pd.concat(frames, ignore_index=True)
    frame["point"] = frame["point"].astype(str)
    return frame


def point_frame(folder: Path, point: str) -> pd.DataFrame:
    """One point's signals as a run's results: time and the signals."""
    return read_signals(folder, [point]).drop(columns="point").reset_index(drop=True)


class Writer:
    """Buffers finished points and writes them as parts of the dataset."""

    def __init__(self, folder: Path, signal_names: list[str], *, flush_points: int = 1000,
                 flush_seconds: float = 10.0, flush_values: int = 4_000_000):
        self.folder = Path(folder)
        for kind in (POINTS, SIGNALS):
            (self.folder / kind).mkdir(parents=True, exist_ok=True)
        self.columns = ["time", *signal_names]
        self.flush_points, self.flush_seconds, self.flush_values = flush_points, flush_seconds, flush_values
        # parts moved aside count too, so a new part never takes the name of one
        existing = [int(p.name.split("-")[1].split(".")[0]) for kind in (POINTS, SIGNALS)
                    for p in (self.folder / kind).glob("part-*.parquet*")]
        self.sequence = max(existing, default=0)
        self._rows: list[dict] = []
        self._signals: list[tuple[str, np.ndarray]] = []
        self._values = 0
        self._since = time.monotonic()
        self.written = 0

    def add(self, row: dict, signals: np.ndarray | None = None) -> None:
        self._rows.append(row)
        if signals is not None:
            self._signals.append((row["point"], signals))
            self._values += signals.size
        if (len(self._rows) >= self.flush_points or self._values >= self.flush_values
                or time.monotonic() - self._since >= self.flush_seconds):
            self.flush()

    def flush(self) -> None:
        self._since = time.monotonic()
        if not self._rows:
            return
        self.sequence += 1
        name = f"part-{self.sequence:06d}.parquet"
        if self._signals:
            ids = np.concatenate([np.full(len(s), i, dtype=np.int32) for i, (_, s) in enumerate(self._signals)])
            labels = pa.array([pid for pid, _ in self._signals], pa.string())
            data = np.concatenate([s for _, s in self._signals])
            table = pa.table({"point": pa.DictionaryArray.from_arrays(pa.array(ids), labels),
                              **{c: data[:, j] for j, c in enumerate(self.columns)}})
            _write(table, self.folder / SIGNALS / name)
        _write(pa.Table.from_pandas(pd.DataFrame(self._rows), preserve_index=False), self.folder / POINTS / name)
        self.written += len(self._rows)
        self._rows, self._signals, self._values = [], [], 0


def _write(table: pa.Table, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    pq.write_table(table, tmp)
    tmp.replace(path)
