"""Declaration -> C -> shared library -> .fmu (FMI 2.0 or 3.0, Co-Simulation and Model Exchange).

This module only runs the steps; each is its own module: what an FMU is built from and its key
(fmu_build.py), the compiler (compiler.py), the archive and its build record (fmu_archive.py),
the documentation page (fmu_docs.py), where FMUs are kept and the records that find one by its
sources (fmu_cache.py, source_key.py).  An export whose key is already in the cache is not built
again; an export into a folder copies it from the shared cache."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ..version import __version__
from . import fmu_cache
from .compiler import compile_library
from .fmu_archive import write_fmu
from .fmu_build import FMI_VERSIONS, LIBRARIES, check_fmi_version, declare, description, fmu_key, guid_of, toolchain

if TYPE_CHECKING:
    from .model import Model

__all__ = ["FMI_VERSIONS", "ExportResult", "export", "export_cached"]


@dataclass(frozen=True)
class ExportResult:
    path: Path
    guid: str
    rebuilt: bool  # False when the cached FMU was up to date


def export(model: Model, out_dir: str | os.PathLike | None = None, *, force: bool = False,
           fmi_version: int = 2, sanitize: bool | None = None) -> ExportResult:
    """Export ``model`` as an FMI ``fmi_version`` (2 or 3) FMU with Co-Simulation and Model
    Exchange: into the shared cache by its key, or into the folder ``out_dir`` by its name
    (fmu_cache.py); skip the build if that FMU is there (into a folder: or in the shared cache, copied).

    ``sanitize`` (default: ``COSIM_SANITIZE``) compiles with AddressSanitizer and
    UndefinedBehaviorSanitizer; such an FMU loads only into a process that preloads libasan."""
    check_fmi_version(model.name, fmi_version)
    return _export(model, out_dir, force, fmi_version, toolchain(fmi_version, sanitize))[0]


def _export(model: Model, out_dir, force: bool, fmi_version: int, tools) -> tuple[ExportResult, str]:
    """The export, and the declaration digest of ``model`` (for a source record)."""
    decl = declare(model, fmi_version, tools)
    key = fmu_key(tools.digest, decl.digest)
    guid = guid_of(key)
    if not force and ((found := fmu_cache.find(model.name, key, out_dir, fmi_version)) is not None or
                      (found := fmu_cache.from_shared(model.name, key, out_dir, fmi_version)) is not None):
        return ExportResult(found, guid, rebuilt=False), decl.digest
    files = {**tools.files, **decl.files, "model.c": decl.files["model.c"].replace("@GUID@", guid)}
    lay = decl.layout
    record = {
        "fmu_sha256": key,
        "fmi_version": f"{fmi_version}.0",
        "generator": f"cosim {__version__}",
        "rk4_substep_nominal_s": lay.solver_max_step.start,
        "spectral_radius_nominal_1_per_s": lay.spectral_radius_nominal,
        "event_indicators": [str(z) for z in lay.event_indicators],
        "at_rest_parameters": model.at_rest,
        "nonsmooth": model.nonsmooth_json(),
        "compiler_flags": list(tools.flags),
        "compiler": tools.compiler.identity.splitlines()[0] if tools.compiler.identity else tools.compiler.command,
    }
    extra = {"documentation/index.html": _documentation(lay, fmi_version)}
    if fmi_version == 3 and (term := _terminals(lay)) is not None:
        extra["terminalsAndIcons/terminalsAndIcons.xml"] = term
    target = fmu_cache.target(model.name, key, out_dir, fmi_version)
    with tempfile.TemporaryDirectory(prefix=f"cosim-{model.name}-") as tmp:
        binary = compile_library(files, decl.compile, tools.flags, tmp, model.name, libraries=LIBRARIES,
                                 compiler=tools.compiler, what=model.name)
        write_fmu(target, description=description(lay, fmi_version, guid, decl.compile), identifier=model.name,
                  fmi_version=fmi_version, binary=binary, sources=files, record=record, extra=extra)
    return ExportResult(target, guid, rebuilt=True), decl.digest


def _documentation(lay, fmi_version: int) -> str:
    from .fmu_docs import documentation

    return documentation(lay, fmi_version)


def _terminals(lay) -> str | None:
    from .model_description3 import terminals

    return terminals(lay)


def export_cached(source: str, load: Callable[[], Model], out_dir: str | os.PathLike | None = None, *,
                  force: bool = False, fmi_version: int = 2, sanitize: bool | None = None) -> ExportResult:
    """The FMU of the model ``load()`` returns, whose declaring sources have the key ``source``
    (source_key.py).

    When those sources were declared before, their declaration digest is on record and the FMU's
    key follows from it and today's toolchain: an FMU of that key is returned without calling
    ``load``.  Otherwise the model is declared and exported as ``export`` does, and recorded."""
    if fmi_version not in FMI_VERSIONS:
        return export(load(), out_dir, fmi_version=fmi_version)  # its error names the model
    tools = toolchain(fmi_version, sanitize)
    known = None if force else fmu_cache.recorded_declaration(source, out_dir, fmi_version, tools.sanitized)
    if known is not None:
        name, declaration = known
        key = fmu_key(tools.digest, declaration)
        if (found := fmu_cache.find(name, key, out_dir, fmi_version)) is not None:
            return ExportResult(found, guid_of(key), rebuilt=False)
    if not force and out_dir is not None and \
            (shared := fmu_cache.recorded_declaration(source, None, fmi_version, tools.sanitized)) is not None:
        name, declaration = shared  # a folder's export of sources the shared cache has declared: copied from it
        key = fmu_key(tools.digest, declaration)
        if (found := fmu_cache.from_shared(name, key, out_dir, fmi_version)) is not None:
            fmu_cache.record_declaration(source, out_dir, fmi_version, tools.sanitized, name, declaration)
            return ExportResult(found, guid_of(key), rebuilt=False)
    model = load()
    result, declaration = _export(model, out_dir, force, fmi_version, tools)
    fmu_cache.record_declaration(source, out_dir, fmi_version, tools.sanitized, model.name, declaration)
    return result
