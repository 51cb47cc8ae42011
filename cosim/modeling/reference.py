"""Monolithic reference: the declarations of connected components integrated as one ODE with scipy.

This is the yardstick for coupling error: it uses the sympy equations directly
(not the generated C, not the FMUs), so an error in code generation, in the
runtime or in a master algorithm shows up as a difference against it.

    ref = Monolithic(
        {"body": quarter_body.model, "car": quarter_car.model, "tire": tire.model},
        [("body.mount.z", "car.mount.z"), ...],
        external={"tire.road.z": A * sp.sin(w * t), "tire.road.dz": A * w * sp.cos(w * t)},
    )
    sol = ref.simulate(t_end=5.0, outputs=["body.body.a"])
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from ..errors import CosimError
from .model import Model

t = sp.Symbol("t", real=True)


@dataclass
class Solution:
    t: np.ndarray
    states: dict[str, np.ndarray]
    outputs: dict[str, np.ndarray]


class Monolithic:
    def __init__(self, components: dict[str, Model], connections, parameters=None, external=None):
        self.components = components
        parameters = dict(parameters or {})
        external = dict(external or {})
        self._sym = {}  # "comp.var" -> symbol unique to the system
        self._expr = {}  # "comp.var" -> equation in system symbols (outputs, locals, derivatives)
        self._states = []  # "comp.var" of every state
        values = {}
        for comp, model in components.items():
            rename = {}
            for var in model.variables:
                key = f"{comp}.{var.name}"
                rename[var.symbol] = self._sym[key] = sp.Symbol(f"{comp}__{var.c_name}", real=True)
            rename[model.time] = t
            for var in model.variables:
                key = f"{comp}.{var.name}"
                if var.kind in ("parameter", "input"):
                    values[self._sym[key]] = parameters.pop(key, var.start)
                if var.kind == "state":
                    self._states.append(key)
                if var.expr is not None and var.kind != "state":
                    self._expr[key] = model.expanded(var).xreplace(rename)
        if parameters:
            raise CosimError(f"reference: unknown parameters {', '.join(parameters)}")
        sources = {}
        for src, dst in connections:
            for key in (src, dst):
                if key not in self._sym:
                    raise CosimError(f"reference: connection names unknown variable '{key}'")
            if dst in sources:
                raise CosimError(f"reference: input '{dst}' has two sources ({sources[dst]} and {src})")
            sources[dst] = src
        subs = {}
        for dst, src in sources.items():
            subs[self._sym[dst]] = self._expr.get(src, self._sym[src])
        for dst, expr in external.items():
            if dst not in self._sym:
                raise CosimError(f"reference: external input for unknown variable '{dst}'")
            subs[self._sym[dst]] = sp.sympify(expr)
        # inputs fed by outputs that are fed by inputs...: substitute until nothing changes
        for _ in range(len(subs) + 1):
            changed = False
            for key in subs:
                new = subs[key].xreplace(subs)
                if new != subs[key]:
                    subs[key], changed = new, True
            if not changed:
                break
        else:
            raise CosimError("reference: the connections form an algebraic loop")
        # remaining inputs keep their start values, parameters their values
        for comp, model in components.items():
            for var in model.of_kind("calculated"):
                key = f"{comp}.{var.name}"
                values[self._sym[key]] = float(self._expr[key].xreplace(values))
        # an output's equation in the states is built when it is asked for: substituting every output and
        # local of a full vehicle takes longer than its integration
        self._inputs, self._values, self._outputs = subs, values, {}
        x = [self._sym[k] for k in self._states]
        rhs = [self._derivative(k).xreplace(subs).xreplace(values) for k in self._states]
        self._x = x
        self._f = sp.lambdify((t, x), rhs, modules="numpy")
        self._start = np.array([self._state_start(k) for k in self._states])

    def _output(self, name):
        """The equation of output or local ``name`` in the states and time."""
        if name not in self._outputs:
            self._outputs[name] = self._expr[name].xreplace(self._inputs).xreplace(self._values)
        return self._outputs[name]

    def _derivative(self, key):
        comp, name = key.split(".", 1)
        model = self.components[comp]
        rename = {v.symbol: self._sym[f"{comp}.{v.name}"] for v in model.variables}
        rename[model.time] = t
        return model.expanded(model[name]).xreplace(rename)

    def _state_start(self, key):
        comp, name = key.split(".", 1)
        return float(self.components[comp][name].start)

    @property
    def state_names(self):
        return list(self._states)

    def simulate(self, t_end, *, t_eval=None, outputs=(), rtol=1e-10, atol=1e-12, x0=None, method="DOP853"):
        x0 = self._start if x0 is None else np.asarray(x0, dtype=float)
        functions = {}
        for name in outputs:
            if name in self._states:
                continue
            if name not in self._expr:
                raise CosimError(f"reference: '{name}' is not an output, local or state of the system")
            functions[name] = sp.lambdify((t, self._x), self._output(name), modules="numpy")
        return integrate(lambda tt, xx: self._f(tt, xx), x0, self._states, t_end, t_eval=t_eval, outputs=outputs,
                         functions=functions, rtol=rtol, atol=atol, method=method)


def integrate(rhs, x0, state_names, t_end, *, t_eval=None, outputs=(), functions=None, rtol=1e-10, atol=1e-12,
              method="DOP853") -> Solution:
    """The reference's integration of dx/dt = rhs(t, x) from x0 at t = 0 to ``t_end`` (scipy, DOP853
    at tight tolerances by default): the states by name, and each of ``outputs`` (a state, or a
    function (t, x) -> value in ``functions``) at the solution's times.  Monolithic serves the
    declarations' equations to it; a test may serve other equations of the same system (its
    FMUs' Model Exchange interface) to the same integration."""
    sol = solve_ivp(rhs, (0.0, t_end), np.asarray(x0, dtype=float), method=method, t_eval=t_eval, rtol=rtol,
                    atol=atol, dense_output=False)
    if not sol.success:
        raise CosimError(f"reference integration failed: {sol.message}")
    states = {k: sol.y[i] for i, k in enumerate(state_names)}
    outs = {}
    for name in outputs:
        if name in states:
            outs[name] = states[name]
        else:
            fn = (functions or {})[name]
            outs[name] = np.array([fn(tt, xx) for tt, xx in zip(sol.t, sol.y.T)], dtype=float)
    return Solution(sol.t, states, outs)
