"""Declaration -> C -> shared library -> .fmu (FMI 2.0 or 3.0, Co-Simulation and Model Exchange).

An export is cached: the FMU records the hash of everything it was built from,
and an unchanged declaration is not rebuilt.  ``export_cached`` goes further for a
model named by its source (a registered model or a user's file): a record beside the
FMU ties the key of the declaring sources (source_key.py) to the FMU, so an FMU whose
sources did not change is found without importing, let alone declaring, the model."""

from __future__ import annotations

import hashlib
import html
import json
import os
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import fmpy

from ..errors import ExportError
from ..version import __version__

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


@dataclass(frozen=True)
class ExportResult:
    path: Path
    guid: str
    rebuilt: bool  # False when the cached FMU was up to date


def default_fmu_dir() -> Path:
    return Path(os.environ.get("COSIM_FMU_DIR", Path.home() / ".cache" / "cosim" / "fmus"))


def _fmi_header_dir() -> Path:
    return Path(fmpy.__file__).parent / "c-code"


def _compiler() -> str:
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        raise ExportError(f"no C compiler '{cc}' on PATH: install gcc (apt-get install gcc) or set CC")
    return cc


def _sources(model: Model, lay: Layout, fmi_version: int) -> dict[str, str]:
    from .codegen import model_source, vr_header

    files = {"model.c": model_source(lay), "model_vr.h": vr_header(lay)}
    for name in (ADAPTERS[fmi_version], *CORE_FILES):
        files[name] = (RUNTIME_DIR / name).read_text()
    for name in FMI_HEADERS[fmi_version]:
        files[name] = (_fmi_header_dir() / name).read_text()
    for src in model.c_sources:
        if not src.is_file():
            raise ExportError(f"{model.name}: extension source '{src}' does not exist")
        if src.name in files:
            raise ExportError(f"{model.name}: extension source '{src.name}' clashes with a generated file")
        files[src.name] = src.read_text()
    return files


FMI3_NOTE = (
    "<h2>FMI 3.0</h2><p>Value references: the reals above keep theirs; integers, booleans and strings "
    "follow them in that order, then <code>time</code>, one <code>event.indicator_N</code> per switch and "
    "one input <code>der(u)</code> per continuous input <code>u</code>: Co-Simulation extrapolates "
    "<code>u</code> linearly over a step with it (FMI 3.0 has no call for input derivatives). "
    "The connectors are terminals in <code>terminalsAndIcons/terminalsAndIcons.xml</code>; "
    "<code>sources/buildDescription.xml</code> lists what to compile.</p>"
)


def _documentation(lay: Layout, fmi_version: int = 2) -> str:
    rows = "\n".join(
        f"<tr><td>{html.escape(s.name)}</td><td>{s.causality}</td><td>{s.type}</td>"
        f"<td>{html.escape(s.unit)}</td><td>{'' if s.start is None else html.escape(str(s.start))}</td>"
        f"<td>{'' if s.min is None else s.min}</td><td>{'' if s.max is None else s.max}</td>"
        f"<td>{html.escape(s.description)}</td></tr>"
        for s in lay.slots
    )
    eqs = "\n".join(
        f"<li><code>{html.escape(s.name)} = {html.escape(str(s.expr))}</code></li>"
        for s in lay.derivatives + lay.computed + lay.discrete + lay.calculated
    )
    return (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{lay.model.name}</title></head><body>"
        f"<h1>{html.escape(lay.model.name)}</h1><p>{html.escape(lay.model.description)}</p>"
        "<table border='1'><tr><th>name</th><th>causality</th><th>type</th><th>unit</th><th>start</th>"
        f"<th>min</th><th>max</th><th>description</th></tr>{rows}</table><h2>Equations</h2><ul>{eqs}</ul>"
        f"{FMI3_NOTE if fmi_version == 3 else ''}</body></html>\n"
    )


def sanitize_requested() -> bool:
    """``COSIM_SANITIZE=1`` makes every export a sanitizer build."""
    return os.environ.get("COSIM_SANITIZE", "") not in ("", "0")


def _description(lay: Layout, fmi_version: int, guid: str, source_names: list[str]) -> str:
    from .model_description import model_description
    from .model_description3 import model_description3

    if fmi_version == 3:
        return model_description3(lay, guid)
    return model_description(lay, guid, source_names)


def _terminals(lay: Layout) -> str | None:
    from .model_description3 import terminals

    return terminals(lay)


def fmu_path(model_name: str, out_dir: str | os.PathLike, fmi_version: int = 2) -> Path:
    """Where ``export`` writes: FMI 2.0 as ``out_dir/<name>.fmu``, FMI 3.0 as
    ``out_dir/fmi3/<name>.fmu`` (the file keeps the model's name; both versions can sit side by side)."""
    out = Path(out_dir)
    return (out / f"{model_name}.fmu") if fmi_version == 2 else (out / f"fmi{fmi_version}" / f"{model_name}.fmu")


def export(model: Model, out_dir: str | os.PathLike | None = None, *, force: bool = False,
           fmi_version: int = 2, sanitize: bool | None = None) -> ExportResult:
    """Export ``model`` as an FMI ``fmi_version`` (2 or 3) FMU with Co-Simulation and Model
    Exchange (see ``fmu_path`` for where); skip the build if it is up to date.

    ``sanitize`` (default: ``COSIM_SANITIZE``) compiles with AddressSanitizer and
    UndefinedBehaviorSanitizer; such an FMU loads only into a process that preloads libasan."""
    from .layout import build

    if fmi_version not in FMI_VERSIONS:
        allowed = ", ".join(map(str, FMI_VERSIONS))
        raise ExportError(f"{model.name}: FMI version {fmi_version!r} is not one of {allowed}")
    lay = build(model)
    files = _sources(model, lay, fmi_version)
    cc = _compiler()
    source_names = ["model.c", "cosim_runtime.c", ADAPTERS[fmi_version]] + [s.name for s in model.c_sources]
    if fmi_version == 3:
        from .model_description3 import build_description, dependency_source

        files["model_fmi3.c"] = dependency_source(lay)  # for fmi3GetVariableDependencies
        source_names.insert(1, "model_fmi3.c")
        files["buildDescription.xml"] = build_description(model.name, source_names)

    cflags = SANITIZE_CFLAGS if (sanitize_requested() if sanitize is None else sanitize) else CFLAGS

    digest = hashlib.sha256()
    digest.update(f"cosim {__version__}\n{' '.join(cflags)}\n".encode())
    digest.update(_description(lay, fmi_version, "@GUID@", source_names).encode())
    for name in sorted(files):
        digest.update(name.encode() + b"\0" + files[name].encode() + b"\0")
    if model.at_rest:
        digest.update(json.dumps(model.at_rest, sort_keys=True).encode())
    key = digest.hexdigest()
    guid = "{" + str(uuid.UUID(key[:32])) + "}"
    files["model.c"] = files["model.c"].replace("@GUID@", guid)
    xml = _description(lay, fmi_version, guid, source_names)

    target = fmu_path(model.name, out_dir if out_dir is not None else default_fmu_dir(), fmi_version)
    out = target.parent
    out.mkdir(parents=True, exist_ok=True)
    if not force and _cached_key(target) == key:
        return ExportResult(target, guid, rebuilt=False)

    with tempfile.TemporaryDirectory(prefix=f"cosim-{model.name}-") as tmp:
        tmp = Path(tmp)
        src = tmp / "sources"
        src.mkdir()
        for name, text in files.items():
            (src / name).write_text(text)
        binary = tmp / f"{model.name}.so"
        cmd = [cc, *cflags, f"-I{src}", *(str(src / n) for n in source_names), "-o", str(binary), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise ExportError(f"{model.name}: the C compiler failed:\n{proc.stderr.strip()}\ncommand: {' '.join(cmd)}")
        meta = {
            "declaration_sha256": key,
            "fmi_version": f"{fmi_version}.0",
            "generator": f"cosim {__version__}",
            "rk4_substep_nominal_s": lay.solver_max_step.start,
            "spectral_radius_nominal_1_per_s": lay.spectral_radius_nominal,
            "event_indicators": [str(z) for z in lay.event_indicators],
            "at_rest_parameters": model.at_rest,
            "compiler_flags": list(cflags),
        }
        partial = out / f".{model.name}.fmu.{os.getpid()}.part"
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("modelDescription.xml", xml)
            # FMI 3.0 names platforms as tuples (x86_64-linux), FMI 2.0 as linux64
            platform = fmpy.platform_tuple if fmi_version == 3 else fmpy.platform
            zf.write(binary, f"binaries/{platform}/{model.name}.so")
            for name in sorted(files):
                zf.write(src / name, f"sources/{name}")
            zf.writestr("resources/cosim.json", json.dumps(meta, indent=2) + "\n")
            zf.writestr("documentation/index.html", _documentation(lay, fmi_version))
            if fmi_version == 3 and (term := _terminals(lay)) is not None:
                zf.writestr("terminalsAndIcons/terminalsAndIcons.xml", term)
        os.replace(partial, target)  # atomic: parallel exports never see half an FMU
    return ExportResult(target, guid, rebuilt=True)


SOURCE_RECORDS = ".by-source"  # beside the FMUs: one small JSON per source key


def export_cached(source: str, load: Callable[[], Model], out_dir: str | os.PathLike | None = None, *,
                  force: bool = False, fmi_version: int = 2, sanitize: bool | None = None) -> ExportResult:
    """The FMU of the model ``load()`` returns, whose declaring sources have the key ``source``.

    When an FMU was exported from the same sources and is still the one recorded, ``load`` is
    not called; otherwise the model is declared and exported as ``export`` does."""
    out = Path(out_dir) if out_dir is not None else default_fmu_dir()
    suffix = "" if fmi_version == 2 else f".fmi{fmi_version}"  # FMI 2.0 records keep their names
    if sanitize_requested() if sanitize is None else sanitize:
        suffix += ".sanitized"  # the same sources build another binary
    record = out / SOURCE_RECORDS / f"{source[:40]}{suffix}.json"
    if not force:
        try:
            known = json.loads(record.read_text())
            target = out / known["fmu"]
            if known["source"] == source and _cached_key(target) == known["declaration_sha256"]:
                return ExportResult(target, known["guid"], rebuilt=False)
        except (OSError, KeyError, ValueError, TypeError):
            pass
    result = export(load(), out, force=force, fmi_version=fmi_version, sanitize=sanitize)
    record.parent.mkdir(parents=True, exist_ok=True)
    partial = record.with_suffix(f".{os.getpid()}.part")
    partial.write_text(json.dumps({"source": source, "fmu": str(result.path.relative_to(out)), "guid": result.guid,
                                   "declaration_sha256": _cached_key(result.path)}) + "\n")
    os.replace(partial, record)  # atomic, as the FMU itself
    return result


def at_rest_parameters(fmu: str | os.PathLike) -> dict:
    """The parameter values under which an FMU exported here is at rest ({} for any other FMU)."""
    try:
        with zipfile.ZipFile(fmu) as zf:
            return dict(json.loads(zf.read("resources/cosim.json")).get("at_rest_parameters", {}))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return {}


def _cached_key(target: Path) -> str | None:
    try:
        with zipfile.ZipFile(target) as zf:
            return json.loads(zf.read("resources/cosim.json"))["declaration_sha256"]
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None
