"""One run: a system (file or System) with overrides -> results file + metadata beside it."""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

from cosim.errors import SimulationStopped
from cosim.simulation.simulate import Recorded, record_run, write_results
from cosim.systems import System, build, load_system, resolve
from cosim.systems.resolve import check_experiment

from . import metadata
from . import overrides as _overrides
from .progress import Bar

if TYPE_CHECKING:
    import pandas as pd

EVALUATION = "eval"  # the evaluation component of orchestrator.systems.vehicle_system


@dataclass
class RunResult:
    recorded: Recorded
    meta: dict
    path: Path | None = None

    @cached_property
    def frame(self) -> pd.DataFrame:
        return self.recorded.frame()

    @property
    def criteria(self) -> dict:
        """The evaluation FMU's outputs at the end of the run: its criteria over the whole record."""
        prefix = EVALUATION + "."
        return {k[len(prefix):]: v for k, v in self.recorded.last().items() if k.startswith(prefix)}


def criteria(frame: pd.DataFrame, component: str = EVALUATION) -> dict:
    """The evaluation FMU's outputs at the end of the run: its criteria over the whole record."""
    prefix = component + "."
    last = frame.iloc[-1]
    return {k[len(prefix):]: float(last[k]) for k in frame.columns if k.startswith(prefix)}


def prepare(system: System | str | Path, overrides=None) -> tuple[System, Path | None]:
    source = None
    if isinstance(system, (str, Path)):
        source = Path(system)
        system = load_system(source)
    return _overrides.apply(system, overrides or {}), source


def run(system: System | str | Path, *, overrides=None, start_time=None, stop_time=None, step_size=None,
        algorithm=None, extrapolation=None, record=None, output_interval=None, output=None, progress=True,
        label=None, compile_missing=False) -> RunResult:
    """Simulate and, when ``output`` is given, write the results (.parquet or .csv) and
    ``<output>.meta.json`` + ``<output>.system.toml`` beside it.  ``compile_missing`` builds a
    missing platform binary from an FMU's sources."""
    system, source = prepare(system, overrides)
    exp = system.experiment
    # the experiment is part of the system, so the written system reruns the same run
    exp.start_time = exp.start_time if start_time is None else start_time
    exp.stop_time = exp.stop_time if stop_time is None else stop_time
    exp.step_size = exp.step_size if step_size is None else step_size
    exp.algorithm = exp.algorithm if algorithm is None else algorithm
    if extrapolation is not None:
        exp.extrapolation, exp.extrapolate = extrapolation, True
    exp.output_interval = exp.output_interval if output_interval is None else output_interval
    t0 = time.perf_counter()
    check_experiment(system)  # before build(), which may export models: a refused experiment exports nothing
    resolved = resolve(build(system, compile_missing=compile_missing))
    stopped = None
    with Bar(label or f"{system.name} to {exp.stop_time:g} s", enabled=progress, start=False) as bar:
        try:
            frame = record_run(resolved, record=record, progress=bar.fraction)
        except SimulationStopped as exc:  # an FMU failed: the rows before it are results all the same
            stopped, frame = exc, exc.results
    elapsed = time.perf_counter() - t0
    path = write_results(frame, output) if output is not None and len(frame) else None
    # described after the results are written: the versions are those of the libraries that wrote them too
    meta = metadata.describe(system, resolved, source=source, overrides=overrides, options={"record": record},
                             elapsed=elapsed)
    ended_by = frame.ended_by if isinstance(frame, Recorded) else None
    if stopped is not None or ended_by:
        meta["stopped"] = str(stopped) if stopped is not None else ended_by
    if path is not None:
        metadata.write(path, meta, system)
    if stopped is not None:
        raise stopped
    return RunResult(frame, meta, path)
