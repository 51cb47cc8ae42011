"""The Evaluation FMU in the quarter-car rig on a random road, against an offline evaluation.

Road (ISO 8608 class C, 20 m/s) -> Tire -> QuarterCar -> QuarterBody, all stepped by the Jacobi
master at 1 ms, EvaluationQuarter fed with body.a, tire.F and travel.  The offline reference
weights the recorded body acceleration with the analog W_k chain discretized by scipy's
bilinear transform (signal.bilinear_zpk, sosfilt) and takes the RMS of the same samples."""

import numpy as np
import pytest
from scipy import signal
from shared_fmus import fmu

from cosim.simulation.algorithms import Jacobi
from cosim.simulation.simulate import simulate
from cosim.systems import System
from fmus.constants import G
from fmus.evaluation_filters import W_K
from orchestrator.studies.quarter_car import CONNECTIONS

H, T_END, T_SETTLE = 1e-3, 20.0, 3.0


def analog_wk_sos(fs):
    zeros, poles, gain = [], [], 1.0
    for s in W_K:
        b, a = np.trim_zeros(np.array(s.num), "f"), np.trim_zeros(np.array(s.den), "f")
        zeros += list(np.roots(b)) if len(b) > 1 else []
        poles += list(np.roots(a))
        gain *= b[0] / a[0]
    z, p, k = signal.bilinear_zpk(zeros, poles, gain, fs)
    return signal.zpk2sos(z, p, k)


@pytest.fixture(scope="module")
def rig_run():
    road = fmu("Road")
    comps = {"road": (road, {"iso.class": 3, "speed": 20.0, "random.seed": 7}),
             "body": fmu("QuarterBody"), "car": fmu("QuarterCar"), "tire": fmu("Tire"),
             "eval": (fmu("EvaluationQuarter"), {"t_settle": T_SETTLE})}
    connections = CONNECTIONS + [("road.FL.z", "tire.road.z"), ("road.FL.dz", "tire.road.dz"),
                                 ("body.body.a", "eval.body.a"), ("tire.tire.F", "eval.tire.F"),
                                 ("car.travel", "eval.travel")]
    frame = simulate(System.of(comps, connections, stop_time=T_END, step_size=H), algorithm=Jacobi(H), record=[
        "body.body.a", "tire.tire.F", "car.travel", "eval.body.weighted_rms", "eval.body.rms",
        "eval.tire.dynamic.rms", "eval.travel.rms", "eval.evaluation.duration"])
    return {key: column.to_numpy() for key, column in frame.items()}


def counted(res):
    """Samples the FMU has evaluated at the last communication point: t_n + h/2 >= t_settle, n < N."""
    t = res["time"][:-1]
    return t + H / 2 >= T_SETTLE


def test_weighted_rms_agrees_with_offline_scipy_weighting(rig_run):
    a = rig_run["body.body.a"][:-1]
    weighted = signal.sosfilt(analog_wk_sos(1 / H), a)
    offline = np.sqrt(np.mean(weighted[counted(rig_run)] ** 2))
    fmu = rig_run["eval.body.weighted_rms"][-1]
    assert fmu == pytest.approx(offline, rel=0.01)
    assert 0.05 < fmu < 5.0  # the road moves the body: the comparison is not of zeros


def test_unweighted_criteria_are_the_rms_of_the_recorded_samples(rig_run):
    mask = counted(rig_run)
    assert rig_run["eval.evaluation.duration"][-1] == pytest.approx(T_END - T_SETTLE, rel=1e-9)
    static = (400.0 + 40.0) * G
    for name, x in (("eval.body.rms", rig_run["body.body.a"]),
                    ("eval.tire.dynamic.rms", rig_run["tire.tire.F"] - static),
                    ("eval.travel.rms", rig_run["car.travel"])):
        assert rig_run[name][-1] == pytest.approx(np.sqrt(np.mean(x[:-1][mask] ** 2)), rel=1e-9)
