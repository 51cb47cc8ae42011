"""An FMU's model description read once per archive content, then loaded from the cache.

FMPy parses modelDescription.xml in about 2 ms an FMU: 25 ms of every `cosim run` of the full
vehicle (11 FMUs), for archives that did not change.  The parsed description is filed in
``<cache>/descriptions/<sha256 of the archive>.pickle`` (the key of the unpacked folders: the
archive's bytes), with FMPy's version, as its parser makes the objects; a file that cannot be
read, or of another archive or FMPy, is a miss, parsed again and filed anew (under a temporary
name, then renamed).  A cache folder that cannot be written costs the parse only; the KEPT most
recently used descriptions stay."""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import fmpy
from fmpy import read_model_description

from ..modeling import kept
from ..modeling.fmu_archive import content_digest
from ..settings import Settings

FORMAT = "1"
KEPT = 512  # descriptions kept, the least recently used beyond that removed (modeling/kept.py)
FOLDER = "descriptions"  # in the cache folder


def _file(cache_dir: Path, digest: str) -> Path:
    return Path(cache_dir) / FOLDER / f"{digest[:40]}.pickle"


def read(path: str | os.PathLike, cache_dir: str | os.PathLike | None = None):
    """FMPy's ModelDescription of the archive ``path`` (a new object each call); raises what
    FMPy raises for an archive that is not an FMU."""
    try:
        digest = content_digest(path)
    except OSError:
        return read_model_description(str(path))
    stamp = (FORMAT, fmpy.__version__, digest)
    file = _file(Path(cache_dir) if cache_dir is not None else Settings.from_environment().cache_dir, digest)
    try:
        with open(file, "rb") as f:
            filed, md = pickle.load(f)
        if filed == stamp:
            kept.touch(file)
            return md
    except Exception:  # noqa: BLE001, S110 - absent, cut short, another FMPy's classes: parsed again
        pass
    md = read_model_description(str(path))
    if not kept.write_pickle(file, (stamp, md)):
        return md
    kept.prune(file.parent, KEPT)
    return md
