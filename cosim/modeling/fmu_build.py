"""What an exported FMU is built from, and its one key.

An FMU is the product of two parts.  The *toolchain*: the C runtime (core and the FMI version's
adapter), the standard's headers, the compiler flags, the compiler itself and this framework's
version; the same for every model.  The *declaration*: the C and XML generated from one model
(plus its extension sources and at-rest parameters).  The FMU's key is the sha256 of the two
digests, so it changes with one byte of either and never with where a checkout lies on disk; the
export cache (fmu_cache.py) files FMUs under it, and a record of a model's declaring sources
keeps the declaration digest, so an unchanged model is found without declaring it even after
the runtime changed (the toolchain digest is recomputed each time, in milliseconds)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import fmpy

from ..errors import ExportError
from ..settings import Settings
from ..version import __version__
from .compiler import Compiler, build_key, find_compiler

if TYPE_CHECKING:  # the code generators import sympy: only an actual export needs them
    from .layout import Layout
    from .model import Model

RUNTIME_DIR = Path(__file__).parent / "runtime"
CORE_FILES = ("cosim_runtime.c", "cosim_runtime.h", "cosim_model.h")
# per FMI version: its adapter of the runtime and the standard's headers (shipped inside FMPy)
ADAPTERS = {2: "fmi2_runtime.c", 3: "fmi3_runtime.c"}
FMI_HEADERS = {
    2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
    3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
}
FMI_VERSIONS = tuple(ADAPTERS)
CFLAGS = ("-std=c99", "-O3", "-flto", "-fPIC", "-shared", "-Wall", "-Wno-unused-variable", "-fvisibility=hidden")
# a checking build: memory errors and undefined behaviour reported at the faulting line.  The binary
# needs the sanitizer runtime loaded first (LD_PRELOAD of libasan into the importing process).
SANITIZE_CFLAGS = ("-std=c99", "-O1", "-g", "-fPIC", "-shared", "-Wall", "-Wno-unused-variable",
                   "-fvisibility=default", "-fsanitize=address,undefined", "-fno-omit-frame-pointer",
                   "-fno-sanitize-recover=undefined")
LIBRARIES = ("-lm",)


def sanitize_requested() -> bool:
    """``COSIM_SANITIZE=1`` makes every export a sanitizer build."""
    return Settings.from_environment().sanitize


def check_fmi_version(name: str, fmi_version) -> None:
    if fmi_version not in FMI_VERSIONS:
        allowed = ", ".join(map(str, FMI_VERSIONS))
        raise ExportError(f"{name}: FMI version {fmi_version!r} is not one of {allowed}")


@dataclass(frozen=True)
class Toolchain:
    """The part of every FMU of one FMI version that no model changes."""

    fmi_version: int
    flags: tuple[str, ...]
    compiler: Compiler
    files: dict[str, str] = field(repr=False)  # the runtime and the FMI headers, by name
    digest: str = ""

    @property
    def sanitized(self) -> bool:
        return self.flags == SANITIZE_CFLAGS


def toolchain(fmi_version: int = 2, sanitize: bool | None = None, runtime_dir: Path | None = None,
              compiler: Compiler | None = None) -> Toolchain:
    """The toolchain an export of FMI ``fmi_version`` uses now (``sanitize`` default: COSIM_SANITIZE)."""
    flags = SANITIZE_CFLAGS if (sanitize_requested() if sanitize is None else sanitize) else CFLAGS
    return _toolchain(fmi_version, flags, Path(runtime_dir or RUNTIME_DIR), compiler or find_compiler())


def _toolchain(fmi_version: int, flags: tuple[str, ...], runtime_dir: Path, compiler: Compiler) -> Toolchain:
    # read each time (a few small files): a runtime edited in the same process is seen
    headers = Path(fmpy.__file__).parent / "c-code"
    try:
        files = {name: (runtime_dir / name).read_text() for name in (ADAPTERS[fmi_version], *CORE_FILES)}
        files.update({name: (headers / name).read_text() for name in FMI_HEADERS[fmi_version]})
    except OSError as exc:
        raise ExportError(f"the C runtime or the FMI headers are incomplete: {exc}") from None
    digest = build_key(files, [*flags, *LIBRARIES], compiler, extra=(f"cosim {__version__}", f"FMI {fmi_version}"))
    return Toolchain(fmi_version, tuple(flags), compiler, files, digest)


def fmu_key(toolchain_digest: str, declaration_digest: str) -> str:
    """The one key of an exported FMU: its toolchain and its declaration."""
    return hashlib.sha256(f"fmu\0{toolchain_digest}\0{declaration_digest}".encode()).hexdigest()


def guid_of(key: str) -> str:
    import uuid

    return "{" + str(uuid.UUID(key[:32])) + "}"


@dataclass
class Declaration:
    """The generated part of one model's FMU: files by name, what to compile, the description
    with the placeholder ``@GUID@`` (the GUID follows from the key, which hashes this text)."""

    model: Model
    layout: Layout
    fmi_version: int
    files: dict[str, str]
    compile: list[str]
    description_template: str

    @property
    def digest(self) -> str:
        digest = hashlib.sha256(self.description_template.encode() + b"\0")
        for name in sorted(self.files):
            digest.update(name.encode() + b"\0" + self.files[name].encode() + b"\0")
        digest.update(json.dumps(self.model.at_rest, sort_keys=True).encode())
        if self.model.nonsmooth:  # the shapes of statistical linearization live in the build record only
            digest.update(json.dumps(self.model.nonsmooth_json(), sort_keys=True).encode())
        return digest.hexdigest()


def description(lay: Layout, fmi_version: int, guid: str, source_names: list[str]) -> str:
    from .model_description import model_description
    from .model_description3 import model_description3

    if fmi_version == 3:
        return model_description3(lay, guid)
    return model_description(lay, guid, source_names)


def declare(model: Model, fmi_version: int, tools: Toolchain) -> Declaration:
    """Generate the sources of ``model``'s FMU (sympy runs here)."""
    from .codegen import model_source, vr_header
    from .layout import built

    lay = built(model)
    if not lay.generated:  # the same C for either FMI version
        lay.generated.update({"model.c": model_source(lay), "model_vr.h": vr_header(lay)})
    files = dict(lay.generated)
    for src in model.c_sources:
        if not src.is_file():
            raise ExportError(f"{model.name}: extension source '{src}' does not exist")
        if src.name in files or src.name in tools.files:
            raise ExportError(f"{model.name}: extension source '{src.name}' clashes with a generated file")
        files[src.name] = src.read_text()
    compile = ["model.c", "cosim_runtime.c", ADAPTERS[fmi_version]] + [s.name for s in model.c_sources]
    if fmi_version == 3:
        from .model_description3 import build_description, dependency_source

        files["model_fmi3.c"] = dependency_source(lay)  # for fmi3GetVariableDependencies
        compile.insert(1, "model_fmi3.c")
        files["buildDescription.xml"] = build_description(model.name, compile)
    return Declaration(model, lay, fmi_version, files, compile, description(lay, fmi_version, "@GUID@", compile))
