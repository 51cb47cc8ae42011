"""Ready-made systems: a vehicle wiring (fmus.vehicles.layout) plus a road and an evaluation FMU.

    system = vehicle_system(van.vehicle(), road={"iso.class": 1, "speed": 20.0}, stop_time=100.0)
    df = simulate(system)
"""

from __future__ import annotations

from cosim.systems import ComponentSpec, ConnectionSpec, Experiment, System
from fmus.vehicles.layout import CORNERS, Vehicle


def _split(parameters: dict) -> dict:
    out = {}
    for key, value in parameters.items():
        comp, name = key.split(".", 1)
        out.setdefault(comp, {})[name] = value
    return out


def vehicle_system(vehicle: Vehicle, *, name="vehicle", road=None, evaluation=True, stop_time=10.0,
                   step_size=1e-3, algorithm="gauss-seidel", t_settle=0.0) -> System:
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
                                ConnectionSpec(f"{c}.travel", f"eval.{c}.travel")]
        else:
            eval_params = {"t_settle": t_settle}
            if "F_static" in params.get("tire", {}):
                eval_params["F_static"] = params["tire"]["F_static"]
            components["eval"] = ComponentSpec("eval", model="EvaluationQuarter", parameters=eval_params)
            connections += [ConnectionSpec("body.body.a", "eval.body.a"), ConnectionSpec("tire.tire.F", "eval.tire.F"),
                            ConnectionSpec("car.travel", "eval.travel")]
    return System(name, components, connections, Experiment(stop_time=stop_time, step_size=step_size,
                                                            algorithm=algorithm))
