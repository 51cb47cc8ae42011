"""A sweep's points on a worker: loaded FMUs kept between points, reset with new parameters.

Per worker process, one initialized Execution is kept per system structure (the set of FMUs a
point runs; a corner swap is another structure). A point resets every FMU (fmi2Reset), sets the
point's parameters and initializes again, so the libraries are loaded, the archives unpacked
and the model descriptions read once per worker, not once per point. A point that fails drops
its execution (its FMUs may be in an error state); the next point builds a new one."""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
import traceback
from collections import OrderedDict

import numpy as np

from cosim.systems import ComponentSpec, ResolvedSystem, System
from cosim.systems.build import build
from cosim.systems.resolve import _check_parameters, resolve

from .overrides import OverrideError, kept_parameters
from .sweep_faults import TOPIC
from .shipping import Job, local_value, model_fmu, unpack, worker_workspace

EVALUATION = "eval"  # the evaluation component of orchestrator.systems.vehicle_system
KEEP = 4  # executions kept per worker (structures: a few corner variants)
SEND_EVENT_S = 0.5  # a worker whose point timed out waits this long for its event to leave before it ends

_systems: dict[str, System] = {}
_executions: OrderedDict = OrderedDict()
_descriptions: dict[str, object] = {}


def point_system(base: System, job: Job, blobs, overrides: dict) -> System:
    """The base system with a point's overrides: swaps (``comp.model``) first, then values."""
    components = {n: ComponentSpec(n, c.fmu, c.model, dict(c.parameters), c.step_multiple)
                  for n, c in base.components.items()}
    for key, value in sorted(overrides.items(), key=lambda kv: not kv[0].endswith(".model")):
        comp, _, var = key.partition(".")
        spec = components.get(comp)
        if spec is None:
            raise OverrideError(f"override '{key}': no component named '{comp}' (components: {', '.join(components)})")
        if var == "model":
            if spec.model != value:
                fmu = model_fmu(job, blobs, str(value))
                names = _variable_names(str(fmu))
                spec.model, spec.fmu = str(value), str(fmu)
                spec.parameters = kept_parameters(spec.parameters, names)
        else:
            spec.parameters[var] = local_value(job, blobs, value)
    return System(base.name, components, base.connections, base.experiment, None, base.base_dir)


def _variable_names(fmu: str) -> set:
    if fmu not in _descriptions:
        from fmpy import read_model_description

        _descriptions[fmu] = {v.name for v in read_model_description(fmu).modelVariables}
    return _descriptions[fmu]


def _execution(system: System, algorithm):
    """A reset execution of ``system`` (kept from an earlier point of the same structure) or a new one."""
    from cosim.simulation.execution import Execution

    key = (tuple((n, c.fmu, c.step_multiple) for n, c in system.components.items()),
           tuple((c.start, c.end, c.factor, c.offset) for c in system.connections),
           getattr(algorithm, "tolerance", None))
    cached = _executions.get(key)
    if cached is not None:
        template, ex = cached
        _executions.move_to_end(key)
        resolved = ResolvedSystem(system, template.fmus, template.descriptions, template.connections)
        for name, spec in system.components.items():
            _check_parameters(system, spec, template.descriptions[name])
        try:
            ex.reset({name: spec.parameters for name, spec in system.components.items()})
        except Exception:
            drop(key)
            raise
        return key, resolved, ex
    resolved = resolve(build(system))
    ex = Execution.create(resolved, tolerance=getattr(algorithm, "tolerance", None), workspace=worker_workspace())
    _executions[key] = (resolved, ex)
    while len(_executions) > KEEP:
        drop(next(iter(_executions)))
    return key, resolved, ex


def drop(key) -> None:
    entry = _executions.pop(key, None)
    if entry is not None:
        entry[1].free()


def recorded(components, outputs, options: dict) -> list[str]:
    """What a point records: the evaluation FMU's criteria outputs plus the study's ``record``;
    without either, every output. ``components`` by name, ``outputs(name)`` their output
    variables (the sweep's record list; also what orchestrator.study_check checks a study's
    criteria against)."""
    keep = list(options.get("record", []))
    if EVALUATION in components:
        keep += [f"{EVALUATION}.{v.name}" for v in outputs(EVALUATION) if v.type == "Real"
                 and not v.name.endswith(("running_rms", "weighted", "running"))]
    if not keep:
        keep = [f"{name}.{v.name}" for name in components for v in outputs(name)
                if v.type in ("Real", "Integer", "Boolean")]
    return keep


def criterion_names(keys: list[str]) -> list[str]:
    """The names ``criteria`` gives the recorded signals ``keys``."""
    prefix = EVALUATION + "."
    names = []
    for key in keys:
        names += [key[len(prefix):]] if key.startswith(prefix) else [f"{key}.rms", f"{key}.peak"]
    return names


def criteria(keys: list[str], data: np.ndarray) -> dict:
    """The evaluation FMU's outputs at the end (its criteria over the whole record); RMS and
    peak of every other recorded signal."""
    out = {}
    prefix = EVALUATION + "."
    for j, key in enumerate(keys):
        column = data[:, j]
        if key.startswith(prefix):
            out[key[len(prefix):]] = float(column[-1])
        else:
            out[f"{key}.rms"] = float(np.sqrt(np.mean(column ** 2)))
            out[f"{key}.peak"] = float(np.max(np.abs(column)))
    return out


def run_point(base: System, job: Job, blobs, point_id: str, overrides: dict, options: dict) -> dict:
    """One point; never raises, so one bad point cannot stop the sweep. Its ``elapsed_s`` is what a
    ``point_timeout`` bounds, the first point's imports on a new worker included."""
    t0 = time.perf_counter()
    from cosim.simulation import algorithms
    from cosim.simulation.simulate import simulate

    key = None
    try:
        system = point_system(base, job, blobs, overrides)
        exp = system.experiment
        h = options.get("step_size") or exp.step_size
        algorithm = algorithms.make(options.get("algorithm") or exp.algorithm, h, exp.extrapolation_choice(),
                                    exp.tolerance)
        key, resolved, ex = _execution(system, algorithm)
        record = options["record"]
        t_sim = time.perf_counter()
        frame = simulate(resolved, algorithm=algorithm, stop_time=options.get("stop_time") or exp.stop_time,
                         record=record, output_interval=options.get("output_interval") or exp.output_interval,
                         execution=ex)
        t_sim = time.perf_counter() - t_sim
        data = frame.to_numpy()
        return {"point": point_id, "status": "ok", "criteria": criteria(record, data[:, 1:]), "signals": data,
                "elapsed_s": time.perf_counter() - t0, "simulate_s": t_sim, "worker": os.getpid()}
    except Exception as exc:  # recorded with the point; the sweep goes on
        if key is not None:
            drop(key)
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        result = {"point": point_id, "status": "failed", "error": f"{type(exc).__name__}: {message}",
                  "traceback": traceback.format_exc(), "elapsed_s": time.perf_counter() - t0, "worker": os.getpid()}
        kept = getattr(exc, "results", None)  # an FMU failed or crashed mid-run: the rows before it are results
        if kept is not None and len(kept) and list(kept.columns) == ["time", *options["record"]]:
            result["signals"] = kept.to_numpy()
        return result


def run_points(shipment, points: list, options: dict, tag=None) -> list[dict]:
    """A task: several points ``[(id, overrides), ...]`` of one job, in order. With ``tag`` =
    (run, task), each point is announced as it starts, so the client knows which point was
    running if this process dies (orchestrator.sweep_faults)."""
    job, blobs = shipment
    base = _systems.get(job.key)
    if base is None:
        base = _systems[job.key] = unpack(job, blobs)
    worker = _worker() if tag is not None else None
    results = []
    for pid, over in points:
        if worker is not None:
            _announce(worker, tag, pid)
        with _watchdog(options.get("point_timeout"), worker, tag, pid):
            results.append(run_point(base, job, blobs, pid, over, options))
    return results


@contextlib.contextmanager
def _watchdog(timeout, worker, tag, pid):
    """Ends this worker process if point ``pid`` runs longer than ``timeout`` seconds.

    A point stuck in an FMU's native code cannot be interrupted from Python; only its process
    can be stopped. The worker first tells the client why (the point's event, with the
    timeout), then kills itself: the client sees the worker die with that point running and
    records it failed as timed out (orchestrator.sweep_faults). Only inside a sweep's worker."""
    if not timeout or worker is None:
        yield
        return

    def expire():
        _announce(worker, tag, pid, timeout=float(timeout))
        time.sleep(SEND_EVENT_S)  # the event goes out on the worker's own thread
        os.kill(os.getpid(), signal.SIGKILL)

    timer = threading.Timer(float(timeout), expire)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()


def _announce(worker, tag, pid: str, **more) -> None:
    """The event the client reads (orchestrator.sweep_faults): point ``pid`` of task ``tag`` is
    running in this process, with ``more`` (a timeout that ends it)."""
    worker.log_event(TOPIC, {"run": tag[0], "task": tag[1], "point": pid, "pid": os.getpid(), **more})


def _worker():
    from distributed import get_worker

    try:
        return get_worker()
    except ValueError:  # called outside a Dask worker
        return None


def clear() -> None:
    """Free every kept execution (tests; a worker frees them when its process ends)."""
    while _executions:
        drop(next(iter(_executions)))
    _systems.clear()
