"""modelDescription.xml (FMI 2.0) written from the same Layout as the C code."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from .. import units
from ..version import __version__
from .layout import Layout, Slot
from .model import REAL, STRING

LOG_CATEGORIES = (
    ("logStatusError", "errors: bad input, parameters out of range, non-finite states, calls in the wrong state"),
    ("logEvents", "integrator settings and other debug messages (with fmi2SetDebugLogging)"),
)


def _num(x) -> str:
    return repr(float(x))


def _scalar(parent, slot: Slot):
    attrs = {"name": slot.name, "valueReference": str(slot.vr)}
    if slot.description:
        attrs["description"] = slot.description
    attrs["causality"] = slot.causality
    attrs["variability"] = slot.variability
    if slot.initial and not (slot.causality == "parameter" and slot.initial == "exact"):
        attrs["initial"] = slot.initial
    sv = ET.SubElement(parent, "ScalarVariable", attrs)
    type_attrs = {}
    if slot.type == REAL:
        if slot.unit:
            type_attrs["unit"] = slot.unit
        if slot.derivative_of is not None:
            type_attrs["derivative"] = str(slot.derivative_of.index)
        if slot.nominal is not None and slot.nominal != 1.0:
            type_attrs["nominal"] = _num(slot.nominal)
    if slot.type in (REAL, "Integer"):
        if slot.min is not None and math.isfinite(slot.min):
            type_attrs["min"] = _num(slot.min) if slot.type == REAL else str(int(slot.min))
        if slot.max is not None and math.isfinite(slot.max):
            type_attrs["max"] = _num(slot.max) if slot.type == REAL else str(int(slot.max))
    if slot.start is not None:
        if slot.type == REAL:
            type_attrs["start"] = repr(float(slot.start))
        elif slot.type == "Integer":
            type_attrs["start"] = str(int(slot.start))
        elif slot.type == "Boolean":
            type_attrs["start"] = "true" if slot.start else "false"
        elif slot.type == STRING:
            type_attrs["start"] = slot.start
    ET.SubElement(sv, slot.type, type_attrs)


def unit_definitions(root, used_units: list[str]) -> None:
    """<UnitDefinitions> (the same element in FMI 2.0 and 3.0): each unit in SI base units."""
    if not used_units:
        return
    defs = ET.SubElement(root, "UnitDefinitions")
    for name in used_units:
        unit = units.parse(name)
        u = ET.SubElement(defs, "Unit", {"name": name})
        base = {k: str(e) for k, e in unit.base_units().items()}
        if unit.factor != 1.0:
            base["factor"] = repr(unit.factor)
        ET.SubElement(u, "BaseUnit", base)


def _unknown(parent, lay: Layout, slot: Slot, knowns):
    deps = lay.dependencies(slot, knowns)
    ET.SubElement(parent, "Unknown", {"index": str(slot.index), "dependencies": " ".join(str(d.index) for d in deps)})


def model_description(lay: Layout, guid: str, sources: list[str]) -> str:
    model = lay.model
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0",
        "modelName": model.name,
        "guid": guid,
        "description": model.description,
        "generationTool": f"cosim {__version__}",
        "variableNamingConvention": "structured",
        "numberOfEventIndicators": str(len(lay.event_indicators)),
    })
    capabilities = {
        "modelIdentifier": model.name,
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "true",
    }
    # discrete states are updated in fmi2CompletedIntegratorStep, so then it is needed
    me = ET.SubElement(root, "ModelExchange", {
        **capabilities, "completedIntegratorStepNotNeeded": "false" if lay.discrete_states else "true"})
    cs = ET.SubElement(root, "CoSimulation", {
        **capabilities,
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "true",
        "maxOutputDerivativeOrder": "1",
    })
    for interface in (me, cs):
        files = ET.SubElement(interface, "SourceFiles")
        for name in sources:
            ET.SubElement(files, "File", {"name": name})

    unit_definitions(root, sorted({s.unit for s in lay.slots if s.type == REAL and s.unit}))

    cats = ET.SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES:
        ET.SubElement(cats, "Category", {"name": name, "description": text})
    ET.SubElement(root, "DefaultExperiment", {
        "startTime": "0.0", "stopTime": repr(float(model.stop_time)),
        "tolerance": "1e-06", "stepSize": repr(float(model.step_size)),
    })

    variables = ET.SubElement(root, "ModelVariables")
    for slot in lay.slots:
        _scalar(variables, slot)

    structure = ET.SubElement(root, "ModelStructure")
    outputs = [s for s in lay.slots if s.causality == "output"]
    if outputs:
        el = ET.SubElement(structure, "Outputs")
        for s in outputs:
            _unknown(el, lay, s, ("input", "state"))
    if lay.derivatives:
        el = ET.SubElement(structure, "Derivatives")
        for d in lay.derivatives:
            _unknown(el, lay, d, ("input", "state"))
    initial = [s for s in lay.slots if s.initial in ("approx", "calculated")
               and (s.causality in ("output", "calculatedParameter") or s.kind == "derivative")]
    if initial:
        el = ET.SubElement(structure, "InitialUnknowns")
        for s in initial:
            _unknown(el, lay, s, ("input", "state", "parameter"))
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
