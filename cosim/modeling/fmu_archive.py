"""The .fmu file: where an FMU keeps its binary, and the record (resources/cosim.json) of how it
was built, written and read in one place."""

from __future__ import annotations

import hashlib
import json
import os
import threading
import zipfile
from pathlib import Path

import fmpy

RECORD = "resources/cosim.json"

_digests: dict[tuple, str] = {}  # (real path, mtime, size) -> sha256, for this process
_digests_lock = threading.Lock()


def content_digest(path: str | os.PathLike) -> str:
    """The sha256 of the archive's bytes: what the caches made from an archive (its unpacked
    folder, its model description, the compiled loop's programs) are keyed by, so the same
    archive anywhere on disk shares them and a changed one never reads the other's.  Computed
    once per version (modification time, size) of a file in a process."""
    real = os.path.realpath(os.fspath(path))
    stat = os.stat(real)
    key = (real, stat.st_mtime_ns, stat.st_size)
    with _digests_lock:
        known = _digests.get(key)
    if known is None:
        h = hashlib.sha256()
        with open(real, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
        known = h.hexdigest()
        with _digests_lock:
            _digests[key] = known
    return known


def platform_folder(fmi_version) -> str:
    """The binaries/ folder of this machine for an FMU of FMI ``fmi_version`` (2, 3, "2.0", "3.0"):
    FMI 3.0 names platforms as tuples (x86_64-linux), FMI 2.0 as linux64."""
    return fmpy.platform_tuple if str(fmi_version).startswith("3") else fmpy.platform


def binary_name(fmi_version, model_identifier: str) -> str:
    """The archive name of this machine's binary of an FMU."""
    return f"binaries/{platform_folder(fmi_version)}/{model_identifier}{fmpy.sharedLibraryExtension}"


def write_fmu(target: Path, *, description: str, identifier: str, fmi_version: int, binary: Path,
              sources: dict[str, str], record: dict, extra: dict[str, str]) -> None:
    """Write the archive atomically (parallel exports never see half an FMU): the description,
    the binary, ``sources/``, the build record and ``extra`` (archive name -> text)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.parent / f".{target.name}.{os.getpid()}.part"
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", description)
        zf.write(binary, binary_name(fmi_version, identifier))
        for name in sorted(sources):
            zf.writestr(f"sources/{name}", sources[name])
        zf.writestr(RECORD, json.dumps(record, indent=2) + "\n")
        for name, text in extra.items():
            zf.writestr(name, text)
    os.replace(partial, target)


def build_record(fmu: str | os.PathLike) -> dict:
    """The build record of an FMU exported here ({} for any other FMU or an unreadable file)."""
    try:
        with zipfile.ZipFile(fmu) as zf:
            record = json.loads(zf.read(RECORD))
        return record if isinstance(record, dict) else {}
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return {}


def recorded_key(fmu: str | os.PathLike) -> str | None:
    """The key (fmu_build.fmu_key) an FMU exported here was built under."""
    key = build_record(fmu).get("fmu_sha256")
    return key if isinstance(key, str) else None


def at_rest_parameters(fmu: str | os.PathLike) -> dict:
    """The parameter values under which an FMU exported here is at rest ({} for any other FMU)."""
    value = build_record(fmu).get("at_rest_parameters", {})
    return dict(value) if isinstance(value, dict) else {}
