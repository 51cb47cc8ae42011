"""ISO 2631-1 frequency weightings W_k and W_d as discretized in the Evaluation FMUs.

Table values: ISO 2631-1:1997 Table 3, weighting factors x 1000 at the nominal one-third-octave
centre frequencies, W_k (column "W_k") and W_d (column "W_d"), transcribed for 0.5-80 Hz.  The
published document could not be consulted in this session; the transcription is checked
against the exact analog chain of Annex A (test_table_is_the_analog_chain), which it matches
within 0.03 dB, i.e. within the rounding of the table to three digits."""

import numpy as np
import pytest
from evaluation_support import drive
from shared_fmus import fmu

from fmus.evaluation_filters import (
    K_HORIZONTAL,
    K_VERTICAL,
    W_D,
    W_E,
    W_K,
    analog_magnitude,
    digital_coefficients,
    digital_magnitude,
    vdi2057_k_law,
)

FREQ = np.array([0.5, 0.63, 0.8, 1, 1.25, 1.6, 2, 2.5, 3.15, 4, 5, 6.3, 8, 10, 12.5, 16, 20, 25, 31.5, 40, 50,
                 63, 80])
TABLE = {
    "W_k": np.array([418, 459, 477, 482, 484, 494, 531, 631, 804, 967, 1039, 1054, 1036, 988, 902, 768, 636, 513,
                     405, 314, 246, 186, 132]) / 1000,
    "W_d": np.array([853, 944, 992, 1011, 1008, 968, 890, 776, 642, 512, 409, 323, 253, 202, 161, 125, 100, 80.0,
                     63.2, 49.4, 38.8, 29.5, 21.1]) / 1000,
}
SECTIONS = {"W_k": W_K, "W_d": W_D}
# largest |dB| difference to the table allowed at each step size: 0.1 dB at 1 ms (the issue);
# at 2 and 5 ms the error near the Nyquist frequency grows as h^2 (80 Hz is 0.8 Nyquist at 5 ms)
TOLERANCE_DB = {1e-3: 0.1, 2e-3: 0.2, 5e-3: 1.5}


def db(x):
    return 20 * np.log10(x)


@pytest.mark.parametrize("weighting", ["W_k", "W_d"])
def test_table_is_the_analog_chain(weighting):
    error = db(analog_magnitude(SECTIONS[weighting], FREQ) / TABLE[weighting])
    assert np.max(np.abs(error)) < 0.03


@pytest.mark.parametrize("h", sorted(TOLERANCE_DB))
@pytest.mark.parametrize("weighting", ["W_k", "W_d"])
def test_discretized_weighting_matches_the_table(weighting, h):
    # the magnitude of the digital sections the FMU generates, evaluated from the same coefficients
    error = db(digital_magnitude(SECTIONS[weighting], FREQ, h) / TABLE[weighting])
    assert np.max(np.abs(error)) < TOLERANCE_DB[h], dict(zip(FREQ, error.round(3)))


# FMU check of the formulas: the weighted RMS of a sine (after 4 s of filter settling, over
# whole periods) is |W(f)| A / sqrt(2); the table value must hold within 0.1 dB at 1 ms
@pytest.mark.parametrize("freq", [1.0, 5.0, 16.0, 63.0])
def test_fmu_weighted_rms_of_a_sine_matches_the_table(freq):
    k = list(FREQ).index(freq)
    out = drive(fmu("EvaluationVehicle"),
                {"driver.a": lambda t: np.sin(2 * np.pi * freq * t), "driver.ax": lambda t: np.sin(2 * np.pi * freq * t)},
                t_end=6.0, start_values={"t_settle": 4.0}, read=["driver.weighted_rms", "driver.x.weighted_rms"])
    for name, weighting in (("driver.weighted_rms", "W_k"), ("driver.x.weighted_rms", "W_d")):
        expected = TABLE[weighting][k] / np.sqrt(2)
        assert abs(db(out[name] / expected)) < 0.1, (name, out[name], expected)


@pytest.mark.parametrize("sections, vertical", [(K_VERTICAL, True), (K_HORIZONTAL, False)])
def test_k_weighting_follows_the_vdi2057_laws_within_its_fit_error(sections, vertical):
    f = 10 ** (np.arange(0, 20) / 10)  # one-third octaves 1-80 Hz, the range of the K laws
    error = db(digital_magnitude(sections, f, 1e-3) / vdi2057_k_law(f, vertical))
    assert np.max(np.abs(error)) < 1.25  # the corners of the piecewise laws cannot be followed by a filter


@pytest.mark.parametrize("chain", [W_K, W_D, W_E], ids=["W_k", "W_d", "W_e"])
def test_the_band_limiting_high_pass_has_both_zeros_exactly_at_dc(chain):
    # s^2 in the analog numerator: the digital numerator is b0 (1 - z^-1)^2, for the symbolic
    # step the FMU is generated from as for a number, so no rounding moves a zero off z = 1
    import sympy as sp

    h = sp.Symbol("h", positive=True)
    b0, b1, b2, _, _ = digital_coefficients(chain[0], h)
    assert sp.simplify(b0 - b2) == 0 and sp.simplify(b1 + 2 * b0) == 0
    for step in (1e-3, 2e-3, 5e-3):
        b0, b1, b2, _, _ = digital_coefficients(chain[0], step)
        assert b0 == b2 and b1 == -2 * b0
