"""Simulate a system: the timeline, the run loops, recording at output points, a DataFrame of results.

    from cosim import simulate
    df = simulate("systems/quarter_car.toml", stop_time=10.0, record=["body.body.a"])
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import partial
from pathlib import Path

from typing import TYPE_CHECKING

import numpy as np

from ..errors import CosimError, FMUCallError, FMUError, FMUTerminated, SimulationStopped
from ..systems import ResolvedSystem, System, build, load_system, resolve
from ..systems.resolve import value_type
from ..systems.variables import element_names, shape
from . import algorithms
from . import typed_values
from .execution import Execution

if TYPE_CHECKING:  # pandas (and pyarrow under it) load when a frame is made: a run records into numpy
    import pandas as pd

_log = logging.getLogger("cosim.simulation")


def default_record(resolved: ResolvedSystem) -> list[str]:
    """Every Real, Integer and Boolean output of every component (FMI 3.0: every numeric type, and
    an array as one column per element, ``y[1]``, ``y[2]``, ...)."""
    keys = []
    for name, md in resolved.descriptions.items():
        parameters = resolved.system.components[name].parameters
        for v in md.modelVariables:
            if v.causality == "output" and value_type(v) in ("Real", "Integer", "Boolean", "Enumeration"):
                keys += [f"{name}.{e}" for e in element_names(v.name, shape(v, md, parameters))]
    return keys


def simulate(system: str | Path | System | ResolvedSystem, *, algorithm: algorithms.Algorithm | str | None = None,
             stop_time: float | None = None, step_size: float | None = None, record=None,
             output_interval: float | None = None, fmu_dir=None, progress=None, fast=True,
             external=None, execution: Execution | None = None, workspace=None) -> pd.DataFrame:
    """Run ``system`` and return a DataFrame with 'time' and one column per recorded '<component>.<variable>'.

    ``external`` maps "component.input" to a function of time returning (value, derivative): inputs
    driven from Python (a test signal, say), applied before every exchange. ``execution``: an
    initialized Execution of ``system`` to run instead of a new one (the caller owns and frees it).
    ``workspace``: where unpacked FMUs and compiled programs are kept (default: the process's own).

    When an FMU ends the simulation in a step, the last row is its outputs at its last successful
    time (the other components' columns NaN: they were not at that time), if that is after the
    last row recorded."""
    return record_run(system, algorithm=algorithm, stop_time=stop_time, step_size=step_size, record=record,
                      output_interval=output_interval, fmu_dir=fmu_dir, progress=progress, fast=fast,
                      external=external, execution=execution, workspace=workspace).frame()


def record_run(system: str | Path | System | ResolvedSystem, *, algorithm: algorithms.Algorithm | str | None = None,
               stop_time: float | None = None, step_size: float | None = None, record=None,
               output_interval: float | None = None, fmu_dir=None, progress=None, fast=True,
               external=None, execution: Execution | None = None, workspace=None) -> "Recorded":
    """``simulate`` without the DataFrame: the recorded columns as numpy arrays (Recorded), which
    the command line writes to its file as they are."""
    if isinstance(system, (str, Path)):
        system = load_system(system)
    resolved = system if isinstance(system, ResolvedSystem) else resolve(build(system, fmu_dir))
    exp = resolved.system.experiment
    if algorithm is None or isinstance(algorithm, str):
        algorithm = algorithms.make(algorithm or exp.algorithm, step_size or exp.step_size,
                                    exp.extrapolation_choice(), exp.tolerance)
    timeline = Timeline.of(resolved, algorithm.h, stop_time, output_interval)
    keys = list(record) if record is not None else default_record(resolved)
    samples = Samples(resolved, keys, timeline.n_rows)
    ex = execution or Execution.create(resolved, tolerance=getattr(algorithm, "tolerance", None),
                                       workspace=workspace)
    run = Run(ex, algorithm, timeline, samples, progress)
    try:
        algorithm.prepare(ex)
        samples.connect(ex)
        run.go(Drives(ex, resolved, external or {}, algorithm), fast)
    except FMUError as exc:  # an FMU ended or failed the run: what was computed before is kept
        run.stopped(exc)
    finally:
        if execution is None:
            ex.free()
    return run.results()


@dataclass
class Recorded:
    """The results of a run column by column: ``time`` (rows), ``data`` (rows x keys, column-major,
    so each signal is one contiguous array) and, when an FMU ended the run, ``ended_by``."""

    keys: list[str]
    time: np.ndarray
    data: np.ndarray
    ended_by: str | None = None

    @property
    def columns(self) -> list[str]:
        return ["time", *self.keys]

    def __len__(self) -> int:
        return len(self.time)

    def last(self) -> dict[str, float]:
        """Every column's value in the last row."""
        return dict(zip(self.columns, (float(self.time[-1]), *map(float, self.data[-1])))) if len(self) else {}

    def frame(self) -> pd.DataFrame:
        import pandas as pd

        frame = pd.DataFrame(self.data, columns=self.keys, copy=False)
        frame.insert(0, "time", self.time)
        if self.ended_by is not None:
            frame.attrs["ended_by"] = self.ended_by
        return frame


@dataclass
class Timeline:
    """The base steps of a run, t = t0 + n h for n = 0 .. n_steps, and a row of results every
    ``every`` steps."""

    t0: float
    h: float
    n_steps: int
    every: int

    @classmethod
    def of(cls, resolved: ResolvedSystem, h: float, stop_time=None, output_interval=None) -> "Timeline":
        exp = resolved.system.experiment
        t0 = exp.start_time
        t_end = exp.stop_time if stop_time is None else stop_time
        n_steps = int(round((t_end - t0) / h))
        if n_steps < 1 or abs(t0 + n_steps * h - t_end) > 1e-9 * max(1.0, abs(t_end)):
            raise CosimError(f"{resolved.system.where()}: stop time {t_end} s is not a whole number of {h} s "
                             f"steps after {t0} s")
        interval = output_interval or exp.output_interval or h
        every = int(round(interval / h))
        if every < 1 or abs(every * h - interval) > 1e-9 * interval:
            raise CosimError(f"{resolved.system.where()}: output interval {interval} s is not a multiple of the "
                             f"step {h} s")
        return cls(t0, h, n_steps, every)

    @property
    def n_rows(self) -> int:
        return self.n_steps // self.every + 1

    def time(self, n: int) -> float:
        return self.t0 + n * self.h

    def row_time(self, row: int) -> float:
        return self.t0 + row * self.every * self.h


class Samples:
    """The recorded variables, read at the output points into a column-major array (a DataFrame's
    layout, so the frame needs no copy); ``rows``: how many are filled."""

    def __init__(self, resolved: ResolvedSystem, keys: list[str], n_rows: int):
        self.keys = keys
        self.probes = [resolved.port(k) for k in keys]
        self.data = np.empty((n_rows, len(keys)), order="F")
        self.rows = 0
        self.readers, self.typed = [], False

    def connect(self, ex: Execution):
        """Read from the slaves of ``ex``; ``typed``: some variable is not a plain value (FMI 3.0
        types and arrays), which the compiled loop does not record."""
        self.readers, self.typed = [], False
        for p in self.probes:
            s = ex.slaves[p.component]
            if not typed_values.is_plain(p, s.md.fmiVersion):
                self.typed = True
                get = lambda _, s=s, p=p: [typed_values.read(s.fmu, p)]  # noqa: E731
            else:
                get = s.fmu.get_float64 if p.type == "Real" else partial(s.fmu.get_values, p.type)
            self.readers.append((s, get, [p.vr]))

    def take(self, row: int):
        for j, (_, get, vr) in enumerate(self.readers):
            self.data[row, j] = get(vr)[0]
        self.rows = row + 1

    def at_last_success(self, stop: FMUTerminated, last_row_time):
        """[time, values...] of the component that ended the run at its last successful time (NaN for
        the others), or None when that time is the last row's already."""
        t = stop.last_time
        if last_row_time is not None and not t - last_row_time > 1e-9 * max(1.0, abs(t)):
            return None
        return [t, *(get(vr)[0] if slave.name == stop.component else np.nan for slave, get, vr in self.readers)]


class Drives:
    """Inputs driven from Python: component.input -> function of time giving (value, derivative)."""

    def __init__(self, ex: Execution, resolved: ResolvedSystem, external: dict, algorithm: algorithms.Algorithm):
        self.inputs = [(ex.slaves[resolved.port(k).component], resolved.port(k).vr, fn) for k, fn in external.items()]
        self.algorithm = algorithm

    def __bool__(self):
        return bool(self.inputs)

    def apply(self, t: float):
        for slave, vr, fn in self.inputs:
            value, derivative = fn(t)
            slave.fmu.set_float64([vr], [value])
            if self.algorithm.extrapolate and slave.can_interpolate:
                slave.fmu.set_input_derivatives([vr], [1], [derivative])


class Run:
    """An algorithm running an execution along a timeline into samples: the compiled loop when it
    takes the algorithm, else the Python loop; where it got to, and the results."""

    def __init__(self, ex, algorithm, timeline: Timeline, samples: Samples, progress=None):
        self.ex, self.algorithm, self.timeline, self.samples, self.progress = ex, algorithm, timeline, samples, progress
        self.now = timeline.t0  # the time of the step under way
        self.stop: FMUError | None = None
        self.last = None  # the row an FMU that ended the run gives at its last successful time

    def go(self, drives: Drives, fast: bool):
        if fast and not drives and self._compiles() and self._compiled():
            return
        if self.algorithm.variable_step:
            if drives:
                raise CosimError("inputs driven from Python need a fixed-step algorithm")
            self._variable_step()
        else:
            self._fixed_step(drives)

    def _compiles(self) -> bool:
        """The compiled loop moves and records plain values (a Model Exchange FMU steps through a
        callback into its integrator)."""
        ex = self.ex
        return self.algorithm.compiles and not self.samples.typed and all(link.move is None for link in ex.links)

    def _compiled(self) -> bool:
        from .fastloop import run_fixed_step

        tl, samples = self.timeline, self.samples
        rows = run_fixed_step(self.ex, self.algorithm, tl.n_steps, tl.every, tl.t0, samples.probes, samples.data,
                              self.progress)
        if rows is not None:
            samples.rows = rows
        return rows is not None

    def _fixed_step(self, drives: Drives):
        tl, ex, algorithm, progress = self.timeline, self.ex, self.algorithm, self.progress
        report = tl.every * max(1, tl.n_rows // 100)
        for n in range(tl.n_steps + 1):
            self.now = tl.time(n)
            drives.apply(self.now)
            algorithm.exchange(ex, n, tl.t0)
            if n % tl.every == 0:
                self.samples.take(n // tl.every)
                if progress and n % report == 0:
                    progress(n / tl.n_steps)
            if n < tl.n_steps:
                algorithm.step(ex, n, tl.t0)

    def _variable_step(self):
        tl, ex, algorithm = self.timeline, self.ex, self.algorithm
        if self.progress:
            self.progress(0.0)  # stepping starts now
        for row in range(tl.n_rows):
            if row:
                self.now = tl.row_time(row - 1)
                algorithm.advance(ex, tl.row_time(row - 1), tl.row_time(row))
            ex.exchange(tl.row_time(row))  # the adaptive algorithm exchanges in dependency order
            algorithm.extrapolation.pass_rates(ex, tl.h)
            self.samples.take(row)
            if row and self.progress:
                self.progress(row / (tl.n_rows - 1))

    def stopped(self, exc: FMUError):
        """An FMU ended or failed the run with ``exc``."""
        self.stop = exc
        if isinstance(exc, FMUCallError):
            self.samples.rows = self.samples.rows if exc.rows is None else exc.rows
            self.now = exc.time
        if isinstance(exc, FMUTerminated):
            rows = self.samples.rows
            self.last = self.samples.at_last_success(exc, self.timeline.row_time(rows - 1) if rows else None)

    def results(self) -> Recorded:
        """What was recorded; SimulationStopped (carrying it as a DataFrame) if an FMU failed."""
        samples, tl, stop = self.samples, self.timeline, self.stop
        rows = tl.n_rows if stop is None else samples.rows
        time, data = tl.t0 + np.arange(rows) * tl.every * tl.h, samples.data[:rows]
        if self.last is not None:
            time = np.append(time, self.last[0])
            data = np.asfortranarray(np.vstack([data, [self.last[1:]]]))
            rows += 1
        recorded = Recorded(samples.keys, time, data)
        if isinstance(stop, FMUTerminated):
            _log.info("%s; results up to t = %.9g s", stop, time[-1] if rows else tl.t0)
            recorded.ended_by = str(stop)
        elif stop is not None:
            kept = f"results kept up to t = {time[-1]:.9g} s" if rows else "no results"
            raise SimulationStopped(f"{stop} (the run stopped at t = {self.now:.9g} s; {kept})",
                                    results=recorded.frame(), time=self.now,
                                    failure=stop if isinstance(stop, FMUCallError) else None) from None
        return recorded


def _parquet_writer(path: Path, schema):
    """pyarrow's own writer with pyarrow.parquet.write_table's defaults (private API)."""
    from pyarrow import _parquet

    return _parquet.ParquetWriter(str(path), schema, use_dictionary=False, compression="snappy", version="2.6",
                                  write_statistics=True, writer_engine_version="V2", data_page_version="1.0")


def write_results(results: pd.DataFrame | Recorded, path: str | Path) -> Path:
    """Parquet for .parquet, CSV for anything else."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # dictionary encoding never pays off for sampled signals and triples the writing time
    if path.suffix == ".parquet" and isinstance(results, Recorded):
        import pyarrow as pa

        # each column of the column-major array is handed to Arrow as its buffer, without a copy (pa.array
        # of a numpy array would import pandas to ask whether it is a Series: 0.3 s CPU for nothing)
        columns = [np.ascontiguousarray(c, dtype=np.float64) for c in (results.time, *results.data.T)]
        table = pa.Table.from_arrays([pa.Array.from_buffers(pa.float64(), len(c), [None, pa.py_buffer(c)])
                                      for c in columns], names=results.columns)
        # the writer under pyarrow.parquet.write_table with its defaults, the same bytes (tests/
        # test_startup_imports.py compares them): pyarrow.parquet imports pyarrow.fs and its cloud file
        # systems, 0.01 s of a one-step run, for a local file.  That writer is pyarrow's private API: where a
        # pyarrow release has changed it, the public write_table writes the same file
        try:
            writer = _parquet_writer(path, table.schema)
        except (ImportError, AttributeError, TypeError):
            import pyarrow.parquet as pq

            pq.write_table(table, str(path), use_dictionary=False)
            return path
        try:
            try:
                writer.write_table(table)
            finally:
                writer.close()
        except Exception:
            path.unlink(missing_ok=True)  # as write_table does: no half-written results file left
            raise
    elif path.suffix == ".parquet":
        results.to_parquet(path, index=False, use_dictionary=False)
    else:
        (results.frame() if isinstance(results, Recorded) else results).to_csv(path, index=False)
    return path
