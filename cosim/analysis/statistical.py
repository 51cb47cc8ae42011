"""Statistical (equivalent, Gaussian) linearization of a system's non-smooth elements on a random road.

A tangent linearization takes each element's slope at the operating point: a damper at rest sits on
the kink of its map at zero speed, a stop that is hit now and then counts as absent, a tire never
lifts off.  Statistical linearization replaces each element by the linear one with the least mean
square error for the response it actually has, assuming every element's argument Gaussian with the
mean and standard deviation the current linear system gives on the road; the response of the new
linear system changes those standard deviations, so the two are iterated to consistency.

For a Gaussian argument the equivalent coefficient is the expected slope (T. S. Atalik and S. Utku,
"Stochastic linearization of multi-degree-of-freedom non-linear systems", Earthquake Engineering and
Structural Dynamics 4, 1976, 411-420: for jointly Gaussian responses the equivalent linear
coefficients are the expected partial derivatives of the nonlinear function; J. B. Roberts and
P. D. Spanos, Random Vibration and Statistical Linearization, Wiley, 1990, ch. 5):

    k_eq = E[f'(a)] = E[(a - mu) f(a)] / sigma^2.

* ``piecewise_linear`` (dampers with their knees, travel stops, tire lift-off): slope s_0 below the
  first breakpoint b_1 and a change Delta s_i at each b_i, so in closed form with the normal CDF
  Phi,   k_eq = s_0 + sum_i Delta s_i Phi((mu - b_i) / sigma).
* ``bouc_wen`` (interleaf friction), z' = A v - beta |v| z - gamma v |z| with exponent 1: Wen's
  equivalent linearization (Y. K. Wen, "Equivalent linearization for hysteretic systems under random
  excitation", Journal of Applied Mechanics 47, 1980, 150-154, the case n = 1), for zero-mean
  jointly Gaussian v and z with correlation rho, z' = c_e v + k_e z with
      c_e = A - sqrt(2/pi) sigma_z (beta rho + gamma),   k_e = -sqrt(2/pi) sigma_v (beta + gamma rho).

The analysis works on FMUs: an exported FMU lists its declared elements in resources/cosim.json
(``Model.piecewise_linear`` and ``Model.bouc_wen``: the argument as an expression of its states,
inputs and parameters, the breakpoints and slopes or Bouc-Wen coefficients as expressions of
parameters), written from the one declaration that also gives the equations.  How an element
enters the component's Jacobian is measured on the FMU itself: the change of the Jacobian across
one breakpoint, divided by the declared change of slope, is the element's unit contribution U
(a rank-one matrix: where its force goes times its argument's gradient), so the equivalent
Jacobian is J(base) + sum U (k_eq - slope at the base point).  A Bouc-Wen element replaces its
state's derivative row.

The mean moves too: each element's linear stand-in f = E[f] + k_eq (a - mu) has a constant against
the tangent model (an asymmetric damper's mean force, a one-sided stop's push), the equivalent
linear system's static response to those constants is the mean of the response, and the arguments'
means (mu above) follow from it.  Elements that are not declared keep their slope at the operating
point (``switches_near`` lists those near one)."""

from __future__ import annotations

import ast
import math
import re
import warnings
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.special import ndtr

from ..errors import LinearizationError, SwitchNearWarning
from ..modeling.fmu_archive import build_record
from .linear_system import LinearSystem
from .road_spectrum import RoadSpectrum
from .spectral import RoadGrid, covariance

KINDS = ("piecewise_linear", "bouc_wen")
TOLERANCE = 1e-3  # on every argument's standard deviation and mean: the last change, or the error a
# contraction at the last two changes' ratio has left (a time-domain RMS over 300 s is uncertain by about 1 %)
MAX_ITERATIONS = 200
POINTS = 200  # frequencies of the arguments' covariances (spectral's own grid has 1000)
SQRT_2_PI = math.sqrt(2 / math.pi)


# --------------------------------------------------------------------------- expressions

_FUNCTIONS = {"Max": max, "Min": min, "Abs": abs, "sqrt": math.sqrt, "exp": math.exp, "log": math.log,
              "sin": math.sin, "cos": math.cos, "tan": math.tan, "pi": math.pi, "E": math.e}
_NODES = (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Name, ast.Load, ast.Constant, ast.Call, ast.Add, ast.Sub,
          ast.Mult, ast.Div, ast.Pow, ast.USub, ast.UAdd)


def compile_expression(text: str, where: str):
    """A function of a name -> value mapping for an expression the exporter printed (sympy's text of
    arithmetic, Max, Min, Abs and elementary functions); anything else in it is refused."""
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError:
        raise LinearizationError(f"{where}: expression '{text}' cannot be read") from None
    for node in ast.walk(tree):
        if not isinstance(node, _NODES) or (isinstance(node, ast.Call) and not (
                isinstance(node.func, ast.Name) and node.func.id in _FUNCTIONS and not node.keywords)) \
                or (isinstance(node, ast.Constant) and not isinstance(node.value, (int, float))):
            raise LinearizationError(f"{where}: expression '{text}' has {type(node).__name__}, which an "
                                     "element's shape may not")
    code = compile(tree, where, "eval")
    names = sorted({n.id for n in ast.walk(tree) if isinstance(n, ast.Name)} - set(_FUNCTIONS))

    def evaluate(values):
        try:
            return float(eval(code, {"__builtins__": {}, **_FUNCTIONS}, values))  # noqa: S307 (checked above)
        except NameError as exc:
            raise LinearizationError(f"{where}: expression '{text}': {exc}") from None

    evaluate.names = names
    return evaluate


def c_name(name: str) -> str:
    """The C name of an FMU variable, as the exporter writes expressions (cosim/modeling/model.py)."""
    return re.sub(r"[^A-Za-z0-9_]", "_", name)


_DECLARED: dict = {}  # FMU path -> its declared elements, expressions compiled


def declared_elements(path) -> list[dict]:
    """The non-smooth elements an FMU declares in resources/cosim.json (none for other FMUs)."""
    key = str(path)
    if key not in _DECLARED:
        items = build_record(path).get("nonsmooth", [])
        out = []
        for item in items:
            where = f"FMU '{path}': non-smooth element '{item.get('name')}'"
            if item.get("kind") not in KINDS:
                raise LinearizationError(f"{where}: kind '{item.get('kind')}' is not one of {', '.join(KINDS)}")
            shape = dict(item)
            for k, v in item.items():
                if k in ("argument", "velocity", "A", "beta", "gamma"):
                    shape[k] = compile_expression(v, where)
                elif k in ("breakpoints", "slopes"):
                    shape[k] = [compile_expression(x, where) for x in v]
            out.append(shape)
        _DECLARED[key] = out
    return _DECLARED[key]


# --------------------------------------------------------------------------- results


@dataclass
class ElementResult:
    """One element as linearized: its argument's mean and RMS (standard deviation about the mean) on
    the road and the equivalent coefficient; ``at_mean`` is the tangent slope there (None on a kink)."""

    component: str
    name: str
    kind: str
    description: str
    argument_unit: str
    unit: str
    mean: float
    rms: float
    coefficient: float
    at_mean: float | None
    linear: bool  # its slopes are all equal with these parameters: nothing to linearize
    extra: dict = field(default_factory=dict)  # bouc_wen: k_e [1/s], the state's RMS, the correlation

    @property
    def unit_text(self) -> str:
        return "" if self.unit in ("", "1") else " " + self.unit

    @property
    def label(self) -> str:
        return f"{self.component}.{self.name}"

    def as_dict(self) -> dict:
        out = {"element": self.label, "kind": self.kind, "argument_mean": self.mean, "argument_rms": self.rms,
               "argument_unit": self.argument_unit, "coefficient": self.coefficient, "unit": self.unit,
               "tangent_at_mean": self.at_mean, "linear": self.linear}
        out.update(self.extra)
        return out


@dataclass
class StatisticalResult:
    linear_system: LinearSystem
    elements: list  # ElementResult
    iterations: int
    road: RoadSpectrum | None
    blocks: dict = field(default_factory=dict)  # component -> its equivalent (A, B, C, D)

    def table(self) -> str:
        rows = [("element", "argument mean", "argument RMS", "equivalent", "tangent at mean")]
        for e in self.elements:
            if e.linear:
                continue
            tangent = "kink" if e.at_mean is None else f"{e.at_mean:.5g}"
            if e.kind == "bouc_wen":
                rows.append((e.label, f"{e.mean:.4g} {e.argument_unit}", f"{e.rms:.4g} {e.argument_unit}",
                             f"c_e {e.coefficient:.4g}{e.unit_text}, k_e {e.extra['k_e']:.4g} 1/s "
                             f"({e.extra['state']} RMS {e.extra['state_rms']:.3g} {e.extra['state_unit']}, "
                             f"rho {e.extra['correlation']:.3f})", tangent))
            else:
                unit = "" if e.unit in ("", "1") else " " + e.unit
                rows.append((e.label, f"{e.mean:.4g} {e.argument_unit}", f"{e.rms:.4g} {e.argument_unit}",
                             f"{e.coefficient:.5g}{unit}", tangent + (unit if e.at_mean is not None else "")))
        if len(rows) == 1:
            return "no non-smooth element (every declared element is linear with these parameters)"
        widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
        lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
        lines.insert(1, "  ".join("-" * w for w in widths))
        return "\n".join(lines)


# --------------------------------------------------------------------------- elements


class _Element:
    """One declared element of one component instance, its shape evaluated with the instance's parameters."""

    def __init__(self, comp, shape, values, v_op):
        self.comp, self.shape = comp, shape
        self.name, self.kind = shape["name"], shape["kind"]
        self.variables = [c_name(n) for n in comp.states + comp.inputs]
        self.values = values
        self.v_op = v_op

    def gradient(self, fn):
        """(value, gradient over the component's [states; inputs]) of a smooth expression at the operating
        point, by central differences (exact for a linear one, as most arguments are; a leaf's deflection
        rate through its shackle is not)."""
        vals = dict(self.values)
        vals.update(zip(self.variables, map(float, self.v_op)))
        base = fn(vals)
        scale = np.concatenate([self.comp.state_nominals, np.ones(len(self.comp.inputs))])
        g = np.zeros(len(self.variables))
        for j, name in enumerate(self.variables):
            if name in fn.names:
                h = 1e-6 * max(abs(self.v_op[j]), scale[j])
                vals[name] = self.v_op[j] + h
                up = fn(vals)
                vals[name] = self.v_op[j] - h
                g[j] = (up - fn(vals)) / (2 * h)
                vals[name] = float(self.v_op[j])
        return base, g


class _PiecewiseLinear(_Element):
    def __init__(self, comp, shape, values, v_op):
        super().__init__(comp, shape, values, v_op)
        self.mean, self.g = self.gradient(shape["argument"])
        self.b = np.array([fn(values) for fn in shape["breakpoints"]])
        self.s = np.array([fn(values) for fn in shape["slopes"]])
        where = f"component '{comp.name}': element '{self.name}'"
        if np.any(np.diff(self.b) < 0):
            raise LinearizationError(f"{where}: breakpoints {self.b.tolist()} must not decrease")
        self.a_op = self.mean  # the argument at the static equilibrium; self.mean moves with the response
        self.ds = np.diff(self.s)
        self.nonlinear = bool(np.any(np.abs(self.ds) > 1e-12 * max(1.0, np.max(np.abs(self.s)))))
        self.rows = [self.g]
        # a standard deviation this small against the breakpoints is zero (rounding), not a change
        self.floors = [1e-9 * max(float(np.max(np.abs(self.b))), abs(self.mean), 1e-300)]

    def slope_at(self, a):
        return self.s[int(np.searchsorted(self.b, a, side="right"))]

    def coefficient(self, mean, std):
        if std > 0:
            return float(self.s[0] + self.ds @ ndtr((mean - self.b) / std))
        return float(self.s[0] + self.ds @ np.where(mean > self.b, 1.0, np.where(mean < self.b, 0.0, 0.5)))

    def ramps(self, a):
        """f(a) - f(0) up to a constant: s_0 a + sum_i Delta s_i max(0, a - b_i)."""
        return self.s[0] * a + self.ds @ np.maximum(0.0, a - self.b)

    def mean_force(self, mean, std):
        """E[f(a)] for Gaussian a, up to the same constant as ``ramps``: E[max(0, a - b)] = sigma phi(u) +
        (mu - b) Phi(u), u = (mu - b) / sigma."""
        if std <= 0:
            return self.ramps(mean)
        u = (mean - self.b) / std
        return self.s[0] * mean + self.ds @ (std * np.exp(-u * u / 2) / math.sqrt(2 * math.pi) + (mean - self.b) * ndtr(u))

    def constant(self):
        """The linear element's constant against the tangent model about the equilibrium:
        E[f] - f(a_op) - k_eq (mu - a_op), to be multiplied by where the force goes (c)."""
        return self.mean_force(self.mean, self.std) - self.ramps(self.a_op) - self.k_eq * (self.mean - self.a_op)

    def prepare(self, jacobian, J0, v0, scale, others):
        """The unit contribution U from the Jacobian's change across the breakpoint of largest slope change,
        crossed along a direction that leaves the arguments of the component's ``others`` (gradients)
        unchanged where it can (a tire's lift-off of force and of deflection lie a nanometre apart)."""
        self.base = float(self.shape["argument"]({**self.values, **dict(zip(self.variables, v0))}))
        self.s_base = self.slope_at(self.base)
        eps = 1e-6 * max(np.max(np.abs(self.b)), float(np.abs(self.g) @ scale), 1e-12)
        # breakpoints closer than eps act as one (a bilinear damper's knees set equal)
        groups = []
        for i, b in enumerate(self.b):
            if groups and b - self.b[groups[-1][-1]] <= 2 * eps:
                groups[-1].append(i)
            else:
                groups.append([i])
        jumps = [float(self.ds[g].sum()) for g in groups]
        k = int(np.argmax(np.abs(jumps)))
        at = float(np.mean(self.b[groups[k]]))
        d = self.g.copy()
        if len(others):
            O = np.array(others)
            d = d - O.T @ np.linalg.lstsq(O @ O.T, O @ d, rcond=None)[0]
            if abs(d @ self.g) <= 1e-9 * float(self.g @ self.g):  # collinear with another: cross along g
                d = self.g.copy()
        gd = float(d @ self.g)
        if gd == 0:
            raise LinearizationError(f"component '{self.comp.name}': element '{self.name}': its argument does not "
                                     "depend on any state or input")
        lo, hi = self.b[groups[k][0]] - eps, self.b[groups[k][-1]] + eps
        # crossed when first needed: a stop the response never reaches costs no Jacobian
        self._crossing = (jacobian, v0 + d * (lo - self.base) / gd, v0 + d * (hi - self.base) / gd, jumps[k])
        self.U = self.c = None
        self.kink = at

    def unit_contribution(self):
        if self.U is None:
            jacobian, v_lo, v_hi, jump = self._crossing
            self.U = (jacobian(v_hi) - jacobian(v_lo)) / jump
            self.c = self.U @ self.g / float(self.g @ self.g)  # U = c g^T: where the element's force goes
            jacobian.restore()
        return self.U

    def moved(self) -> bool:
        """Whether the equivalent slope differs from the base point's by more than rounding."""
        return abs(self.k_eq - self.s_base) > 1e-9 * float(np.max(np.abs(self.s)))

    def contribution(self, cov):
        std = math.sqrt(max(cov[0, 0], 0.0))
        self.std = std
        self.k_eq = self.coefficient(self.mean, std)
        return self.unit_contribution() * (self.k_eq - self.s_base) if self.moved() else 0.0

    def result(self):
        scale = max(np.max(np.abs(self.b)), 1e-300)
        on_kink = bool(np.any(np.abs(self.mean - self.b) <= 1e-9 * scale))
        sh = self.shape
        return ElementResult(self.comp.name, self.name, self.kind, sh.get("description", ""),
                             sh.get("argument_unit", ""), sh.get("unit", ""), float(self.mean),
                             float(getattr(self, "std", 0.0)),
                             float(getattr(self, "k_eq", self.coefficient(self.mean, 0.0))),
                             None if on_kink else float(self.slope_at(self.mean)), not self.nonlinear)


class _BoucWen(_Element):
    def __init__(self, comp, shape, values, v_op):
        super().__init__(comp, shape, values, v_op)
        where = f"component '{comp.name}': element '{self.name}'"
        if shape["state"] not in comp.states:
            raise LinearizationError(f"{where}: state '{shape['state']}' is not a continuous state of the FMU")
        self.row = comp.states.index(shape["state"])
        self.mean, self.g = self.gradient(shape["velocity"])
        self.A, self.beta, self.gamma = (shape[k](values) for k in ("A", "beta", "gamma"))
        e = np.zeros(len(self.variables))
        e[self.row] = 1.0
        self.e = e
        # A = 0 (no friction band): z stays at its start, 0, whatever the motion
        self.nonlinear = (self.beta != 0 or self.gamma != 0) and self.A != 0
        self.rows = [self.g, e]
        bound = abs(self.A) / (abs(self.beta) + abs(self.gamma)) if self.nonlinear else 0.0  # |z| stays below
        self.floors = [1e-12, 1e-9 * bound]

    def prepare(self, jacobian, J0, v0, scale, others):
        pass

    def gains(self, cov):
        sv, sz = (math.sqrt(max(cov[k, k], 0.0)) for k in (0, 1))
        rho = cov[0, 1] / (sv * sz) if sv > 0 and sz > 0 else 0.0
        c_e = self.A - SQRT_2_PI * sz * (self.beta * rho + self.gamma)
        k_e = -SQRT_2_PI * sv * (self.beta + self.gamma * rho)
        self.std, self.state_std, self.rho, self.c_e, self.k_e = sv, sz, rho, c_e, k_e
        return c_e, k_e

    def apply(self, J, cov):
        c_e, k_e = self.gains(cov)
        J[self.row] = c_e * self.g + k_e * self.e

    def result(self):
        sh = self.shape
        v_unit = self.comp.units.get(sh["state"], "")
        # c_e: state unit per velocity unit (m/s, the velocity of every element here)
        c_unit = "1" if v_unit in ("m", "") else f"{v_unit}.s/m"
        return ElementResult(self.comp.name, self.name, self.kind, sh.get("description", ""), "m/s", c_unit,
                             float(self.mean), float(getattr(self, "std", 0.0)), float(getattr(self, "c_e", self.A)),
                             None, not self.nonlinear,
                             {"k_e": float(getattr(self, "k_e", 0.0)), "state": sh["state"], "state_unit": v_unit,
                              "state_rms": float(getattr(self, "state_std", 0.0)),
                              "correlation": float(getattr(self, "rho", 0.0))})


_CLASSES = {"piecewise_linear": _PiecewiseLinear, "bouc_wen": _BoucWen}


def _parameter_values(comp) -> dict:
    """C name -> value of every Real and Integer parameter (set and calculated) of a started instance."""
    out = {}
    for kind, getter in (("Real", comp.fmu.getReal), ("Integer", comp.fmu.getInteger)):
        vs = [v for v in comp.md.modelVariables
              if v.type == kind and v.causality in ("parameter", "calculatedParameter")]
        if vs:
            out.update(zip((c_name(v.name) for v in vs), map(float, getter([v.valueReference for v in vs]))))
    return out


# --------------------------------------------------------------------------- the iteration


class StatisticalLinearizer:
    """Statistical linearization of the declared non-smooth elements of a Linearizer's system on ``road``.

    ``linearize`` linearizes about the static equilibrium, then iterates: the covariance of every
    element's argument from the current linear system on the road (cosim.analysis.spectral), the
    equivalent coefficients from it, the components' Jacobians with them, the connected system
    again; until no argument's standard deviation changes by more than ``tolerance`` (relative)."""

    def __init__(self, linearizer, road: RoadSpectrum, tolerance=TOLERANCE, max_iterations=MAX_ITERATIONS,
                 points=POINTS, wheels=None, mean_shift=True):
        """``mean_shift=False`` keeps every argument's mean at the static equilibrium."""
        self.mean_shift = mean_shift
        self.linearizer, self.road = linearizer, road
        self.tolerance, self.max_iterations, self.points, self.wheels = tolerance, max_iterations, points, wheels
        # the arguments' covariances on ``points`` frequencies: 200 give the bus's element RMS within 2e-4
        # of 3000 (a fifth of the 1e-3 tolerance); the outputs' RMS are spectral()'s, on its own grid
        self.grid = RoadGrid.of(road, points)

    def linearize(self, parameters=None) -> StatisticalResult:
        lz = self.linearizer
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", SwitchNearWarning)
            lin0 = lz.linearize(parameters=parameters)
        comps, x, u = lz.point
        elements, by_comp = [], {}
        for c in comps:
            shapes = declared_elements(c.path)
            if not shapes:
                continue
            values = _parameter_values(c)
            v_op = np.concatenate([x[lz.x_slices[c.name]], u[lz.u_slices[c.name]]])
            found = [_CLASSES[s["kind"]](c, s, values, v_op) for s in shapes]
            elements += found
            by_comp[c.name] = (c, v_op, [e for e in found if e.nonlinear])
        # a switch of an undeclared element is still worth a warning; declared ones are handled here
        kept = [s for s in lin0.switches_near if s.split(":", 1)[0] not in by_comp]
        for w in caught:
            if kept:
                warnings.warn(SwitchNearWarning("; ".join(kept)), stacklevel=2)
                break
        base = {name: self._base(c, v_op, mine) for name, (c, v_op, mine) in by_comp.items() if mine}
        fixed = {}
        for name, (c, v_op, mine) in by_comp.items():
            # a hysteretic state that drives nothing (a friction band F_c = 0) needs no linearization
            for e in mine:
                if isinstance(e, _BoucWen) and not np.any(np.delete(base[name][:, e.row], e.row)):
                    e.nonlinear = False
            by_comp[name] = (c, v_op, [e for e in mine if e.nonlinear])
            if name in base:
                # a hysteresis left linear keeps its row at the operating point itself (at rest: z' = 0), not
                # the offset base point's |v| / beta nor what a damper's kink at the same speed adds to it
                op = np.block([[lz.blocks[name][0], lz.blocks[name][1]], [lz.blocks[name][2], lz.blocks[name][3]]])
                fixed[name] = [(e.row, op[e.row]) for e in elements
                               if e.comp is c and isinstance(e, _BoucWen) and not e.nonlinear]
        active = [e for e in elements if e.nonlinear]
        if not active:
            return StatisticalResult(lin0, [e.result() for e in elements], 0, self.road, dict(lz.blocks))

        blocks = dict(lz.blocks)
        std = means = None
        relax, change = 1.0, np.inf
        for iteration in range(1, self.max_iterations + 1):
            for name, J0 in base.items():
                c, _, mine = by_comp[name]
                J = J0.copy()
                if iteration > 1:
                    for e in mine:
                        if isinstance(e, _PiecewiseLinear):
                            J += e.contribution(e.cov)
                    for e in mine:
                        if isinstance(e, _BoucWen):
                            e.apply(J, e.cov)
                for row, values in fixed.get(name, []):
                    J[row] = values
                blocks[name] = _split(J, c.n)
            lin = lz.assemble(blocks, lin0.operating_point, outputs=False)
            cov_all = self._covariance(lin, active, self.grid)
            if iteration > 1 and self.mean_shift:
                self._shift_means(lin, active)
            new_std = np.sqrt(np.maximum(np.diag(cov_all), 0.0))
            new_means = np.array([e.mean for e in active])
            if std is not None:
                floor = np.concatenate([e.floors for e in active])
                arg_std = np.array([max(new_std[e.index.start], e.floors[0]) for e in active])
                last, change = change, max(np.max(np.abs(new_std - std) / np.maximum(std, floor)),
                                           np.max(np.abs(new_means - means) / arg_std))
                # a contraction's remaining error is about change r / (1 - r), r the ratio of two changes
                ratio = change / last if np.isfinite(last) and last > 0 else 1.0
                left = change * ratio / (1 - ratio) if ratio < 0.9 else np.inf
                if min(change, left) <= self.tolerance * relax:  # a damped step moves less: judge its full size
                    break
                if change > 0.9 * last:  # oscillating about the fixed point (a hysteretic element): damp it
                    relax = max(0.1, relax / 2)
            for e in active:
                new = cov_all[e.index, e.index]
                e.cov = new if iteration == 1 else relax * new + (1 - relax) * e.cov
            std, means = new_std, new_means
        else:
            raise LinearizationError(f"{lz.system.where()}: statistical linearization did not settle in "
                                     f"{self.max_iterations} iterations (largest relative change {change:.3g})")
        for e in active:
            e.cov = cov_all[e.index, e.index]
        lin = lz.assemble(blocks, lin0.operating_point)
        # the coefficients reported are those of the last system, at the standard deviations it gives
        for e in active:
            if isinstance(e, _PiecewiseLinear):
                e.contribution(e.cov)
            else:
                e.gains(e.cov)
        op = replace(lin0.operating_point, source=lin0.operating_point.source + (
            f", statistical linearization of {len(active)} elements on the road ({iteration} iterations)"))
        lin.operating_point = op
        lin.switches_near = kept
        return StatisticalResult(lin, [e.result() for e in elements], iteration, self.road, dict(blocks))

    def _shift_means(self, lin, active):
        """The mean response of the equivalent linear system to the elements' constants (an asymmetric
        damper's mean force, a one-sided stop's push), and the arguments' means it gives."""
        lz = self.linearizer
        terms = {}
        for e in active:
            if isinstance(e, _PiecewiseLinear) and e.U is not None:  # else at its base slope: no constant either
                r = e.c * e.constant()
                tx, ty = terms.get(e.comp.name, (0.0, 0.0))
                terms[e.comp.name] = (tx + r[:e.comp.n], ty + r[e.comp.n:])
        if not terms:
            return
        rx, u_const = lz.constant_response(terms)
        try:
            dx = -np.linalg.solve(lin.A, rx)
        except np.linalg.LinAlgError:  # a state nothing moves (a friction state without a band)
            dx = -np.linalg.lstsq(lin.A, rx, rcond=None)[0]
        du = lz._state_to_inputs @ dx + u_const
        for e in active:
            if isinstance(e, _PiecewiseLinear):
                c = e.comp
                e.mean = e.a_op + e.g[:c.n] @ dx[lz.x_slices[c.name]] + e.g[c.n:] @ du[lz.u_slices[c.name]]

    def _base(self, c, v_op, mine):
        """The component's Jacobian a little off the operating point (no argument exactly on a kink, so
        each element's slope there is known) and each element's unit contribution."""
        lz = self.linearizer
        jac = lz._jacobian(c)
        n = c.n
        scale = np.concatenate([c.state_nominals, np.maximum(1.0, np.abs(v_op[n:]))])
        golden = (np.arange(len(v_op)) * 0.6180339887 + 0.31) % 1.0 + 0.5
        v0 = v_op + 1e-7 * scale * golden

        def full(v):
            A, B, C, D = jac.matrices(c, v[:n], v[n:])
            return np.block([[A, B], [C, D]])

        full.restore = lambda: c.set_point(v_op[:n], v_op[n:])

        J0 = full(v0)
        for e in mine:
            others = [o.g for o in mine if o is not e and isinstance(o, _PiecewiseLinear)
                      and abs(o.g @ e.g) < 0.999999 * np.linalg.norm(o.g) * np.linalg.norm(e.g)]
            e.prepare(full, J0, v0, scale, others)
        c.set_point(v_op[:n], v_op[n:])
        return J0

    def _covariance(self, lin, active, grid):
        lz = self.linearizer
        rows_C, rows_D, rows_D1 = [], [], []
        k = 0
        for e in active:
            c = e.comp
            Cu, Du, Du1 = lz.input_rows(c.name)
            xs = lz.x_slices[c.name]
            e.index = slice(k, k + len(e.rows))
            for g in e.rows:
                Cr = np.zeros(lz.nx)
                Cr[xs] = g[:c.n]
                Cr += g[c.n:] @ Cu
                rows_C.append(Cr)
                rows_D.append(g[c.n:] @ Du)
                rows_D1.append(g[c.n:] @ Du1)
                k += 1
        names = [f"argument {i}" for i in range(k)]
        tracked = replace(lin, C=np.array(rows_C), D=np.array(rows_D), D_rate=np.array(rows_D1), outputs=names)
        return covariance(tracked, self.road, names, self.wheels, grid=grid)


def _split(J, n):
    return J[:n, :n], J[:n, n:], J[n:, :n], J[n:, n:]
