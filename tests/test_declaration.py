"""Mistakes in a declaration raise a DeclarationError naming the model and the variable."""

import pytest
import sympy as sp

from cosim import DeclarationError, Model, units
from cosim.modeling.layout import build


def corner():
    m = Model("Corner")
    k = m.parameter("k", 1000.0, unit="N/m", min=0.0)
    x = m.state("x", unit="m")
    v = m.state("v", unit="m/s")
    m.derivative(x, v)
    return m, k, x, v


def test_undeclared_symbol_in_an_equation():
    m, k, x, v = corner()
    stray = sp.Symbol("mass")
    m.derivative(v, -k * x / stray)
    with pytest.raises(DeclarationError, match=r"Corner: the equation of 'v' uses mass, which no parameter"):
        m.check()


def test_duplicate_name():
    m, *_ = corner()
    with pytest.raises(DeclarationError, match=r"Corner: variable 'k' is declared twice"):
        m.parameter("k", 1.0)


def test_names_that_become_the_same_c_identifier():
    m = Model("Clash")
    m.input("hub.z")
    with pytest.raises(DeclarationError, match=r"clashes with 'hub.z'"):
        m.input("hub_z")


def test_output_without_equation():
    m, k, x, v = corner()
    m.derivative(v, -k * x)
    m.output("spring.F")
    with pytest.raises(DeclarationError, match=r"Corner: output 'spring.F' has no equation"):
        m.check()


def test_state_without_derivative():
    m, *_ = corner()
    with pytest.raises(DeclarationError, match=r"Corner: state 'v' has no derivative equation"):
        m.check()


def test_min_greater_than_max():
    m = Model("Bounds")
    with pytest.raises(DeclarationError, match=r"Bounds: variable 'c': min = 5 is greater than max = 1"):
        m.parameter("c", 2.0, min=5, max=1)


@pytest.mark.parametrize("start, bounds", [(-1.0, dict(min=0.0)), (11.0, dict(max=10.0))])
def test_start_outside_its_range(start, bounds):
    m = Model("Bounds")
    with pytest.raises(DeclarationError, match=r"Bounds: variable 'mass': start = .* is outside"):
        m.parameter("mass", start, **bounds)


def test_unknown_unit():
    m = Model("Units")
    with pytest.raises(DeclarationError, match=r"Units: variable 'k'.*'lbf' is not a known unit"):
        m.parameter("k", 1.0, unit="lbf/in")


def test_equations_referring_to_each_other_in_a_cycle():
    m = Model("Loop")
    a = m.output("a")
    b = m.output("b", a + 1)
    m.equation(a, b * 2)
    with pytest.raises(DeclarationError, match=r"cycle: a -> b -> a|cycle: b -> a -> b"):
        m.check()


def test_real_output_given_a_condition():
    m = Model("Kind")
    x = m.input("x")
    m.output("y", x > 0)
    with pytest.raises(DeclarationError, match=r"'y' is Real but its equation is a condition"):
        m.check()


def test_reserved_c_name():
    m = Model("Reserved")
    with pytest.raises(DeclarationError, match=r"reserved by the generated C code"):
        m.parameter("double", 1.0)


def test_outputs_used_in_other_equations_are_inlined():
    m, k, x, v = corner()
    F = m.output("spring.F", -k * x, unit="N")
    m.derivative(v, F / 2)
    lay = build(m)
    der_v = next(d for d in lay.derivatives if d.name == "der(v)")
    assert sp.simplify(der_v.expr - (-k * x / 2)) == 0


def test_rk4_substep_bound_from_the_fastest_eigenvalue():
    m, k, x, v = corner()
    m.derivative(v, -k * x / 0.1)  # omega = 100 rad/s
    lay = build(m)
    assert lay.spectral_radius_nominal == pytest.approx(100.0, rel=1e-12)
    assert lay.solver_max_step.start == pytest.approx(0.2 / 100.0, rel=1e-12)


@pytest.mark.parametrize("name, factor, base", [
    ("N.s/m", 1.0, {"kg": 1, "s": -1}),
    ("m/s2", 1.0, {"m": 1, "s": -2}),
    ("kN/mm", 1e6, {"kg": 1, "s": -2}),
    ("GPa", 1e9, {"kg": 1, "m": -1, "s": -2}),
])
def test_units_reduce_to_si_base_units(name, factor, base):
    u = units.parse(name)
    assert u.factor == pytest.approx(factor)
    assert u.base_units() == base


def test_derivative_unit_names():
    assert units.per_second("m") == "m/s"
    assert units.per_second("m/s") == "m/s2"
    assert units.parse(units.per_second("rad/s")).base_units() == {"s": -2, "rad": 1}


def test_calculated_parameters_may_use_each_other_and_pi(tmp_path):
    from fmi_helpers import Instance

    from cosim import export

    m = Model("Chain", "calculated parameters built on each other")
    d = m.parameter("d", 0.02, unit="m", min=0.0, description="bar diameter")
    area = m.calculated("area", sp.pi * d**2 / 4, unit="m", description="cross-section (unit kept simple)")
    m.calculated("twice_area", 2 * area, unit="m", description="twice the cross-section")
    x = m.state("x", 1.0, output=True)
    m.derivative(x, -x)
    inst = Instance(export(m, tmp_path).path, "CS").start()
    assert inst.get("twice_area") == pytest.approx(2 * 3.141592653589793 * 0.02**2 / 4, rel=1e-15)
    inst.free()
