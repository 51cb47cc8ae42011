"""Component models, one small declaration per file.

They reach the framework through the ``cosim.models`` entry points in pyproject.toml, like
any installed package's models; ``get`` and ``names`` are the registry's, for convenience."""

from cosim.modeling.registry import get, names

__all__ = ["get", "names"]
