"""Ready-made systems: a vehicle wiring (fmus.vehicles.layout) plus a road and an evaluation FMU.

    system = vehicle_system(van.vehicle(), road={"iso.class": 1, "speed": 20.0}, stop_time=100.0)
    df = simulate(system)
"""

from __future__ import annotations

from pathlib import Path

from cosim.systems import ComponentSpec, ConnectionSpec, Experiment, System
from fmus.vehicles.layout import CORNERS, Vehicle


STEP = 1e-3  # [s] the vehicle systems' communication step


def _split(parameters: dict) -> dict:
    out = {}
    for key, value in parameters.items():
        comp, name = key.split(".", 1)
        out.setdefault(comp, {})[name] = value
    return out


def vehicle_system(vehicle: Vehicle, *, name="vehicle", road=None, evaluation=True, stop_time=10.0,
                   step_size=STEP, algorithm="gauss-seidel", t_settle=0.0) -> System:
    """The vehicle on a Road FMU (parameters ``road``), with its Evaluation FMU."""
    params = _split(vehicle.parameters)
    components = {c: ComponentSpec(c, model=model, parameters=params.get(c, {}))
                  for c, model in vehicle.components.items()}
    connections = [ConnectionSpec(a, b) for a, b in vehicle.connections]
    full = "VehicleBody" in vehicle.components.values()
    road_params = dict(road or {})
    if full:
        body = params.get("body", {})
        if "a" in body and "b" in body:
            road_params.setdefault("wheelbase", body["a"] + body["b"])
        if "track.front" in body:
            road_params.setdefault("track_width", body["track.front"])
    components["road"] = ComponentSpec("road", model="Road", parameters=road_params)
    for wheel, (z_in, dz_in) in vehicle.road_inputs.items():
        corner = wheel if wheel in CORNERS else "FL"  # a quarter car rides the front left track
        connections += [ConnectionSpec(f"road.{corner}.z", z_in), ConnectionSpec(f"road.{corner}.dz", dz_in)]
    if evaluation:
        if full:
            tire = params.get("FL_tire", {}), params.get("RL_tire", {})
            eval_params = {"t_settle": t_settle}
            if "F_static" in tire[0]:
                eval_params["F_static.front"] = tire[0]["F_static"]
            if "F_static" in tire[1]:
                eval_params["F_static.rear"] = tire[1]["F_static"]
            components["eval"] = ComponentSpec("eval", model="EvaluationVehicle", parameters=eval_params)
            for point in ("driver", "middle", "rear"):
                connections.append(ConnectionSpec(f"body.{point}.a", f"eval.{point}.a"))
            connections += [ConnectionSpec("body.pitch.a", "eval.pitch.a"), ConnectionSpec("body.roll.a", "eval.roll.a")]
            for c in CORNERS:
                connections += [ConnectionSpec(f"{c}_tire.tire.F", f"eval.{c}.tire.F"),
                                ConnectionSpec(vehicle.travel(c), f"eval.{c}.travel")]
        else:
            eval_params = {"t_settle": t_settle}
            if "F_static" in params.get("tire", {}):
                eval_params["F_static"] = params["tire"]["F_static"]
            components["eval"] = ComponentSpec("eval", model="EvaluationQuarter", parameters=eval_params)
            connections += [ConnectionSpec("body.body.a", "eval.body.a"), ConnectionSpec("tire.tire.F", "eval.tire.F"),
                            ConnectionSpec("car.travel", "eval.travel")]
    return System(name, components, connections, Experiment(stop_time=stop_time, step_size=step_size,
                                                            algorithm=algorithm))


# --------------------------------------------------------------------------- the shipped vehicle files
# Every study vehicle is built here and only here: the study runs what these functions return, and
# systems/<name>.toml is written from them (`python -m orchestrator.systems`; tests/test_study_systems.py
# checks that each shipped file equals what its function builds).

LEV_SPEED = 70 / 3.6  # [m/s] seed 002: class D at 70 km/h
VAN_SPEED = 60 / 3.6  # [m/s] seed 000: class A, the speed of its largest leaf vs coil difference
BUS_SPEED = 20.0  # [m/s] seed 001: class B at 72 km/h


def iso_road(iso_class: int, speed: float, seed: int = 1) -> dict:
    """An ISO 8608 random road of class 1..8 (A..H) at ``speed`` [m/s], phases seeded."""
    return {"profile": "iso8608", "iso.class": iso_class, "speed": speed, "random.seed": seed}


def lev_quarter(variant="2M", *, stop_time=20.0, road=None) -> System:
    """Seed 002's front quarter car (2M reference or 3M split carrier) on class D at 70 km/h."""
    from fmus.vehicles import lev

    return vehicle_system(lev.vehicle(variant), name="lev-quarter" if variant == "2M" else f"lev-quarter-{variant}",
                          road=road or iso_road(4, LEV_SPEED), stop_time=stop_time)


def lev_vehicle(variant="3M", *, stop_time=100.0, road=None) -> System:
    """Seed 002's light electric vehicle, four corners on a VehicleBody, on class D at 70 km/h."""
    from .studies import lev_vehicle as lev_full

    return vehicle_system(lev_full.vehicle(variant), name="lev-vehicle" if variant == "3M" else f"lev-vehicle-{variant}",
                          road=road or iso_road(4, LEV_SPEED), stop_time=stop_time)


def van_vehicle(*, stop_time=60.0, road=None) -> System:
    """Seed 000's van with its leaf-spring suspensions, on class A at 60 km/h."""
    from fmus.vehicles import van

    return vehicle_system(van.leaf_vehicle(), name="van-vehicle", road=road or iso_road(1, VAN_SPEED),
                          stop_time=stop_time)


def van_vehicle_coil(*, stop_time=60.0, road=None) -> System:
    """The same van with each leaf suspension replaced by its equivalent coil spring (seed 000's method:
    the same suspension rate at the wheel), on class A at 60 km/h."""
    from fmus.vehicles import van

    return vehicle_system(van.equivalent_coil_vehicle(), name="van-vehicle-coil", road=road or iso_road(1, VAN_SPEED),
                          stop_time=stop_time)


def bus_vehicle(*, stop_time=60.0, road=None) -> System:
    """Seed 001's city bus on class B at 20 m/s."""
    from fmus.vehicles import bus

    return vehicle_system(bus.axle_vehicle(), name="bus-vehicle", road=road or iso_road(2, BUS_SPEED),
                          stop_time=stop_time)


SHIPPED = {  # file stem in systems/ -> (builder, the comment at the top of the file)
    "lev_quarter": (lev_quarter, "Seed 002's LEV front quarter car (2M) on ISO 8608 class D at 70 km/h, with "
                                 "EvaluationQuarter.\nSwap car.model for SplitCarrier (systems/lev_corner_sweep.toml "
                                 "does, with the 3M masses)."),
    "lev_vehicle": (lev_vehicle, "Seed 002's light electric vehicle with the split wheel carrier (3M) at every "
                                 "corner, on ISO 8608\nclass D at 70 km/h, with EvaluationVehicle "
                                 "(docs/studies/seed_002_lev.md)."),
    "van_vehicle": (van_vehicle, "Seed 000's van on its leaf springs: front transverse single leaf on each lower arm "
                                 "(LeafSpring),\nits roll coupling of the two front wheels as front_arb (AntiRollBar, "
                                 "rate given: fmus.vehicles.van.front_leaf_roll_rate),\nrear solid axle on parabolic leaves with shackles and interleaf "
                                 "friction (SolidAxle), on ISO 8608 class A\nat 60 km/h, with EvaluationVehicle "
                                 "(docs/studies/seed_000_van.md)."),
    "van_vehicle_coil": (van_vehicle_coil, "Seed 000's van with every leaf replaced by its equivalent coil spring "
                                           "(the leaf suspension's\nwheel rate at design, at the leaf's place; "
                                           "the leaves' mass gone), on ISO 8608 class A at 60 km/h\n"
                                           "(docs/studies/seed_000_van.md)."),
    "bus_vehicle": (bus_vehicle, "Seed 001's city bus on solid axles front and rear (SolidAxle: parabolic leaves, "
                                 "bilinear dampers,\nanti-roll bars), on ISO 8608 class B at 20 m/s, with "
                                 "EvaluationVehicle (docs/studies/seed_001_bus.md)."),
}


def shipped_text(name: str) -> str:
    """The text of systems/<name>.toml: its comment, then the system its builder returns."""
    import tomli_w

    from cosim.systems.toml_file import to_dict

    builder, comment = SHIPPED[name]
    head = "".join(f"# {line}\n" for line in comment.splitlines())
    head += "# Written by `python -m orchestrator.systems` from orchestrator/systems.py: edit that, not this file.\n"
    return head + tomli_w.dumps(to_dict(builder()))


def write_shipped(folder: Path, names=None) -> list[Path]:
    folder = Path(folder)
    paths = []
    for name in names or SHIPPED:
        path = folder / f"{name}.toml"
        path.write_text(shipped_text(name))
        paths.append(path)
    return paths


def main(argv=None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="python -m orchestrator.systems",
                                     description="write the study vehicles' system files (systems/*.toml)")
    parser.add_argument("--folder", type=Path, default=Path(__file__).resolve().parent.parent / "systems")
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 if a file differs")
    parser.add_argument("names", nargs="*", choices=[[], *SHIPPED], help="default: all")
    args = parser.parse_args(argv)
    if args.check:
        stale = [n for n in args.names or SHIPPED
                 if not (args.folder / f"{n}.toml").is_file() or (args.folder / f"{n}.toml").read_text() != shipped_text(n)]
        for n in stale:
            print(f"{args.folder / n}.toml differs from orchestrator.systems.{SHIPPED[n][0].__name__}()")
        return 1 if stale else 0
    for path in write_shipped(args.folder, args.names):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
