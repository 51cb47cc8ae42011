"""Models by name: the ones installed packages register, and models in a user's Python file.

A package adds models through the entry-point group ``cosim.models`` (name = "module:attribute",
the attribute a declared Model); the framework itself knows no model.  A system file may also
name ``"path/to/file.py:attribute"``, relative to the system file."""

from __future__ import annotations

import hashlib
import importlib.util
import sys
from functools import lru_cache
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import DeclarationError
from . import source_key
from .exporter import ExportResult, export_cached

if TYPE_CHECKING:
    from .model import Model  # imports sympy: only a model being declared needs it

GROUP = "cosim.models"


@lru_cache(maxsize=1)
def _entries() -> dict[str, EntryPoint]:
    found = {}
    for ep in entry_points(group=GROUP):
        found.setdefault(ep.name, ep)  # the first installed distribution wins, as for console scripts
    return found


def refresh() -> None:
    """Forget the entry points read so far (after installing a package in the same process)."""
    _entries.cache_clear()


def names() -> list[str]:
    """The registered model names, in registration order."""
    return list(_entries())


def entry(name: str) -> EntryPoint:
    """The entry point of model ``name`` (its module and attribute), without importing it."""
    entries = _entries()
    if name not in entries:
        known = ", ".join(entries) or "none: is the package installed (pip install .)?"
        raise DeclarationError(f"no model named '{name}'; known models: {known}")
    return entries[name]


def get(name: str) -> Model:
    """The declared Model registered as ``name``."""
    from .model import Model

    ep = entry(name)
    try:
        model = ep.load()
    except Exception as exc:
        raise DeclarationError(f"model '{name}' ({ep.value}) cannot be loaded: {exc}") from exc
    if not isinstance(model, Model):
        raise DeclarationError(f"model '{name}': {ep.value} is a {type(model).__name__}, not a cosim Model")
    return model


def is_file_reference(spec: str) -> bool:
    """``"corner.py:model"`` or ``"corner.py"`` names a model in a user's file."""
    return spec.partition(":")[0].endswith(".py")


def from_file(spec: str, base_dir: Path | None = None) -> Model:
    """The Model named by ``"path/file.py:attribute"`` (attribute defaults to ``model``)."""
    from .model import Model

    path, attribute = _file_path(spec, base_dir)
    if not path.is_file():
        raise DeclarationError(f"model file '{path}' does not exist")
    # a module name from the file's path, so two user files of the same name do not collide
    module_name = "cosim_user_model_" + hashlib.sha256(str(path.resolve()).encode()).hexdigest()[:16]
    loaded = sys.modules.get(module_name)
    if loaded is None or getattr(loaded, "__cosim_mtime__", None) != path.stat().st_mtime_ns:
        spec_ = importlib.util.spec_from_file_location(module_name, path)
        loaded = importlib.util.module_from_spec(spec_)
        loaded.__cosim_mtime__ = path.stat().st_mtime_ns
        sys.modules[module_name] = loaded
        try:
            spec_.loader.exec_module(loaded)
        except Exception as exc:
            del sys.modules[module_name]
            raise DeclarationError(f"model file '{path}' failed to load: {type(exc).__name__}: {exc}") from exc
    model = getattr(loaded, attribute, None)
    if not isinstance(model, Model):
        what = "has no attribute" if model is None else f"has a {type(model).__name__} as"
        raise DeclarationError(f"model file '{path}' {what} '{attribute}' (a cosim Model is needed)")
    return model


def _file_path(spec: str, base_dir: Path | None) -> tuple[Path, str]:
    file, _, attribute = spec.partition(":")
    path = Path(file)
    if not path.is_absolute():
        path = (base_dir or Path.cwd()) / path
    return path, attribute or "model"


def export_model(spec: str, base_dir: Path | None = None, out_dir=None, *, force: bool = False,
                 fmi_version: int = 2) -> ExportResult:
    """The FMU of a registered name or a file reference, declared only if its sources changed."""
    if is_file_reference(spec):
        path, attribute = _file_path(spec, base_dir)
        if not path.is_file():
            raise DeclarationError(f"model file '{path}' does not exist")
        key = source_key.of_file(path, attribute)
    else:
        ep = entry(spec)
        key = source_key.of_entry(ep.value)
    return export_cached(key, lambda: resolve_model(spec, base_dir), out_dir, force=force, fmi_version=fmi_version)


def resolve_model(spec: str, base_dir: Path | None = None) -> Model:
    """A registered name or a file reference, as a system file writes it."""
    return from_file(spec, base_dir) if is_file_reference(spec) else get(spec)
