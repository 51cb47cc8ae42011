"""C99 code for one model, printed from its Layout with common-subexpression elimination.

The generated file defines the table and functions declared in
runtime/cosim_model.h; the generic runtime does the rest."""

from __future__ import annotations

import contextlib
import math

import sympy as sp
from sympy.printing.c import C99CodePrinter

from .layout import Layout, Slot
from .model import BOOLEAN, INTEGER, REAL, STRING

KIND_C = {
    "parameter": "COSIM_PARAMETER",
    "calculated": "COSIM_CALCULATED",
    "input": "COSIM_INPUT",
    "state": "COSIM_STATE",
    "derivative": "COSIM_DERIVATIVE",
    "output": "COSIM_OUTPUT",
    "local": "COSIM_OUTPUT",
    "solver": "COSIM_SOLVER",
    "discrete": "COSIM_DISCRETE",
}


class _Printer(C99CodePrinter):
    def __init__(self, c_functions):
        super().__init__()
        self._c_functions = set(c_functions)

    def _print_Function(self, expr):
        name = type(expr).__name__
        if name in self._c_functions:
            return f"{name}(values, {', '.join(self._print(a) for a in expr.args)})"
        return super()._print_Function(expr)

    def _print_Piecewise(self, expr):
        # one-line nested ternaries; the last branch must be the unconditional one
        if expr.args[-1].cond != True:  # noqa: E712 (sympy true)
            raise ValueError("Piecewise needs a final (value, True) branch so every input has a value")
        text = self._print(expr.args[-1].expr)
        for e, c in reversed(expr.args[:-1]):
            text = f"(({self._print(c)}) ? ({self._print(e)}) : ({text}))"
        return text

    # Max and Min as the inline functions of the generated file: the libm calls through the
    # PLT cost more than the comparison.  Nested from the right, as sympy nests fmax.
    def _print_Max(self, expr):
        return self._nest("cosim_max", expr.args)

    def _print_Min(self, expr):
        return self._nest("cosim_min", expr.args)

    def _nest(self, name, args):
        if len(args) == 1:
            return self._print(args[0])
        return f"{name}({self._print(args[0])}, {self._nest(name, args[1:])})"

    # Small integer powers as products, x**-0.5 as 1/sqrt(x), x**0.25 as sqrt(sqrt(x)): libm's pow costs tens of
    # nanoseconds a call, and the evaluation filters square and fourth-power every step.  Not
    # in code run once (``exact_powers``): the filter coefficients subtract nearly equal terms,
    # and pow's rounding keeps them as they were designed and tested.
    exact_powers = False

    @contextlib.contextmanager
    def exactly(self):
        """Powers printed through pow inside the block (code run once)."""
        self.exact_powers = True
        try:
            yield
        finally:
            self.exact_powers = False

    def _print_Pow(self, expr):
        from sympy.printing.precedence import PRECEDENCE

        base, e = expr.base, expr.exp
        if self.exact_powers:
            return super()._print_Pow(expr)
        if e.is_Integer and 2 <= abs(int(e)) <= 4:
            b = self.parenthesize(base, PRECEDENCE["Atom"])
            product = {2: f"({b}*{b})", 3: f"({b}*{b}*{b})", 4: f"(({b}*{b})*({b}*{b}))"}[abs(int(e))]
            return product if e > 0 else f"(1.0/{product})"
        if e == sp.Rational(-1, 2):
            return f"(1.0/sqrt({self._print(base)}))"
        if e == sp.Rational(1, 4):  # the vibration dose value's fourth root
            return f"sqrt(sqrt({self._print(base)}))"
        return super()._print_Pow(expr)

    def _print_BooleanTrue(self, expr):
        return "1"

    def _print_BooleanFalse(self, expr):
        return "0"


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _c_double(x) -> str:
    if x is None:
        return "0.0"
    x = float(x)
    if math.isinf(x):
        return "HUGE_VAL" if x > 0 else "-HUGE_VAL"
    return repr(x) if ("." in repr(x) or "e" in repr(x)) else repr(x) + ".0"


class CodeWriter:
    def __init__(self, lay: Layout):
        self.lay = lay
        self.printer = _Printer(lay.model.c_functions)
        self.symbols = lay.by_symbol()

    # ------------------------------------------------------------- functions

    def _loads(self, exprs) -> list[str]:
        used = set()
        for e in exprs:
            used |= e.free_symbols
        lines = []
        if self.lay.model.time in used:
            lines.append("    const double t = values->time;")
        for slot in sorted((self.symbols[s] for s in used if s in self.symbols), key=lambda s: s.index):
            cname = slot.var.c_name
            if slot.type == REAL:
                lines.append(f"    const double {cname} = values->r[{slot.vr}]; /* {slot.name} */")
            elif slot.type == INTEGER:
                lines.append(f"    const double {cname} = (double)values->i[{slot.vr}]; /* {slot.name} */")
            elif slot.type == BOOLEAN:
                lines.append(f"    const double {cname} = (double)values->b[{slot.vr}]; /* {slot.name} */")
        return lines

    def _body(self, targets: list[tuple[str, sp.Expr, str]]) -> list[str]:
        """targets: (C lvalue, expression, wrapper) where wrapper formats the value."""
        exprs = [e for _, e, _ in targets]
        if not exprs:
            return ["    (void)values;"]
        replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("cse_"), order="none")
        lines = self._loads(exprs)
        for sym, sub in replacements:
            lines.append(f"    const double {sym} = {self.printer.doprint(sub)};")
        for (lvalue, _, wrap), e in zip(targets, reduced):
            lines.append(f"    {lvalue} = {wrap.format(self.printer.doprint(e))};")
        return lines

    def _discrete_update(self) -> str:
        """cosim_discrete_update, its subexpressions of parameters and the step size alone (a
        filter's coefficients) computed once per parameter set and step size, not every step:
        the same expressions as inline, so the same numbers."""
        lay = self.lay
        signature = "void cosim_discrete_update(cosim_values *values, double h_step, double *next)"
        targets = [(f"next[{k}]", d.expr, "{}") for k, d in enumerate(lay.discrete_states)]
        self.n_step_constants = 0
        if not targets:
            return signature + " {\n    (void)values;\n    (void)h_step;\n    (void)next;\n}\n"
        exprs = [e for _, e, _ in targets]
        replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("cse_"), order="none")
        fixed = {lay.model.step} | {sym for sym, slot in self.symbols.items() if slot.kind in ("parameter", "calculated")}
        constant = []
        for sym, sub in replacements:
            if sub.free_symbols <= fixed:
                fixed.add(sym)
                constant.append((sym, sub))
        lines = self._loads(exprs)
        if constant:
            self.n_step_constants = len(constant)
            lines += ["    double *c = values->step_constants;",
                      "    if (!values->step_constants_valid || values->step_constants_h != h_step) {"]
            with self.printer.exactly():
                for j, (sym, sub) in enumerate(constant):
                    lines.append(f"        const double {sym} = {self.printer.doprint(sub)};")
                    lines.append(f"        c[{j}] = {sym};")
            lines += ["        values->step_constants_h = h_step;", "        values->step_constants_valid = 1;", "    }"]
        kept = {sym: j for j, (sym, _) in enumerate(constant)}
        for sym, sub in replacements:
            if sym in kept:
                lines.append(f"    const double {sym} = c[{kept[sym]}];")
            else:
                lines.append(f"    const double {sym} = {self.printer.doprint(sub)};")
        for (lvalue, _, wrap), e in zip(targets, reduced):
            lines.append(f"    {lvalue} = {wrap.format(self.printer.doprint(e))};")
        lines.append("    (void)h_step;")
        return signature + " {\n" + "\n".join(lines) + "\n}\n"

    def _derivatives_use_time(self) -> bool:
        """Whether the state derivatives may depend on time: t in them, or a C function (it is
        handed the values, time included)."""
        for d in self.lay.derivatives:
            if self.lay.model.time in d.expr.free_symbols or any(
                    f.func.__name__ in self.lay.model.c_functions for f in d.expr.atoms(sp.Function)):
                return True
        return False

    def _function(self, signature, targets) -> str:
        return signature + " {\n" + "\n".join(self._body(targets)) + "\n}\n"

    @staticmethod
    def _target(slot: Slot):
        if slot.type == REAL:
            return f"values->r[{slot.vr}]", "{}"
        if slot.type == INTEGER:
            return f"values->i[{slot.vr}]", "(int)llround({})"
        return f"values->b[{slot.vr}]", "(({}) ? 1 : 0)"

    # ------------------------------------------------------------------ file

    def source(self) -> str:
        lay, model = self.lay, self.lay.model
        parts = [
            f"/* Generated by cosim from the declaration of {model.name}; do not edit. */",
            "#include <math.h>",
            "#ifndef M_PI /* sympy prints pi and E as these; strict C99 does not define them */",
            "#define M_PI 3.14159265358979323846",
            "#endif",
            "#ifndef M_E",
            "#define M_E 2.71828182845904523536",
            "#endif",
            "#include <stddef.h>",
            "#include <limits.h>",
            '#include "cosim_model.h"',
            "",
            "/* fmax and fmin as glibc computes them (the other argument when one is NaN, the first",
            " * when equal), inline */",
            "static inline double cosim_max(double a, double b) { return (a >= b || b != b) ? a : b; }",
            "static inline double cosim_min(double a, double b) { return (a <= b || b != b) ? a : b; }",
            "",
        ]
        for fn in model.c_functions.values():
            args = ", ".join(["cosim_values *v"] + ["double"] * fn.nargs)
            parts.append(f"double {fn.name}({args});")
        discrete = self._discrete_update()
        parts.append(self._tables())
        with self.printer.exactly():  # run once per parameter set
            parts.append(self._function(
                "void cosim_calculate_parameters(cosim_values *values)",
                [(f"values->r[{s.vr}]", s.expr, "{}") for s in lay.calculated]))
        parts.append(self._function(
            "void cosim_derivatives(cosim_values *values)",
            [(f"values->r[{d.vr}]", d.expr, "{}") for d in lay.derivatives]))
        parts.append(self._function(
            "void cosim_outputs(cosim_values *values)",
            [(*self._target(s)[:1], s.expr, self._target(s)[1]) for s in lay.computed + lay.discrete]))
        parts.append(self._function(
            "void cosim_event_indicators(cosim_values *values, double *z)",
            [(f"z[{k}]", z, "{}") for k, z in enumerate(lay.event_indicators)]).replace(
                "    (void)values;", "    (void)values;\n    (void)z;"))
        parts.append(discrete)
        parts.append(self._jacobian())
        if not model.c_sources:
            parts.append(
                "int cosim_initialize(cosim_values *values, const char *resource_location, char *msg, size_t msg_len) {\n"
                "    (void)values; (void)resource_location; (void)msg; (void)msg_len;\n    return 0;\n}\n\n"
                "void cosim_free(cosim_values *values) { (void)values; }\n"
            )
        return "\n".join(parts)

    def _jacobian(self) -> str:
        lay = self.lay
        seeds = [sp.Symbol(f"seed[{j}]", real=True) for j in range(lay.jacobian.shape[1])]
        targets = []
        for k in range(lay.jacobian.shape[0]):
            row = sum((lay.jacobian[k, j] * seeds[j] for j in range(len(seeds)) if lay.jacobian[k, j] != 0),
                      sp.Integer(0))
            targets.append((f"out[{k}]", row, "{}"))
        text = self._function("void cosim_jacobian_product(cosim_values *values, const double *seed, double *out)", targets)
        if not targets:
            text = text.replace("    (void)values;", "    (void)values;\n    (void)seed;\n    (void)out;")
        elif not any(lay.jacobian[k, j] != 0 for k in range(lay.jacobian.shape[0]) for j in range(len(seeds))):
            text = text.replace(" {\n", " {\n    (void)seed;\n", 1)
        return text

    def _tables(self) -> str:
        lay = self.lay
        out = []

        def array(ctype, name, items):
            body = ",\n".join(f"    {x}" for x in items) if items else "    0"
            out.append(f"static const {ctype} {name}[] = {{\n{body}\n}};")

        reals = lay.of_type(REAL)
        array("cosim_real_var", "reals", [
            f"{{{_c_string(s.name)}, {_c_string(s.unit)}, {KIND_C[s.kind]}, {_c_double(s.start)}, "
            f"{_c_double(-math.inf if s.min is None else s.min)}, {_c_double(math.inf if s.max is None else s.max)}}}"
            for s in reals])
        array("cosim_int_var", "ints", [
            f"{{{_c_string(s.name)}, {KIND_C[s.kind]}, {int(s.start or 0)}, "
            f"{'INT_MIN' if s.min is None else int(s.min)}, {'INT_MAX' if s.max is None else int(s.max)}}}"
            for s in lay.of_type(INTEGER)])
        array("cosim_bool_var", "bools", [
            f"{{{_c_string(s.name)}, {KIND_C[s.kind]}, {1 if s.start else 0}}}" for s in lay.of_type(BOOLEAN)])
        array("cosim_string_var", "strings", [
            f"{{{_c_string(s.name)}, {_c_string(s.start or '')}}}" for s in lay.of_type(STRING)])
        array("int", "state_vr", [s.vr for s in lay.states])
        array("int", "derivative_vr", [s.vr for s in lay.derivatives])
        array("double", "state_nominal", [_c_double(s.nominal) for s in lay.states])
        array("int", "input_vr", [s.vr for s in lay.inputs])
        array("int", "computed_vr", [s.vr for s in lay.computed])
        array("int", "discrete_vr", [s.vr for s in lay.discrete_states])
        guid = "@GUID@"  # filled in by the exporter once the whole source is known
        out.append(
            "const cosim_model_info cosim_model = {\n"
            f"    {_c_string(lay.model.name)}, {_c_string(guid)},\n"
            f"    {len(reals)}, {len(lay.of_type(INTEGER))}, {len(lay.of_type(BOOLEAN))}, {len(lay.of_type(STRING))},\n"
            "    reals, ints, bools, strings,\n"
            f"    {len(lay.states)}, state_vr, derivative_vr, state_nominal,\n"
            f"    {len(lay.inputs)}, input_vr,\n"
            f"    {len(lay.computed)}, computed_vr,\n"
            f"    {len(lay.discrete_states)}, discrete_vr,\n"
            f"    {len(lay.event_indicators)}, {self.n_step_constants},\n"
            f"    {lay.solver_method.vr}, {lay.solver_max_step.vr}, {_c_double(lay.jacobian_norm_nominal)},\n"
            f"    {int(self._derivatives_use_time())}\n"
            "};\n"
        )
        return "\n".join(out)


def model_source(lay: Layout) -> str:
    return CodeWriter(lay).source()


def vr_header(lay: Layout) -> str:
    """#defines of every value reference, for hand-written extension sources."""
    lines = [f"/* Value references of {lay.model.name}; generated, do not edit. */", "#ifndef MODEL_VR_H", "#define MODEL_VR_H"]
    for s in lay.slots:
        cname = s.var.c_name if s.var is not None else s.name.replace(".", "_").replace("(", "_").replace(")", "")
        lines.append(f"#define VR_{cname} {s.vr} /* {s.type} {s.name} */")
    lines.append("#endif")
    return "\n".join(lines) + "\n"
