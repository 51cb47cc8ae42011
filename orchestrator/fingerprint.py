"""What determines the results in a sweep or optimization folder, kept with it so that a rerun
resumes only the study that made it.

``fingerprint.json`` is written when the folder is made, before any result; a rerun into the
folder compares the new fingerprint with it and refuses (ResumeError, exit 2 in the CLI) when they
differ, before anything in the folder is read, moved or written. Its parts:

    system    every component: its FMU by content (``archive_digest``; not its file's name or
              place), parameters and step multiple; the connections; the experiment; every model a point swaps in (by
              content); every data file a value names (a measured road: by its bytes)
    study     a sweep: the run options and the points (their ids, a hash of each point's
              overrides); an optimization: objective, bounds, fixed values, constraints,
              reference, run options and the optimizer's settings
    criteria  the evaluation component (FMU by content, parameters), the recorded signals and
              the code that turns a run into criteria (orchestrator/sweep_worker.py)
    code      cosim's version and the sha256 of every source of the simulation (cosim/simulation,
              cosim/systems, how a worker receives a system and applies a point's values)

``point_timeout`` is left out: it decides whether a point finishes, not what a finished point
holds (``--retry-failed`` runs again the points it stopped). An FMU is identified by the sha256
of its archive's members (names and bytes), not of the zip file: exporting the same model again
writes new dates into the zip (two exports of QuarterCar: different file sha256, the same members),
and a cleared export cache must not make a folder unresumable."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import zipfile
from pathlib import Path

from cosim.errors import CosimError
from cosim.systems.build import component_fmu

FILE = "fingerprint.json"
FORMAT = 1  # what the fingerprint is made of; a folder of another format is not resumed
EVALUATION = "eval"  # the component whose outputs are the criteria (orchestrator.sweep_worker)
NOT_IN_RESULT = {"point_timeout"}
_ROOT = Path(__file__).resolve().parents[1]  # where cosim/ and orchestrator/ are (a checkout, site-packages)
_CODE = ("cosim/simulation", "cosim/systems", "orchestrator/shipping.py", "orchestrator/overrides.py")
_CRITERIA_CODE = ("orchestrator/sweep_worker.py",)
# what a sweep or an optimization writes in its folder: what --restart removes, and what counts
# as results already there
RESULTS = ("points", "signals", "criteria.parquet", "criteria.csv", "sweep.json", "optimization.json",
           "optimum.csv", "history.csv", FILE)

_digests: dict[tuple, str] = {}


class ResumeError(CosimError):
    """A results folder holds the results of another study (or ones that cannot be verified):
    ``folder``, ``reason``; nothing in the folder was changed."""

    def __init__(self, folder: Path, reason: str):
        self.folder, self.reason = Path(folder), reason
        super().__init__(f"{folder}: {reason}; not resumed, nothing in it changed: use another folder, "
                         "or --restart (restart=True) to compute it anew there")


def _file_digest(path: Path) -> str:
    real = os.path.realpath(path)
    stat = os.stat(real)
    key = ("file", real, stat.st_mtime_ns, stat.st_size)
    if key not in _digests:
        h = hashlib.sha256()
        with open(real, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
        _digests[key] = h.hexdigest()
    return _digests[key]


def archive_digest(path: str | os.PathLike) -> str:
    """sha256 of an FMU's members, names and bytes in name order (an unpacked FMU folder: its
    files the same way); once per version of a file in a process."""
    real = os.path.realpath(path)
    if not os.path.exists(real):
        return "missing"  # the run then names it
    if os.path.isdir(real):
        h = hashlib.sha256()
        for f in sorted(p for p in Path(real).rglob("*") if p.is_file()):
            h.update(f"{f.relative_to(real).as_posix()}\0{_file_digest(f)}\0".encode())
        return h.hexdigest()
    stat = os.stat(real)
    key = ("archive", real, stat.st_mtime_ns, stat.st_size)
    if key not in _digests:
        h = hashlib.sha256()
        try:
            with zipfile.ZipFile(real) as zf:
                for info in sorted(zf.infolist(), key=lambda i: i.filename):
                    if info.is_dir():
                        continue
                    h.update(f"{info.filename}\0{info.file_size}\0".encode())
                    with zf.open(info) as member:
                        for block in iter(lambda: member.read(1 << 20), b""):
                            h.update(block)
        except (zipfile.BadZipFile, OSError, EOFError, zipfile.LargeZipFile):
            return "file:" + _file_digest(real)  # not an archive we can read: its bytes
        _digests[key] = h.hexdigest()
    return _digests[key]


def _data_files(base_dir: Path, values) -> dict:
    """value -> sha256 of each string value that names a file (as orchestrator.shipping sends them)."""
    files = {}
    for value in values:
        if not isinstance(value, str) or not value or "\n" in value or len(value) > 4096 or value in files:
            continue
        path = Path(value) if Path(value).is_absolute() else Path(base_dir) / value
        try:
            if path.is_file():
                files[value] = _file_digest(path)
        except OSError:
            continue
    return files


def _component(system, spec) -> dict:
    # the FMU by content only: a file's name or place, or the model's name, does not change a result
    return {"fmu": archive_digest(component_fmu(system, spec)), "parameters": dict(spec.parameters),
            "step_multiple": spec.step_multiple}


def _system(system, overrides: list[dict]) -> dict:
    from .shipping import export_model

    models = {}
    for model in sorted({str(v) for o in overrides for k, v in o.items() if k.endswith(".model")}):
        try:
            models[model] = archive_digest(export_model(model, system.base_dir))
        except CosimError as exc:  # the points that swap it in fail with this
            models[model] = "error: " + str(exc).splitlines()[0]
    values = [v for spec in system.components.values() for v in spec.parameters.values()]
    values += [v for o in overrides for v in o.values()]
    exp = system.experiment
    return {"components": {n: _component(system, s) for n, s in system.components.items() if n != EVALUATION},
            "connections": sorted([c.start, c.end, c.factor, c.offset] for c in system.connections),
            "experiment": {k: getattr(exp, k) for k in ("start_time", "stop_time", "step_size", "algorithm",
                                                        "extrapolation", "extrapolate", "tolerance",
                                                        "output_interval")},
            "models": models, "files": _data_files(system.base_dir, values)}


def _sources(paths) -> dict:
    out = {}
    for rel in paths:
        path = _ROOT / rel
        files = sorted(p for p in path.rglob("*") if p.suffix in (".py", ".c", ".h")) if path.is_dir() else [path]
        for f in files:
            if f.is_file():
                out[f.relative_to(_ROOT).as_posix()] = _file_digest(f)
    return out


def _criteria(system, options: dict) -> dict:
    spec = system.components.get(EVALUATION)
    return {"evaluation": _component(system, spec) if spec is not None else None,
            "record": list(options.get("record", [])), "code": _sources(_CRITERIA_CODE)}


def _code() -> dict:
    from cosim import __version__

    return {"cosim": __version__, "sources": _sources(_CODE)}


def _plain(data: dict) -> dict:
    """As read back from the file (tuples as lists, keys as strings), so the two compare equal."""
    return json.loads(json.dumps(data, sort_keys=True, default=str))


def _options(options: dict) -> dict:
    return {k: v for k, v in options.items() if k not in NOT_IN_RESULT}


def of_sweep(system, sweep) -> dict:
    """The fingerprint of ``sweep`` on ``system`` (a System)."""
    study = {"options": _options(sweep.options), "swept": list(sweep.swept),
             "points": sorted({p.id for p in sweep.points})}
    return _plain({"format": FORMAT, "kind": "sweep", "code": _code(),
                   "system": _system(system, [p.overrides for p in sweep.points]), "study": study,
                   "criteria": _criteria(system, sweep.options)})


def of_optimization(system, problem) -> dict:
    """The fingerprint of ``problem`` (an optimize_file.Problem) on ``system``."""
    study = {"objective": problem.objective, "bounds": problem.bounds, "fixed": problem.fixed,
             "constraints": problem.constraints, "reference": problem.reference,
             "options": _options(problem.options),
             "optimizer": {"seed": problem.seed, "popsize": problem.popsize, "maxiter": problem.maxiter,
                           "tol": problem.tol, "penalty": problem.penalty, "grid": problem.grid}}
    overrides = [problem.fixed, problem.reference or {}]
    return _plain({"format": FORMAT, "kind": "optimization", "code": _code(), "system": _system(system, overrides),
                   "study": study, "criteria": _criteria(system, problem.options)})


# --------------------------------------------------------------------------- the folder

def holds_results(folder: Path) -> bool:
    """Whether ``folder`` holds anything a sweep or an optimization writes besides its fingerprint."""
    folder = Path(folder)
    for name in RESULTS:
        path = folder / name
        if name != FILE and (path.is_file() or (path.is_dir() and any(path.iterdir()))):
            return True
    return False


def check(folder: Path, new: dict) -> None:
    """Raise ResumeError unless ``folder`` is new, holds no results, or holds results of the same
    fingerprint. Reads only; changes nothing."""
    folder = Path(folder)
    if not folder.is_dir() or not holds_results(folder):
        return
    kind = new["kind"]
    path = folder / FILE
    if not path.is_file():
        raise ResumeError(folder, f"holds results without a {FILE} (made before resuming was checked), so "
                                  f"whether they are of this system and {kind} cannot be verified")
    try:
        old, problem = json.loads(path.read_text()), "not a JSON object"
    except (OSError, ValueError) as exc:
        old, problem = None, str(exc).splitlines()[0]
    if not isinstance(old, dict):
        raise ResumeError(folder, f"its {FILE} is not readable ({problem}), so whether its results are of "
                                  f"this system and {kind} cannot be verified")
    if old != new:
        raise ResumeError(folder, f"holds results of another {old.get('kind', 'study')}: {difference(old, new)}")


def write(folder: Path, new: dict) -> None:
    """``folder``'s fingerprint (atomically); an equal one already there is left as it is."""
    path = Path(folder) / FILE
    try:
        if json.loads(path.read_text()) == new:
            return
    except (OSError, ValueError):
        pass
    tmp = path.with_name(f".{FILE}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(new, indent=1, sort_keys=True))
    tmp.replace(path)


def clear(folder: Path) -> list[Path]:
    """Remove what a sweep or an optimization wrote in ``folder`` (RESULTS); the removed paths.
    Anything else in it (a report, the user's own files) stays."""
    removed = []
    for name in RESULTS:
        path = Path(folder) / name
        if path.is_dir():
            shutil.rmtree(path)
        elif path.exists():
            path.unlink()
        else:
            continue
        removed.append(path)
    return removed


# --------------------------------------------------------------------------- saying what differs

def _value(v) -> str:
    text = json.dumps(v, default=str)
    return text if len(text) <= 40 else text[:37] + "..."


def _walk(old, new, path=()):
    """(path, old, new) of every leaf that differs; a key on one side only: the other is MISSING."""
    if isinstance(old, dict) and isinstance(new, dict):
        for key in sorted(set(old) | set(new), key=str):
            yield from _walk(old.get(key, _MISSING), new.get(key, _MISSING), (*path, key))
    elif old != new:
        yield path, old, new


_MISSING = object()


def _phrase(path, old, new) -> str:
    head, rest = path[0], path[1:]
    if head == "study" and rest == ("points",) and isinstance(old, list) and isinstance(new, list):
        added, removed = len(set(new) - set(old)), len(set(old) - set(new))
        return f"its points ({added} added, {removed} removed)"
    if len(rest) >= 2 and rest[0] == "components" and len(rest) == 2:
        return f"component '{rest[1]}' {'added' if old is _MISSING else 'removed'}"
    if len(rest) >= 3 and rest[0] == "components":
        name, what = rest[1], rest[2]
        if what == "fmu":
            return f"component '{name}': its FMU"
        if what == "parameters" and len(rest) == 4:
            return f"parameter '{name}.{rest[3]}' {_then_now(old, new)}"
        return f"component '{name}': {what} {_then_now(old, new)}"
    if head == "criteria" and rest[:1] == ("evaluation",):
        if len(rest) >= 3 and rest[1] == "parameters":
            return f"parameter '{EVALUATION}.{rest[2]}' {_then_now(old, new)}"
        return f"the evaluation component '{EVALUATION}'" + (": its FMU" if rest[1:2] == ("fmu",) else "")
    if rest[:1] == ("models",) and len(rest) == 2:
        return f"model '{rest[1]}' a point swaps in"
    if rest[:1] == ("files",) and len(rest) == 2:
        return f"data file '{rest[1]}'"
    if rest[:1] in (("code",), ("sources",)) and len(rest) == 2:
        return f"{rest[1]}"
    if rest == ("connections",):
        return "its connections"
    if rest == ("cosim",):
        return f"cosim {_then_now(old, new)}"
    return f"{'.'.join(map(str, rest)) or head} {_then_now(old, new)}"


def _then_now(old, new) -> str:
    then = "not set" if old is _MISSING else _value(old)
    now = "not set" if new is _MISSING else _value(new)
    return f"{then} then, {now} now"


PARTS = {"format": "the fingerprint's format", "kind": "the kind of study", "system": "the system",
         "study": "the study", "criteria": "the criteria", "code": "the simulation code"}


def difference(old: dict, new: dict) -> str:
    """What differs between two fingerprints, by part, a few details each: one line."""
    said = []
    for part, title in PARTS.items():
        if part == "study":
            title = f"the {new.get('kind', 'study')}"
        if part in ("format", "kind"):
            if old.get(part) != new.get(part):
                said.append(f"{title} ({_value(old.get(part))} then, {_value(new.get(part))} now)")
            continue
        details = [_phrase((part, *p), o, n) for p, o, n in _walk(old.get(part, {}), new.get(part, {}))]
        if details:
            unique = list(dict.fromkeys(details))
            more = f" and {len(unique) - 3} more" if len(unique) > 3 else ""
            said.append(f"{title} differs ({', '.join(unique[:3])}{more})")
    return "; ".join(said) or "the fingerprints differ"
