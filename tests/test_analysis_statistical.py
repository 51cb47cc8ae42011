"""Statistical linearization (cosim/analysis/statistical.py): the equivalent gains against their
definition by quadrature, the declared shapes against the equations they stand for, the shapes an
exported FMU carries, and the equivalent linear system's RMS against time-domain runs.

A time-domain RMS over T seconds has the relative standard deviation 0.5 sqrt(integral S^2 df / T) /
integral S df (Bendat & Piersol, Random Data, 4th ed., eq. 8.119); the runs here are 100 s and allow
four of these plus 3 % (the method's own error, measured by bench/linearize.py --statistical: up to
1.8 % with the bilinear damper in 300 s, 2.8 % for the soft stop's travel in 1200 s)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import sympy as sp
from scipy import integrate, stats
from scipy.integrate import trapezoid

import fmus
from cosim.analysis import Linearizer
from cosim.analysis.road_spectrum import RoadSpectrum
from cosim.analysis.spectral import spectral
from cosim.analysis.statistical import StatisticalLinearizer, _BoucWen, _PiecewiseLinear, declared_elements
from cosim.errors import DeclarationError, LinearizationError
from cosim.modeling.model import Model
from cosim.simulation.simulate import simulate
from cosim.systems import build, resolve
from fmus import damper
from fmus.vehicles.layout import quarter_car
from orchestrator.systems import vehicle_system

from test_analysis_spectral import cosim, cosim_here

ROAD = {"profile": "iso8608", "iso.class": 3, "speed": 20.0, "random.seed": 2}
OUTPUTS = ["body.body.a", "tire.tire.F", "car.travel"]
BILINEAR = {f"car.{k}": v for k, v in damper.bilinear(3000, 800, 0.1, 1200, 400, 0.1).items()}


def element(kind, **shape):
    """An element object without an FMU: shape values given, the argument a state of its own."""
    e = (_PiecewiseLinear if kind == "piecewise_linear" else _BoucWen).__new__(
        _PiecewiseLinear if kind == "piecewise_linear" else _BoucWen)
    for k, v in shape.items():
        setattr(e, k, v)
    return e


# ------------------------------------------------------------------ the gains


@pytest.mark.parametrize("mean, std", [(0.0, 0.3), (0.05, 0.02), (-0.4, 0.1), (0.12, 1e-3)])
def test_piecewise_linear_gain_is_the_expected_slope_and_stein_s_ratio(mean, std):
    """k_eq = s_0 + sum Delta s_i Phi((mu - b_i) / sigma) equals E[f'(a)] and E[(a - mu) f(a)] / sigma^2,
    and E[f(a)] its closed form, by quadrature over the Gaussian density."""
    b = np.array([-0.3, -0.1, 0.0, 0.1, 0.3])
    s = np.array([800.0, 900.0, 3000.0, 1200.0, 500.0, 400.0])
    e = element("piecewise_linear", b=b, s=s, ds=np.diff(s))

    def f(a):
        return e.ramps(a)

    pdf = stats.norm(mean, std).pdf
    lo, hi = mean - 12 * std, mean + 12 * std
    points = [p for p in b if lo < p < hi]
    slope = integrate.quad(lambda a: e.slope_at(a) * pdf(a), lo, hi, points=points, limit=200)[0]
    stein = integrate.quad(lambda a: (a - mean) * f(a) * pdf(a), lo, hi, points=points, limit=200)[0] / std**2
    mean_f = integrate.quad(lambda a: f(a) * pdf(a), lo, hi, points=points, limit=200)[0]
    k = e.coefficient(mean, std)
    assert k == pytest.approx(slope, rel=1e-8)
    assert k == pytest.approx(stein, rel=1e-7)
    assert e.mean_force(mean, std) == pytest.approx(mean_f, rel=1e-8, abs=1e-9 * s.max() * std)


@pytest.mark.parametrize("rho", [0.0, 0.5, -0.3, 0.9])
def test_bouc_wen_gains_are_wen_s_expected_derivatives(rho):
    """c_e = E[dg/dv], k_e = E[dg/dz] for g = A v - beta |v| z - gamma v |z| over a zero-mean Gaussian
    (v, z) (Wen 1980), by quadrature over the joint density."""
    sv, sz, A, beta, gamma = 0.05, 8e-4, 1.0, 400.0, 250.0
    e = element("bouc_wen", A=A, beta=beta, gamma=gamma)
    cov = np.array([[sv**2, rho * sv * sz], [rho * sv * sz, sz**2]])
    c_e, k_e = e.gains(cov)
    # the density written out for the quadrature's many scalar calls (with scipy's frozen pdf the case
    # rho = 0.9 took 2.0 s, now 0.15 s), checked against scipy's
    inv, norm = np.linalg.inv(cov), 1.0 / (2 * math.pi * math.sqrt(np.linalg.det(cov)))

    def pdf(v, z):
        return norm * math.exp(-0.5 * (inv[0, 0] * v * v + 2 * inv[0, 1] * v * z + inv[1, 1] * z * z))

    for v, z in ((0.0, 0.0), (sv, -sz), (-2 * sv, 0.5 * sz)):
        assert pdf(v, z) == pytest.approx(stats.multivariate_normal([0, 0], cov).pdf([v, z]), rel=1e-12)

    def expect(fn):
        return sum(integrate.dblquad(lambda z, v: fn(v, z) * pdf(v, z), *v_range, *z_range, epsabs=1e-12)[0]
                   for v_range in ((-8 * sv, 0), (0, 8 * sv)) for z_range in ((-8 * sz, 0), (0, 8 * sz)))

    assert c_e == pytest.approx(expect(lambda v, z: A - beta * np.sign(v) * z - gamma * abs(z)), rel=1e-5, abs=1e-9)
    assert k_e == pytest.approx(expect(lambda v, z: -beta * abs(v) - gamma * v * np.sign(z)), rel=1e-5, abs=1e-6)


# ------------------------------------------------------------------ the declarations


@pytest.mark.parametrize("name", ["QuarterCar", "SplitCarrier", "LeafEquivalent", "LeafSpring", "SolidAxle", "Tire"])
def test_declared_shape_is_the_equation(name):
    """Each declared piecewise-linear element's breakpoints and slopes reproduce its expression at random
    parameters (a non-trivial damper map) and arguments, up to a constant."""
    model = fmus.get(name)
    rng = np.random.default_rng(7)
    values = {}
    for v in model.variables:
        if v.kind == "parameter" and v.type == "Real":
            values[v.symbol] = v.start
    for key in ("damper.rebound", "damper.compression"):
        if f"{key}.d_low" in {v.name for v in model.variables}:
            for slope in damper.SLOPES:
                values[model[f"{key}.{slope}"].symbol] = float(rng.uniform(0, 3000))
            values[model[f"{key}.v_knee1"].symbol], values[model[f"{key}.v_knee2"].symbol] = 0.08, 0.25
    items = [e for e in model.nonsmooth if e["kind"] == "piecewise_linear"]
    assert items
    for e in items:
        arg = model._inlined(e["argument"]).subs(values)
        expr = model._inlined(e["expression"]).subs(values)
        moving = sorted(arg.free_symbols, key=str)
        b = np.array([float(x.subs(values)) for x in e["breakpoints"]])
        s = np.array([float(x.subs(values)) for x in e["slopes"]])
        f = sp.lambdify(moving, expr)
        a = sp.lambdify(moving, arg)
        shape = element("piecewise_linear", b=b, s=s, ds=np.diff(s))
        span = max(1.0, np.abs(b).max())
        pts = [rng.normal(0, span, len(moving)) for _ in range(60)]
        got = np.array([f(*p) for p in pts])
        want = np.array([shape.ramps(a(*p)) for p in pts])
        assert np.ptp(got - want) <= 1e-9 * max(1.0, np.abs(got).max()), (name, e["name"])


def test_a_shape_that_moves_or_an_argument_with_a_kink_is_refused():
    m = Model("Bad")
    x = m.state("x", nominal=1.0)
    k = m.parameter("k", 1.0)
    m.derivative(x, m.piecewise_linear("kinked", sp.Max(0, sp.Abs(x) - 1), sp.Abs(x), [1], [0, 1]))
    with pytest.raises(DeclarationError, match="'kinked'.*not smooth"):
        m.nonsmooth_json()
    m = Model("Bad2")
    x = m.state("x", nominal=1.0)
    m.derivative(x, m.piecewise_linear("moving", sp.Max(k * 0 + x, 0), x, [x], [0, 1]))
    with pytest.raises(DeclarationError, match="'moving'.*breakpoints depends on x"):
        m.nonsmooth_json()


def test_an_exported_fmu_carries_its_elements(core_fmus):
    found = {e["name"]: e for e in declared_elements(core_fmus["QuarterCar"])}
    assert set(found) == {"stop", "damper"}
    values = {"stop_rebound": -0.08, "stop_bump": 0.08, "stop_c": 5e5}
    assert [fn(values) for fn in found["stop"]["breakpoints"]] == [-0.08, 0.08]
    assert found["stop"]["argument"]({"hub_z": 0.03, "mount_z": 0.01}) == pytest.approx(0.02)
    tire = {e["name"] for e in declared_elements(core_fmus["Tire"])}
    assert tire == {"lift_off", "lift_off.deflection"}
    assert declared_elements(core_fmus["QuarterBody"]) == []


def test_an_expression_with_anything_but_arithmetic_is_refused():
    from cosim.analysis.statistical import compile_expression

    assert compile_expression("Max(0, a - 2*b)", "here")({"a": 5.0, "b": 1.0}) == 3.0
    with pytest.raises(LinearizationError, match="here: expression"):
        compile_expression("__import__('os').getcwd()", "here")
    with pytest.raises(LinearizationError, match="Attribute"):
        compile_expression("a.real", "here")


# ------------------------------------------------------------------ against the time domain


def relative_std_of_rms(f, S, T):
    return 0.5 * np.sqrt(trapezoid(S**2, f) / T) / trapezoid(S, f)


def check_against_run(params, fmu_dir, T=100.0, settle=5.0, corner="QuarterCar", road=ROAD):
    system = vehicle_system(quarter_car(corner, parameters=params), road=road, evaluation=False, stop_time=T)
    resolved = resolve(build(system, fmu_dir))
    road = RoadSpectrum.iso_class(road["iso.class"], road["speed"])
    with Linearizer(resolved, outputs=OUTPUTS, check_switches=False) as lz:
        tangent = lz.linearize()
        result = StatisticalLinearizer(lz, road).linearize()
    res = spectral(result.linear_system, road, OUTPUTS)
    frame = simulate(resolved, record=OUTPUTS, output_interval=0.002)
    kept = frame[frame["time"] >= settle]
    for name in OUTPUTS:
        x = kept[name].to_numpy()
        measured = np.std(x - x.mean())
        tol = 4 * relative_std_of_rms(res.frequencies, res.psd[name], T - settle) + 0.03
        assert res.rms[name] == pytest.approx(measured, rel=tol), (name, measured, res.rms[name], tol)
    return result, tangent, res, kept


def test_bilinear_damper_quarter_car_matches_the_time_domain_where_the_tangent_fails(fmu_dir):
    result, tangent, res, _ = check_against_run(BILINEAR, fmu_dir)
    d = next(e for e in result.elements if e.label == "car.damper")
    # the damper sits on its kink at rest, where the tangent slope is not a damping at all
    assert d.at_mean is None
    # linearized at its own RMS rate (0.31 m/s, beyond both knees): between the high- and low-speed slopes
    assert 0.2 < d.rms < 0.5
    assert 400 < d.coefficient < 3000
    assert spectral(tangent, RoadSpectrum.iso_class("C", 20.0), ["body.body.a"]).rms["body.body.a"] > \
        5 * res.rms["body.body.a"]


def test_one_sided_stop_that_is_hit_moves_the_mean_and_matches_the_time_domain(fmu_dir):
    """An elastomer bump stop (100 kN/m, 5 times the spring) 15 mm from design, about one travel RMS."""
    result, _, _, kept = check_against_run({"car.stop.bump": 0.015, "car.stop.c": 1e5}, fmu_dir)
    stop = next(e for e in result.elements if e.label == "car.stop")
    assert stop.coefficient > 0.05 * 1e5  # engaged a good part of the time
    # it pushes the mean travel into rebound: the run's mean, within four standard errors of batch means
    batches = np.array_split(kept["car.travel"].to_numpy(), 10)
    means = np.array([b.mean() for b in batches])
    se = means.std(ddof=1) / math.sqrt(len(means))
    assert stop.mean < 0 and kept["car.travel"].mean() < 0
    assert stop.mean == pytest.approx(kept["car.travel"].mean(), abs=4 * se + 0.1 * abs(stop.mean))


def test_leaf_friction_quarter_car_matches_the_time_domain_where_the_stuck_leaf_does_not(fmu_dir):
    """A LeafSpring corner with a 250 N interleaf friction band (Bouc-Wen form of the exponential
    envelope) on class A at 60 km/h: at rest the tangent sees the stuck leaf (F_c / beta more rate)."""
    road = {"profile": "iso8608", "iso.class": 1, "speed": 60 / 3.6, "random.seed": 2}
    result, tangent, res, _ = check_against_run({"body.m": 483.5, "car.friction.F_c": 250.0}, fmu_dir,
                                                corner="LeafSpring", road=road)
    friction = next(e for e in result.elements if e.label == "car.friction")
    assert friction.kind == "bouc_wen" and 0 < friction.extra["state_rms"] < 250.0  # inside the band
    assert friction.extra["k_e"] < 0 and 0 < friction.extra["correlation"] < 1
    stuck = spectral(tangent, RoadSpectrum.iso_class("A", 60 / 3.6), ["body.body.a"]).rms["body.body.a"]
    assert stuck > 1.25 * res.rms["body.body.a"]


# ------------------------------------------------------------------ commands


def test_spectral_and_modes_report_each_element(tmp_path):
    args = [f"-p{k}={v}" for k, v in BILINEAR.items()]
    res = cosim("spectral", "systems/lev_quarter.toml", "--json", *args)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["linearization"]["method"] == "statistical" and out["linearization"]["road"]["from_system"]
    d = next(e for e in out["linearization"]["elements"] if e["element"] == "car.damper")
    assert d["argument_unit"] == "m/s" and d["unit"] == "N.s/m" and d["tangent_at_mean"] is None
    assert 400 < d["coefficient"] < 3000 and d["argument_rms"] > 0.1
    # the rest in this process (cli.main): `cosim spectral` ran as typed just above, `cosim modes` in test_analysis_spectral
    tangent = json.loads(cosim_here("spectral", "systems/lev_quarter.toml", "--json", "--linearization", "tangent",
                                    *args).stdout)
    assert tangent["linearization"] == {"method": "tangent"}
    res = cosim_here("modes", "systems/lev_quarter.toml", *args, "--road-class", "B")
    assert res.returncode == 0, res.stderr
    assert "car.damper" in res.stdout and "kink" in res.stdout and "statistical linearization" in res.stdout
    found = json.loads(cosim_here("modes", "systems/lev_quarter.toml", "--json", *args).stdout)["modes"]
    # the body mode is damped by the equivalent damper, not by the zero slope at the kink
    assert found[0]["dominant"] == ["body heave"] and found[0]["damping_ratio"] > 0.1


def test_a_helper_used_twice_declares_two_elements():
    """A solid axle's two dampers from one damper map: the second is numbered, not refused."""
    m = Model("TwoDampers")
    x, y = m.state("x", nominal=1.0), m.state("y", nominal=1.0)
    f = damper.declare(m)
    m.derivative(x, -f(x))
    m.derivative(y, -f(y, name="right.damper"))
    m.output("both", f(x + y))
    assert [e["name"] for e in m.nonsmooth_json()] == ["damper", "right.damper", "damper.2"]
