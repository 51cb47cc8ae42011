"""A key of everything a model declaration is built from, computed without importing it.

Declaring a model (building its sympy expressions) can take seconds; reading its source files
takes milliseconds.  The key hashes the declaring module, every module of the same package it
imports (found by reading ``import`` statements, also inside functions, never by running them),
the C and header files beside them, the framework's Python that declares and generates (the
modules the exporter and Model import, found the same way), and the versions of the libraries
that generate the code.  Files enter by their place relative to their package or model folder,
never by an absolute path, so two checkouts of the same files give the same key.

What a declaration produces is the same for the same key: fmu_cache.py records its digest
under it.  The C runtime, flags and compiler are not in this key; they are the toolchain part of
the FMU's key (fmu_build.py), computed at each use.  An import made by computing a module name at
run time is not seen; such a declaration should be exported with ``force``."""

from __future__ import annotations

import ast
import hashlib
import importlib.util
import os
import pickle
import sys
import tempfile
from functools import lru_cache
from importlib.machinery import PathFinder
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from ..settings import Settings
from ..version import __version__

# the framework modules whose import closure declares a model and generates its sources
FRAMEWORK_ENTRIES = ("cosim.modeling.exporter", "cosim.modeling.model")
GENERATORS = ("sympy", "numpy", "fmpy")  # sympy prints the C, numpy may compute values, fmpy ships the headers
EXTENSIONS = (".c", ".h")


@lru_cache(maxsize=None)
def _find(name: str) -> Path | None:
    """The file of module ``name`` (a package's __init__.py), without importing any package."""
    top, *rest = name.split(".")
    try:
        spec = importlib.util.find_spec(top)  # a top-level name imports nothing
    except (ImportError, ValueError):
        return None
    for k in range(len(rest)):
        if spec is None or not spec.submodule_search_locations:
            return None
        spec = PathFinder.find_spec(".".join([top, *rest[: k + 1]]), list(spec.submodule_search_locations))
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        return None
    return Path(spec.origin)


def _imports(path: Path, module: str) -> set[str]:
    """Absolute names of the modules ``path`` (module ``module``) may import, and their parents."""
    return _parsed_imports(path, module, path.stat().st_mtime_ns)


class _ParsedStore:
    """What each module imports, by the sha256 of its name and content, kept across processes in
    ``<cache>/source_imports.pickle``: parsing the framework's modules (some 50) took 0.15 s CPU of
    every process that checks an FMU is up to date.  A damaged or unreadable file is parsed anew,
    an unwritable cache only parses."""

    FORMAT = 1
    KEEP = 4000  # entries; past that only what this process used is kept (old versions of edited files)

    def __init__(self):
        self.path = Settings.from_environment().cache_dir / "source_imports.pickle"
        try:
            with open(self.path, "rb") as f:
                stored = pickle.load(f)
            self.names = stored["names"] if stored.get("format") == self.FORMAT else {}
        except Exception:  # absent, damaged or of another format: parse
            self.names = {}
        self.used, self.new = set(), False

    def key(self, module: str, data: bytes) -> str:
        return hashlib.sha256(f"{self.FORMAT} {sys.version_info[:2]} {module}\n".encode() + data).hexdigest()

    def save(self) -> None:
        if not self.new:
            return
        names = self.names if len(self.names) <= self.KEEP else {k: self.names[k] for k in self.used}
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile(dir=self.path.parent, prefix=".source_imports.", delete=False) as f:
                pickle.dump({"format": self.FORMAT, "names": names}, f, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(f.name, self.path)  # whole or not at all, whoever writes last
            self.new = False
        except OSError:
            pass


@lru_cache(maxsize=1)
def _store() -> _ParsedStore:
    return _ParsedStore()


@lru_cache(maxsize=None)  # the models of a package share most of their modules
def _parsed_imports(path: Path, module: str, mtime_ns: int) -> frozenset[str]:
    data = path.read_bytes()
    store = _store()
    key = store.key(module, data)
    store.used.add(key)
    names = store.names.get(key)
    if names is None:
        names = store.names[key] = _parse_imports(data, path, module)
        store.new = True
    return names


def _parse_imports(data: bytes, path: Path, module: str) -> frozenset[str]:
    tree = ast.parse(data, str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            else:
                base = node.module or ""
            names.add(base)
            names.update(f"{base}.{alias.name}" for alias in node.names)  # a name may be a submodule
    out = set()
    for name in names:
        parts = name.split(".")
        out.update(".".join(parts[: k + 1]) for k in range(len(parts)))  # a package's __init__ runs first
    return frozenset(out)


def package_root(module: str) -> Path:
    """The folder that holds ``module``'s top-level package (the paths of a key are relative to it)."""
    path = _find(module.split(".")[0])
    if path is None:
        raise ImportError(f"no module named '{module}'")
    return path.parent.parent if path.name == "__init__.py" else path.parent


def module_closure(module: str) -> list[Path]:
    """The source files of ``module`` and of every module of its top-level package it imports."""
    top = module.split(".")[0]
    seen, files, todo = set(), {}, [module]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        path = _find(name)
        if path is None:
            continue
        files[name] = path
        todo += [n for n in _imports(path, name) if n.split(".")[0] == top and n not in seen]
    _store().save()
    return sorted(set(files.values()))


def file_closure(path: Path) -> list[Path]:
    """A user's model file and the files beside it it imports by name (``import helpers``)."""
    path = path.resolve()
    files, todo = set(), [path]
    while todo:
        p = todo.pop()
        if p in files:
            continue
        files.add(p)
        for name in _imports(p, p.stem):
            candidate = p.parent / (name.replace(".", "/") + ".py")
            if candidate.is_file():
                todo.append(candidate)
    _store().save()
    return sorted(files)


@lru_cache(maxsize=1)
def _framework_digest() -> str:
    digest = hashlib.sha256(f"cosim {__version__}\n".encode())
    for lib in GENERATORS:
        try:
            digest.update(f"{lib} {version(lib)}\n".encode())
        except PackageNotFoundError:
            digest.update(f"{lib} none\n".encode())
    files = sorted({p for entry in FRAMEWORK_ENTRIES for p in module_closure(entry)})
    _hash_files(digest, files, package_root(FRAMEWORK_ENTRIES[0]))
    return digest.hexdigest()


def _hash_files(digest, files, root: Path) -> None:
    """Each file by its place relative to ``root`` and its content, with the C and header files
    beside it (an extension source a model compiles in)."""
    extra = set()
    for p in files:
        extra.update(q for q in p.parent.iterdir() if q.suffix in EXTENSIONS)
    for p in sorted(set(files) | extra):
        digest.update(os.path.relpath(p, root).encode() + b"\0" + p.read_bytes() + b"\0")


def key(files: list[Path], what: str, root: Path) -> str:
    """The key of a declaration ``what`` (its module:attribute) made from ``files`` (below ``root``)."""
    digest = hashlib.sha256(f"{_framework_digest()}\n{what}\n".encode())
    _hash_files(digest, files, root)
    return digest.hexdigest()


def of_entry(value: str) -> str:
    """The key of an entry point ``module:attribute``."""
    module = value.partition(":")[0].strip()
    return key(module_closure(module), value, package_root(module))


def of_file(path: Path, attribute: str) -> str:
    """The key of ``attribute`` in a user's model file (its folder is the root of the key's paths)."""
    path = path.resolve()
    return key(file_closure(path), f"{path.name}:{attribute}", path.parent)
