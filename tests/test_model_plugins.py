"""Models from outside the framework: a user's Python file named in a system file, and a
package that registers its models through the ``cosim.models`` entry points."""

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from cosim.errors import SystemDescriptionError
from cosim.modeling import registry
from cosim.simulation.simulate import simulate
from cosim.systems import load_system

ROOT = Path(__file__).resolve().parents[1]
QUARTER_CAR = ROOT / "systems" / "quarter_car.toml"

# A corner written by a user: the linear two-mass corner with QuarterCar's default data, in
# equations of its own (no stops, no damper map), behind the same connectors.
USER_CORNER = '''
import sympy as sp
from cosim import Model

G = 9.80665
model = Model("UserCorner", "A user's linear two-mass corner")
m_b = model.parameter("m_b", 400.0, unit="kg", min=0.0, description="sprung mass share")
m_w = model.parameter("m_w", 40.0, unit="kg", min=0.01, description="unsprung mass")
c = model.parameter("c_bw", 20e3, unit="N/m", min=0.0, description="wheel rate")
d = model.parameter("d_bw", 1500.0, unit="N.s/m", min=0.0, description="damping at the wheel")
mount_z = model.input("mount.z", unit="m", description="body mount height")
mount_v = model.input("mount.v", unit="m/s", description="body mount velocity")
tire_F = model.input("tire.F", (400.0 + 40.0) * G, unit="N", description="tire force")
hub_z = model.state("hub.z", unit="m", output=True, nominal=0.01, description="wheel height")
hub_v = model.state("hub.v", unit="m/s", output=True, nominal=0.1, description="wheel velocity")
travel = model.output("travel", hub_z - mount_z, unit="m", description="suspension travel")
F = model.output("mount.F", m_b * G + c * travel + d * (hub_v - mount_v), unit="N", description="force on the body")
model.derivative(hub_z, hub_v)
model.derivative(hub_v, (tire_F - F) / m_w - G)
'''


def _quarter_car_with(tmp_path, corner_line):
    text = QUARTER_CAR.read_text().replace('[components.car]\nmodel = "QuarterCar"', f"[components.car]\n{corner_line}")
    assert corner_line in text
    path = tmp_path / "quarter_car_user.toml"
    path.write_text(text)
    return path


def test_a_user_corner_file_swaps_into_the_quarter_car_system(tmp_path, fmu_dir):
    """On the 5 mm swept sine the stops never engage and the damper map is zero, so the user's
    linear corner and the built-in QuarterCar are the same system: body acceleration within 1e-9
    of its peak (both integrate with RK4 at the same bounded substep)."""
    (tmp_path / "my_corner.py").write_text(USER_CORNER)
    user = _quarter_car_with(tmp_path, 'model = "my_corner.py:model"')
    record = ["body.body.a", "car.travel"]
    ours = simulate(user, record=record, stop_time=2.0, fmu_dir=fmu_dir)
    builtin = simulate(QUARTER_CAR, record=record, stop_time=2.0, fmu_dir=fmu_dir)
    a, a_ref = ours["body.body.a"].to_numpy(), builtin["body.body.a"].to_numpy()
    assert np.max(np.abs(a_ref)) > 0.1  # the road moves the body
    assert np.max(np.abs(a - a_ref)) <= 1e-9 * np.max(np.abs(a_ref))
    assert (fmu_dir / "UserCorner.fmu").exists()  # exported and cached like a built-in


@pytest.mark.parametrize("line, message", [
    ('model = "missing.py:model"', r"model file '.*missing.py' does not exist"),
    ('model = "my_corner.py:corner"', r"model file '.*my_corner.py' has no attribute 'corner'"),
    ('model = "NoSuchModel"', r"component 'car': no model named 'NoSuchModel'; known models: .*QuarterCar"),
])
def test_a_bad_model_reference_is_named(tmp_path, fmu_dir, line, message):
    (tmp_path / "my_corner.py").write_text(USER_CORNER)
    with pytest.raises(SystemDescriptionError, match=message):
        simulate(_quarter_car_with(tmp_path, line), stop_time=0.01, fmu_dir=fmu_dir)


TINY_PACKAGE = {
    "pyproject.toml": '''
        [build-system]
        requires = ["setuptools>=68"]
        build-backend = "setuptools.build_meta"

        [project]
        name = "tiny-cosim-models"
        version = "1.0"

        [project.entry-points."cosim.models"]
        TinyMass = "tiny_models:model"
    ''',
    "tiny_models.py": '''
        from cosim import Model

        model = Model("TinyMass", "A mass on a spring, from a third-party package")
        k = model.parameter("k", 100.0, unit="N/m", min=0.0, description="spring rate")
        m = model.parameter("m", 1.0, unit="kg", min=1e-6, description="mass")
        x = model.state("x", 0.01, unit="m", output=True, description="position")
        v = model.state("v", 0.0, unit="m/s", output=True, description="velocity")
        model.derivative(x, v)
        model.derivative(v, -k / m * x)
    ''',
}

TINY_SYSTEM = '''
[experiment]
stop_time = 1.0
step_size = 0.001

[components.mass]
model = "TinyMass"
'''


def test_an_installed_package_registers_a_model_through_the_entry_point(tmp_path, fmu_dir):
    """pip installs a tiny package (into a folder of its own, not this environment); a system names
    its model and runs it: x(t) = x0 cos(w t), w = 10 rad/s, within 1e-6 of x0 (RK4 substeps)."""
    src = tmp_path / "tiny"
    src.mkdir()
    for name, text in TINY_PACKAGE.items():
        (src / name).write_text(textwrap.dedent(text))
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                    "--target", str(site), str(src)], check=True, capture_output=True)
    sys.path.insert(0, str(site))
    registry.refresh()
    try:
        assert "TinyMass" in registry.names()
        system = tmp_path / "tiny.toml"
        system.write_text(TINY_SYSTEM)
        frame = simulate(load_system(system), record=["mass.x"], fmu_dir=fmu_dir)
        t, x = frame["time"].to_numpy(), frame["mass.x"].to_numpy()
        assert np.max(np.abs(x - 0.01 * np.cos(10.0 * t))) < 1e-6 * 0.01
    finally:
        sys.path.remove(str(site))
        sys.modules.pop("tiny_models", None)
        registry.refresh()
