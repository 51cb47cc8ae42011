"""FMU archives unpacked once per machine, into a folder named by the archive's content.

Unpacking an .fmu for every instance cost a few milliseconds each and left one folder per
instance in the temporary directory for good: a sweep of thousands of points filled the disk.
Then each process unpacked every archive again (some 4 ms an FMU, 40 ms for the full vehicle in
every `cosim run`).  Now an archive is unpacked into ``<cache>/unpacked/<sha256 of its bytes>``
(the FMU cache's kind of key: by content, so the same archive anywhere on disk, from an SSP or
a sweep worker's copy, shares one folder, and a changed one never reads the other's), made under
a temporary name and renamed into place, so processes unpacking it at once each see a whole
folder or none.  A list of the files with their sizes and modification times is kept beside
them: a folder a user damaged (a file deleted, cut short or edited) is unpacked again, and
with no cache folder to write to (read-only, full) an archive is unpacked into a temporary
folder as before, so the run works.
The KEPT most recently used archives stay unpacked; older ones are removed when a new one is.

Instances of the same archive share one folder, so they also share one loaded library, as the
standard allows unless the FMU declares canBeInstantiatedOnlyOncePerProcess; such an FMU gets a
folder of its own per instance (a separate copy of the library), removed when the instance is
freed.  After an instance crashed, its folder's loaded library is not trusted again in this
process: the next instance of the archive gets a fresh temporary copy (``forget``)."""

from __future__ import annotations

import os
import shutil
import tempfile
import threading
import weakref
from pathlib import Path

from fmpy import extract

from ..modeling import kept
from ..modeling.fmu_archive import content_digest
from . import load_check

KEPT = 128  # archives kept unpacked, the least recently used beyond that removed (modeling/kept.py)
MANIFEST = ".cosim-unpacked"  # "<size> <mtime> <relative path>" of each file unpacked, written before the rename

# folders whose library crashed in this process (any workspace's): never handed out again
_untrusted: set[str] = set()
_untrusted_lock = threading.Lock()


def private(path) -> str:
    """A new folder holding ``path`` unpacked; the caller removes it (``remove``)."""
    return str(extract(str(path), unzipdir=tempfile.mkdtemp(prefix="cosim-fmu-")))


def remove(folder) -> None:
    shutil.rmtree(folder, ignore_errors=True)


def once_per_process(md) -> bool:
    """The FMU says it cannot be instantiated twice in one process (so not from one library)."""
    return any(getattr(interface, "canBeInstantiatedOnlyOncePerProcess", False)
               for interface in (md.coSimulation, md.modelExchange) if interface is not None)


def digest(path) -> str:
    """The sha256 of the archive's bytes (fmu_archive.content_digest)."""
    return content_digest(path)


def _files(folder: Path) -> list[str]:
    return sorted(f"{s.st_size} {s.st_mtime_ns} {p.relative_to(folder).as_posix()}"
                  for p, s in ((p, p.stat()) for p in folder.rglob("*") if p.is_file() and p.name != MANIFEST))


def intact(folder: Path) -> bool:
    """Every file the manifest lists is there with its size and modification time (what a
    deletion, a cut or an edit changes)."""
    try:
        lines = (folder / MANIFEST).read_text().splitlines()
        for line in lines:
            size, mtime, name = line.split(" ", 2)
            stat = (folder / name).stat()
            if stat.st_size != int(size) or stat.st_mtime_ns != int(mtime):
                return False
    except (OSError, ValueError):
        return False
    return bool(lines)


def stored(path, key: str, root: Path) -> str:
    """``root/<key>``, holding archive ``path`` unpacked: the one there if it is intact, else
    unpacked now (under a temporary name, then renamed: a concurrent process's folder wins).
    Raises OSError when ``root`` cannot be written."""
    folder = root / key
    if intact(folder):
        kept.touch(folder / MANIFEST)
        return str(folder)
    root.mkdir(parents=True, exist_ok=True)
    part = Path(tempfile.mkdtemp(prefix=f".{key[:16]}.", suffix=".part", dir=root))
    try:
        extract(str(path), unzipdir=part)
        (part / MANIFEST).write_text("".join(f"{line}\n" for line in _files(part)))
        if intact(folder):  # another process's rename came first, while this one was unpacking
            kept.touch(folder / MANIFEST)
            return str(folder)
        if folder.exists():  # damaged: moved aside first (a library loaded from it stays mapped)
            aside = Path(tempfile.mkdtemp(prefix=f".{key[:16]}.", suffix=".damaged", dir=root))
            try:
                os.replace(folder, aside / "folder")
            except OSError:
                pass  # another process moved it already
            finally:
                remove(aside)
        try:
            os.rename(part, folder)
        except OSError:  # another process renamed its own first: the same bytes
            if not intact(folder):
                raise
    finally:
        remove(part)
    kept.prune(root, KEPT, lambda entry: entry / MANIFEST)
    return str(folder)


def _remove_all(folders: dict, owned: set, lock) -> None:
    with lock:
        for folder in folders.values():
            if folder in owned and Path(folder).is_dir():
                remove(folder)
        folders.clear()
        owned.clear()


class UnpackedFMUs:
    """The folders archives were unpacked into, by archive (path, modification time, size):
    shared ones under ``root`` (kept for other processes), else temporary ones this object
    removes when it is closed (or collected, or the process ends)."""

    def __init__(self, root: Path | None = None):
        self.root = None if root is None else Path(root)
        self._folders: dict[tuple, str] = {}
        self._owned: set[str] = set()  # temporary folders, removed on close
        self._lock = threading.Lock()
        self._finalizer = weakref.finalize(self, _remove_all, self._folders, self._owned, self._lock)

    @staticmethod
    def _stat_key(path) -> tuple:
        path = os.path.realpath(str(path))
        stat = os.stat(path)
        return path, stat.st_mtime_ns, stat.st_size

    def digest(self, path) -> str:
        """The sha256 of the archive's bytes, computed once per archive version in this process."""
        return content_digest(path)

    def shared(self, path) -> str:
        """The folder ``path`` is unpacked in (unpacking it the first time); a changed archive
        (modification time or size) is looked up again."""
        key = self._stat_key(path)
        with self._lock:
            folder = self._folders.get(key)
        if folder is not None and os.path.isdir(folder) and folder not in _untrusted:
            kept.touch(Path(folder) / MANIFEST)  # in use: never the least recently used one
            return folder
        content = self.digest(path)
        folder = None
        if self.root is not None:
            try:
                folder = stored(key[0], content, self.root)
            except OSError:
                folder = None  # no cache folder to write to: a temporary one, as before
        if folder is None or folder in _untrusted:
            folder = private(key[0])
            with self._lock:
                self._owned.add(folder)
        with self._lock:
            self._folders[key] = folder
        return folder

    def for_instance(self, path, md) -> tuple[str, bool]:
        """(folder, owned): the shared folder, or a private one the instance removes when freed.
        The binary is first loaded in a child process, once per binary (load_check)."""
        try:
            content = self.digest(path)
        except OSError:
            content = None  # unreadable: the check says so, in one line
        load_check.check(path, md, archive=content)
        if once_per_process(md):
            return private(path), True
        return self.shared(path), False

    def forget(self, path) -> None:
        """The next ``shared(path)`` in this process, in any workspace, unpacks a new folder, so a
        new copy of the library is loaded: after an instance of it crashed, the loaded copy's
        state is not to be trusted.  A temporary folder is removed with the others (the crashed
        library stays mapped from it until then)."""
        path = os.path.realpath(str(path))
        with self._lock:
            for key in [k for k in self._folders if k[0] == path]:
                folder = self._folders.pop(key)
                with _untrusted_lock:
                    _untrusted.add(folder)
                self._folders[(*key, "abandoned", len(self._folders))] = folder

    def folders(self) -> list[str]:
        with self._lock:
            return list(self._folders.values())

    def close(self) -> None:
        """Remove the temporary folders (no instance of them may be alive); the shared ones stay
        for the next process."""
        self._finalizer()
