"""The frequency-domain part of the seed 002 study: Figures 2, 3, 9 as PNG and CSV, the road-level table.

Seed 002 Fig. 3: with k = 1 "it is possible to shift the frequency of the mode related to the unsprung
mass and also to reduce the magnitude of the resonance peak" against the two-mass corner."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from cosim.analysis.road_spectrum import class_gd_n0
from orchestrator.studies import frequency, seed_002


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("lev_frequency")
    # the FMUs from the export cache every test process shares (tests/shared_fmus.py)
    images, tables, meta = frequency.seed_002(out, seed_002.SPEED, seed_002.CLASS_D, seed_002.SEED_TABLE2)
    return out, images, dict(tables)


def _wheel_hop_peak(f, magnitude):
    """Peak of the response to road displacement (the figures' per road acceleration times (2 pi f)^2)."""
    band = (f > 5.0) & (f < 15.0)
    per_displacement = magnitude * (2 * np.pi * f) ** 2
    k = int(np.argmax(per_displacement[band]))
    return f[band][k], per_displacement[band][k]


def test_split_carrier_k1_lowers_the_wheel_hop_peak_and_its_frequency(study):
    out, images, _ = study
    fig3 = pd.read_csv(out / "fig3_3M_k.csv")
    f = fig3["frequency_Hz"].to_numpy()
    f2, m2 = _wheel_hop_peak(f, fig3["magnitude [2M]"].to_numpy())
    f3, m3 = _wheel_hop_peak(f, fig3["magnitude [3M k = 1]"].to_numpy())
    assert abs(f3 / f2 - 1) > 0.02 and m3 < 0.9 * m2
    # Fig. 9 draws the same 2M response as Fig. 3, with the 3M of k = 1
    fig9 = pd.read_csv(out / "fig9_2M_vs_3M.csv")
    np.testing.assert_allclose(fig9["magnitude [2M]"], fig3["magnitude [2M]"], rtol=1e-12)
    np.testing.assert_allclose(fig9["magnitude [3M]"], fig3["magnitude [3M k = 1]"], rtol=1e-12)
    for name in ("fig2_2M_c_bw", "fig2_2M_d_bw", "fig3_3M_k", "fig9_2M_vs_3M"):
        assert (out / f"{name}.png").stat().st_size > 10_000 and (out / f"{name}.csv").is_file()
    assert len(images) == 4


def test_road_level_for_the_seed_rms_scales_as_the_square_of_the_rms_ratio(study):
    out, _, tables = study
    levels = pd.read_csv(out / "road_level_for_seed_rms.csv")
    ours = levels.filter(like="ours_class_D").iloc[:, 0]
    # linear: G_needed = G_D (target / ours)^2
    np.testing.assert_allclose(levels["G_d(n0)_needed_m3"], class_gd_n0("D") * (levels["seed_002"] / ours) ** 2,
                               rtol=1e-9)



def test_bus_modes_from_the_linearized_system_are_seed_001s(tmp_path):
    """The bus's unsprung masses and bar diameter are fitted to seed 001's roll and wheel-hop
    frequencies on the 7-DOF matrices (bench/tune_vehicles.py); the linearized system of FMUs must
    give them too.  Bounce and pitch of a bus of plausible mass on the seed's leaf rates stay below
    the seed's (fmus/vehicles/bus.py)."""
    from fmus.vehicles import bus

    tables = dict(frequency.seed_001(tmp_path, bus.vehicle(), bus.SEED["modes"],
                                     frequency.corner_keys(bus.parameters())))
    table = next(t for h, t in tables.items() if "without damping" in h)
    assert table["undamped_Hz"].notna().all()
    by_mode = table.set_index("mode")
    fitted = [m for m in by_mode.index if any(k in m for k in bus.FITTED_MODES)]
    assert len(fitted) == 3 and by_mode.loc[fitted, "difference_%"].abs().max() < 2.0
    assert (by_mode.drop(index=fitted)["difference_%"] < 0).all()
    assert (tmp_path / "modes_vs_seed.csv").is_file()


def test_van_body_frequencies_from_the_modes_are_seed_000s():
    """Within 0.1 Hz of seed 000's 1.56 / 1.95 Hz, as the drop test (the same tolerance)."""
    from fmus.vehicles import van
    from orchestrator.studies.seed_000 import axle_points

    seed = {k: van.SEED[f"f_{k}"] for k in ("front", "rear")}
    table = frequency.seed_000(van.vehicle(), {}, seed, axle_points()).set_index("axle")
    for axle, f in seed.items():
        assert table.loc[axle, "modes_damped_Hz"] == pytest.approx(f, abs=0.1)
