"""Reading a user's TOML input file (sweep, optimization) with errors that name the file."""

from __future__ import annotations

import tomllib
from pathlib import Path


def read_table(path: Path, error: type[Exception], what: str) -> dict:
    """The parsed TOML of ``path``; ``error`` names the file when it is missing or not TOML."""
    if not path.is_file():
        raise error(f"{path}: no such {what} file")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML: {exc}") from None
