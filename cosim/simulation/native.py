"""The engine's one native library: the compiled master loop (fastloop/master_loop.c), the fault
guard (fault_guard.c) and the guarded FMI calls (guard.py generates them), built by the C build
helper into the cache folder (named by the sha256 of what it is built from; compiled only the
first time), loaded once per workspace.  One library, so the loop and the Python loop's calls
share one guard: one signal handler, one jump point per thread, a call nested in the loop's
step (a Model Exchange FMU's integrator) guarded on its own."""

from __future__ import annotations

import logging
from ctypes import CDLL, c_int, c_void_p
from pathlib import Path

import fmpy

from ..errors import CosimError
from ..modeling.compiler import compile_library, find_compiler
from . import guard

LIBRARY = "cosim_native"
HERE = Path(__file__).parent
SOURCES = (HERE / "fastloop" / "master_loop.c", HERE / "fault_guard.c")
GUARD_HEADER = HERE / "fault_guard.h"
CALLS = "guarded_calls.c"  # generated
FMI_HEADERS = Path(fmpy.__file__).parent / "c-code"  # the FMI 2.0 and 3.0 standards' headers
# GNU C: the loop's program runs threaded (labels as values); no contraction of a * b + c into one
# fused multiply-add, which rounds once where Python rounds twice
CFLAGS = ["-std=gnu99", "-O3", "-ffp-contract=off", "-fPIC", "-shared"]
_UNAVAILABLE = f"{LIBRARY} (unavailable)"  # the workspace's note that it could not be had

_log = logging.getLogger("cosim.native")


def library_path(workspace) -> Path:
    """The library: the workspace's prebuilt one (a sweep worker's, shipped from the client), else
    built into its cache folder (ExportError without a C compiler)."""
    prebuilt = workspace.prebuilt.get(LIBRARY)
    if prebuilt is not None:
        return Path(prebuilt)
    files = {s.name: s.read_bytes() for s in SOURCES}
    files[GUARD_HEADER.name] = GUARD_HEADER.read_bytes()
    files[CALLS] = guard.calls_source()
    files.update({h.name: h.read_bytes() for h in sorted(FMI_HEADERS.glob("fmi[23]*.h"))})
    return compile_library(files, [*(s.name for s in SOURCES), CALLS], CFLAGS, workspace.settings.cache_dir,
                           LIBRARY, compiler=find_compiler(workspace.settings.cc),
                           what="the engine's native library (compiled loop, fault guard)")


def load(workspace) -> CDLL:
    """The library, loaded once per workspace."""
    lib = workspace.libraries.get(LIBRARY)
    if lib is None:
        lib = CDLL(str(library_path(workspace)))
        lib.cosim_guard_take_signal.restype = c_int
        lib.cosim_guard_install.restype = None
        lib.cosim_guard_swap.argtypes, lib.cosim_guard_swap.restype = [c_void_p], c_void_p
        workspace.libraries[LIBRARY] = lib
        workspace.libraries.pop(_UNAVAILABLE, None)
    return lib


def guarded_calls(workspace) -> CDLL | None:
    """The library for the guarded calls, or None where it cannot be had (no C compiler and none
    given): the engine runs unguarded then, as it did before the guard, and says so once."""
    lib = workspace.libraries.get(LIBRARY)
    if lib is not None or _UNAVAILABLE in workspace.libraries:
        return lib
    try:
        return load(workspace)
    except (CosimError, OSError) as exc:
        workspace.libraries[_UNAVAILABLE] = str(exc)
        _log.info("FMI calls outside the compiled loop are not guarded against crashes: %s",
                  str(exc).splitlines()[0])
        return None
