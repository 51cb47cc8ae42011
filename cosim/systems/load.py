"""Read a system file, whatever its form."""

from __future__ import annotations

from pathlib import Path

from ..errors import SystemDescriptionError
from .spec import System
from .ssp import read_ssp
from .toml_file import read_toml


def load_system(path: str | Path) -> System:
    """Read a system file: SSP archive (.ssp), SSD folder or file, or TOML."""
    path = Path(path)
    if not path.exists():
        raise SystemDescriptionError(f"{path}: no such system file")
    if path.suffix == ".toml":
        return read_toml(path)
    return read_ssp(path)
