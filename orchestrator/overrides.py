"""Parameter overrides as a user types them: ``-p car.d_bw=1200``, ``-p road.profile=brick``,
``-p lqr.K=[1.5, 0.2, 3]`` (an array parameter: all its elements, as a TOML array).

``comp.model=SplitCarrier`` swaps a component for another built-in model behind the same
connectors; the system check then names any parameter the new model does not have."""

from __future__ import annotations

import copy

from cosim.errors import CosimError


class OverrideError(CosimError):
    """An override is malformed or names a component the system does not have."""


def parse_value(text: str):
    """TOML-like literals: true/false, integers, floats, [arrays of them], else the text itself (a String parameter)."""
    if text.strip().startswith("["):
        import tomllib

        try:
            return tomllib.loads(f"value = {text.strip()}")["value"]
        except tomllib.TOMLDecodeError as exc:
            raise OverrideError(f"'{text}' is not an array of values like [1.0, 2.5, 3]: {exc}") from None
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text.strip().strip('"').strip("'")


def parse(items) -> dict:
    """["comp.var=value", ...] -> {"comp.var": value}."""
    out = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or "." not in key or not value.strip():
            raise OverrideError(f"override '{item}' must be 'component.variable=value'")
        out[key] = parse_value(value)
    return out


def apply(system, overrides: dict):
    """A copy of ``system`` with the overrides set; swaps (``comp.model``) first, so a point can
    swap a corner and set the new corner's parameters together."""
    system = copy.deepcopy(system)
    items = sorted(overrides.items(), key=lambda kv: not kv[0].endswith(".model"))
    for key, value in items:
        comp, _, var = key.partition(".")
        if comp not in system.components:
            raise OverrideError(f"{system.where()}: override '{key}': no component named '{comp}' "
                                f"(components: {', '.join(system.components)})")
        spec = system.components[comp]
        if var == "model":
            if spec.model != value:
                spec.model, spec.fmu = str(value), None
                spec.parameters = kept_parameters(spec.parameters, _variables(str(value), system.base_dir))
        else:
            spec.parameters[var] = value
    return system


def kept_parameters(parameters: dict, names: set[str] | None) -> dict:
    """The parameters of a component that the model swapped in also has, by its FMU's variable names
    (an array parameter ``k`` by its elements ``k[1]``, ...); all of them when the names are unknown.
    The client (here) and a sweep's workers (sweep_worker.py) keep the same ones."""
    return {k: v for k, v in parameters.items()
            if names is None or k in names or any(n.startswith(k + "[") for n in names)}


def _variables(model: str, base_dir) -> set[str] | None:
    """The variables of a model swapped in, so its component keeps the parameters the new model also
    has (m_b, m_w, ...): from its FMU's model description (exported once, then found by its source
    record; declaring the model for its names took SplitCarrier 1.1 s per swap). None: an unknown
    model, which the system check reports with its name."""
    from cosim.modeling import registry
    from cosim.systems.descriptions import read

    try:
        return {v.name for v in read(registry.export_model(model, base_dir).path).modelVariables}
    except Exception:
        return None
