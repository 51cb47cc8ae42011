"""The generated C computes Max, Min and small powers inline (not through libm calls): the values
are those of C's fmax/fmin and of the powers, over signs, zeros, ties and magnitudes."""

import itertools
import math

import pytest
import sympy as sp
from fmi_helpers import Instance

from cosim import Model, export

# every output is computed on every read, so a**4 must stay finite: |a| < 1e75
VALUES = [-3.5, -1.0, -1e-300, 0.0, 1e-300, 0.7, 1.0, 2.0, 1e70, -1e70]


@pytest.fixture(scope="module")
def math_fmu(tmp_path_factory):
    m = Model("InlineMath", "Max, Min and powers of two inputs")
    a, b = m.input("a"), m.input("b")
    m.output("max", sp.Max(a, b))
    m.output("min", sp.Min(a, b))
    m.output("max3", sp.Max(a, b, 2 * a))
    m.output("square", a**2)
    m.output("cube", a**3)
    m.output("fourth", a**4)
    m.output("inverse_square", 1 / (a**2 + 1))
    m.output("inverse_fourth", (a**2 + 1) ** -4)
    m.output("inverse_sqrt", (a**2 + 1) ** sp.Rational(-1, 2))
    m.output("fourth_root", (a**2 + 1) ** sp.Rational(1, 4))
    return export(m, tmp_path_factory.mktemp("math")).path


def test_max_min_and_powers_equal_c_math(math_fmu):
    inst = Instance(math_fmu, "CS").start()
    try:
        for a, b in itertools.product(VALUES, VALUES):
            inst.set("a", a)
            inst.set("b", b)
            assert inst.get("max") == max(a, b) and inst.get("min") == min(a, b)
            assert inst.get("max3") == max(a, b, 2 * a)
            assert inst.get("square") == a * a
            assert inst.get("cube") == pytest.approx(a**3, rel=1e-15, abs=0.0)
            assert inst.get("fourth") == pytest.approx(a**4, rel=1e-15, abs=0.0)
            assert inst.get("inverse_square") == pytest.approx(1 / (a * a + 1), rel=1e-15)
            assert inst.get("inverse_fourth") == pytest.approx((a * a + 1) ** -4, rel=1e-15, abs=1e-300)
            assert inst.get("inverse_sqrt") == pytest.approx(1 / math.sqrt(a * a + 1), rel=1e-15)
            assert inst.get("fourth_root") == pytest.approx((a * a + 1) ** 0.25, rel=1e-15)
    finally:
        inst.free()
