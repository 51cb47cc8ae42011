"""FMUs built with -fsanitize=address,undefined: the FMI call fuzzing and a quarter-car run report nothing.

The full campaign (every FMU, 30 call sequences of each interface, the full vehicle) is
`python bench/fuzz_sanitized.py`; here the quarter car's FMUs get 4 each."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "bench" / "fuzz_sanitized.py"


def _libasan():
    cc = os.environ.get("CC", "cc")
    try:
        lib = subprocess.run([cc, "-print-file-name=libasan.so"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return None
    return lib if lib and Path(lib).exists() else None


MODELS = ("Tire", "QuarterCar", "QuarterBody", "Road")  # the quarter car's FMUs
EXAMPLES = 4  # call sequences per FMU and interface: the longer campaign is the bench script's (30 by default)
needs_libasan = pytest.mark.skipif(_libasan() is None,
                                   reason="the C compiler has no libasan.so (e.g. apt-get install libasan8)")


@pytest.fixture(scope="module")
def sanitized(tmp_path_factory):
    """The folder the campaign writes to, with the quarter car's sanitized FMUs exported into its
    fmus/ once: the script finds them there (by their key) and so does the instrumentation test,
    which compiled its own Tire before (3-7 s)."""
    import fmus
    from cosim import export

    out = tmp_path_factory.mktemp("sanitized")
    for name in MODELS:
        export(fmus.get(name), out / "fmus", sanitize=True)
    return out


@needs_libasan
def test_sanitized_fmus_survive_the_fuzzing_and_a_run_with_zero_reports(sanitized):
    proc = subprocess.run([sys.executable, str(SCRIPT), "-o", str(sanitized), "--models", *MODELS,
                           "--examples", str(EXAMPLES), "--system", "quarter-car", "--vehicle-seconds", "0.5"],
                          capture_output=True, text=True, timeout=1500, cwd=ROOT)
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["failed"] == [] and summary["reports"] == 0, summary
    assert proc.returncode == 0
    assert len(summary["fuzz"]) == 2 * len(MODELS)  # every FMU, Co-Simulation and Model Exchange
    assert all(r["sequences"] >= EXAMPLES and r["calls"] > 0 for r in summary["fuzz"].values()), summary["fuzz"]
    assert summary["vehicle"]["output"] == "rows 501 finite True"


@needs_libasan
def test_a_sanitized_fmu_is_really_instrumented(sanitized):
    """Loaded without the sanitizer runtime it refuses to start: the checks are compiled in."""
    import fmus
    from cosim import export

    fmu = export(fmus.get("Tire"), sanitized / "fmus", sanitize=True).path
    code = ("import fmpy, sys; sys.exit(0 if fmpy.simulate_fmu(sys.argv[1], stop_time=0.01) is not None else 1)")
    plain = subprocess.run([sys.executable, "-c", code, str(fmu)], capture_output=True, text=True, timeout=300,
                           env={k: v for k, v in os.environ.items() if k != "LD_PRELOAD"})
    assert plain.returncode != 0 and "ASan runtime does not come first" in plain.stderr + plain.stdout
