"""The seed studies by name, for `cosim study NAME`."""

from __future__ import annotations

import importlib
import time
from pathlib import Path

STUDIES = {
    "lev": "seed 002: quarter car 2M vs split carrier 3M on ISO 8608 class D at 70 km/h (200 s), full vehicle (100 s)",
    "van": "seed 000: van roll-off drop test (FFT front/rear), swept sine, RMS body acceleration 10-90 km/h class A",
    "bus": "seed 001: city bus at 20 m/s on class B, ISO 2631-1 weighted RMS at driver/middle/rear, spring and damper variants",
}
MODULES = {"lev": "seed_002", "van": "seed_000", "bus": "seed_001"}


def run(args) -> int:
    from .common import check_steps

    module = importlib.import_module(f"orchestrator.studies.{MODULES[args.name]}")
    check_steps(args.name, module.runs(args.duration), args.step)
    out = Path(args.output)
    print(STUDIES[args.name])
    t0 = time.perf_counter()
    text = module.main(out, duration=args.duration, step_size=args.step, workers=args.workers)
    print(text)
    print(f"results, figures and report in {out} (open {out / 'index.html'}); {time.perf_counter() - t0:.1f} s")
    return 0
