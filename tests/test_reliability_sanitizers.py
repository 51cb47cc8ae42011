"""FMUs built with -fsanitize=address,undefined: the FMI call fuzzing and a quarter-car run report nothing.

The full campaign (every FMU, the full vehicle) is `python bench/fuzz_sanitized.py`."""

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


@pytest.mark.skipif(_libasan() is None, reason="the C compiler has no libasan.so (e.g. apt-get install libasan8)")
def test_sanitized_fmus_survive_the_fuzzing_and_a_run_with_zero_reports(tmp_path):
    proc = subprocess.run([sys.executable, str(SCRIPT), "-o", str(tmp_path), "--models", "Tire", "QuarterCar",
                           "QuarterBody", "Road", "--examples", "8", "--system", "quarter-car",
                           "--vehicle-seconds", "0.5"], capture_output=True, text=True, timeout=1500, cwd=ROOT)
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["failed"] == [] and summary["reports"] == 0, summary
    assert proc.returncode == 0
    assert len(summary["fuzz"]) == 8 and all(r["sequences"] >= 8 for r in summary["fuzz"].values())
    assert summary["vehicle"]["output"] == "rows 501 finite True"


@pytest.mark.skipif(_libasan() is None, reason="the C compiler has no libasan.so (e.g. apt-get install libasan8)")
def test_a_sanitized_fmu_is_really_instrumented(tmp_path):
    """Loaded without the sanitizer runtime it refuses to start: the checks are compiled in."""
    import fmus
    from cosim import export

    fmu = export(fmus.get("Tire"), tmp_path, sanitize=True).path
    code = ("import fmpy, sys; sys.exit(0 if fmpy.simulate_fmu(sys.argv[1], stop_time=0.01) is not None else 1)")
    plain = subprocess.run([sys.executable, "-c", code, str(fmu)], capture_output=True, text=True, timeout=300,
                           env={k: v for k, v in os.environ.items() if k != "LD_PRELOAD"})
    assert plain.returncode != 0 and "ASan runtime does not come first" in plain.stderr + plain.stdout
