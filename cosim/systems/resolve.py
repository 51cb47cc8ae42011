"""Resolve a built system (build.py): the wiring and the parameters checked against the FMUs, nothing written.

Messages name the file, the component and the connector."""

from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass
from pathlib import Path

from .. import units
from ..errors import CosimError
from ..modeling.fmu_archive import binary_name, platform_folder
from .descriptions import read as read_description
from .interface import interface_element
from .variables import INTEGER_RANGES, element_names, flat_index, group, parse_element, clock_refusal, shape
from .variables import fmi_type as exact_type
from .spec import ALGORITHMS, EXTRAPOLATIONS, ComponentSpec, ConnectionSpec, System

MAX_STEPS = 1e10  # a run of more base steps would not end in a working day


@dataclass
class Port:
    component: str
    name: str
    causality: str
    type: str
    unit: str | None
    vr: int
    fmi_type: str = ""  # the exact type it is got and set as (variables.fmi_type): Float32, UInt8, ...
    index: int | None = None  # an array element: its 0-based position in the array's values
    size: int = 1  # the variable's number of elements (1 for a scalar)

    @property
    def key(self) -> str:
        return f"{self.component}.{self.name}"


@dataclass
class ResolvedConnection:
    spec: ConnectionSpec
    start: Port
    end: Port
    factor: float  # including unit conversion
    offset: float


@dataclass
class ResolvedSystem:
    """A checked system: every component an FMU on disk with its model description."""

    system: System
    fmus: dict[str, Path]
    descriptions: dict
    connections: list[ResolvedConnection]

    def port(self, key: str) -> Port:
        return _port(self.system, self.descriptions, key, None)


# FMI 3.0 names its types by width; the engine's ports speak FMI 2.0's four type names, so that
# an FMI 3.0 output connects to an FMI 2.0 input of the same kind
FMI3_TYPES = {"Float64": "Real", "Float32": "Real", "Int8": "Integer", "UInt8": "Integer", "Int16": "Integer",
              "UInt16": "Integer", "Int32": "Integer", "UInt32": "Integer", "Int64": "Integer", "UInt64": "Integer"}


def value_type(variable) -> str:
    """'Real', 'Integer', 'Boolean', 'String' (or FMI 3.0's Binary, Clock) for a variable of FMI 2.0 or 3.0."""
    return FMI3_TYPES.get(variable.type, variable.type)


def check_experiment(system: System) -> None:
    """Check what needs no FMU: the system has components, its experiment's numbers are finite and
    in order, its algorithm and extrapolation are known.  run.py calls it before build() too, so a
    refused experiment exports nothing (an infinite stop time cost a fresh HOME 4-12 s of export)."""
    if not system.components:
        raise system.error("the system has no components")
    exp = system.experiment
    for key in ("start_time", "stop_time", "step_size", "tolerance", "output_interval"):
        value = getattr(exp, key)
        if key == "output_interval" and value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise system.error(f"experiment {key} must be a finite number, got {value!r}")
    if not isinstance(exp.algorithm, str) or not isinstance(exp.extrapolate, bool):
        raise system.error("experiment algorithm must be a name and extrapolate true or false")
    if exp.algorithm not in ALGORITHMS:
        raise system.error(f"unknown algorithm '{exp.algorithm}' (allowed: {', '.join(ALGORITHMS)})")
    if exp.extrapolation is not None and exp.extrapolation not in EXTRAPOLATIONS:
        raise system.error(f"unknown extrapolation {exp.extrapolation!r} (allowed: {', '.join(EXTRAPOLATIONS)})")
    if not exp.extrapolate and exp.extrapolation not in (None, EXTRAPOLATIONS[-1]):
        raise system.error(f"experiment extrapolate = false (no extrapolation) contradicts extrapolation = "
                           f"'{exp.extrapolation}'")
    if not exp.step_size > 0:
        raise system.error(f"experiment step_size must be positive, got {exp.step_size}")
    if not exp.stop_time > exp.start_time:
        raise system.error(f"experiment stop_time {exp.stop_time} must be after start_time {exp.start_time}")
    steps = (exp.stop_time - exp.start_time) / exp.step_size
    if steps > MAX_STEPS:
        raise system.error(f"experiment from {exp.start_time} s to {exp.stop_time} s in steps of {exp.step_size} s "
                           f"is {steps:.3g} steps (at most {MAX_STEPS:.0e})")


def resolve(system: System) -> ResolvedSystem:
    """Check a built system (build.py: every component an FMU file) against its FMUs; reads only."""
    check_experiment(system)
    paths, descriptions = {}, {}
    for name, comp in system.components.items():
        path = _component_fmu(system, comp)
        descriptions[name] = _check_fmu(system, comp, path)
        paths[name] = path
        _check_parameters(system, comp, descriptions[name])
        if not (isinstance(comp.step_multiple, int) and comp.step_multiple >= 1):
            raise system.error(f"component '{name}': step_multiple must be a whole number >= 1")
    resolved = []
    sources = {}
    for conn in system.connections:
        for start, end in _element_pairs(system, descriptions, conn):
            key_start, key_end = start.key, end.key
            if start.causality not in ("output", "calculatedParameter", "parameter", "local"):
                raise system.error(f"connection {key_start} -> {key_end}: '{key_start}' is a {start.causality}, "
                                   "a connection starts at an output")
            if end.causality not in ("input", "parameter"):
                raise system.error(f"connection {key_start} -> {key_end}: '{key_end}' is a {end.causality}, "
                                   "a connection ends at an input")
            if key_end in sources:
                raise system.error(f"input '{key_end}' has two sources: '{sources[key_end]}' and '{key_start}'")
            sources[key_end] = key_start
            # numeric types connect across widths (each value converted where it fits); others only alike
            if group(start.fmi_type) != group(end.fmi_type) or (group(start.fmi_type) != "numeric"
                                                                and start.type != end.type):
                raise system.error(f"connection {key_start} -> {key_end}: type mismatch, "
                                   f"{start.type if start.fmi_type == 'Float64' else start.fmi_type} to "
                                   f"{end.type if end.fmi_type == 'Float64' else end.fmi_type}")
            factor, offset = conn.factor, conn.offset
            if start.unit and end.unit and start.unit != end.unit:
                us, ue = units.parse(start.unit), units.parse(end.unit)
                if us.exponents != ue.exponents:
                    raise system.error(f"connection {key_start} -> {key_end}: unit mismatch, "
                                       f"{start.unit} cannot be converted to {end.unit}")
                conversion = us.factor / ue.factor  # through the SI base units
                factor, offset = factor * conversion, offset * conversion
            if (factor != 1.0 or offset != 0.0) and start.type != "Real":
                raise system.error(f"connection {key_start} -> {key_end}: a linear transformation needs Real "
                                   "connectors")
            resolved.append(ResolvedConnection(conn, start, end, factor, offset))
    return ResolvedSystem(system, paths, descriptions, resolved)


def _component_fmu(system: System, comp: ComponentSpec) -> Path:
    if comp.fmu is None and comp.model is None:
        raise system.error(f"component '{comp.name}': give 'fmu' (a path) or 'model' (a built-in name)")
    if comp.fmu is None:
        raise system.error(f"component '{comp.name}': model '{comp.model}' has no FMU yet: build the system "
                           "first (cosim.systems.build exports its models)")
    path = Path(comp.fmu)
    return path if path.is_absolute() else system.base_dir / path


def _check_fmu(system: System, comp: ComponentSpec, path: Path):
    if not path.exists():
        raise system.error(f"component '{comp.name}': FMU '{path}' does not exist")
    if not zipfile.is_zipfile(path):
        raise system.error(f"component '{comp.name}': '{path}' is not an FMU (not a zip archive)")
    try:
        md = read_description(path)
    except Exception as exc:
        raise system.error(f"component '{comp.name}': '{path}' is not an FMU: {exc}") from None
    if clock_refusal(md):
        raise system.error(f"component '{comp.name}': {clock_refusal(md)}")
    interface = interface_element(md)  # Co-Simulation, else Model Exchange (the engine integrates it)
    if interface is None:
        raise system.error(f"component '{comp.name}': FMU '{path}' has neither a Co-Simulation nor a "
                           f"Model Exchange interface")
    platform = platform_folder(md.fmiVersion)
    binary = binary_name(md.fmiVersion, interface.modelIdentifier)
    with zipfile.ZipFile(path) as zf:
        names = set(zf.namelist())
    if binary not in names:
        hint = (" It ships its sources: build the system with compile_missing=True (cosim run --compile) to "
                "compile one." if any(n.startswith("sources/") for n in names) else " It ships no sources to build one from.")
        raise system.error(f"component '{comp.name}': FMU '{path}' has no binary for {platform}.{hint}")
    return md


def _check_parameters(system: System, comp: ComponentSpec, md):
    variables = {v.name: v for v in md.modelVariables}
    for key, value in comp.parameters.items():
        var = variables.get(key)
        if var is None:
            raise system.error(f"component '{comp.name}': no variable '{key}' to set")
        if var.causality not in ("parameter", "input", "structuralParameter") and not (
                var.initial == "exact" and var.causality != "input"):
            raise system.error(f"component '{comp.name}': '{key}' is a {var.causality} and cannot be set")
        try:
            dims = shape(var, md, comp.parameters)
        except CosimError as exc:
            raise system.error(f"component '{comp.name}': {exc}") from None
        if dims:
            n = math.prod(dims)
            if not isinstance(value, (list, tuple)) or len(value) != n:
                raise system.error(f"component '{comp.name}': '{key}' is an array of {n} {var.type} values "
                                   f"({'x'.join(map(str, dims))}), got {value!r}")
            for i, item in enumerate(value):
                _check_value(system, comp, f"{key}[{i + 1}]", var, item)
        else:
            _check_value(system, comp, key, var, value)


def _check_value(system: System, comp: ComponentSpec, key: str, var, value):
    type_ = value_type(var)
    expected = {"Real": (int, float), "Integer": (int,), "Boolean": (bool,), "String": (str,),
                "Binary": (bytes, bytearray), "Enumeration": (int,)}.get(type_, ())
    if isinstance(value, bool) and type_ != "Boolean" or not isinstance(value, expected):
        raise system.error(f"component '{comp.name}': '{key}' is {var.type}, got {value!r}")
    if type_ == "Real" and not math.isfinite(value):
        raise system.error(f"component '{comp.name}': '{key}' = {value} is not a finite number")
    if type_ in ("Real", "Integer", "Enumeration"):
        lo = float(var.min) if var.min is not None else None
        hi = float(var.max) if var.max is not None else None
        limits = INTEGER_RANGES.get(var.type)
        if limits and not (lo is not None or hi is not None):
            lo, hi = limits
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise system.error(f"component '{comp.name}': '{key}' = {value} is outside its allowed range "
                               f"[{var.min if var.min is not None else lo}, {var.max if var.max is not None else hi}]"
                               f"{' ' + var.unit if var.unit else ''}")


def _port(system: System, descriptions, key: str, role) -> Port:
    """The connector ``key`` ('component.variable', or an array element 'component.variable[2]')."""
    comp, _, var = key.partition(".")
    if not var:
        raise system.error(f"'{key}' must be 'component.variable'")
    if comp not in descriptions:
        raise system.error(f"{'connection ' + role + ' ' if role else ''}'{key}': no component named '{comp}' "
                           f"(components: {', '.join(descriptions)})")
    md = descriptions[comp]
    base, index = parse_element(var)
    for v in md.modelVariables:
        if v.name == var or (index is not None and v.name == base):
            unit = v.unit or (v.declaredType.unit if getattr(v, "declaredType", None) is not None else None)
            parameters = system.components[comp].parameters if comp in system.components else {}
            try:
                dims = shape(v, md, parameters)
                flat = flat_index(index, dims) if v.name != var else None
            except (ValueError, CosimError) as exc:
                raise system.error(f"'{key}': {exc}") from None
            return Port(comp, var, v.causality, value_type(v), unit, v.valueReference, exact_type(v, md.fmiVersion),
                        flat, math.prod(dims) if dims else 1)
    raise system.error(f"{'connection ' + role + ' ' if role else ''}'{key}': component '{comp}' has no "
                       f"connector '{var}'")


def _element_pairs(system: System, descriptions, conn: ConnectionSpec):
    """The (start, end) ports a connection joins: one pair, or an array's elements pairwise."""
    start = _port(system, descriptions, conn.start, "start")
    end = _port(system, descriptions, conn.end, "end")
    whole = [p for p in (start, end) if p.size > 1 and p.index is None]
    if not whole:
        return [(start, end)]
    if len(whole) == 1 or start.size != end.size:
        raise system.error(f"connection {conn.start} -> {conn.end}: an array connects whole only to an array of "
                           f"as many elements ({start.size} to {end.size}); connect elements as "
                           f"'{conn.start}[1]'")
    return [(_port(system, descriptions, f"{start.component}.{a}", "start"),
             _port(system, descriptions, f"{end.component}.{b}", "end"))
            for a, b in zip(_elements(system, descriptions, start), _elements(system, descriptions, end))]


def _elements(system: System, descriptions, port: Port) -> list[str]:
    md = descriptions[port.component]
    v = next(v for v in md.modelVariables if v.name == port.name)
    return element_names(v.name, shape(v, md, system.components[port.component].parameters))
