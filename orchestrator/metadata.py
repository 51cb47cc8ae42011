"""What a result needs to be reproduced: system hash, FMU GUIDs, parameters, seeds, versions, command.

Written as JSON beside every result file (``<result>.meta.json``) together with the system
itself as TOML, so ``cosim run <result>.system.toml`` reruns it."""

from __future__ import annotations

import hashlib
import json
import platform
import subprocess
import sys
import time
from pathlib import Path

from cosim.systems.toml_file import to_dict, write_toml

# the distributions whose versions a result records, each by the module it provides
PACKAGES = {"cosim-ride": "cosim", "fmpy": "fmpy", "numpy": "numpy", "scipy": "scipy", "pandas": "pandas",
            "pyarrow": "pyarrow", "sympy": "sympy", "dask": "dask", "distributed": "distributed",
            "matplotlib": "matplotlib"}


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    path = Path(path)
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for f in files:  # an SSD folder hashes all its files in name order
        h.update(f.read_bytes())
    return h.hexdigest()


def system_hash(system) -> str:
    """The system file's sha256 when it came from a file (and was not changed), else of its canonical form."""
    return hashlib.sha256(json.dumps(to_dict(system), sort_keys=True, default=str).encode()).hexdigest()


def versions() -> dict:
    """Python's version, cosim's and that of each library of PACKAGES the results were made with
    (those this process has imported: their ``__version__`` is the code that ran; looking up the
    installed distributions cost a one-step run 0.04 s), and the git commit of the checkout with
    whether it has uncommitted changes."""
    out = {"python": platform.python_version()}
    for name, module in PACKAGES.items():
        version = getattr(sys.modules.get(module), "__version__", None)
        if version:
            out[name] = version
    try:  # one git process gives both the commit and the changed files
        status = subprocess.run(["git", "-C", str(Path(__file__).resolve().parent.parent), "status",
                                 "--porcelain=v2", "--branch", "--untracked-files=no"], capture_output=True,
                                text=True, timeout=5, check=False).stdout.splitlines()
        head = next((line.split()[2] for line in status if line.startswith("# branch.oid ")), None)
        out["git"] = head if head != "(initial)" else None
        if out["git"]:  # uncommitted changes mean the commit alone does not reproduce the result
            out["git_dirty"] = any(not line.startswith("#") for line in status)
    except (OSError, subprocess.SubprocessError):
        pass
    return out


def unit_of(variable) -> str:
    """A variable's unit: its declared unit, else a trailing "[unit]" in its description
    (how declarations give units that are not SI unit strings, e.g. VDV's m/s2.s^0.25)."""
    unit = getattr(variable, "unit", None) or getattr(getattr(variable, "declaredType", None), "unit", None)
    if unit:
        return unit
    text = (getattr(variable, "description", None) or "").rstrip()
    if text.endswith("]") and "[" in text:
        return text[text.rindex("[") + 1:-1]
    return ""


def units(resolved) -> dict:
    """'component.variable' -> unit of every variable of the system's FMUs (from their modelDescription)."""
    return {f"{name}.{v.name}": unit_of(v) for name, md in resolved.descriptions.items() for v in md.modelVariables}


def seeds(system) -> dict:
    return {f"{c}.{k}": v for c, spec in system.components.items() for k, v in spec.parameters.items() if "seed" in k}


def describe(system, resolved=None, *, source=None, overrides=None, options=None, elapsed=None) -> dict:
    meta = {
        "system": system.name,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "command": sys.argv[:],
        "system_sha256": system_hash(system),
        "overrides": dict(overrides or {}),
        "experiment": to_dict(system)["experiment"],
        "parameters": {f"{c}.{k}": v for c, spec in system.components.items() for k, v in spec.parameters.items()},
        "models": {c: spec.model or spec.fmu for c, spec in system.components.items()},
        "seeds": seeds(system),
        "versions": versions(),
    }
    if source is not None:
        meta["system_file"] = str(source)
        meta["system_file_sha256"] = sha256_of(source)
    if resolved is not None:
        meta["fmu_guids"] = {name: md.guid for name, md in resolved.descriptions.items()}
        meta["units"] = units(resolved)
    if options:
        meta["options"] = dict(options)
    if elapsed is not None:
        meta["elapsed_s"] = round(elapsed, 3)
    return meta


def write(result_path: Path, meta: dict, system=None) -> Path:
    result_path = Path(result_path)
    path = result_path.with_name(result_path.stem + ".meta.json")
    path.write_text(json.dumps(meta, indent=2, default=str))
    if system is not None:
        write_toml(system, result_path.with_name(result_path.stem + ".system.toml"))
    return path


def read(result_path: Path) -> dict:
    result_path = Path(result_path)
    path = result_path.with_name(result_path.stem + ".meta.json")
    return json.loads(path.read_text()) if path.is_file() else {}
