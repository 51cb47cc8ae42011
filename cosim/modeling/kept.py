"""Cache folders kept to a number of entries: the least recently used beyond it removed.

The caches keyed by content (unpacked FMUs, the compiled loop's programs, parsed model
descriptions) get a new entry for every new archive or change of the code, and nothing else
removes the old ones: a test session exports its FMUs anew (new bytes, new keys) and would add
tens of megabytes each time.  An entry is marked used (``touch``: its modification time) when
it is found, and after a new one is made the oldest beyond ``keep`` are removed (``prune``),
moved aside first so a process looking one up sees it whole or not at all."""

from __future__ import annotations

import os
import pickle
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path


def touch(path: Path) -> None:
    """Mark ``path`` used now (a read-only cache stays as it is)."""
    try:
        os.utime(path)
    except OSError:
        pass


def prune(folder: Path, keep: int, used: Callable[[Path], Path] = lambda entry: entry) -> list[Path]:
    """Remove the entries of ``folder`` (names not starting with '.', which are being made) beyond
    the ``keep`` most recently used, by the modification time of ``used(entry)``; the removed."""
    try:
        entries = []
        for entry in Path(folder).iterdir():
            if entry.name.startswith("."):
                continue
            try:
                entries.append((used(entry).stat().st_mtime_ns, entry))
            except OSError:
                entries.append((0, entry))  # damaged (no manifest): the first to go
    except OSError:
        return []
    entries.sort(reverse=True)
    removed = []
    for _, entry in entries[keep:]:
        try:
            if entry.is_dir():
                aside = Path(tempfile.mkdtemp(prefix=f".{entry.name[:16]}.", suffix=".old", dir=folder))
                os.replace(entry, aside / entry.name)
                shutil.rmtree(aside, ignore_errors=True)
            else:
                entry.unlink()
            removed.append(entry)
        except OSError:
            pass  # another process removed or renewed it
    return removed


def write_pickle(file: Path, value) -> bool:
    """Pickle ``value`` into ``file`` atomically (a temporary name in its folder, then renamed, so a
    reader never sees half of it); False when the folder cannot be written, which costs a cache
    only its entry."""
    try:
        file.parent.mkdir(parents=True, exist_ok=True)
        fd, part = tempfile.mkstemp(prefix=f".{file.stem[:16]}.", suffix=".part", dir=file.parent)
        try:
            with os.fdopen(fd, "wb") as f:
                pickle.dump(value, f, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(part, file)
        except BaseException:
            Path(part).unlink(missing_ok=True)
            raise
    except OSError:
        return False
    return True
