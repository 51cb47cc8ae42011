"""The declaration shared by the Road models.

The C core (road_core.c) knows the road as a function of distance only: height,
slope and curvature of the left and right tracks at distance s.  Everything that
involves time is written here, so the exporter sees it:

    front axle at s_F(t), rear axle at s_F(t) - wheelbase (the same road, later)
    z = z_track(s),  dz = dz_track/ds(s) * ds/dt

Two ways to move along the road: a constant ``speed`` parameter (s_F = start + V t,
computed from time, never accumulated) or a ``speed`` input whose integral is the
state ``distance`` (variable-speed runs)."""

from __future__ import annotations

from pathlib import Path

from cosim import Model

HERE = Path(__file__).parent
CORE = HERE / "road_core.c"
BESSEL = HERE / "bessel_k1.c"

PROFILES = ("flat", "iso8608", "power_law", "brick", "step", "bump", "pothole", "sine_sweep", "measured")


def _track_functions(model: Model, side: str):
    """z(s) and dz/ds(s) of one track, each with the derivative the Jacobian needs.

    The same slope has two C names (``dz_ds`` as the derivative of z, ``slope`` as a
    function of its own with the curvature as derivative) because the framework does
    not let a derivative function have a derivative of its own."""
    height = model.c_function(f"road_{side}_z", 1, CORE, derivatives=[f"road_{side}_dz_ds"])
    slope = model.c_function(f"road_{side}_slope", 1, CORE, derivatives=[f"road_{side}_curvature"])
    return height, slope


def _parameters(model: Model) -> None:
    model.parameter("profile", "iso8608", type="String",
                    description="road: " + ", ".join(PROFILES))
    model.parameter("wheelbase", 2.7, unit="m", min=0.0, max=30.0,
                    description="front to rear axle distance; the rear wheels see the front profile this much later")
    model.parameter("track_width", 1.5, unit="m", min=0.1, max=5.0,
                    description="left to right wheel distance B, for the isotropic coherence of the tracks")

    # random roads
    model.parameter("iso.class", 3, type="Integer", min=0, max=8,
                    description="ISO 8608 class 1..8 = A..H (geometric-mean G_d(n0)); 0 uses iso.Gd_n0")
    model.parameter("iso.Gd_n0", 256e-6, unit="m3", min=0.0, max=1.0,
                    description="displacement PSD at n0 = 0.1 cycle/m when iso.class = 0 [m^3 = m^2/(cycle/m)]")
    model.parameter("iso.waviness", 2.0, min=0.5, max=5.0,
                    description="waviness w of G_d(n) = G_d(n0) (n/n0)^-w")
    # Wong, Theory of Ground Vehicles: smooth highway C_sp = 4.8e-7, N = 2.1 (seed 001's road, ISO class B)
    model.parameter("power_law.C_sp", 4.8e-7, min=0.0, max=1.0,
                    description="roughness coefficient of S(n) = C_sp n^-N [m^2/(cycle/m) at n = 1 cycle/m]")
    model.parameter("power_law.N", 2.1, min=0.5, max=5.0, description="wave number N of S(n) = C_sp n^-N")
    model.parameter("band.n_min", 0.011, unit="1/m", min=1e-5, max=100.0,
                    description="lowest spatial frequency of a random road [cycle/m] (ISO 8608: 0.011)")
    model.parameter("band.n_max", 2.83, unit="1/m", min=1e-5, max=100.0,
                    description="highest spatial frequency of a random road [cycle/m] (ISO 8608: 2.83)")
    model.parameter("random.harmonics", 1000, type="Integer", min=1, max=1_000_000,
                    description="number of harmonics in the sum; each carries the exact variance of its band "
                                "(the cost per step does not depend on it: the sum is evaluated once on a grid)")
    model.parameter("random.seed", 1, type="Integer",
                    description="seed of the phases: the same seed gives the same road on any machine")
    model.parameter("random.period", 10_000.0, unit="m", min=1.0, max=1e7,
                    description="length after which a random road repeats; harmonics sit on multiples of "
                                "1/period, so spectrum and variance over one period are exact")
    model.parameter("random.grid_step", 0.05, unit="m", min=1e-4, max=10.0,
                    description="largest spacing of the grid on which a random road is evaluated once (inverse FFT) "
                                "and interpolated (quintic Hermite, height, slope and curvature exact at the "
                                "points): the grid has the next power of two of random.period / random.grid_step "
                                "points and takes 48 bytes per point (12.6 MB at the defaults); at most "
                                "1/(4 band.n_max)")
    model.parameter("random.tracks", "isotropic", type="String",
                    description="left vs right track: independent, identical, or isotropic "
                                "(coherence 2 pi n B K_1(2 pi n B))")

    # deterministic inputs
    model.parameter("obstacle.position", 5.0, unit="m", min=-1e6, max=1e6,
                    description="distance along the road where the brick, step, bump, pothole or sweep begins")
    model.parameter("obstacle.height", 0.09, unit="m", min=0.0, max=1.0,
                    description="height of brick, step and bump; depth of the pothole")
    model.parameter("obstacle.length", 0.2, unit="m", min=1e-4, max=1e4,
                    description="length of brick, bump and pothole along the road")
    model.parameter("obstacle.edge_length", 0.01, unit="m", min=0.0, max=1e3,
                    description="half-cosine rounding of brick, step and pothole edges; 0 gives sharp edges "
                                "(a jump in z)")
    model.parameter("obstacle.sides", "both", type="String",
                    description="tracks that carry the deterministic input: both, left, right")
    model.parameter("sweep.amplitude", 0.005, unit="m", min=0.0, max=1.0, description="swept sine amplitude")
    model.parameter("sweep.f_start", 0.5, unit="Hz", min=1e-3, max=1e3,
                    description="swept sine frequency at its start (temporal, at the sweep speed)")
    model.parameter("sweep.f_end", 20.0, unit="Hz", min=1e-3, max=1e3,
                    description="swept sine frequency after sweep.duration; it runs on to the next zero")
    model.parameter("sweep.duration", 30.0, unit="s", min=1e-3, max=1e5,
                    description="time of the linear frequency sweep")
    model.parameter("measured.file", "", type="String",
                    description="CSV of distance [m], left [m], right [m] per line (one header line allowed); "
                                "a relative path is looked up in the FMU resources")


def _outputs(model: Model, s_front, ds_dt) -> None:
    wheelbase = model["wheelbase"].symbol
    left = _track_functions(model, "left")
    right = _track_functions(model, "right")
    for axle, s in (("F", s_front), ("R", s_front - wheelbase)):
        for side, (height, slope) in (("L", left), ("R", right)):
            corner = axle + side
            where = f"{'front' if axle == 'F' else 'rear'} {'left' if side == 'L' else 'right'}"
            model.output(f"{corner}.z", height(s), unit="m", description=f"road height under the {where} wheel")
            model.output(f"{corner}.dz", slope(s) * ds_dt, unit="m/s",
                         description=f"time derivative of {corner}.z (exact, chain rule)")


def road_model(name: str, *, variable_speed: bool) -> Model:
    if variable_speed:
        model = Model(name, "Road profile under four wheels, ISO 8608 random roads, test obstacles, measured "
                            "profiles; speed is an input and the distance is integrated", step_size=1e-3,
                      stop_time=10.0)
    else:
        model = Model(name, "Road profile under four wheels at constant speed: ISO 8608 random roads, test "
                            "obstacles, measured profiles", step_size=1e-3, stop_time=10.0)
    model.at_rest = {"profile": "flat"}
    _parameters(model)
    if variable_speed:
        model.parameter("sweep.speed", 20.0, unit="m/s", min=1e-3, max=150.0,
                        description="speed at which the swept sine has its frequencies")
        speed = model.input("speed", 20.0, unit="m/s", min=0.0, max=150.0, description="forward speed")
        distance = model.state("distance", 0.0, unit="m", output=True, nominal=100.0,
                               description="distance of the front axle along the road (start value: where it starts)")
        model.derivative(distance, speed)
        _outputs(model, distance, speed)
    else:
        speed = model.parameter("speed", 20.0, unit="m/s", min=1e-3, max=150.0,
                                description="constant forward speed (also the speed of the swept sine)")
        start = model.parameter("start_distance", 0.0, unit="m", min=-1e6, max=1e6,
                                description="distance of the front axle along the road at t = 0")
        s_front = start + speed * model.time
        model.output("distance", s_front, unit="m", description="distance of the front axle along the road")
        _outputs(model, s_front, speed)
    model.c_source(BESSEL)
    return model
