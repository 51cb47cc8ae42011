"""Where exported FMUs are kept, and the records that find one without declaring its model.

The shared cache (``~/.cache/cosim/fmus``, or ``COSIM_FMU_DIR``) files every FMU under its key
(fmu_build.fmu_key): ``<cache>/<key[:20]>/<name>.fmu``.  Two checkouts whose runtimes, flags or
compilers differ build different keys and so different files, and never overwrite the FMU the
other is running.  A folder the caller names keeps FMUs by model name (``<dir>/<name>.fmu``,
FMI 3.0 in ``<dir>/fmi3/``), as a user exporting into a folder expects; such an FMU is reused
only when the key it records is the one asked for, and one the shared cache holds under that key
is copied into the folder instead of being built again (the key covers all it is built from).

A *source record* (``<cache>/.by-source/<source key>.json``, source_key.py) holds the
declaration digest of a model whose declaring sources have that key: with it the FMU's key is
known from the sources alone, so an up-to-date FMU is found without importing the model."""

from __future__ import annotations

import json
import os
from pathlib import Path

from ..settings import Settings
from .fmu_archive import recorded_key

SOURCE_RECORDS = ".by-source"


def default_fmu_dir() -> Path:
    return Settings.from_environment().fmu_dir


def fmu_path(model_name: str, out_dir: str | os.PathLike, fmi_version: int = 2) -> Path:
    """Where an export into the folder ``out_dir`` writes: FMI 2.0 as ``out_dir/<name>.fmu``,
    FMI 3.0 as ``out_dir/fmi3/<name>.fmu`` (both versions can sit side by side)."""
    out = Path(out_dir)
    return (out / f"{model_name}.fmu") if fmi_version == 2 else (out / f"fmi{fmi_version}" / f"{model_name}.fmu")


def cache_path(model_name: str, key: str, cache_dir: str | os.PathLike | None = None) -> Path:
    """Where the shared cache keeps the FMU of key ``key``."""
    return Path(cache_dir if cache_dir is not None else default_fmu_dir()) / key[:20] / f"{model_name}.fmu"


def target(model_name: str, key: str, out_dir: str | os.PathLike | None, fmi_version: int) -> Path:
    """Where an export writes: the shared cache by key, a named folder by name."""
    return cache_path(model_name, key) if out_dir is None else fmu_path(model_name, out_dir, fmi_version)


def find(model_name: str, key: str, out_dir: str | os.PathLike | None, fmi_version: int) -> Path | None:
    """An FMU of key ``key`` already there: in the shared cache under its key or (a folder set up
    by name, e.g. a test session's) by name with that key recorded; in a named folder by name."""
    places = [target(model_name, key, out_dir, fmi_version)]
    if out_dir is None:
        places.append(fmu_path(model_name, default_fmu_dir(), fmi_version))
    return next((p for p in places if recorded_key(p) == key), None)


def from_shared(model_name: str, key: str, out_dir: str | os.PathLike | None, fmi_version: int) -> Path | None:
    """The FMU of key ``key`` in the folder ``out_dir``, copied there from the shared cache when the
    cache holds it (the bytes an export would build: the key covers everything an FMU is built from);
    None when there is no folder or the cache has no such FMU."""
    if out_dir is None or (found := find(model_name, key, None, fmi_version)) is None:
        return None
    import shutil
    import threading

    dest = target(model_name, key, out_dir, fmi_version)
    dest.parent.mkdir(parents=True, exist_ok=True)
    partial = dest.parent / f".{dest.name}.{os.getpid()}.{threading.get_ident()}.part"
    try:
        shutil.copyfile(found, partial)
        if recorded_key(partial) != key:  # the by-name file was replaced while it was copied
            return None
        os.replace(partial, dest)  # atomic, as a built FMU
    finally:
        partial.unlink(missing_ok=True)
    return dest


def _record_path(source: str, out_dir, fmi_version: int, sanitized: bool) -> Path:
    suffix = ("" if fmi_version == 2 else f".fmi{fmi_version}") + (".sanitized" if sanitized else "")
    base = Path(out_dir) if out_dir is not None else default_fmu_dir()
    return base / SOURCE_RECORDS / f"{source[:40]}{suffix}.json"


def recorded_declaration(source: str, out_dir, fmi_version: int, sanitized: bool) -> tuple[str, str] | None:
    """(model name, declaration digest) recorded for the declaring sources of key ``source``."""
    try:
        known = json.loads(_record_path(source, out_dir, fmi_version, sanitized).read_text())
        if known["source"] == source and isinstance(known["name"], str) and isinstance(known["declaration"], str):
            return known["name"], known["declaration"]
    except (OSError, KeyError, ValueError, TypeError):
        pass
    return None


def record_declaration(source: str, out_dir, fmi_version: int, sanitized: bool, name: str, declaration: str):
    record = _record_path(source, out_dir, fmi_version, sanitized)
    record.parent.mkdir(parents=True, exist_ok=True)
    partial = record.with_suffix(f".{os.getpid()}.part")
    partial.write_text(json.dumps({"source": source, "name": name, "declaration": declaration}) + "\n")
    os.replace(partial, record)  # atomic, as the FMU itself
