"""What a declaration turns into before any text is written: value references,
expanded equations, dependencies, Jacobian, event indicators, integrator bound.

Both the C code and modelDescription.xml are generated from one Layout, so the
two cannot disagree."""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from ..errors import DeclarationError
from .model import BOOLEAN, INTEGER, REAL, STRING, Model, Variable

# |lambda| * h for the RK4 substep: keeps the local error of the fastest mode ~1e-5.
RK4_LAMBDA_H = 0.2
RK4_MAX_STEP = 1e-2  # [s] bound when the model has no stiff dynamics at all


@dataclass(eq=False)
class Slot:
    """One variable as it appears in the FMU."""

    name: str
    type: str
    vr: int
    causality: str
    variability: str
    initial: str | None
    start: object
    unit: str = ""
    min: float | None = None
    max: float | None = None
    description: str = ""
    kind: str = ""  # parameter, calculated, input, state, discrete, derivative, output, local, solver
    derivative_of: "Slot | None" = None
    nominal: float | None = None
    var: Variable | None = None
    expr: sp.Expr | None = None  # fully expanded equation
    index: int = 0  # 1-based position in ModelVariables


@dataclass
class Layout:
    model: Model
    slots: list[Slot] = field(default_factory=list)
    states: list[Slot] = field(default_factory=list)
    derivatives: list[Slot] = field(default_factory=list)
    inputs: list[Slot] = field(default_factory=list)
    computed: list[Slot] = field(default_factory=list)  # real outputs and locals
    discrete: list[Slot] = field(default_factory=list)  # boolean and integer outputs
    discrete_states: list[Slot] = field(default_factory=list)  # Real, updated once per step
    calculated: list[Slot] = field(default_factory=list)
    event_indicators: list[sp.Expr] = field(default_factory=list)
    jacobian: sp.Matrix | None = None  # rows: derivatives + computed, cols: states + inputs + time
    solver_method: Slot | None = None
    solver_max_step: Slot | None = None
    jacobian_norm_nominal: float = 0.0
    spectral_radius_nominal: float = 0.0
    generated: dict = field(default_factory=dict, repr=False, compare=False)  # C text by file name, once

    def of_type(self, type_):
        return [s for s in self.slots if s.type == type_]

    def by_symbol(self):
        return {s.var.symbol: s for s in self.slots if s.var is not None}

    def dependencies(self, slot: Slot, knowns: tuple[str, ...] = ("input", "state")) -> list[Slot]:
        """Variables among ``knowns`` that the equation of ``slot`` really uses."""
        if slot.kind == "state":
            return [slot] if "state" in knowns else []
        if slot.kind == "discrete":
            return []  # it changes only at the end of a step, from the values at its start
        expr = slot.expr
        if expr is None:
            return []
        if "parameter" in knowns:
            # at initialization a calculated parameter stands for the parameters it is made of
            expr = expr.xreplace({c.var.symbol: c.expr for c in self.calculated})
        symbols = self.by_symbol()
        used = {symbols[s] for s in expr.free_symbols if s in symbols}
        return sorted((s for s in used if s.kind in knowns), key=lambda s: s.index)


# id(model) -> (model, what its layout was built from, layout); the entry holds the model, so its id
# is not reused while it is kept
_BUILT: OrderedDict[int, tuple] = OrderedDict()
KEPT = 32  # layouts kept, the least recently used dropped beyond that


def _declared(model: Model) -> tuple:
    """Everything of ``model`` its layout is built from, to compare with a later look at it."""
    variables = tuple((v.name, v.kind, v.type, v.start, v.unit, v.min, v.max, v.description, v.nominal, v.symbol,
                       v.expr, v.is_output) for v in model.variables)
    return (model.name, variables, tuple(model.c_functions.items()), tuple(model.c_sources),
            repr(model.at_rest), repr(model.nonsmooth))


def built(model: Model) -> Layout:
    """``build(model)``, kept while the model's declaration does not change: the FMI 2.0 and 3.0
    exports of a model, and its export into another folder, share the sympy work (seconds for a
    corner with friction and stops).  A model changed since (a variable, start value, equation)
    is built anew."""
    declared = _declared(model)
    kept = _BUILT.get(id(model))
    if kept is not None and kept[1] == declared:
        _BUILT.move_to_end(id(model))
        return kept[2]
    lay = build(model)
    _BUILT[id(model)] = (model, declared, lay)
    _BUILT.move_to_end(id(model))
    while len(_BUILT) > KEPT:
        _BUILT.popitem(last=False)
    return lay


def build(model: Model) -> Layout:
    model.check()
    lay = Layout(model)
    counters = {REAL: 0, INTEGER: 0, BOOLEAN: 0, STRING: 0}

    def add(**kw) -> Slot:
        slot = Slot(vr=counters[kw["type"]], **kw)
        counters[kw["type"]] += 1
        lay.slots.append(slot)
        slot.index = len(lay.slots)
        return slot

    order = ("parameter", "calculated", "input", "state", "discrete", "output", "local")
    for kind in order:
        for var in model.of_kind(kind):
            expr = model.expanded(var) if var.expr is not None else None
            if kind == "parameter":
                slot = add(name=var.name, type=var.type, causality="parameter", variability="fixed",
                           initial="exact", start=var.start, kind=kind)
            elif kind == "calculated":
                slot = add(name=var.name, type=REAL, causality="calculatedParameter", variability="fixed",
                           initial="calculated", start=None, kind=kind, expr=expr)
                lay.calculated.append(slot)
            elif kind == "input":
                slot = add(name=var.name, type=REAL, causality="input", variability="continuous",
                           initial=None, start=var.start, kind=kind)
                lay.inputs.append(slot)
            elif kind == "discrete":
                slot = add(name=var.name, type=REAL, causality=var.causality, variability="discrete",
                           initial="exact", start=var.start, kind=kind, expr=expr)
                lay.discrete_states.append(slot)
            elif kind == "state":
                slot = add(name=var.name, type=REAL, causality=var.causality, variability="continuous",
                           initial="exact", start=var.start, kind=kind, nominal=var.nominal)
                lay.states.append(slot)
            else:
                variability = "continuous" if var.type == REAL else "discrete"
                slot = add(name=var.name, type=var.type, causality=var.causality, variability=variability,
                           initial="calculated", start=None, kind=kind, expr=expr)
                (lay.computed if var.type == REAL else lay.discrete).append(slot)
            slot.unit, slot.min, slot.max, slot.description, slot.var = var.unit, var.min, var.max, var.description, var
    from .. import units

    for state in lay.states:
        d = add(name=f"der({state.name})", type=REAL, causality="local", variability="continuous",
                initial="calculated", start=None, kind="derivative",
                unit=units.per_second(state.unit) if state.unit else "",
                description=f"time derivative of {state.name}", derivative_of=state,
                expr=model.expanded(state.var))
        lay.derivatives.append(d)
    lay.solver_method = add(
        name="solver.method", type=INTEGER, causality="parameter", variability="fixed", initial="exact",
        start=1, min=1, max=2, kind="solver",
        description="Co-Simulation integrator: 1 = RK4 with fixed substeps, "
        "2 = adaptive Dormand-Prince 5(4) at the tolerance given in fmi2SetupExperiment",
    )
    _analyse(lay)
    lay.solver_max_step = add(
        name="solver.max_step", type=REAL, causality="parameter", variability="fixed", initial="exact",
        start=_rk4_bound(lay), min=1e-9, max=1e3, unit="s", kind="solver",
        description="largest RK4 substep; the default keeps |lambda| h <= 0.2 for the fastest eigenvalue "
        "at nominal parameters, and stiffer parameters shrink it further at initialization",
    )
    return lay


def _analyse(lay: Layout) -> None:
    known_slots = lay.states + lay.inputs
    # the last column is the explicit time dependence, used for output derivatives
    knowns = [s.var.symbol for s in known_slots] + [lay.model.time]
    row_slots = lay.derivatives + lay.computed
    rows = [s.expr for s in row_slots]
    jac = sp.zeros(len(rows), len(knowns))
    for i, expr in enumerate(rows):
        for j, x in enumerate(knowns):
            if x in expr.free_symbols:
                d = _c_function_derivatives(sp.diff(expr, x), lay.model)
                if d.has(sp.Derivative, sp.Subs):
                    raise DeclarationError(
                        f"{lay.model.name}: cannot differentiate the equation of '{row_slots[i].name}' with "
                        f"respect to '{known_slots[j].name if j < len(known_slots) else 'time'}': a C function "
                        "gets an argument that depends on it; declare its derivative functions"
                    )
                jac[i, j] = _smooth_derivative(d)
    lay.jacobian = jac
    indicators: list[sp.Expr] = []
    seen: set = set()
    for expr in rows + [s.expr for s in lay.discrete]:
        for z in _switches(expr):
            # expansion makes the same switch written twice (or with the sign flipped) equal;
            # simplify would catch more but is orders of magnitude slower
            key = sp.expand(z)
            if z.free_symbols and key not in seen and -key not in seen:
                seen.add(key)
                indicators.append(z)
    lay.event_indicators = indicators
    ns = len(lay.states)
    if ns:
        values = _nominal_values(lay)
        jxx = np.array(jac[:ns, :ns].xreplace(values).evalf(), dtype=float) if ns else np.zeros((0, 0))
        if not np.all(np.isfinite(jxx)):
            raise DeclarationError(f"{lay.model.name}: the Jacobian is not finite at the start values")
        lay.jacobian_norm_nominal = float(np.max(np.sum(np.abs(jxx), axis=1)))
        lay.spectral_radius_nominal = float(np.max(np.abs(np.linalg.eigvals(jxx))))


def _nominal_values(lay: Layout) -> dict:
    values = {lay.model.time: 0.0}
    for s in lay.slots:
        if s.var is not None and s.kind in ("parameter", "input", "state", "discrete") and s.type != STRING:
            values[s.var.symbol] = float(s.start)
    for s in lay.calculated:
        values[s.var.symbol] = float(s.expr.xreplace(values))
    return values


def _rk4_bound(lay: Layout) -> float:
    rho = lay.spectral_radius_nominal
    if rho <= 0 or not math.isfinite(rho):
        return RK4_MAX_STEP
    return min(RK4_MAX_STEP, RK4_LAMBDA_H / rho)


def _c_function_derivatives(d: sp.Expr, model: Model) -> sp.Expr:
    """Replace d f(args)/d arg_k of a declared C function by its declared derivative function."""
    def swap(node):
        fn = node.expr
        name = type(fn).__name__
        decl = model.c_functions.get(name)
        if decl is None or not decl.derivatives or len(node.variables) != 1:
            return node
        arg = node.variables[0]
        k = list(fn.args).index(arg) if arg in fn.args else -1
        if k < 0:
            return node
        return model.c_functions[decl.derivatives[k]](*fn.args)

    # the chain rule leaves Subs(Derivative(f(xi), xi), xi, arg): swap inside, then substitute
    d = d.replace(lambda n: isinstance(n, sp.Derivative), swap)
    return d.replace(lambda n: isinstance(n, sp.Subs), lambda n: n.doit())


def _smooth_derivative(d: sp.Expr) -> sp.Expr:
    """Replace distributions from differentiating switches by their values off the switch."""
    d = d.replace(sp.DiracDelta, lambda *a: sp.Integer(0))
    d = d.replace(sp.Heaviside, lambda x, *a: sp.Piecewise((1, x > 0), (0, True)))
    d = d.replace(sp.sign, lambda x: sp.Piecewise((1, x > 0), (-1, x < 0), (0, True)))
    return d


def _switches(expr) -> list[sp.Expr]:
    """Zero-crossing functions: where a Max/Min/Piecewise/Abs/relation changes branch."""
    found = []
    for node in sp.preorder_traversal(expr):
        if isinstance(node, (sp.Max, sp.Min)):
            args = list(node.args)
            for a in range(len(args)):
                for b in range(a + 1, len(args)):
                    found.append(args[a] - args[b])
        elif isinstance(node, (sp.Abs, sp.sign, sp.Heaviside)):
            found.append(node.args[0])
        elif isinstance(node, sp.core.relational.Relational) and not isinstance(node, (sp.Eq, sp.Ne)):
            found.append(node.lhs - node.rhs)
    return found
