"""The compiled loop's programs kept on disk, so a new process does not record them again.

Recording an algorithm and compiling what it recorded (record.py) took 0.13 s of every
`cosim run` of the full vehicle: the same work, in every process, for the same system.  A
program is filed in ``<cache>/programs/<key>.pickle`` under a key (sha256) made of everything
the recording reads:

- the slaves in order, each by the sha256 of its FMU archive (its model description: variables,
  value references, dependencies, input ranges, capabilities), its step multiple and what the
  execution derived from the archive (can interpolate, gives output derivatives, what each
  output may depend on);
- the links in exchange order (ends, factor, offset, type);
- the algorithm's class and settings (step size, extrapolation and its settings:
  ``Algorithm.settings``);
- the recorded slaves (``probed``) and each input's range;
- the source of the recorder and compiler (this package), of the execution and the algorithms,
  and of the module of every class the algorithm, its extrapolation and the slaves' instances
  are made of (a user's own algorithm too; an FMI 3.0 instance says where input rates go);
- the machine and the layout of an op, as the ops are filed as master_loop.c reads them (bytes),
  with the format of the file.

What is filed is the flattened programs (fastloop.Flat), so a new process neither records nor
flattens.  A program that the compiled loop declines (None) is kept too.  A file that cannot be read, or
whose key differs (a damaged or foreign file), is a miss: the program is recorded again and the
file written anew (under a temporary name, then renamed, so a reader never sees half of one).
A cache folder that cannot be written costs the recording only.  The KEPT most recently used
files stay; older ones are removed when a new one is filed."""

from __future__ import annotations

import hashlib
import pickle
import sys
from pathlib import Path

from ...modeling import kept

FORMAT = "1"  # the file's layout and what the key is made of
KEPT = 256  # files kept, the least recently used beyond that removed (modeling/kept.py)
_HERE = Path(__file__).resolve().parent
_SIMULATION = _HERE.parent
# what the recording runs besides the algorithm's own classes: the stand-ins and the compiler,
# the program's passes, the key and flattening (this package), the links and the exchange, how
# links of other types move
_SOURCES = (*sorted(_HERE.glob("*.py")), *(_SIMULATION / name for name in ("execution.py", "algorithms.py",
                                                                          "typed_values.py")),
            _SIMULATION.parent / "systems" / "variables.py")  # element names, read by the exchange order
_source_digests: dict = {}


def _file_digest(path: Path) -> str:
    """sha256 of a source file, once per process and version of the file."""
    try:
        stat = path.stat()
        key = (str(path), stat.st_mtime_ns, stat.st_size)
    except OSError:
        return f"{path}: missing"
    known = _source_digests.get(key)
    if known is None:
        known = _source_digests[key] = hashlib.sha256(path.read_bytes()).hexdigest()
    return known


def _class_sources(obj) -> list[Path]:
    """The files of the modules that define the classes ``obj`` is an instance of."""
    files = []
    for cls in type(obj).__mro__:
        module = sys.modules.get(cls.__module__)
        file = getattr(module, "__file__", None)
        if file and file.endswith(".py"):
            files.append(Path(file).resolve())
    return files


def sources(objects) -> tuple:
    """(file name, sha256) of every source the recording runs with ``objects`` (the algorithm,
    its extrapolation, the slaves' instances: their classes' modules)."""
    files = set(_SOURCES)
    for obj in objects:
        files.update(_class_sources(obj))
    return tuple(sorted((p.name, _file_digest(p)) for p in files))


def key(structure: tuple, ranges: tuple, archives: tuple, objects) -> str:
    """The file's key: the structure (fastloop._structure, with each slave's archive by
    ``archives``, its sha256, in place of its path, and the layout of the ops), the inputs'
    ranges and the sources (``sources(objects)``)."""
    text = repr((FORMAT, archives, structure, ranges, sources(objects)))
    return hashlib.sha256(text.encode()).hexdigest()


def path(folder: Path, key: str) -> Path:
    return Path(folder) / f"{key[:40]}.pickle"


MISSING = object()


def load(folder: Path, key: str):
    """What was filed under ``key`` (None: programs the compiled loop declines), or MISSING."""
    file = path(folder, key)
    try:
        with open(file, "rb") as f:
            stored_key, compiled = pickle.load(f)
    except Exception:  # noqa: BLE001 - absent, cut short, another version's classes: recorded again
        return MISSING
    if stored_key != key:
        return MISSING
    kept.touch(file)
    return compiled


def store(folder: Path, key: str, compiled) -> None:
    """File ``compiled`` (plain values) under ``key``, atomically; a folder that cannot be written
    is skipped."""
    target = path(folder, key)
    if not kept.write_pickle(target, (key, compiled)):
        return
    kept.prune(target.parent, KEPT)
