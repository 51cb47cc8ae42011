"""What a sweep's workers need, sent from the client by content hash: no shared filesystem.

On the client, ``pack`` exports every built-in model a sweep uses (the system's and those its
points swap in) once, reads every FMU file and every data file a parameter names (a measured
road, say), and the compiled master loop, and keys each by its sha256. The system travels as
a small ``Job`` that names files by hash only; the bytes travel once per worker (Dask scatter).

On a worker, ``unpack`` writes each blob into the worker's own cache folder under its hash
(once per process; a file already there is not written again) and turns the job back into a
System whose components are those cached FMUs. A worker needs no C compiler, no export cache
and nothing from the client's disk; it must run the client's platform (the FMU binaries)."""

from __future__ import annotations

import hashlib
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from cosim.errors import CosimError
from cosim.systems import ComponentSpec, ConnectionSpec, Experiment, System
from cosim.systems.build import build
from cosim.systems.resolve import resolve

FMU = "fmu"
FILE = "file"


class ShippingError(CosimError):
    """Something a sweep's point needs cannot be read or exported on the client."""


@dataclass
class Job:
    """A system as the workers see it: FMUs and data files by sha256, nothing by path."""

    name: str
    components: dict  # name -> {"fmu": sha, "model": label, "parameters": {...}, "step_multiple": n}
    connections: list  # (start, end, factor, offset)
    experiment: dict
    models: dict = field(default_factory=dict)  # model name a point may swap in -> sha (or error text)
    files: dict = field(default_factory=dict)  # parameter value as the client wrote it -> sha
    loop: tuple | None = None  # (file name, sha) of the compiled master loop

    @property
    def key(self) -> str:
        return hashlib.sha256(repr((self.name, sorted(self.components.items()), self.connections,
                                    sorted(self.experiment.items()))).encode()).hexdigest()[:16]


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


class Packer:
    """Collects blobs by hash on the client."""

    def __init__(self, base_dir: Path):
        self.base_dir = Path(base_dir)
        self.blobs: dict[str, bytes] = {}
        self.files: dict[str, str] = {}

    def add(self, data: bytes) -> str:
        key = sha256(data)
        self.blobs.setdefault(key, data)
        return key

    def add_path(self, path: Path) -> str:
        try:
            return self.add(Path(path).read_bytes())
        except OSError as exc:
            raise ShippingError(f"cannot read '{path}' to send it to the workers: {exc}") from None

    def data_file(self, value) -> None:
        """A String parameter naming a file on the client (absolute or relative to the system folder)."""
        if not isinstance(value, str) or not value or "\n" in value or len(value) > 4096 or value in self.files:
            return
        path = Path(value) if Path(value).is_absolute() else self.base_dir / value
        try:
            if not path.is_file():
                return
        except OSError:
            return
        self.files[value] = self.add_path(path)


def _component_fmu(system: System, name: str) -> Path:
    """The FMU a component runs, exported here if it is a model (the system check names problems)."""
    single = System(system.name, {name: system.components[name]}, [], system.experiment, system.source,
                    system.base_dir)
    return resolve(build(single)).fmus[name]


def export_model(model: str, base_dir: Path) -> Path:
    """The FMU of a model a point swaps in, found by its source record as build() finds a
    component's (declaring it first took SplitCarrier 1.1 s per sweep, optimization or refusal)."""
    from cosim.modeling import registry

    return registry.export_model(model, base_dir).path


def pack(system: System, swapped_models=(), override_values=()) -> tuple[Job, dict[str, bytes]]:
    """The job and the blobs (sha -> bytes) for ``system`` and the values its points set."""
    packer = Packer(system.base_dir)
    components = {}
    for name, spec in system.components.items():
        components[name] = {"fmu": packer.add_path(_component_fmu(system, name)),
                            "model": spec.model or Path(str(spec.fmu)).name,
                            "parameters": dict(spec.parameters), "step_multiple": spec.step_multiple}
        for value in spec.parameters.values():
            packer.data_file(value)
    for value in override_values:
        packer.data_file(value)
    models = {}
    for model in sorted(set(swapped_models)):
        try:
            models[model] = packer.add_path(export_model(model, system.base_dir))
        except CosimError as exc:  # the points that swap it in record this
            models[model] = {"error": str(exc).splitlines()[0]}
    exp = system.experiment
    experiment = {k: getattr(exp, k) for k in ("start_time", "stop_time", "step_size", "algorithm", "extrapolation",
                                               "extrapolate", "tolerance", "output_interval")}
    connections = [(c.start, c.end, c.factor, c.offset) for c in system.connections]
    job = Job(system.name, components, connections, experiment, models, packer.files, _master_loop(packer))
    return job, packer.blobs


def _master_loop(packer: Packer):
    """The compiled fixed-step loop (it drives FMI 2.0 and FMI 3.0 FMUs alike), so workers need no
    compiler (None if it cannot be built here)."""
    from cosim.simulation import fastloop, workspace

    try:
        path = fastloop.library_path(workspace.default())
    except CosimError:
        return None
    return path.name, packer.add_path(path)


# ---------------------------------------------------------------------------- worker side

_written: dict[str, Path] = {}


def cache_dir() -> Path:
    """The worker's own folder (Dask's local directory), else this process's temporary folder."""
    try:
        from distributed import get_worker

        base = Path(get_worker().local_directory)
    except (ImportError, ValueError):
        base = Path(tempfile.gettempdir())
    folder = base / "cosim-shipped"
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def materialize(key: str, blobs: dict[str, bytes], suffix: str = "") -> Path:
    """The cached file of blob ``key``, written once (atomically, so concurrent workers agree)."""
    path = _written.get(key)
    if path is not None and path.exists():
        return path
    path = cache_dir() / f"{key}{suffix}"
    if not path.exists() or sha256(path.read_bytes()) != key:
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_bytes(blobs[key])
        tmp.replace(path)
    _written[key] = path
    return path


def install_master_loop(job: Job, blobs: dict[str, bytes]) -> None:
    """Put the shipped master loop in this worker's cache folder, and have this worker's
    workspace load it instead of building one."""
    if job.loop is None:
        return
    name, key = job.loop
    target = cache_dir() / name
    if not target.exists():
        tmp = target.with_name(f".{name}.{os.getpid()}.tmp")
        tmp.write_bytes(blobs[key])
        tmp.replace(target)
    from cosim.simulation import fastloop

    worker_workspace().prebuilt[fastloop.LIBRARY] = target


_workspaces: dict = {}


def worker_workspace():
    """This worker's workspace (one per cache folder, kept for the process): built libraries go
    to its own cache folder, where the shipped ones are."""
    from cosim.settings import Settings
    from cosim.simulation.workspace import Workspace

    folder = cache_dir()
    ws = _workspaces.get(folder)
    if ws is None:
        ws = _workspaces[folder] = Workspace(Settings.from_environment().but(cache_dir=folder))
    return ws


def unpack(job: Job, blobs: dict[str, bytes]) -> System:
    """The job's system on this worker: every FMU a cached file, data files renamed to their cache."""
    install_master_loop(job, blobs)
    components = {}
    for name, c in job.components.items():
        parameters = {k: local_value(job, blobs, v) for k, v in c["parameters"].items()}
        components[name] = ComponentSpec(name, fmu=str(materialize(c["fmu"], blobs, ".fmu")), model=c["model"],
                                         parameters=parameters, step_multiple=c["step_multiple"])
    connections = [ConnectionSpec(*c) for c in job.connections]
    return System(job.name, components, connections, Experiment(**job.experiment), None, cache_dir())


def local_value(job: Job, blobs, value):
    """A parameter value on this worker: a shipped data file becomes the path of its cached copy."""
    if isinstance(value, str) and value in job.files:
        key = job.files[value]
        return str(materialize(key, blobs, Path(value).suffix))
    return value


def model_fmu(job: Job, blobs, model: str) -> Path:
    entry = job.models.get(model)
    if entry is None:
        raise ShippingError(f"model '{model}' was not exported on the client")
    if isinstance(entry, dict):
        raise ShippingError(entry["error"])
    return materialize(entry, blobs, ".fmu")
