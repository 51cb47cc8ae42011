"""Every exported FMU loads and steps in Ecos, an FMI master that is not FMPy."""

import pytest
from ecos_support import require_ecospy
from shared_fmus import fmu

from fmus.constants import G

ecospy = require_ecospy()


@pytest.mark.parametrize("name, probe", [("Tire", "tire.F"), ("QuarterCar", "mount.F"), ("QuarterBody", "body.a")])
def test_loads_and_steps_in_ecos(name, probe):
    from ecospy import EcosSimulation, EcosSimulationStructure

    with EcosSimulationStructure() as ss:
        ss.add_model("m", str(fmu(name)))
        with EcosSimulation(structure=ss, step_size=1e-3) as sim:
            sim.init()
            sim.step(500)
            value = sim.get_real(f"m::{probe}")
            assert sim.get_time() == pytest.approx(0.5, abs=1e-9)
    expected = {"Tire": (400 + 40) * G, "QuarterCar": 400 * G, "QuarterBody": 0.0}[name]
    assert value == pytest.approx(expected, abs=1e-9 * max(1.0, expected))


@pytest.mark.parametrize("name", ["Road", "RoadVariableSpeed"])
def test_road_in_ecos_gives_the_same_profile_as_fmpy(name):
    """Two independent masters step the same road FMU to the same heights."""
    import numpy as np
    from ecospy import EcosSimulation, EcosSimulationStructure
    from fmpy import simulate_fmu


    path = fmu(name)
    with EcosSimulationStructure() as ss:
        ss.add_model("road", str(path))
        with EcosSimulation(structure=ss, step_size=1e-3) as sim:
            sim.init()
            sim.step(500)
            ecos = [sim.get_real(f"road::{v}") for v in ("FL.z", "RR.dz")]
    res = simulate_fmu(str(path), stop_time=0.5, step_size=1e-3, output=["FL.z", "RR.dz"])
    fmpy_values = [res["FL.z"][-1], res["RR.dz"][-1]]
    assert np.all(np.isfinite(ecos)) and ecos[0] != 0.0
    assert ecos == pytest.approx(fmpy_values, rel=1e-9, abs=1e-15)
