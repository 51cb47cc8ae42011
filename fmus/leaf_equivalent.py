"""LeafEquivalent: two-mass corner whose spring is the equivalent coil spring of a leaf suspension
(seed 000; docs/interfaces.md, docs/physics.md).

The leaf rate is measured (leaf.rate > 0, e.g. seed 001's 278 and 406 N/mm) or, with
leaf.rate = 0, computed from the geometry over the clamped length
l = span - clamp_factor * clamp (the U-bolt clamp makes part of the leaf inactive):
  parabolic (leaf.type 1), n leaves of centre thickness t0:   k = 2 E n b t0^3 / l^3
  multi-leaf (leaf.type 2), n_full full-length + (n - n_full) graduated leaves of
  thickness t:   k = 4 E b t^3 (3 n_full + 2 (n - n_full)) / (3 l^3)
(semi-elliptic spring loaded at its centre; both from cantilever beam theory, each
half a cantilever of length l/2; the first is the formula of docs/physics.md).  The wheel rate is
k_wheel = k MR^2 cos^2(angle) (MR = leaf travel / wheel travel, angle between the
leaf's force line and the wheel travel), times an optional progressive factor
interpolated linearly in a five-point table over wheel travel (factor 1 at design).
Bump-stops at the travel limits, a piecewise-linear damper (fmus/damper.py) and optional
interleaf friction: the one friction element of the project, fmus/interleaf_friction.py (the
exponential envelope Fancher et al. measured on truck leaf springs, SAE 800905, UMTRI 1980;
Bouc-Wen with n = 1, gamma = 0), acting at the leaf as in the LeafSpring corner: driven by the
leaf's deflection rate MR cos(angle) times the travel rate, its force at the wheel MR cos(angle)
times the force at the leaf (state friction.F; band friction.F_c, 0 N by default, decay length
friction.beta, 2 mm by default).

Defaults: the rear longitudinal parabolic leaf corner of the seed 000 van, with
rear bump-stops at -50/+100 mm (seed 000); the leaf geometry (2 leaves, 70 mm wide,
1.4 m span, 0.1 m clamp, 206 GPa), masses and damping are assumed, and are the
values of fmus/vehicles/van.py (body frequency 1.95 Hz with its tire)."""

import sympy as sp

from cosim import Model

from . import corner, damper, interleaf_friction
from .constants import G

TABLE_POINTS = 5

model = Model("LeafEquivalent", "Leaf-spring corner as an equivalent coil spring: wheel rate, stops, damper, friction")

m_b = model.parameter("m_b", 483.5, unit="kg", min=0.0, max=1e5,
                      description="sprung mass carried by this corner (sets the static spring preload)")
m_w = model.parameter("m_w", 70.0, unit="kg", min=0.01, max=1e4, description="unsprung mass (wheel, half axle, brake)")
measured = model.parameter("leaf.rate", 0.0, unit="N/m", min=0.0, max=1e9,
                           description="measured leaf rate; 0: compute it from the leaf geometry")
kind = model.parameter("leaf.type", 1, type="Integer", min=1, max=2,
                       description="leaf geometry formula: 1 parabolic, 2 multi-leaf (constant thickness)")
E = model.parameter("leaf.E", 206e9, unit="Pa", min=1e6, max=1e12, description="Young's modulus of the leaf material")
n = model.parameter("leaf.n", 2, type="Integer", min=1, max=50, description="number of leaves")
n_full = model.parameter("leaf.n_full", 1, type="Integer", min=0, max=50,
                         description="full-length leaves of a multi-leaf spring (the rest are graduated)")
b = model.parameter("leaf.width", 0.07, unit="m", min=1e-4, max=10.0, description="leaf width")
t0 = model.parameter("leaf.thickness", 0.0185, unit="m", min=1e-4, max=1.0,
                     description="leaf thickness (centre thickness of a parabolic leaf)")
span = model.parameter("leaf.span", 1.4, unit="m", min=1e-3, max=100.0, description="eye-to-eye length")
clamp = model.parameter("leaf.clamp", 0.1, unit="m", min=0.0, max=10.0, description="U-bolt clamp length at the centre")
clamp_factor = model.parameter("leaf.clamp_factor", 0.5, unit="1", min=0.0, max=1.0,
                               description="inactive fraction of the clamp (0 pinned ... 1 rigid clamp)")
ratio = model.parameter("leaf.motion_ratio", 1.0, unit="1", min=1e-3, max=100.0,
                        description="leaf travel / wheel travel at the design position")
angle = model.parameter("leaf.angle", 0.0, unit="rad", min=-1.5, max=1.5,
                        description="angle between the leaf's force line and the wheel travel")

# calculated parameters are declared from parameters only: the runtime evaluates them in
# one pass, so one calculated parameter may not read another (the expressions are reused)
length = span - clamp_factor * clamp
model.calculated("leaf.length_clamped", length, unit="m", min=1e-3, description="effective (clamped) leaf length")
graduated = n - n_full
geometric = sp.Piecewise((2 * E * n * b * t0**3 / length**3, sp.Eq(kind, 1)),
                         (4 * E * b * t0**3 * (3 * n_full + 2 * graduated) / (3 * length**3), True))
leaf_rate = sp.Piecewise((measured, measured > 0), (geometric, True))
model.calculated("leaf.rate_used", leaf_rate, unit="N/m", description="leaf rate used: measured, or from the geometry")
wheel_rate = leaf_rate * ratio**2 * sp.cos(angle)**2
model.calculated("wheel_rate", wheel_rate, unit="N/m",
                 description="wheel rate at the design position, k MR^2 cos^2(angle)")

points = []
for i, x in enumerate((-0.1, -0.05, 0.0, 0.05, 0.1), start=1):
    xi = model.parameter(f"rate.travel{i}", x, unit="m", min=-10.0, max=10.0,
                         description=f"wheel travel of point {i} of the progressive rate table (increasing)")
    fi = model.parameter(f"rate.factor{i}", 1.0, unit="1", min=0.0, max=100.0,
                         description=f"wheel rate / design wheel rate at rate.travel{i}")
    points.append((xi, fi))
stop_force = corner.stops(model, bump=0.10, rebound=-0.05, stiffness=1e6)
damper_map = damper.declare(model)
friction_band = interleaf_friction.parameters(model, where="at the leaf")  # 0 N: no friction; beta 2 mm
d_bw = model.parameter("d_bw", 3000.0, unit="N.s/m", min=0.0, max=1e6,
                       description="linear damping rate at the wheel (the damper.* map adds to it)")

mount_z, mount_v, tire_F, arb_F, hub_z, hub_v = corner.connectors(model, (483.5 + 70.0) * G)


def table_integral(x):
    """Integral of the piecewise-linear factor table from the first point to x (constant
    factors beyond the ends), so the spring force is the integral of the wheel rate."""
    branches = [(points[0][1] * (x - points[0][0]), x < points[0][0])]
    area = 0
    for (xa, fa), (xb, fb) in zip(points, points[1:]):
        h = sp.Max(xb - xa, 1e-9)  # a degenerate segment acts as a step, never a division by 0
        branches.append((area + fa * (x - xa) + (fb - fa) / (2 * h) * (x - xa) ** 2, x < xb))
        area = area + (fa + fb) / 2 * h
    branches.append((area + points[-1][1] * (x - points[-1][0]), True))
    return sp.Piecewise(*branches)


def table_factor(x):
    branches = [(points[0][1], x < points[0][0])]
    for (xa, fa), (xb, fb) in zip(points, points[1:]):
        branches.append((fa + (fb - fa) * (x - xa) / sp.Max(xb - xa, 1e-9), x < xb))
    branches.append((points[-1][1], True))
    return sp.Piecewise(*branches)


design = table_integral(sp.Integer(0))
model.calculated("rate.integral_at_design", design, unit="m",
                 description="integral of the rate factor from rate.travel1 to the design position")
travel = model.output("travel", hub_z - mount_z, unit="m", description="suspension travel, hub minus mount, bump positive")
rate = hub_v - mount_v
spring_F = model.local("spring.F", m_b * G + wheel_rate * (table_integral(travel) - design), unit="N",
                       description="equivalent spring force at the wheel, preload included")
model.local("spring.rate", wheel_rate * table_factor(travel), unit="N/m", description="wheel rate at the current travel")
# the leaf deflects MR cos(angle) times the wheel travel (the wheel rate's k MR^2 cos^2 says the same), so
# the friction is driven by that rate and reaches the wheel through the same lever
lever = ratio * sp.cos(angle)
friction_leaf = interleaf_friction.declare_state(model, friction_band, lever * rate, what="the leaf")
friction = model.local("friction.F_wheel", lever * friction_leaf, unit="N",
                       description="interleaf friction force at the wheel, compression positive")
stop_F = model.local("stop.F", stop_force(travel), unit="N", description="bump-stop force, compression positive")
F = model.output("mount.F", spring_F + damper_map(rate, d_bw) + stop_F + friction + arb_F, unit="N",
                 description="total suspension force on the body, up positive (static preload included)")

model.derivative(hub_z, hub_v)
model.derivative(hub_v, (tire_F - F) / m_w - G)
