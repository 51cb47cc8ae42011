"""The Jacobi master against the monolithic reference, its load-time errors, and the CLI."""

import subprocess
import sys

import numpy as np
import pytest

import fmus
from cosim.errors import CosimError
from cosim.modeling.reference import Monolithic
from cosim.simulation.algorithms import Jacobi
from cosim.simulation.simulate import simulate
from cosim.systems import System
from orchestrator.studies.quarter_car import CONNECTIONS

W = 2 * np.pi * 3.0
ROAD = {"tire.road.z": lambda t: (0.005 * np.sin(W * t), 0.005 * W * np.cos(W * t)),
        "tire.road.dz": lambda t: (0.005 * W * np.cos(W * t), -0.005 * W * W * np.sin(W * t))}


def rig(core_fmus, connections=CONNECTIONS, stop_time=3.0):
    return System.of({name: core_fmus[model] for name, model in
                      (("body", "QuarterBody"), ("car", "QuarterCar"), ("tire", "Tire"))},
                     connections, stop_time=stop_time, step_size=1e-3)


def test_jacobi_rms_body_acceleration_within_half_a_percent_of_reference(core_fmus):
    import sympy as sp

    res = simulate(rig(core_fmus), algorithm=Jacobi(1e-3), record=["body.body.a"], external=ROAD)
    t = sp.Symbol("t", real=True)
    ref = Monolithic({"body": fmus.get("QuarterBody"), "car": fmus.get("QuarterCar"), "tire": fmus.get("Tire")},
                     CONNECTIONS, external={"tire.road.z": 0.005 * sp.sin(W * t), "tire.road.dz": 0.005 * W * sp.cos(W * t)})
    sol = ref.simulate(3.0, t_eval=res["time"].to_numpy(), outputs=["body.body.a"])
    rms = np.sqrt(np.mean(res["body.body.a"] ** 2))
    rms_ref = np.sqrt(np.mean(sol.outputs["body.body.a"] ** 2))
    assert rms == pytest.approx(rms_ref, rel=5e-3)


def test_input_with_two_sources_is_refused(core_fmus):
    with pytest.raises(CosimError, match=r"input 'car.mount.z' has two sources: 'body.mount.z' and 'body.mount.v'"):
        simulate(rig(core_fmus, [("body.mount.z", "car.mount.z"), ("body.mount.v", "car.mount.z")], 0.01))


def test_unknown_connector_is_named(core_fmus):
    with pytest.raises(CosimError, match=r"'car.mount.x': component 'car' has no connector 'mount.x'"):
        simulate(rig(core_fmus, [("body.mount.z", "car.mount.x")], 0.01))


def cli(*args):
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args], capture_output=True, text=True)


def test_cli_export_info_validate(tmp_path):
    out = cli("export", "Tire", "-o", str(tmp_path))
    assert out.returncode == 0, out.stderr
    fmu = tmp_path / "Tire.fmu"
    assert fmu.is_file()
    info = cli("info", str(fmu))
    assert info.returncode == 0 and "tire.F" in info.stdout and "N/m" in info.stdout
    valid = cli("validate", str(fmu))
    assert valid.returncode == 0 and "valid" in valid.stdout


def test_cli_unknown_model_fails_with_one_line_reason(tmp_path):
    out = cli("export", "Nope", "-o", str(tmp_path))
    assert out.returncode == 2
    assert "no model named 'Nope'" in out.stderr


def test_cli_missing_fmu_fails(tmp_path):
    out = cli("info", str(tmp_path / "missing.fmu"))
    assert out.returncode != 0 and "is not a file" in out.stderr


def test_cli_validate_reports_a_broken_fmu(tmp_path):
    bad = tmp_path / "bad.fmu"
    bad.write_bytes(b"not a zip")
    out = cli("validate", str(bad))
    assert out.returncode == 1 and "is not an FMU (not a zip archive)" in out.stderr
