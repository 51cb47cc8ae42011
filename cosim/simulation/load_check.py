"""An FMU's binary loaded first in a child process, so a damaged one cannot take the master down.

Loading a shared library runs its code (constructors, relocations) in the loading process: a
truncated ``.so`` ends the process with a bus error, an FMU that crashes in ``fmi2Instantiate``
with a segfault, both before the master can say which file it was. So the first time a binary
is used (``check``, from the instance layer and from ``cosim validate``) a child process loads
it, looks up every function the standard requires for the interfaces the FMU declares (the
names of the standard's own headers, as FMPy ships them) and instantiates it once. A failure is
one line naming the FMU, the file and the cause; a binary that passed is remembered by its
content hash in the cache folder, so the check costs one child process per binary and machine,
not per run.

    python -m cosim.simulation.load_check FMU   # the child: prints "ok" or the cause, one line
"""

from __future__ import annotations

import hashlib
import os
import re
import signal
import struct
import subprocess
import sys
import threading
import zipfile
import zlib
from functools import cache
from pathlib import Path

from ..errors import FMUError
from ..settings import Settings

CHECK_VERSION = "1"  # part of the cache key: a change of what is checked checks every binary again
TIMEOUT_S = 120.0  # a child that loads and instantiates one FMU for longer is stuck
ELF_MACHINES = {3: "x86 (32-bit)", 40: "ARM (32-bit)", 62: "x86_64", 183: "aarch64", 243: "RISC-V", 8: "MIPS",
                20: "PowerPC", 21: "PowerPC64", 22: "s390"}
HOST_MACHINE = {"x86_64": 62, "aarch64": 183, "arm64": 183}.get(os.uname().machine)

_passed: set = set()  # (real path, mtime, size) of archives checked in this process
_lock = threading.Lock()


def cache_dir() -> Path:
    return Settings.from_environment().cache_dir / "loads"


@cache
def required_functions(fmi_version: str) -> dict[str, list[str]]:
    """Kind ('common', 'ME', 'CS') -> the function names the standard's header declares for it:
    FMPy's fmi2Functions.h / fmi3Functions.h, the files the standard publishes."""
    import fmpy

    major = "3" if fmi_version.startswith("3") else "2"
    header = Path(fmpy.__file__).with_name("c-code") / f"fmi{major}Functions.h"
    kinds: dict[str, list[str]] = {"common": [], "ME": [], "CS": [], "SE": []}
    kind = "common"
    for line in header.read_text(errors="replace").splitlines():
        if "Functions for" in line and "Model Exchange" in line:
            kind = "ME"
        elif "Functions for" in line and "Co-Simulation" in line:
            kind = "CS"
        match = re.match(rf"#define (fmi{major}\w+)\s+fmi{major}FullName\(", line)
        if match and match.group(1) not in sum(kinds.values(), []):
            kinds[kind].append(match.group(1))
    if major == "3":  # the instantiation of each interface type belongs to that type
        for name, owner in (("fmi3InstantiateModelExchange", "ME"), ("fmi3InstantiateCoSimulation", "CS"),
                            ("fmi3InstantiateScheduledExecution", "SE"), ("fmi3ActivateModelPartition", "SE")):
            for names in kinds.values():
                if name in names:
                    names.remove(name)
            kinds[owner].append(name)
    return kinds


def _platform(md) -> str:
    import fmpy

    return fmpy.platform_tuple if md.fmiVersion.startswith("3") else fmpy.platform


def binaries(zf: zipfile.ZipFile, md) -> dict[str, str]:
    """Interface kind -> archive member of its binary for this machine (the ones present)."""
    import fmpy

    names = set(zf.namelist())
    found = {}
    for kind, interface in (("CS", md.coSimulation), ("ME", md.modelExchange)):
        if interface is not None:
            member = f"binaries/{_platform(md)}/{interface.modelIdentifier}{fmpy.sharedLibraryExtension}"
            if member in names:
                found[kind] = member
    return found


def _archive_stamp(archive: str) -> Path:
    """The stamp of an archive that passed, by the sha256 of its bytes (``archive``): found
    without reading its binaries again (11 FMUs: 15 ms of every `cosim run` of the vehicle)."""
    return cache_dir() / f"archive-{hashlib.sha256(f'{CHECK_VERSION} {archive}'.encode()).hexdigest()[:32]}.ok"


def check(path, md=None, archive: str | None = None) -> None:
    """Raise FMUError (one line: the FMU, the file, the cause) unless the FMU's binaries for this
    machine load, export the standard's functions and instantiate in a child process.
    ``archive``: the sha256 of the archive's bytes, if the caller has it (an archive that passed
    is then known by it)."""
    path = os.path.realpath(str(path))
    stat = os.stat(path)
    key = (path, stat.st_mtime_ns, stat.st_size)
    if key in _passed:
        return
    if archive is not None and _archive_stamp(archive).exists():
        with _lock:
            _passed.add(key)
        return
    if md is None:
        from fmpy import read_model_description

        md = read_model_description(path)
    try:
        with zipfile.ZipFile(path) as zf:
            members = binaries(zf, md)
            digest = hashlib.sha256(f"{CHECK_VERSION} {md.fmiVersion} {sorted(members.items())}".encode())
            for member in sorted(members.values()):
                digest.update(zf.read(member))
    except (zipfile.BadZipFile, OSError, EOFError, zlib.error) as exc:  # a damaged archive: its CRC or its structure
        raise _error(path, f"damaged archive: {exc}") from None
    if not members:
        _passed.add(key)
        return  # no binary for this machine: the system check and `cosim validate` say so
    stamp = cache_dir() / f"{digest.hexdigest()[:32]}.ok"
    if not stamp.exists():
        cause = _probe(path)
        if cause is not None:
            raise _error(path, cause)
        _stamp(stamp, path)
    if archive is not None:
        _stamp(_archive_stamp(archive), path)
    with _lock:
        _passed.add(key)


def _stamp(stamp: Path, path: str) -> None:
    """Write the stamp atomically; a cache folder that cannot be written only costs a new check."""
    try:
        stamp.parent.mkdir(parents=True, exist_ok=True)
        part = stamp.with_suffix(f".{os.getpid()}.part")
        part.write_text(path + "\n")
        part.replace(stamp)
    except OSError:
        pass


def _error(path: str, cause: str) -> FMUError:
    exc = FMUError(f"FMU '{path}': {cause}")
    exc.cause = cause  # what `cosim validate` lists under the FMU's name
    return exc


def _probe(path: str) -> str | None:
    """None if the child loaded and instantiated the FMU, else the cause."""
    env = dict(os.environ, PYTHONFAULTHANDLER="")  # the child's crash is read from its exit status
    try:
        proc = subprocess.run([sys.executable, "-m", "cosim.simulation.load_check", path], capture_output=True,
                              text=True, timeout=TIMEOUT_S, env=env)
    except subprocess.TimeoutExpired:
        return f"loading and instantiating it took longer than {TIMEOUT_S:g} s"
    lines = proc.stdout.strip().splitlines()
    if proc.returncode == 0 and lines and lines[-1] == "ok":
        return None
    stage = next((line[len("stage "):] for line in reversed(lines) if line.startswith("stage ")), "loading")
    if proc.returncode < 0:
        number = -proc.returncode
        try:
            name = f" ({signal.Signals(number).name})"
        except ValueError:
            name = ""
        return f"crashes on {stage} with signal {number}{name}"
    causes = [line for line in lines if not line.startswith("stage ")]
    if causes:
        return causes[-1]
    err = proc.stderr.strip().splitlines()
    return f"the check process failed on {stage} (exit {proc.returncode}){': ' + err[-1] if err else ''}"


# ------------------------------------------------------------------ the child


def elf_problem(data: bytes) -> str | None:
    """What makes ``data`` not a loadable shared library for this machine, from its ELF header."""
    if data[:4] != b"\x7fELF":
        return "not an ELF file (a shared library for Linux starts with \\x7fELF)"
    if len(data) < 64:
        return f"truncated ({len(data)} bytes, shorter than an ELF header)"
    bits, order = data[4], data[5]
    if bits != 2:
        return "a 32-bit library; this process is 64-bit"
    end = "<" if order == 1 else ">"
    machine = struct.unpack_from(end + "H", data, 18)[0]
    if HOST_MACHINE is not None and machine != HOST_MACHINE:
        return (f"built for {ELF_MACHINES.get(machine, f'machine {machine}')}, "
                f"this machine is {os.uname().machine} (wrong architecture)")
    phoff, shoff = struct.unpack_from(end + "QQ", data, 32)
    phentsize, phnum, shentsize, shnum = struct.unpack_from(end + "HHHH", data, 54)
    needed = max(shoff + shentsize * shnum, phoff + phentsize * phnum)
    for k in range(phnum):
        at = phoff + k * phentsize
        if at + 56 <= len(data):
            offset, filesz = struct.unpack_from(end + "Q", data, at + 8)[0], struct.unpack_from(end + "Q", data, at + 32)[0]
            needed = max(needed, offset + filesz)
    if needed > len(data):
        return f"truncated ({len(data)} of at least {needed} bytes)"
    return None


def _child(path: str) -> int:
    import ctypes
    import tempfile

    from fmpy import extract, read_model_description

    def say(text):
        print(text, flush=True)

    md = read_model_description(path)
    with zipfile.ZipFile(path) as zf:
        members = binaries(zf, md)
        images = {kind: zf.read(member) for kind, member in members.items()}
    kinds = required_functions(md.fmiVersion)
    for kind, member in members.items():
        problem = elf_problem(images[kind])
        if problem:
            say(f"{member}: {problem}")
            return 1
    with tempfile.TemporaryDirectory(prefix="cosim-load-") as tmp:
        folder = extract(path, unzipdir=tmp)
        for kind, member in members.items():
            say(f"stage loading {member}")
            try:
                lib = ctypes.CDLL(str(Path(folder) / member))
            except OSError as exc:
                say(f"{member}: cannot be loaded: {str(exc).splitlines()[0]}")
                return 1
            missing = [name for name in kinds["common"] + kinds[kind] if not hasattr(lib, name)]
            if missing:
                shown = ", ".join(missing[:6]) + (f" and {len(missing) - 6} more" if len(missing) > 6 else "")
                say(f"{member}: missing function{'s' if len(missing) > 1 else ''} {shown} "
                    f"(FMI {md.fmiVersion} {'Co-Simulation' if kind == 'CS' else 'Model Exchange'})")
                return 1
        for kind, member in members.items():
            say(f"stage instantiate ({member})")
            try:
                fmu = _instance(md, folder, kind)
                fmu.instantiate()
                fmu.freeInstance()
            except Exception as exc:  # FMPy raises what the FMU's status says
                say(f"{member}: instantiating it failed: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}")
                return 1
    say("ok")
    return 0


def _instance(md, folder, kind):
    if md.fmiVersion.startswith("3"):
        from fmpy.fmi3 import FMU3Model, FMU3Slave

        cls, interface = (FMU3Slave, md.coSimulation) if kind == "CS" else (FMU3Model, md.modelExchange)
        return cls(guid=md.guid, unzipDirectory=folder, modelIdentifier=interface.modelIdentifier,
                   instanceName="load_check")
    from fmpy.fmi2 import FMU2Model, FMU2Slave

    cls, interface = (FMU2Slave, md.coSimulation) if kind == "CS" else (FMU2Model, md.modelExchange)
    return cls(guid=md.guid, unzipDirectory=folder, modelIdentifier=interface.modelIdentifier,
               instanceName="load_check")


if __name__ == "__main__":
    sys.exit(_child(sys.argv[1]))
