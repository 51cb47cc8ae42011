"""Regression CSVs of the component FMUs (tests/reference/components_<model>.csv).

    python bench/components_reference.py      # rewrite every CSV from the current FMUs

Each case drives one FMU alone (Co-Simulation, FMPy, 1 ms step) with smooth
inputs large enough to reach its nonlinear parts (stops, damper knees, friction,
progressive rate) and records its outputs.  tests/test_components.py reruns the
cases and compares with the stored CSV, so a change in a component's physics fails
the test; regenerate only after checking the new behaviour is the intended one."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "tests" / "reference"
G = 9.80665
T_END, STEP = 2.0, 1e-3


def _sine(amp, freq, phase=0.0):
    w = 2 * np.pi * freq
    return (lambda t: amp * np.sin(w * t + phase)), (lambda t: amp * w * np.cos(w * t + phase))


def _cases():
    z2, v2 = _sine(0.03, 2.0)
    z3, v3 = _sine(0.02, 3.0)
    bilinear = {"d_bw": 0.0, "damper.rebound.d_low": 6000.0, "damper.rebound.d_mid": 1500.0,
                "damper.rebound.d_high": 1500.0, "damper.compression.d_low": 3000.0,
                "damper.compression.d_mid": 800.0, "damper.compression.d_high": 800.0,
                "damper.rebound.v_knee1": 0.1, "damper.compression.v_knee1": 0.1,
                "damper.rebound.v_knee2": 0.3, "damper.compression.v_knee2": 0.3}
    return {
        # carrier joint driven into its +-10 mm stops by a 6 kN tire-force swing
        "SplitCarrier": ({"joint.stop.bump": 0.004, "joint.stop.rebound": -0.004, **bilinear},
                         {"mount.z": lambda t: z2(t), "mount.v": lambda t: v2(t),
                          "tire.F": lambda t: 223 * G + 3000 * np.sin(2 * np.pi * 6 * t)},
                         ["mount.F", "hub.z", "carrier.z", "joint.travel", "travel"]),
        # progressive table, friction and bump-stop all engaged (friction: 400 N band, beta 2 mm, so its
        # stiffness after a reversal, 2 F_c / beta = 400 kN/m, is the one the former variant had here)
        "LeafEquivalent": ({"friction.F_c": 400.0, "rate.factor1": 1.6, "rate.factor2": 1.1, "rate.factor4": 1.2,
                            "rate.factor5": 2.0, "stop.bump": 0.04, **bilinear},
                           {"mount.z": lambda t: -2 * z2(t), "mount.v": lambda t: -2 * v2(t),
                            "tire.F": lambda t: 553.5 * G + 8000 * np.sin(2 * np.pi * 1.5 * t)},
                           ["mount.F", "hub.z", "travel"]),
        "VehicleBody": ({}, {f"{c}.mount.F": (lambda t, k=k: 400 * G + 500 * np.sin(2 * np.pi * (1 + k) * t))
                             for k, c in enumerate(("FL", "FR", "RL", "RR"))},
                        ["heave.a", "pitch.a", "roll.a", "FL.mount.z", "RR.mount.v", "driver.a", "rear.a"]),
        "AntiRollBar": ({}, {"left.travel": lambda t: z3(t), "right.travel": lambda t: -0.5 * z2(t)},
                        ["left.F", "right.F", "twist"]),
    }


CASES = _cases()


def simulate(fmu_path, name) -> tuple[list[str], np.ndarray]:
    import fmpy

    start, inputs, outputs = CASES[name]
    t = np.arange(0.0, T_END + STEP / 2, STEP)
    signal = np.zeros(len(t), dtype=[("time", float)] + [(k, float) for k in inputs])
    signal["time"] = t
    for key, fn in inputs.items():
        signal[key] = fn(t)
    res = fmpy.simulate_fmu(str(fmu_path), fmi_type="CoSimulation", stop_time=T_END, step_size=STEP,
                            output_interval=STEP, start_values=start, input=signal, output=outputs)
    columns = ["time"] + outputs
    return columns, np.column_stack([res[c] for c in columns])


def main() -> None:
    sys.path.insert(0, str(ROOT))
    import fmus
    from cosim import export

    REFERENCE.mkdir(parents=True, exist_ok=True)
    for name in CASES:
        fmu = export(fmus.get(name), ROOT / "build" / "fmus").path
        columns, data = simulate(fmu, name)
        out = REFERENCE / f"components_{name}.csv"
        np.savetxt(out, data, delimiter=",", header=",".join(columns), comments="", fmt="%.17g")
        print(f"wrote {out.relative_to(ROOT)} ({len(data)} rows)")


if __name__ == "__main__":
    main()
