"""The short, human-written system file: the concepts of SSP in TOML.

    [system]
    name = "quarter-car"

    [experiment]
    stop_time = 10.0
    step_size = 0.001
    algorithm = "gauss-seidel"      # jacobi | jacobi-simultaneous | gauss-seidel | adaptive
    extrapolation = "output-derivatives"  # | "past-outputs" | "none"; default: output derivatives
                                    # when every connected FMU gives them, else past outputs

    [components.car]
    model = "QuarterCar"            # a built-in model, or: fmu = "path/to/Car.fmu"
    parameters = { c_bw = 25000.0, "stop.c" = 0.0 }

    [[connections]]
    from = "body.mount.z"
    to = "car.mount.z"
    # factor = 1.0, offset = 0.0    (to = factor * from + offset)
"""

from __future__ import annotations

from pathlib import Path

import tomli_w

from ..errors import SystemDescriptionError
from .spec import ComponentSpec, ConnectionSpec, Experiment, System

_EXPERIMENT_KEYS = {"start_time", "stop_time", "step_size", "algorithm", "extrapolation", "extrapolate", "tolerance",
                    "output_interval"}
_COMPONENT_KEYS = {"fmu", "model", "parameters", "step_multiple"}
_CONNECTION_KEYS = {"from", "to", "factor", "offset"}


def read_toml(path: Path) -> System:
    import tomllib  # the reader only: a run of an SSP writes TOML (its .system.toml) but reads none

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except UnicodeDecodeError as exc:
        raise SystemDescriptionError(f"{path}: not valid TOML: not UTF-8 text ({exc.reason} at byte {exc.start})") \
            from None
    except tomllib.TOMLDecodeError as exc:
        raise SystemDescriptionError(f"{path}: not valid TOML: {exc}") from None
    return from_dict(data, source=path)


def from_dict(data: dict, source: Path | None = None) -> System:
    where = str(source) if source else "system"

    def unknown(keys, allowed, what):
        extra = sorted(set(keys) - allowed)
        if extra:
            raise SystemDescriptionError(f"{where}: {what}: unknown key(s) {', '.join(extra)} "
                                         f"(allowed: {', '.join(sorted(allowed))})")

    def expect(value, kind, what):
        if not isinstance(value, kind) or isinstance(value, bool):  # a TOML boolean is never a number here
            names = {dict: "a table", list: "an array of tables", str: "a string", (int, float): "a number"}
            raise SystemDescriptionError(f"{where}: {what} must be {names.get(kind, kind)}, got {value!r}"[:300])
        return value

    unknown(data, {"system", "experiment", "components", "connections"}, "top level")
    name = expect(expect(data.get("system", {}), dict, "[system]").get("name", source.stem if source else "system"),
                  str, "system name")
    exp_data = expect(data.get("experiment", {}), dict, "[experiment]")
    unknown(exp_data, _EXPERIMENT_KEYS, "[experiment]")
    experiment = Experiment(**exp_data)
    components = {}
    for cname, cdata in expect(data.get("components", {}), dict, "components").items():
        if not isinstance(cdata, dict):
            raise SystemDescriptionError(f"{where}: component '{cname}' must be a table")
        unknown(cdata, _COMPONENT_KEYS, f"component '{cname}'")
        for key in ("fmu", "model"):
            if key in cdata:
                expect(cdata[key], str, f"component '{cname}' {key}")
        components[cname] = ComponentSpec(cname, cdata.get("fmu"), cdata.get("model"),
                                          dict(expect(cdata.get("parameters", {}), dict,
                                                      f"component '{cname}' parameters")),
                                          cdata.get("step_multiple", 1))
    connections = []
    for k, cdata in enumerate(expect(data.get("connections", []), list, "connections")):
        expect(cdata, dict, f"connection {k + 1}")
        unknown(cdata, _CONNECTION_KEYS, f"connection {k + 1}")
        for key in ("from", "to"):
            if key not in cdata:
                raise SystemDescriptionError(f"{where}: connection {k + 1} has no '{key}'")
            expect(cdata[key], str, f"connection {k + 1} '{key}'")
        connections.append(ConnectionSpec(cdata["from"], cdata["to"],
                                          float(expect(cdata.get("factor", 1.0), (int, float), f"connection {k + 1} factor")),
                                          float(expect(cdata.get("offset", 0.0), (int, float), f"connection {k + 1} offset"))))
    base = source.parent if source else Path.cwd()
    return System(name, components, connections, experiment, source, base)


def to_dict(system: System) -> dict:
    exp = system.experiment
    experiment = {k: getattr(exp, k) for k in sorted(_EXPERIMENT_KEYS) if getattr(exp, k) is not None}
    components = {}
    for name, c in system.components.items():
        entry = {"model": c.model} if c.model is not None else {"fmu": c.fmu}
        if c.parameters:
            entry["parameters"] = dict(c.parameters)
        if c.step_multiple != 1:
            entry["step_multiple"] = c.step_multiple
        components[name] = entry
    connections = []
    for c in system.connections:
        entry = {"from": c.start, "to": c.end}
        if c.factor != 1.0:
            entry["factor"] = c.factor
        if c.offset != 0.0:
            entry["offset"] = c.offset
        connections.append(entry)
    return {"system": {"name": system.name}, "experiment": experiment, "components": components,
            "connections": connections}


def write_toml(system: System, path: Path) -> Path:
    path = Path(path)
    path.write_text(tomli_w.dumps(to_dict(system)))
    return path
