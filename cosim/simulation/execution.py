"""Running a resolved system: slaves, the exchange plan, initialization, an algorithm, results.

Roles as in libcosim: an *algorithm* decides how the slaves advance (algorithms.py),
the *execution* owns the slaves and the time line, an *observer* records values
into a pandas DataFrame (results.py)."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import AlgebraicLoopError
from ..systems import ResolvedSystem
from ..systems.interface import MODEL_EXCHANGE, interface_element, interface_for
from ..systems.variables import parse_element, shape
from . import typed_values
from .instance import open_instance
from .model_exchange import open_model_exchange
from .workspace import Workspace
from .workspace import default as default_workspace


def feedthrough(md) -> dict:
    """Output name -> the inputs it depends on directly (the model description's dependencies)."""
    return {u.variable.name: {d.name for d in (u.dependencies or []) if d.causality == "input"} for u in md.outputs}


@dataclass
class _Ends:
    """What the exchange order needs of a link's ends, known before any FMU is instantiated."""

    src: object
    dst: object
    src_name: str
    dst_name: str


@dataclass
class _Component:
    name: str
    feedthrough: dict


def check_loops(resolved: ResolvedSystem) -> None:
    """Refuse an algebraic loop through direct feedthrough from the model descriptions alone, before
    the FMUs are loaded: a loop in the quarter car was found after its five instances were made,
    2.9 s of the 5.7 s its refusal took with an empty cache."""
    parts = {name: _Component(name, feedthrough(md)) for name, md in resolved.descriptions.items()}
    exchange_order([_Ends(parts[rc.start.component], parts[rc.end.component], rc.start.name, rc.end.name)
                    for rc in resolved.connections])


class Slave:
    """One FMU instance of the system with what the exchange needs to know about it."""

    def __init__(self, name, path, md, parameters, step_multiple=1, tolerance=None, start_time=0.0, workspace=None,
                 integrator_tolerance=None):
        self.name, self.md, self.step_multiple = name, md, step_multiple
        self.path = str(path)
        self.feedthrough = feedthrough(md)
        # an output without declared dependencies may depend on every input (FMI): a master
        # that keeps a value it read must read such an output again after any set
        inputs = {v.name for v in md.modelVariables if v.causality == "input"}
        self.may_depend = {u.variable.name: inputs if u.dependencies is None else self.feedthrough[u.variable.name]
                           for u in md.outputs}
        self.inputs = inputs
        cs = md.coSimulation
        # a Model Exchange-only FMU is integrated by the engine (model_exchange.py): no output
        # derivatives, inputs held over a step
        self.model_exchange = interface_for(md) == MODEL_EXCHANGE
        self.output_derivatives = cs is not None and (cs.maxOutputDerivativeOrder or 0) >= 1
        self.can_rollback = bool(interface_element(md).canGetAndSetFMUstate)
        self.tolerance, self.start_time = tolerance, start_time
        if self.model_exchange:
            self.fmu = open_model_exchange(name, path, md, integrator_tolerance=integrator_tolerance,
                                           tolerance=tolerance, start_time=start_time, workspace=workspace)
        else:
            self.fmu = open_instance(name, path, md, tolerance=tolerance, start_time=start_time, workspace=workspace)
        # how an FMU takes input rates depends on its FMI version: the adapter knows
        self.can_interpolate = self.fmu.can_interpolate_inputs
        try:
            self._set_parameters(parameters)
        except Exception:
            self.fmu.free()
            raise

    def _set_parameters(self, parameters):
        """Structural parameters first, in configuration mode (they size arrays), then the others;
        an array (or a Binary) takes all its values at once."""
        variables = {v.name: v for v in self.md.modelVariables}
        structural = {k: v for k, v in parameters.items() if variables[k].causality == "structuralParameter"}
        typed_values.configure(self.fmu, structural, self.tolerance, self.start_time)
        for key, value in parameters.items():
            if key in structural:
                continue
            dims = shape(variables[key], self.md, parameters)
            if dims or variables[key].type == "Binary":
                typed_values.set_parameter(self.fmu, variables[key], value, dims)
            else:
                self.fmu.set(key, value)

    def reset(self, parameters):
        """Reset (fmi2Reset, fmi3Reset) and the parameters set again: as new, with its library still loaded."""
        self.fmu.reset(tolerance=self.tolerance)
        self._set_parameters(parameters)

    def free(self):
        self.fmu.free()


@dataclass
class Link:
    """One connection, ready to move a value: dst.in = factor * src.out + offset."""

    src: Slave
    src_vr: int
    dst: Slave
    dst_vr: int
    factor: float
    offset: float
    src_name: str
    dst_name: str
    type: str = "Real"
    last: float = 0.0  # value moved at the last exchange
    rate: float = 0.0  # its derivative passed to the destination (0 without interpolation)
    move: typed_values.TypedMove | None = None  # other FMI 3.0 types, array elements, conversions

    def read(self):
        if self.move is not None:
            return self.move.read(self.src.fmu)
        if self.type == "Real":
            return self.factor * self.src.fmu.get_float64([self.src_vr])[0] + self.offset
        return self.src.fmu.get_values(self.type, [self.src_vr])[0]

    def write(self, value):
        if self.move is not None:
            self.move.write(self.dst.fmu, value)
        elif self.type == "Real":
            self.dst.fmu.set_float64([self.dst_vr], [value])
        else:
            self.dst.fmu.set_values(self.type, [self.dst_vr], [value])

    def source_rate(self):
        """d/dt of the moved value from the source's output derivative (0 if not provided)."""
        if self.type != "Real" or not self.src.output_derivatives:
            return 0.0
        return self.factor * self.src.fmu.get_output_derivatives([self.src_vr], [1])[0]

    def write_rate(self, rate):
        if self.type == "Real" and self.dst.can_interpolate:
            self.dst.fmu.set_input_derivatives([self.dst_vr], [1], [rate])
            self.rate = rate


def _feeding(links) -> dict:
    """(component, input variable) -> the links into it (several for an array's elements)."""
    feeding: dict = {}
    for link in links:
        feeding.setdefault((link.dst.name, parse_element(link.dst_name)[0]), []).append(link)
    return feeding


def _depends_on(link) -> set:
    """The inputs of its source that the output a link reads depends on (an element: its array's)."""
    return link.src.feedthrough.get(parse_element(link.src_name)[0], ())


def exchange_order(links: list[Link]) -> list[Link]:
    """Links sorted so an output with direct feedthrough is read only after its inputs are set."""
    feeding = _feeding(links)
    done, order = set(), []

    def visit(link, path):
        key = (link.dst.name, link.dst_name)
        if key in done:
            return
        if key in path:
            cycle = " -> ".join(f"{a}.{b}" for a, b in (*path[path.index(key):], key))
            raise AlgebraicLoopError(f"algebraic loop through direct feedthrough: {cycle}")
        for inp in sorted(_depends_on(link)):
            for upstream in feeding.get((link.src.name, inp), ()):
                visit(upstream, [*path, key])
        done.add(key)
        order.append(link)

    for link in links:
        visit(link, [])
    return order


def upstream_links(order: list[Link], slave: Slave) -> list[Link]:
    """The links (in exchange order) that decide the inputs of ``slave``, through feedthrough chains."""
    feeding = _feeding(order)
    needed = set()
    stack = [l for l in order if l.dst is slave]
    while stack:
        link = stack.pop()
        if id(link) in needed:
            continue
        needed.add(id(link))
        for inp in _depends_on(link):
            stack.extend(feeding.get((link.src.name, inp), ()))
    return [l for l in order if id(l) in needed]


@dataclass
class Execution:
    """The slaves of a resolved system and the links between them, initialized and at rest at t0."""

    resolved: ResolvedSystem
    slaves: dict[str, Slave] = field(default_factory=dict)
    links: list[Link] = field(default_factory=list)
    workspace: Workspace = field(default_factory=default_workspace)  # unpacked FMUs, compiled loop, ...

    @classmethod
    def create(cls, resolved: ResolvedSystem, tolerance=None, workspace: Workspace | None = None) -> "Execution":
        check_loops(resolved)
        ex = cls(resolved, workspace=workspace or default_workspace())
        system = resolved.system
        try:
            for name, comp in system.components.items():
                ex.slaves[name] = Slave(name, resolved.fmus[name], resolved.descriptions[name], comp.parameters,
                                        comp.step_multiple, tolerance, system.experiment.start_time,
                                        ex.workspace, integrator_tolerance=system.experiment.tolerance)
        except Exception:
            ex.free()
            raise
        for rc in resolved.connections:
            src, dst = ex.slaves[rc.start.component], ex.slaves[rc.end.component]
            plain = (typed_values.is_plain(rc.start, src.md.fmiVersion) and typed_values.is_plain(rc.end, dst.md.fmiVersion)
                     and rc.start.fmi_type == rc.end.fmi_type)
            move = None if plain else typed_values.TypedMove(rc.start, rc.end, rc.factor, rc.offset)
            ex.links.append(Link(src, rc.start.vr, dst, rc.end.vr, rc.factor, rc.offset, rc.start.name,
                                 rc.end.name, rc.start.type if plain else "typed", move=move))
        try:
            ex.order = exchange_order(ex.links)
            ex.initialize()
        except Exception:
            ex.free()
            raise
        return ex

    def initialize(self):
        """Propagate initial outputs in dependency order, then leave initialization mode."""
        for link in self.order:
            link.last = link.read()
            link.write(link.last)
        for slave in self.slaves.values():
            slave.fmu.exit_initialization_mode()

    def reset(self, parameters: dict[str, dict]):
        """Back to the state ``create`` leaves, with new parameter values per component: every slave
        reset and initialized again. A sweep reuses loaded FMUs this way."""
        for name, slave in self.slaves.items():
            slave.reset(parameters.get(name, {}))
        for link in self.links:
            link.last, link.rate = 0.0, 0.0
        self.initialize()

    def exchange(self, t, simultaneous=False):
        """Move every value at time t (the algorithm's extrapolation passes rates after).

        Values move in dependency order, so an output with direct feedthrough sees inputs
        already updated; ``simultaneous`` reads every output before writing any input
        instead (what Ecos does), a delay of one step through each feedthrough."""
        if simultaneous:
            values = [link.read() for link in self.order]
            for link, value in zip(self.order, values):
                link.last, link.rate = value, 0.0
                link.write(value)
            return
        for link in self.order:
            link.last = link.read()
            link.write(link.last)
            link.rate = 0.0

    def check_at_rest(self, tol=1e-6):
        """Components whose continuous states do not start at rest: (component, derivative, value)."""
        moving = []
        for slave in self.slaves.values():
            for unknown in slave.md.derivatives:
                der = unknown.variable
                value = slave.fmu.get_float64([der.valueReference])[0]
                if abs(value) > tol:
                    moving.append((slave.name, der.name, value))
        return moving

    def free(self):
        for slave in self.slaves.values():
            slave.free()
        self.slaves = {}
