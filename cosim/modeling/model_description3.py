"""modelDescription.xml, terminalsAndIcons.xml and buildDescription.xml (FMI 3.0),
written from the same Layout as the C code and the FMI 2.0 description.

FMI 3.0 numbers every variable in one value-reference space.  The FMI 3.0
adapter of the runtime (runtime/fmi3_runtime.c) lays the per-type spaces of
the generated code end to end and appends the variables FMI 3.0 declares on
their own (time, the event indicators, the input derivatives);
``ValueReferences`` is the same layout on this side."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import sympy as sp

from .. import units
from ..version import __version__
from .layout import Layout, Slot
from .model import BOOLEAN, INTEGER, REAL, STRING
from .model_description import LOG_CATEGORIES, unit_definitions

TYPE3 = {REAL: "Float64", INTEGER: "Int32", BOOLEAN: "Boolean", STRING: "String"}
INDICATOR_TEXT_MAX = 200  # characters of a switch expression kept in an event indicator's description


@dataclass(frozen=True)
class ValueReferences:
    """FMI 3.0 value references of a Layout (the runtime's FMI 3.0 adapter computes the same)."""

    n_real: int
    n_int: int
    n_bool: int
    n_string: int
    n_indicators: int
    n_inputs: int

    @classmethod
    def of(cls, lay: Layout) -> "ValueReferences":
        return cls(len(lay.of_type(REAL)), len(lay.of_type(INTEGER)), len(lay.of_type(BOOLEAN)),
                   len(lay.of_type(STRING)), len(lay.event_indicators), len(lay.inputs))

    def slot(self, s: Slot) -> int:
        offset = {REAL: 0, INTEGER: self.n_real, BOOLEAN: self.n_real + self.n_int,
                  STRING: self.n_real + self.n_int + self.n_bool}[s.type]
        return offset + s.vr

    @property
    def time(self) -> int:
        return self.n_real + self.n_int + self.n_bool + self.n_string

    def indicator(self, k: int) -> int:
        return self.time + 1 + k

    def input_derivative(self, k: int) -> int:
        return self.time + 1 + self.n_indicators + k


def _num(x) -> str:
    return repr(float(x))


def _variable(parent, slot: Slot, vr: int):
    attrs = {"name": slot.name, "valueReference": str(vr)}
    if slot.description:
        attrs["description"] = slot.description.replace("fmi2SetupExperiment", "fmi3EnterInitializationMode")
    attrs["causality"] = slot.causality
    attrs["variability"] = slot.variability
    if slot.initial and not (slot.causality == "parameter" and slot.initial == "exact"):
        attrs["initial"] = slot.initial
    if slot.type == REAL:
        if slot.unit:
            attrs["unit"] = slot.unit
        if slot.derivative_of is not None:
            attrs["derivative"] = str(slot.derivative_of.vr)  # a real's FMI 3.0 reference is its own
        if slot.nominal is not None and slot.nominal != 1.0:
            attrs["nominal"] = _num(slot.nominal)
    if slot.type in (REAL, INTEGER):
        if slot.min is not None and math.isfinite(slot.min):
            attrs["min"] = _num(slot.min) if slot.type == REAL else str(int(slot.min))
        if slot.max is not None and math.isfinite(slot.max):
            attrs["max"] = _num(slot.max) if slot.type == REAL else str(int(slot.max))
    if slot.start is not None and slot.type != STRING:
        if slot.type == REAL:
            attrs["start"] = repr(float(slot.start))
        elif slot.type == INTEGER:
            attrs["start"] = str(int(slot.start))
        else:
            attrs["start"] = "true" if slot.start else "false"
    el = ET.SubElement(parent, TYPE3[slot.type], attrs)
    if slot.type == STRING and slot.start is not None:
        ET.SubElement(el, "Start", {"value": slot.start})


def _indicator_dependencies(lay: Layout, z: sp.Expr) -> list[Slot]:
    symbols = lay.by_symbol()
    used = {symbols[s] for s in z.free_symbols if s in symbols}
    return sorted((s for s in used if s.kind in ("input", "state")), key=lambda s: s.index)


def dependencies(lay: Layout) -> dict[str, list[tuple[int, list[int]]]]:
    """ModelStructure as FMI 3.0 value references: per kind of unknown, (unknown, [knowns])."""
    refs = ValueReferences.of(lay)

    def deps(slot, knowns):
        return [refs.slot(d) for d in lay.dependencies(slot, knowns)]

    return {
        "Output": [(refs.slot(s), deps(s, ("input", "state"))) for s in lay.slots if s.causality == "output"],
        "ContinuousStateDerivative": [(refs.slot(d), deps(d, ("input", "state"))) for d in lay.derivatives],
        "InitialUnknown": [(refs.slot(s), deps(s, ("input", "state", "parameter"))) for s in lay.slots
                           if s.initial in ("approx", "calculated")
                           and (s.causality in ("output", "calculatedParameter") or s.kind == "derivative")],
        "EventIndicator": [(refs.indicator(k), [refs.slot(d) for d in _indicator_dependencies(lay, z)])
                           for k, z in enumerate(lay.event_indicators)],
    }


def dependency_source(lay: Layout) -> str:
    """model_fmi3.c: the dependencies again, as tables for fmi3GetVariableDependencies
    (in initialization mode the InitialUnknown ones, else the others)."""
    table = dependencies(lay)

    def arrays(prefix, pairs):
        pairs = sorted(pairs)
        starts, flat = [0], []
        for _, ds in pairs:
            flat += ds
            starts.append(len(flat))

        def c(values):
            return "{" + ", ".join(str(v) for v in values or [0]) + "}"

        return (f"const int {prefix}_n = {len(pairs)};\n"
                f"const unsigned {prefix}_unknown[] = {c([u for u, _ in pairs])};\n"
                f"const int {prefix}_start[] = {c(starts)};\n"
                f"const unsigned {prefix}_known[] = {c(flat)};\n")

    running = {}
    for kind in ("Output", "ContinuousStateDerivative", "EventIndicator"):
        running.update(dict(table[kind]))  # a state that is an output is listed once
    return ("/* Dependencies of the FMI 3.0 unknowns (value references); generated, do not edit. */\n"
            + arrays("cosim_fmi3_deps", running.items()) + arrays("cosim_fmi3_init_deps", table["InitialUnknown"]))


def _unknown(parent, tag: str, vr: int, deps: list[int]):
    ET.SubElement(parent, tag, {"valueReference": str(vr), "dependencies": " ".join(str(d) for d in deps)})


def model_description3(lay: Layout, token: str) -> str:
    model = lay.model
    refs = ValueReferences.of(lay)
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0",
        "modelName": model.name,
        "instantiationToken": token,
        "description": model.description,
        "generationTool": f"cosim {__version__}",
        "variableNamingConvention": "structured",
    })
    capabilities = {
        "modelIdentifier": model.name,
        "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true",
        "providesDirectionalDerivatives": "true",
        "providesAdjointDerivatives": "true",
        "providesPerElementDependencies": "true",  # fmi3GetVariableDependencies (every variable a scalar)
    }
    # discrete states are updated in fmi3CompletedIntegratorStep, so then it is needed
    ET.SubElement(root, "ModelExchange", {
        **capabilities, "needsCompletedIntegratorStep": "true" if lay.discrete_states else "false"})
    # steps are synchronous and never end early; there is no event mode in Co-Simulation, and the
    # intermediate-update callback is never called (input derivatives come in as variables instead)
    ET.SubElement(root, "CoSimulation", {
        **capabilities,
        "canHandleVariableCommunicationStepSize": "true",
        "maxOutputDerivativeOrder": "1",
        "providesIntermediateUpdate": "false",
        "mightReturnEarlyFromDoStep": "false",
        "canReturnEarlyAfterIntermediateUpdate": "false",
        "hasEventMode": "false",
    })

    input_units = [units.per_second(s.unit) if s.unit else "" for s in lay.inputs]
    used_units = sorted({s.unit for s in lay.slots if s.type == REAL and s.unit} | {u for u in input_units if u})
    unit_definitions(root, used_units)

    cats = ET.SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES:
        ET.SubElement(cats, "Category", {"name": name, "description": text.replace("fmi2", "fmi3")})
    ET.SubElement(root, "DefaultExperiment", {
        "startTime": "0.0", "stopTime": repr(float(model.stop_time)),
        "tolerance": "1e-06", "stepSize": repr(float(model.step_size)),
    })

    variables = ET.SubElement(root, "ModelVariables")
    ET.SubElement(variables, "Float64", {"name": "time", "valueReference": str(refs.time),
                                         "causality": "independent", "variability": "continuous",
                                         "description": "simulation time", "unit": "s"})
    for slot in lay.slots:
        _variable(variables, slot, refs.slot(slot))
    for k, z in enumerate(lay.event_indicators):
        text = str(z)
        if len(text) > INDICATOR_TEXT_MAX:
            text = text[:INDICATOR_TEXT_MAX] + "..."
        ET.SubElement(variables, "Float64", {
            "name": f"event.indicator_{k + 1}", "valueReference": str(refs.indicator(k)),
            "description": f"switch {text} (zero where the branch changes)",
            "causality": "local", "variability": "continuous"})
    for k, (u, unit) in enumerate(zip(lay.inputs, input_units)):
        attrs = {"name": f"der({u.name})", "valueReference": str(refs.input_derivative(k)),
                 "description": f"time derivative of {u.name}; Co-Simulation extrapolates the input linearly "
                                "over a step with it (0: held constant)",
                 "causality": "input", "variability": "continuous", "start": "0.0",
                 "derivative": str(u.vr)}
        if unit:
            attrs["unit"] = unit
        ET.SubElement(variables, "Float64", attrs)

    structure = ET.SubElement(root, "ModelStructure")
    for kind, unknowns in dependencies(lay).items():  # in the schema's order of elements
        for vr, deps in unknowns:
            _unknown(structure, kind, vr, deps)
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def terminals(lay: Layout) -> str | None:
    """The component interface as FMI 3.0 terminals, nested as the dotted names of the inputs and
    outputs are: ``mount.z`` is member ``z`` of terminal ``mount``, ``FL.mount.F`` member ``F`` of
    terminal ``mount`` inside terminal ``FL``.  So a corner's ``mount`` plugs into each of the
    body's ``FL`` ... ``RR`` mounts, and each of the road's wheel tracks into a tire's ``road``,
    by member name.  None when the model has no dotted input or output."""
    tree: dict = {}
    for s in lay.slots:
        if s.causality in ("input", "output") and "." in s.name:
            *path, member = s.name.split(".")
            node = tree
            for segment in path:
                node = node.setdefault(segment, {"members": [], "terminals": {}})
                members, node = node["members"], node["terminals"]
            members.append((member, s))
    if not tree:
        return None

    def add(parent, name, node, prefix):
        where = f"{prefix}{name}"
        members = node["members"]
        directions = sorted({s.causality for _, s in members})
        text = f"{where} connector of {lay.model.name}"
        if members:
            text += f": {' and '.join(d + 's' for d in directions)} " + ", ".join(m for m, _ in members)
        t = ET.SubElement(parent, "Terminal", {
            "name": name, "matchingRule": "plug", "terminalKind": "cosim.connector", "description": text})
        for member, s in members:
            ET.SubElement(t, "TerminalMemberVariable", {
                "variableName": s.name, "memberName": member, "variableKind": "signal"})
        for child, sub in node["terminals"].items():
            add(t, child, sub, f"{where}.")

    root = ET.Element("fmiTerminalsAndIcons", {"fmiVersion": "3.0"})
    el = ET.SubElement(root, "Terminals")
    for name, node in tree.items():
        add(el, name, node, "")
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def build_description(model_identifier: str, sources: list[str]) -> str:
    """sources/buildDescription.xml: what an importer compiles to rebuild the binary."""
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    cfg = ET.SubElement(root, "BuildConfiguration", {"modelIdentifier": model_identifier})
    files = ET.SubElement(cfg, "SourceFileSet", {"language": "C99"})
    for name in sources:
        ET.SubElement(files, "SourceFile", {"name": name})
    ET.SubElement(cfg, "Library", {"name": "m", "description": "C math library"})
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
