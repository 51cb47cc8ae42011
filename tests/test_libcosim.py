"""SSPs written here run in libcosim (the Open Simulation Platform's engine, through libcosimpy), a
second external master beside Ecos, and give this engine's results for the same algorithm.

libcosim's fixed-step algorithm steps every slave, then passes every output on (no derivatives,
no extrapolation): this engine's jacobi-simultaneous without extrapolation.  Its observer reads
an output right after the step, before the exchange, so an output that depends on an input (per
the FMU's ModelStructure) is sampled with the inputs of the step before: those that depend on
inputs only equal this engine's previous sample; those that mix states and inputs (a corner's
``travel`` and ``mount.F``) match neither sample and are only listed.  libcosimpy 0.0.6 refuses
FMI 3.0 FMUs ("Unsupported FMI version"), so the systems here are FMI 2.0: the quarter car, the
full vehicle, and a mixed one (a hand-written FMU beside this project's, through an SSP
LinearTransformation, which libcosim takes)."""

import copy
from pathlib import Path

import numpy as np
from fmpy import read_model_description
from libcosim_support import LibcosimRun, feedthrough, relative, require_libcosimpy
from shared_fmus import fmu

from cosim import simulate
from cosim.simulation import algorithms
from cosim.systems import load_system, resolve
from cosim.systems.spec import ComponentSpec, ConnectionSpec
from cosim.systems.ssp import write_ssp

require_libcosimpy()
ROOT = Path(__file__).resolve().parents[1]
H = 1e-3


def _jacobi(system_or_resolved, record, stop=None):
    return simulate(system_or_resolved, algorithm=algorithms.make("jacobi-simultaneous", H, False),
                    record=record, stop_time=stop)


def _classify(resolved):
    """'comp.out' -> (depends on an input, on inputs only), for every real output of every FMU."""
    return {f"{comp}.{name}": dep for comp, path in resolved.fmus.items()
            for name, dep in feedthrough(path).items()}


def test_quarter_car_ssp_in_libcosim_matches_every_step(tmp_path):
    system = copy.deepcopy(load_system(ROOT / "systems" / "quarter_car.toml"))
    for comp in system.components.values():
        comp.fmu = str(fmu(comp.model))
    n = 400
    system.experiment.stop_time, system.experiment.step_size = n * H, H
    ssp = write_ssp(system, tmp_path / "quarter_car.ssp")
    resolved = resolve(load_system(ssp))
    kinds = _classify(resolved)
    probes = sorted(kinds)
    run = LibcosimRun(ssp, H)
    theirs = []
    for _ in range(n):
        run.step()
        theirs.append([run.get(p) for p in probes])
    assert run.time() == n * H
    theirs = np.array(theirs)
    ours = _jacobi(resolved, probes)[probes].to_numpy()
    assert np.ptp(ours[:, probes.index("car.hub.z")]) > 1e-4, "the road must move the car"
    for j, p in enumerate(probes):
        uses_input, inputs_only = kinds[p]
        if not uses_input:  # hub.z, hub.v, body.mount.z, road.FL.z, ...
            assert relative(theirs[:, j], ours[1:, j]) <= 1e-9, p
        elif inputs_only:  # tire.F, body.a: read before the exchange, so one sample behind
            assert relative(theirs[:, j], ours[:-1, j]) <= 1e-9, p
            assert relative(theirs[:, j], ours[1:, j]) > 1e-6, p
    assert {p for p, (u, only) in kinds.items() if u and not only} == {"car.travel", "car.mount.F"}


def test_full_vehicle_ssp_in_libcosim_agrees(tmp_path):
    from fmus.vehicles import layout
    from orchestrator.systems import vehicle_system

    n = 500
    system = vehicle_system(layout.full_vehicle("QuarterCar"), road={"iso.class": 3, "speed": 25.0},
                            stop_time=n * H, step_size=H)
    ssp = write_ssp(system, tmp_path / "vehicle.ssp")
    resolved = resolve(load_system(ssp))
    kinds = _classify(resolved)
    run = LibcosimRun(ssp, H)
    run.step(n)
    assert run.time() == n * H
    ours = _jacobi(resolved, sorted(kinds))
    state_only = [p for p, (u, _) in kinds.items() if not u]
    inputs_only = [p for p, (u, only) in kinds.items() if u and only]
    assert {"body.heave.z", "FL.hub.z", "RR.hub.z", "body.pitch.angle"} <= set(state_only)
    for p in state_only:
        assert relative(run.get(p), ours[p].iloc[-1]) <= 1e-9, p
    for p in inputs_only:  # the tires' forces, the body's accelerations
        assert relative(run.get(p), ours[p].iloc[-2]) <= 1e-9, p
    # parameters the SSP sets away from the FMU's defaults reached libcosim (the road heights agree)
    starts = {v.name: v.start for v in read_model_description(str(resolved.fmus["road"])).modelVariables}
    assert float(starts["speed"]) != 25.0
    assert "road.FL.z" in state_only and np.ptp(ours["road.FL.z"]) > 1e-4


def test_mixed_system_with_a_hand_written_fmu_in_libcosim_agrees(tmp_path):
    """FMUs of two origins in one SSP: a hand-written FMI 2.0 clock (y = t, tests/fault_fmu.py)
    sets the speed of this project's variable-speed road through a linear transformation
    (speed = 10 m/s + 2 m/s2 t), which drives the quarter car."""
    import fault_fmu

    system = copy.deepcopy(load_system(ROOT / "systems" / "quarter_car.toml"))
    for comp in system.components.values():
        comp.fmu = str(fmu("RoadVariableSpeed" if comp.model == "Road" else comp.model))
        if comp.model == "Road":
            comp.parameters = {k: v for k, v in comp.parameters.items() if k != "speed"}
    system.components["clock"] = ComponentSpec("clock", fmu=str(fault_fmu.build(tmp_path)))
    system.connections.append(ConnectionSpec("clock.y", "road.speed", factor=2.0, offset=10.0))
    n = 400
    system.experiment.stop_time, system.experiment.step_size = n * H, H
    ssp = write_ssp(system, tmp_path / "mixed.ssp")
    resolved = resolve(load_system(ssp))
    probes = ["car.hub.z", "body.mount.z", "road.FL.z", "road.distance"]
    run = LibcosimRun(ssp, H)
    theirs = []
    for _ in range(n):
        run.step()
        theirs.append([run.get(p) for p in probes])
    ours = _jacobi(resolved, probes)[probes].to_numpy()[1:]
    theirs = np.array(theirs)
    # the road ran faster and faster: 10 m/s for 0.4 s would be 4 m; the held clock adds 2 t per step
    assert ours[-1, probes.index("road.distance")] > 4.1
    for j, p in enumerate(probes):
        assert relative(theirs[:, j], ours[:, j]) <= 1e-9, p
