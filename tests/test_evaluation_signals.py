"""Criteria of analytic signals against closed forms (EvaluationQuarter, 1 ms steps).

Weighted criteria use the weighting's exact magnitude at the sine's frequency (from the
coefficients, test_evaluation_weighting checks those), so the closed forms below test the
RMS, VDV, MTVV, crest factor and time-fraction arithmetic itself; tolerance 0.5 % (the issue)."""

import math

import numpy as np
import pytest
from evaluation_support import drive
from shared_fmus import fmu

from fmus import comfort
from fmus.evaluation_filters import W_K, digital_magnitude
from orchestrator.report import criteria_table

H = 1e-3
F_STATIC = 4000.0
REL = 5e-3


def gain(f):
    return float(digital_magnitude(W_K, f, H))


@pytest.fixture(scope="module")
def sine_run():
    """A 5 Hz sine of amplitude 2 m/s2, evaluated from 5 s to 25 s."""
    return drive(fmu("EvaluationQuarter"), {"body.a": lambda t: 2.0 * np.sin(2 * np.pi * 5.0 * t)},
                 t_end=25.0, start_values={"t_settle": 5.0, "F_static": F_STATIC},
                 read=["evaluation.duration", "body.rms", "body.peak", "body.weighted_rms", "body.vdv", "body.mtvv",
                       "body.crest_factor", "body.running_rms", "comfort.total", "comfort.class"])


def test_duration_counts_from_the_settling_time(sine_run):
    assert sine_run["evaluation.duration"] == pytest.approx(20.0, rel=1e-9)


def test_sine_rms_and_peak(sine_run):
    assert sine_run["body.rms"] == pytest.approx(2.0 / math.sqrt(2), rel=REL)
    assert sine_run["body.peak"] == pytest.approx(2.0, rel=REL)


def test_sine_weighted_rms_vdv_crest_factor(sine_run):
    amplitude = 2.0 * gain(5.0)
    assert sine_run["body.weighted_rms"] == pytest.approx(amplitude / math.sqrt(2), rel=REL)
    # VDV = (int a^4 dt)^(1/4), mean of sin^4 = 3/8
    assert sine_run["body.vdv"] == pytest.approx((3 / 8 * amplitude**4 * 20.0) ** 0.25, rel=REL)
    assert sine_run["body.crest_factor"] == pytest.approx(math.sqrt(2), rel=REL)


def test_sine_mtvv_of_the_exponential_running_rms(sine_run):
    # tau r' + r = A^2 sin^2(wt): steady ripple of the mean square is (A^2/2) / sqrt(1 + (2 w tau)^2)
    amplitude, w = 2.0 * gain(5.0), 2 * np.pi * 5.0
    mtvv = math.sqrt(amplitude**2 / 2 * (1 + 1 / math.sqrt(1 + (2 * w * 1.0) ** 2)))
    assert sine_run["body.mtvv"] == pytest.approx(mtvv, rel=REL)
    assert sine_run["body.mtvv"] > sine_run["body.weighted_rms"] * 1.005  # the ripple is seen, not averaged away


def test_comfort_class_of_the_total_value(sine_run):
    assert sine_run["comfort.total"] == pytest.approx(sine_run["body.weighted_rms"], rel=1e-12)  # k_z = 1
    assert 1.25 <= sine_run["comfort.total"] < 2.0 and sine_run["comfort.class"] == 4  # very uncomfortable


def test_a_value_where_the_bands_overlap_has_one_class_in_the_fmu_and_on_the_page():
    # a_w = 0.55 m/s2 lies in Annex C's 0.315-0.63 and 0.5-1 bands: the table's rule (fmus/comfort.py)
    # gives the more severe, class 2 "fairly uncomfortable", in comfort.class and in the report alike
    amplitude = 0.55 * math.sqrt(2) / gain(5.0)
    out = drive(fmu("EvaluationQuarter"), {"body.a": lambda t: amplitude * np.sin(2 * np.pi * 5.0 * t)},
                t_end=10.0, start_values={"t_settle": 5.0}, read=["comfort.total", "comfort.class"])
    assert out["comfort.total"] == pytest.approx(0.55, rel=REL)
    assert out["comfort.class"] == comfort.comfort_class(0.55) == 2
    table, flags = criteria_table(out, {})
    judged = dict(zip(table["criterion"], table["verdict"]))
    assert judged["comfort.class"] == judged["comfort.total"] == \
        "within: ISO 2631-1 Annex C class 2 of 0-5: fairly uncomfortable"
    assert set(table["limit"]) == {"class < 3 of 0-5 (below 0.8 m/s²; from there ISO 2631-1 Annex C: uncomfortable)"}
    assert not flags["value"].any()  # flagged from class 3, uncomfortable
    # without the FMU's class the page judges the value by the same table
    alone, _ = criteria_table({"comfort.total": out["comfort.total"]}, {})
    assert alone["verdict"][0] == judged["comfort.class"]


def test_sum_of_sines():
    a1, f1, a2, f2 = 1.0, 4.0, 0.5, 10.0  # no cross terms of the 4th power average out over 0.5 s
    out = drive(fmu("EvaluationQuarter"),
                {"body.a": lambda t: a1 * np.sin(2 * np.pi * f1 * t) + a2 * np.sin(2 * np.pi * f2 * t + 0.3)},
                t_end=15.0, start_values={"t_settle": 5.0}, read=["body.rms", "body.weighted_rms", "body.vdv"])
    w1, w2 = a1 * gain(f1), a2 * gain(f2)
    assert out["body.rms"] == pytest.approx(math.sqrt((a1**2 + a2**2) / 2), rel=REL)
    assert out["body.weighted_rms"] == pytest.approx(math.sqrt((w1**2 + w2**2) / 2), rel=REL)
    # mean of (x + y)^4 for sines of distinct frequencies: 3/8 X^4 + 6 (X^2/2)(Y^2/2) + 3/8 Y^4
    mean4 = 3 / 8 * w1**4 + 1.5 * w1**2 * w2**2 + 3 / 8 * w2**4
    assert out["body.vdv"] == pytest.approx((mean4 * 10.0) ** 0.25, rel=REL)


def test_settling_time_excludes_the_transient():
    # a 50 m/s2 step before t_settle must not reach rms, peak or the tire criteria
    out = drive(fmu("EvaluationQuarter"),
                {"body.a": lambda t: np.where(t < 2.0, 50.0, np.sin(2 * np.pi * 2.0 * t)),
                 "tire.F": lambda t: np.where(t < 2.0, 0.0, F_STATIC)},
                t_end=12.0, start_values={"t_settle": 2.0, "F_static": F_STATIC},
                read=["body.rms", "body.peak", "tire.dynamic.rms", "tire.liftoff.fraction"])
    assert out["body.rms"] == pytest.approx(1 / math.sqrt(2), rel=REL)
    assert out["body.peak"] == pytest.approx(1.0, rel=REL)
    assert out["tire.dynamic.rms"] == 0.0 and out["tire.liftoff.fraction"] == 0.0


def test_tire_load_liftoff_and_travel_outside_the_working_space():
    amp_F, amp_x, limit = 6000.0, 0.1, 0.05
    out = drive(fmu("EvaluationQuarter"),
                {"tire.F": lambda t: np.maximum(0.0, F_STATIC + amp_F * np.sin(2 * np.pi * 1.0 * t)),
                 "travel": lambda t: amp_x * np.sin(2 * np.pi * 1.0 * t)},
                t_end=20.0, start_values={"F_static": F_STATIC, "travel.bump": limit, "travel.rebound": -limit},
                read=["tire.dynamic.rms", "tire.dynamic_ratio", "tire.liftoff.fraction", "travel.rms", "travel.peak",
                      "travel.outside.fraction", "travel.outside.time"])
    c = F_STATIC / amp_F
    # lifted off while sin(theta) < -c: a fraction 1/2 - asin(c)/pi of the period
    lift = 0.5 - math.asin(c) / math.pi
    # mean square of the dynamic load max(0, F0 + A sin) - F0 over one period, by fine quadrature
    theta = np.linspace(0, 2 * np.pi, 2_000_001)[:-1]
    exact_ms = np.mean((np.maximum(0.0, F_STATIC + amp_F * np.sin(theta)) - F_STATIC) ** 2)
    assert out["tire.dynamic.rms"] == pytest.approx(math.sqrt(exact_ms), rel=REL)
    assert out["tire.dynamic_ratio"] == pytest.approx(math.sqrt(exact_ms) / F_STATIC, rel=REL)
    # counting by 1 ms steps: each of the 2 crossings per 1 s period is off by at most one step
    assert out["tire.liftoff.fraction"] == pytest.approx(lift, abs=2e-3)
    assert out["travel.rms"] == pytest.approx(amp_x / math.sqrt(2), rel=REL)
    assert out["travel.peak"] == pytest.approx(amp_x, rel=REL)
    outside = 1 - 2 * math.asin(limit / amp_x) / math.pi
    assert out["travel.outside.fraction"] == pytest.approx(outside, abs=4e-3)
    assert out["travel.outside.time"] == pytest.approx(outside * 20.0, abs=0.08)
