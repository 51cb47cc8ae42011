"""Benchmark (run on demand, not a test): cost of one CS doStep of the Evaluation FMUs.

    python bench/evaluation_dostep.py

Measured with fmpy's raw ctypes call fmu.fmi2DoStep(component, t, h, 1) in a loop (inputs
held), so it includes the ctypes call overhead but not FMPy's wrapper."""

from tempfile import TemporaryDirectory

from quarter_car_dostep import dostep_cost

import fmus
from cosim import export


def main():
    with TemporaryDirectory() as tmp:
        for name in ("EvaluationQuarter", "EvaluationVehicle", "Tire"):
            path = export(fmus.get(name), tmp).path
            # nonzero inputs: every branch of the criteria runs
            print(f"{name:18s} doStep(1 ms) {dostep_cost(path, inputs=0.3) * 1e6:6.2f} us incl. ctypes call overhead")


if __name__ == "__main__":
    main()
