"""What the engine keeps between runs, in one object passed where it is needed.

A process that runs systems again and again (a sweep point after point, a study, a benchmark,
a notebook) should not unpack the same FMU archives, look up the same FMI functions, compile
the master loop or its programs every time.  A ``Workspace`` holds all of that:

- ``settings``: compiler and cache folders (cosim.settings, the one reader of the environment);
- ``unpacked``: the folders FMU archives were unpacked into: shared ones in the cache folder
  (``<cache>/unpacked/<content hash>``, kept for other processes), temporary ones removed on
  ``close``; and the archives' content hashes;
- ``wrappers``: FMPy's wrappers of loaded libraries whose instance was freed;
- ``libraries``: compiled libraries loaded (the master loop), by name; ``prebuilt``: library
  files to load instead of building them (a sweep worker's, shipped from the client);
- ``programs``: the compiled loop's programs, by the structure they were compiled for (and
  on disk, ``<cache>/programs``, for the next process: fastloop/stored.py).

``Execution.create(..., workspace=...)`` takes one (and its instances and the compiled loop use
it); without one it is ``default()``, the process's own, made on first use."""

from __future__ import annotations

import copy
import threading
from collections import OrderedDict
from ctypes import CDLL

from ..settings import Settings
from .unpacked import UnpackedFMUs

UNPACKED = "unpacked"  # in the cache folder: archives unpacked, by content hash
PROGRAMS = "programs"  # in the cache folder: the compiled loop's programs, by key


class WrapperPool:
    """FMPy's wrappers of loaded libraries whose instance was freed, by (class, folder, model
    identifier): making one looks up and describes every FMI function (about 2 ms: FMPy reads
    each function's signature).  A changed archive is unpacked into a new folder, so a wrapper
    found here is of the same binary.

    With none free, a new wrapper of a library already wrapped is a copy of the first one as it
    was made (the functions FMPy described, in a table of its own) with a handle of its own on
    the library: the four corners of a vehicle describe their FMU's functions once, not four
    times.  The first one's copy keeps a handle that is never closed, so a copy's
    ``freeLibrary`` (after a failed instantiation) leaves the functions the others call loaded."""

    def __init__(self):
        self._idle: dict[tuple, list] = {}
        self._first: dict[tuple, object] = {}  # key -> a wrapper as made, never instantiated
        self._lock = threading.Lock()

    def take(self, cls, md, folder, identifier, name):
        """A wrapper given back for this library, or a new one."""
        key = (cls, folder, identifier)
        with self._lock:
            kept = self._idle.get(key)
            fmu = kept.pop() if kept else None
            first = self._first.get(key)
        if fmu is not None:
            fmu.instanceName = name
            return fmu
        if first is not None:
            return self._copy(first, name)
        fmu = cls(guid=md.guid, unzipDirectory=folder, modelIdentifier=identifier, instanceName=name)
        first = self._copy(fmu, fmu.instanceName)
        with self._lock:
            self._first.setdefault(key, first)
        return fmu

    @staticmethod
    def _copy(fmu, name):
        """A wrapper as ``fmu`` was made: its own handle on the library and its own table of
        the (already described) functions, which the fault guard points at its guarded calls
        and a crash replaces by refusals, for this wrapper only."""
        twin = copy.copy(fmu)
        twin.dll = CDLL(fmu.dll._name)
        twin._functions = dict(fmu._functions)
        twin.instanceName = name
        return twin

    def give_back(self, fmu) -> None:
        """Keep the wrapper of a freed instance, under the key ``take`` looks it up by."""
        with self._lock:
            self._idle.setdefault((type(fmu), fmu.unzipDirectory, fmu.modelIdentifier), []).append(fmu)

    def idle(self) -> list:
        with self._lock:
            return [fmu for kept in self._idle.values() for fmu in kept]

    def clear(self) -> None:
        with self._lock:
            self._idle.clear()
            self._first.clear()


class Programs:
    """The compiled loop's programs by key, the oldest dropped beyond ``kept``."""

    def __init__(self, kept: int = 32):
        self.kept = kept
        self._programs: OrderedDict = OrderedDict()

    def __contains__(self, key) -> bool:
        return key in self._programs

    def __getitem__(self, key):
        return self._programs[key]

    def __setitem__(self, key, value) -> None:
        if len(self._programs) >= self.kept:
            self._programs.popitem(last=False)
        self._programs[key] = value

    def __len__(self) -> int:
        return len(self._programs)


class Workspace:
    def __init__(self, settings: Settings | None = None, prebuilt: dict | None = None):
        self.settings = settings or Settings.from_environment()
        self.prebuilt = dict(prebuilt or {})
        self.unpacked = UnpackedFMUs(self.settings.cache_dir / UNPACKED)
        self.wrappers = WrapperPool()
        self.libraries: dict[str, object] = {}
        self.programs = Programs()

    def close(self) -> None:
        """Forget what is kept and remove the temporary unpacked folders (no instance may be alive)."""
        self.wrappers.clear()
        self.unpacked.close()


_default: Workspace | None = None
_default_lock = threading.Lock()


def default() -> Workspace:
    """The process's own workspace, made (from the environment's settings) on first use."""
    global _default
    with _default_lock:
        if _default is None:
            _default = Workspace()
        return _default
