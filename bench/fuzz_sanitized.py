"""The FMI call fuzzing and one full-vehicle simulation on FMUs built with -fsanitize=address,undefined.

    python bench/fuzz_sanitized.py -o build/sanitized --examples 100 --vehicle-seconds 5

Every FMU is exported with ``sanitize=True`` into ``<out>/fmus``; each run loads the sanitizer
runtime first (LD_PRELOAD of the compiler's libasan) in its own process, and a sanitizer report
(AddressSanitizer, UndefinedBehaviorSanitizer) anywhere in its output is a failure.  The last line
printed is a JSON summary; the exit code is 0 only with zero reports and every run passing."""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPORT = re.compile(r"ERROR: AddressSanitizer|runtime error:|ERROR: LeakSanitizer|SUMMARY: UndefinedBehaviorSanitizer")

VEHICLE = """
from cosim.simulation.simulate import simulate
from fmus.vehicles import bus
from orchestrator.systems import vehicle_system
system = vehicle_system(bus.vehicle(), name="bus-sanitized", road={{"iso.class": 2, "speed": 20.0}},
                        stop_time={stop})
frame = simulate(system)
print("rows", len(frame), "finite", bool(frame.notna().all().all()))
"""
QUARTER = """
from cosim.simulation.simulate import simulate
frame = simulate("systems/quarter_car.toml", stop_time={stop})
print("rows", len(frame), "finite", bool(frame.notna().all().all()))
"""


def sanitizer_runtime() -> str:
    cc = os.environ.get("CC", "cc")
    lib = subprocess.run([cc, "-print-file-name=libasan.so"], capture_output=True, text=True).stdout.strip()
    if not lib or not Path(lib).exists():
        raise SystemExit(f"fuzz_sanitized: {cc} has no libasan.so (install the compiler's sanitizer runtime)")
    return lib


def sanitized_env(fmu_dir: Path) -> dict:
    return dict(os.environ, LD_PRELOAD=sanitizer_runtime(), COSIM_SANITIZE="1", COSIM_FMU_DIR=str(fmu_dir),
                # Python itself never frees some memory at exit: leaks are not what is looked for here
                ASAN_OPTIONS="detect_leaks=0:halt_on_error=1:abort_on_error=0",
                UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1",
                PYTHONPATH=str(HERE.parent) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def export_all(fmu_dir: Path, names) -> dict:
    import fmus
    from cosim import export

    return {name: export(fmus.get(name), fmu_dir, sanitize=True).path for name in names}


def run(cmd, env, timeout):
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    reports = [line for line in (proc.stdout + proc.stderr).splitlines() if REPORT.search(line)]
    return proc, reports


def main(argv=None):
    import fmus

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-o", "--output", default="build/sanitized", help="folder for the sanitized FMUs")
    p.add_argument("--models", nargs="*", default=None, help="models to fuzz (default: all)")
    p.add_argument("--examples", type=int, default=30, help="call sequences per FMU and interface")
    p.add_argument("--vehicle-seconds", type=float, default=2.0, help="simulated time of the bus (0: skip)")
    p.add_argument("--system", choices=["vehicle", "quarter-car"], default="vehicle",
                   help="the simulation run: the bus (full vehicle) or systems/quarter_car.toml")
    args = p.parse_args(argv)
    fmu_dir = Path(args.output) / "fmus"
    names = args.models or fmus.names()
    paths = export_all(fmu_dir, names)
    env = sanitized_env(fmu_dir)
    summary = {"fuzz": {}, "reports": 0, "failed": []}
    for name, path in paths.items():
        for kind in ("CS", "ME"):
            proc, reports = run([sys.executable, str(HERE / "fuzz_fmi.py"), str(path), "--kind", kind,
                                 "--examples", str(args.examples)], env, timeout=1800)
            last = proc.stdout.strip().splitlines()[-1:] or ["{}"]
            result = json.loads(last[0]) if last[0].startswith("{") else {}
            summary["fuzz"][f"{name}/{kind}"] = {"calls": result.get("calls"), "sequences": result.get("sequences"),
                                                 "exit": proc.returncode, "reports": len(reports)}
            summary["reports"] += len(reports)
            if proc.returncode != 0 or reports:
                summary["failed"].append(f"{name}/{kind}: exit {proc.returncode}; "
                                         f"{(reports or proc.stderr.strip().splitlines()[-1:] or [''])[0]}")
    if args.vehicle_seconds > 0:
        script = (VEHICLE if args.system == "vehicle" else QUARTER).format(stop=args.vehicle_seconds)
        proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=3600,
                              cwd=HERE.parent)
        reports = [line for line in (proc.stdout + proc.stderr).splitlines() if REPORT.search(line)]
        summary["vehicle"] = {"exit": proc.returncode, "reports": len(reports), "output": proc.stdout.strip()}
        summary["reports"] += len(reports)
        if proc.returncode != 0 or reports:
            summary["failed"].append(f"vehicle: exit {proc.returncode}; "
                                     f"{(reports or proc.stderr.strip().splitlines()[-1:] or [''])[0]}")
    print(json.dumps(summary))
    return 1 if summary["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
