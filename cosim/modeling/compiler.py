"""C sources -> a shared library in a cache folder, named by the sha256 of what it is built from.

The one place the framework runs a C compiler: the FMU exporter, the compiled master loop and the
FMI 3.0 call table all build through ``compile_library``.  The compiler is found and asked who it
is once per process (``find_compiler``); a missing one is one clear error naming it.  The key of
a build hashes every source and header by name and content, the flags and the compiler's own
account of itself (``--version``, ``-dumpmachine``), never a path on disk: two checkouts that
build the same bytes share a library, and two that differ in one byte of a source do not."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from ..errors import ExportError
from ..settings import Settings


@dataclass(frozen=True)
class Compiler:
    """A C compiler found on PATH: how to call it and what it says it is (its part of a key)."""

    command: str  # as the user named it (CC), e.g. "cc" or "gcc-12"
    executable: str  # where PATH found it
    identity: str  # `--version` and `-dumpmachine` output: the compiler's part of a build key


def find_compiler(command: str | None = None) -> Compiler:
    """The compiler ``command`` (default: ``$CC``, else ``cc``), checked once per process.

    Raises ExportError naming the command when it is not on PATH or does not answer ``--version``."""
    return _find(command or Settings.from_environment().cc)


@lru_cache(maxsize=None)
def _find(command: str) -> Compiler:
    executable = shutil.which(command)
    if executable is None:
        raise ExportError(f"no C compiler '{command}' on PATH: install gcc (apt-get install gcc) or set CC")
    answers = []
    for flag in ("--version", "-dumpmachine"):
        try:
            proc = subprocess.run([executable, flag], capture_output=True, text=True, timeout=30)
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise ExportError(f"the C compiler '{command}' ({executable}) does not run: {exc}") from None
        if flag == "--version" and proc.returncode != 0:
            raise ExportError(f"the C compiler '{command}' ({executable}) does not answer --version: "
                              f"{proc.stderr.strip() or proc.returncode}")
        answers.append(proc.stdout.strip())
    return Compiler(command, executable, "\n".join(answers))


def _bytes(text: str | bytes) -> bytes:
    return text.encode() if isinstance(text, str) else text


def build_key(files: Mapping[str, str | bytes], flags: Sequence[str], compiler: Compiler,
              extra: Sequence[str | bytes] = ()) -> str:
    """The sha256 (hex) of a build: every file by name and content, the flags, the compiler's
    identity, and ``extra`` (what else the product holds, e.g. an FMU's model description)."""
    digest = hashlib.sha256()
    for part in (compiler.identity, "\0".join(flags), *extra):
        digest.update(_bytes(part) + b"\0\0")
    for name in sorted(files):
        digest.update(name.encode() + b"\0" + _bytes(files[name]) + b"\0")
    return digest.hexdigest()


def compile_library(files: Mapping[str, str | bytes], compile: Sequence[str], flags: Sequence[str],
                    cache_dir: str | os.PathLike, name: str, *, libraries: Sequence[str] = (),
                    compiler: Compiler | None = None, what: str | None = None) -> Path:
    """``cache_dir/<name>-<key>.so`` built from ``files`` (name -> text: sources and headers,
    written side by side, so ``#include "x.h"`` finds them), compiling the names in ``compile``.

    An existing library of the same key is returned without compiling; a new one appears
    atomically (parallel builds never see half a library).  A failed compile raises ExportError
    naming ``what`` (default: ``name``) with the compiler's messages and the command."""
    compiler = compiler or find_compiler()
    missing = [n for n in compile if n not in files]
    if missing:
        raise ExportError(f"{what or name}: nothing to compile named {', '.join(missing)}")
    key = build_key(files, [*flags, *libraries, "compile:", *compile], compiler)
    cache = Path(cache_dir)
    so = cache / f"{name}-{key[:16]}.so"
    if so.exists():
        return so
    try:
        cache.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a file in its place, no permission, a full disk: say which folder
        raise ExportError(f"{what or name}: cannot write to the cache folder '{cache}' (COSIM_CACHE): "
                          f"{exc.strerror or exc}") from None
    with tempfile.TemporaryDirectory(prefix=f"cosim-{name}-") as tmp:
        src = Path(tmp)
        for file, text in files.items():
            (src / file).write_bytes(_bytes(text))
        part = cache / f".{so.name}.{os.getpid()}.part"
        cmd = [compiler.executable, *flags, f"-I{src}", *(str(src / n) for n in compile), "-o", str(part),
               *libraries]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            part.unlink(missing_ok=True)
            raise ExportError(f"{what or name}: the C compiler failed:\n{proc.stderr.strip()}\n"
                              f"command: {' '.join(cmd)}")
        os.replace(part, so)
    return so
