"""The engine's one native library: the compiled master loop (fastloop/master_loop.c), the fault
guard (fault_guard.c) and the guarded FMI calls (guard.py generates them), built by the C build
helper into the cache folder, loaded once per workspace.

It is found by the sha256 of what it is built from: its sources and headers, the flags and the
machine it runs on (``<cache>/cosim_native-<key>.so``); the C compiler is looked for and asked
who it is only when that file is missing and a build is needed, not in every process that loads
it (two probes, some 6-8 ms).  The compiler is not part of the name: any C compiler for this
machine builds these sources with these flags into the same program (C's semantics, IEEE
arithmetic with no contraction, no fast-math), so a library built by another one is as good;
one built for another machine (a cache folder shared over the network) is not, hence the machine.
Removing the file rebuilds it with the compiler set now (CC, COSIM_CC).  One library, so the loop and the Python loop's calls
share one guard: one signal handler, one jump point per thread, a call nested in the loop's
step (a Model Exchange FMU's integrator) guarded on its own."""

from __future__ import annotations

import hashlib
import logging
import os
import platform
import shutil
import sys
import sysconfig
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
    the one in its cache folder built from these sources for this machine, built now if there is
    none (ExportError without a C compiler)."""
    prebuilt = workspace.prebuilt.get(LIBRARY)
    if prebuilt is not None:
        return Path(prebuilt)
    files = {s.name: s.read_bytes() for s in SOURCES}
    files[GUARD_HEADER.name] = GUARD_HEADER.read_bytes()
    files[CALLS] = guard.calls_source()
    files.update({h.name: h.read_bytes() for h in sorted(FMI_HEADERS.glob("fmi[23]*.h"))})
    compiled = [*(s.name for s in SOURCES), CALLS]
    cache = Path(workspace.settings.cache_dir)
    found = cache / f"{LIBRARY}-{_key(files, compiled)[:16]}.so"
    if found.exists():
        return found
    built = compile_library(files, compiled, CFLAGS, cache, LIBRARY, compiler=find_compiler(workspace.settings.cc),
                            what="the engine's native library (compiled loop, fault guard)")
    # a second name for the same file (the build helper's stays: a process of an older checkout
    # may be loading it), given by one rename: a process loading it sees all of it or nothing
    part = found.with_name(f".{found.name}.{os.getpid()}.part")
    try:
        os.link(built, part)
    except OSError:  # a file system without hard links
        shutil.copyfile(built, part)
    os.replace(part, found)
    return found


def _key(files, compiled) -> str:
    """The sha256 of what the library is built from and for (no compiler: the module's docstring)."""
    digest = hashlib.sha256()
    machine = (sys.platform, platform.machine(), sysconfig.get_config_var("MULTIARCH") or "",
               os.confstr("CS_GNU_LIBC_VERSION") if "CS_GNU_LIBC_VERSION" in os.confstr_names else "")
    for part in (*machine, "\0".join(CFLAGS), "\0".join(compiled)):
        digest.update(part.encode() + b"\0\0")
    for name in sorted(files):
        digest.update(name.encode() + b"\0" + (files[name].encode() if isinstance(files[name], str) else files[name])
                      + b"\0")
    return digest.hexdigest()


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
