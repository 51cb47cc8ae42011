"""Values of every FMI 3.0 type and of arrays, through an instance of the engine's interface.

The exchange's fast path moves scalar Float64 (and FMI 2.0's four types) values; a port of
another FMI 3.0 type, or an array element, goes through here: ``read`` gets the variable with
its own call (fmi3GetFloat32, fmi3GetUInt8, ..., all its elements at once: the instance's
``get_values``, its adapter's VALUE_CALLS naming the call of each type) and picks the element,
``write`` sets it (an element: the array read back, the element replaced, the array set again).  ``Converted`` is the link's conversion between numeric types (variables.converter),
``configure`` sets structural parameters in configuration mode, before the arrays they size
exist."""

from __future__ import annotations

from ..errors import FMUError
from ..systems.variables import converter

PLAIN = {"2": ("Float64", "Int32", "Boolean", "String"), "3": ("Float64", "Int32", "Boolean")}


def is_plain(port, fmi_version: str) -> bool:
    """A port the exchange's fast path moves (a scalar of a type it has a plain call for)."""
    return (port.size == 1 and port.type != "Enumeration"
            and port.fmi_type in PLAIN["2" if fmi_version.startswith("2") else "3"])


def read_all(instance, fmi_type: str, vr: int, size: int) -> list:
    """Every element of variable ``vr`` (``size`` of them) by its type's own call."""
    return list(instance.get_values(fmi_type, [vr], size))


def write_all(instance, fmi_type: str, vr: int, values) -> None:
    instance.set_values(fmi_type, [vr], list(values))


def read(instance, port):
    values = read_all(instance, port.fmi_type, port.vr, port.size)
    return values[port.index or 0]


def write(instance, port, value):
    if port.index is None:
        write_all(instance, port.fmi_type, port.vr, [value])
        return
    values = read_all(instance, port.fmi_type, port.vr, port.size)
    values[port.index] = value
    write_all(instance, port.fmi_type, port.vr, values)


class TypedMove:
    """A link's move between ports that are not both plain: read by the source's type, convert
    where the types differ (ConversionError naming the connection where a value does not fit),
    write by the destination's type."""

    def __init__(self, start, end, factor, offset):
        self.start, self.end, self.factor, self.offset = start, end, factor, offset
        self.convert = converter(start.fmi_type, end.fmi_type, f"connection {start.key} -> {end.key}")

    def read(self, src_instance):
        value = read(src_instance, self.start)
        if self.factor != 1.0 or self.offset != 0.0:
            value = self.factor * value + self.offset
        return self.convert(value) if self.convert else value

    def write(self, dst_instance, value):
        write(dst_instance, self.end, value)


def set_parameter(instance, md_variable, value, dims):
    """A parameter (or start value) by name: an array takes all its elements at once."""
    from ..systems.variables import fmi_type

    t = fmi_type(md_variable, instance.fmi_version)
    if t == "Binary" and isinstance(value, str):
        value = bytes.fromhex(value)
    values = list(value) if dims else [value]
    try:
        write_all(instance, t, md_variable.valueReference, values)
    except FMUError as exc:
        raise FMUError(f"component '{instance.name}': setting '{md_variable.name}' = {value!r} failed: {exc}") from None


def configure(instance, structural: dict, tolerance, start_time):
    """Set structural parameters in configuration mode (FMI 3.0): the instance, in initialization
    mode when made, is reset to instantiated, configured, and put into initialization mode again."""
    if not structural:
        return
    variables = {v.name: v for v in instance.md.modelVariables}
    instance._call("reset")
    instance._call("enterConfigurationMode")
    for name, value in structural.items():
        set_parameter(instance, variables[name], value, ())
    instance._call("exitConfigurationMode")
    instance._enter_initialization(tolerance, start_time)
