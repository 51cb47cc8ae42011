"""Connected Model Exchange FMUs as one ODE, for tests: right-hand side and its linearization.

The FMUs are evaluated as they are (their generated C); inputs fed by outputs are
resolved by passing over the connections until nothing changes (a chain of direct
feedthrough is as deep as the number of components at most).  The Jacobian is by
central differences, which is exact to rounding in a linear range."""

from __future__ import annotations

from ctypes import c_double

import numpy as np
from fmi_helpers import Instance


class MESystem:
    def __init__(self, paths: dict, components: dict, connections, parameters=None, inputs=()):
        """paths: model name -> FMU; components: name -> model name; inputs: external "comp.input"."""
        split = {name: {} for name in components}
        for key, value in (parameters or {}).items():
            comp, var = key.split(".", 1)
            split[comp][var] = value
        self.inst = {name: Instance(paths[model], "ME", name, split[name]).start() for name, model in components.items()}
        self.links = [(*src.split(".", 1), *dst.split(".", 1)) for src, dst in connections]
        self.inputs = [key.split(".", 1) for key in inputs]
        self.n = {name: inst.md.numberOfContinuousStates for name, inst in self.inst.items()}
        self.state_names = [f"{name}.{d.variable.derivative.name}" for name, inst in self.inst.items()
                            for d in inst.md.derivatives]
        self.size = sum(self.n.values())

    def _set_states(self, x):
        k = 0
        for name, inst in self.inst.items():
            n = self.n[name]
            if n:
                arr = (c_double * n)(*x[k:k + n])
                inst.fmu.setContinuousStates(arr, n)
            k += n

    def _resolve(self, u):
        for (comp, var), value in zip(self.inputs, u):
            self.inst[comp].set(var, value)
        for _ in range(len(self.inst) + 1):
            changed = False
            for sc, sv, dc, dv in self.links:
                value = self.inst[sc].get(sv)
                if self.inst[dc].get(dv) != value:
                    self.inst[dc].set(dv, value)
                    changed = True
            if not changed:
                return
        raise AssertionError("connections did not settle: algebraic loop?")

    def rhs(self, x, u=()):
        self._set_states(np.asarray(x, dtype=float))
        self._resolve(u)
        out = []
        for name, inst in self.inst.items():
            n = self.n[name]
            if n:
                arr = (c_double * n)()
                inst.fmu.getDerivatives(arr, n)
                out.extend(arr)
        return np.array(out)

    def get(self, key):
        comp, var = key.split(".", 1)
        return self.inst[comp].get(var)

    def linearize(self, u0=(), h=1e-7):
        """A = df/dx, B = df/du at x = 0 (static equilibrium), u = u0."""
        x0 = np.zeros(self.size)
        u0 = np.asarray(u0, dtype=float)
        A = np.zeros((self.size, self.size))
        for j in range(self.size):
            e = np.zeros(self.size)
            e[j] = h
            A[:, j] = (self.rhs(x0 + e, u0) - self.rhs(x0 - e, u0)) / (2 * h)
        B = np.zeros((self.size, len(u0)))
        for j in range(len(u0)):
            e = np.zeros(len(u0))
            e[j] = h
            B[:, j] = (self.rhs(x0, u0 + e) - self.rhs(x0, u0 - e)) / (2 * h)
        self.rhs(x0, u0)
        return A, B

    def index(self, key):
        return self.state_names.index(key)

    def free(self):
        for inst in self.inst.values():
            inst.free()
