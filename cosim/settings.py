"""The environment variables the toolkit reads, read here and nowhere else.

    CC              the C compiler that builds FMUs and the compiled master loop (default ``cc``)
    COSIM_CACHE     where compiled libraries, unpacked FMUs, parsed model descriptions, the
                    imports of model sources and the compiled loop's programs are kept
                    (default ``~/.cache/cosim``)
    COSIM_FMU_DIR   where exported FMUs are kept (default ``~/.cache/cosim/fmus``)
    COSIM_SANITIZE  ``1``: every export is an AddressSanitizer build (default off)
    COSIM_SSP_MAX_BYTES  the most bytes an SSP archive may unpack to (default: cosim.systems.ssp's)

A ``Settings`` is a value: code that needs one is given it (a simulation Workspace holds one);
``Settings.from_environment()`` is what the defaults are made of."""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path


@dataclass(frozen=True)
class Settings:
    cc: str
    cache_dir: Path
    fmu_dir: Path
    sanitize: bool
    ssp_max_bytes: int | None = None

    @classmethod
    def from_environment(cls, environ: Mapping[str, str] | None = None) -> "Settings":
        env = os.environ if environ is None else environ
        cache = Path.home() / ".cache" / "cosim"
        return cls(cc=env.get("CC") or "cc",
                   cache_dir=Path(env["COSIM_CACHE"]) if env.get("COSIM_CACHE") else cache,
                   fmu_dir=Path(env["COSIM_FMU_DIR"]) if env.get("COSIM_FMU_DIR") else cache / "fmus",
                   sanitize=env.get("COSIM_SANITIZE", "") not in ("", "0"),
                   ssp_max_bytes=int(env["COSIM_SSP_MAX_BYTES"]) if env.get("COSIM_SSP_MAX_BYTES") else None)

    def but(self, **changes) -> "Settings":
        """These settings with some changed (a sweep worker's own cache folder, say)."""
        return replace(self, **changes)
