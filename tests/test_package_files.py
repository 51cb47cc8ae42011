"""The installed package carries every file its code reads at run time: the C sources and headers the
exporter, the compiled loop and the fault guard build from.  The suite runs from the checkout, where
they are always there; a user's `pip install .` gets only what the wheel holds (a missing
fault_guard.c once ended the README's first command in a FileNotFoundError)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("cosim", "fmus", "road_fmu", "orchestrator")


def _package_sources() -> set[str]:
    """Every non-Python file of the packages in the source tree (build output and caches left out)."""
    found = set()
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*"):
            if path.is_file() and path.suffix in (".c", ".h", ".json", ".toml", ".csv", ".xml", ".xsd") \
                    and "__pycache__" not in path.parts:
                found.add(path.relative_to(ROOT).as_posix())
    return found


def test_the_wheel_holds_every_c_source_and_header_of_the_packages(tmp_path):
    # built from a copy: setuptools writes build/ and *.egg-info beside the sources
    tree = tmp_path / "tree"
    tree.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, tree / name)
    for package in PACKAGES:
        shutil.copytree(ROOT / package, tree / package, ignore=shutil.ignore_patterns("__pycache__"))
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w",
                    str(tmp_path), str(tree)], check=True, capture_output=True, timeout=600)
    (wheel,) = tmp_path.glob("*.whl")
    with zipfile.ZipFile(wheel) as zf:
        held = set(zf.namelist())
    sources = _package_sources()
    assert {"cosim/simulation/fault_guard.c", "cosim/simulation/fastloop/master_loop.c"} <= sources
    assert sorted(sources - held) == []
