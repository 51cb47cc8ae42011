"""The FMUs of registered models, from the one export cache every test process shares.

``fmu(name)`` is ``cosim.modeling.registry.export_model`` into the shared cache (COSIM_FMU_DIR,
default ``~/.cache/cosim/fmus``), the cache the ``cosim`` subprocesses of the study tests use too.
So a model is exported once for the whole suite however many pytest-xdist workers and
subprocesses ask for it (a session fixture runs once per worker), and a later run finds it by its
sources without declaring it (modeling/source_key.py).  The FMU is the one a fresh export builds
today: the cache files it under the key of its declaration and of the runtime, flags and compiler
(modeling/fmu_build.py), so an edited model or runtime is exported anew."""

from __future__ import annotations

from pathlib import Path

from cosim.modeling.registry import export_model


def fmu(name: str, fmi_version: int = 2) -> Path:
    """The FMI ``fmi_version`` FMU of the registered model ``name``."""
    return export_model(name, fmi_version=fmi_version).path


def fmus_of(names, fmi_version: int = 2) -> dict[str, Path]:
    """name -> FMU of each registered model in ``names``."""
    return {name: fmu(name, fmi_version) for name in names}
