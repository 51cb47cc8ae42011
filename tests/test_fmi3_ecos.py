"""FMI 3.0 FMUs in Ecos, an FMI master that is not FMPy: an SSP of FMI 3.0 components gives the
results of the same SSP with FMI 2.0 components, and of this engine on either."""

import copy
from pathlib import Path

import numpy as np
import pytest
from ecos_support import require_ecospy
from shared_fmus import fmu

from cosim import simulate
from cosim.systems import load_system
from cosim.systems.ssp import PARAMETER_SET, write_ssp

ecospy = require_ecospy()
ROOT = Path(__file__).resolve().parents[1]
PROBES = ["car.hub.z", "body.body.a", "tire.tire.F", "road.FL.z"]
N, H = 400, 1e-3


def _system(version):
    """systems/quarter_car.toml with every component exported as FMI ``version``; Ecos exchanges
    every output before any input and passes no derivatives, so this engine is told to do the same."""
    system = copy.deepcopy(load_system(ROOT / "systems" / "quarter_car.toml"))
    for comp in system.components.values():
        comp.fmu = str(fmu(comp.model, version))
    system.experiment.stop_time = N * H
    system.experiment.step_size = H
    system.experiment.algorithm = "jacobi-simultaneous"
    system.experiment.extrapolate = False
    return system


def _ecos(ssp):
    rows = []
    with ecospy.EcosSimulation(ssp_path=str(ssp), step_size=H) as sim:
        sim.init(parameter_set=PARAMETER_SET)
        for _ in range(N):
            sim.step(1)
            rows.append([sim.get_real(p.replace(".", "::", 1)) for p in PROBES])
        assert sim.get_time() == pytest.approx(N * H, abs=1e-9)
    return np.array(rows)


def test_ssp_of_fmi3_components_runs_in_ecos_as_fmi2_and_here(tmp_path):
    runs = {}
    for version in (2, 3):
        system = _system(version)
        ssp = write_ssp(system, tmp_path / f"quarter_car_fmi{version}.ssp")
        runs[version] = _ecos(ssp)
    here = simulate(_system(2), record=PROBES)[PROBES].to_numpy()[1:]
    here3 = simulate(_system(3), record=PROBES)[PROBES].to_numpy()[1:]
    scale = np.maximum(1.0, np.max(np.abs(here), axis=0))
    assert np.all(np.ptp(here, axis=0) > 0), "the road must move the car, or nothing is compared"
    assert np.all(np.max(np.abs(runs[3] - runs[2]), axis=0) <= 1e-12 * scale)
    assert np.all(np.max(np.abs(runs[3] - here), axis=0) <= 1e-12 * scale)
    assert np.all(np.max(np.abs(here3 - here), axis=0) <= 1e-12 * scale)
