"""Benchmark (on demand): what a careless user gets from damaged FMUs and mistyped study files.

    python bench/bad_inputs.py

Each case runs the `cosim` command a user would type, in a fresh process with its own empty cache, and
the table gives the exit code, the lines the command printed on stderr (progress lines left out) and
whether the output folder or file it was told to write exists afterwards.  What every row should
show (issue 27): exit 1 from `cosim validate` for a damaged FMU and 2 from every other command, one
line naming the file, component or variable and the cause, no traceback, and nothing written but
the rows computed before an FMU crashed in a run.  The
damaged FMUs are tests/fault_fmu.py's and tests/test_load_check.py's; the study files are the
shipped systems/lev_corner_sweep.toml and systems/lev_split_carrier_optimize.toml with one mistake
each.  tests/ has a test for each row; this prints them side by side."""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import fault_fmu  # noqa: E402  (tests/: the FMU that segfaults on request)
from test_load_check import _damaged  # noqa: E402  (tests/: the damaged copies of it)

PROGRESS = re.compile(r"^\S.* to [0-9.e+-]+ s: ")


def cosim(args, cache: Path):
    env = dict(os.environ, COSIM_CACHE=str(cache), PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    res = subprocess.run([sys.executable, "-c", "import sys; from orchestrator.cli import command; command()", *map(str, args)],
                         capture_output=True, text=True, cwd=ROOT, env=env, timeout=900)
    lines = [line for line in res.stderr.splitlines() if line.strip() and not PROGRESS.match(line)]
    if lines and lines[0].startswith("usage:"):  # argparse: its usage, then the line that says what is wrong
        lines = [line for line in lines if "error:" in line]
    if not lines:  # validate reports on stdout
        lines = [line for line in res.stdout.splitlines() if "problem" in line or ": " in line][-2:]
    return res.returncode, lines


def edited(path: Path, target: Path, old: str, new: str) -> Path:
    text = path.read_text()
    assert old in text, (path, old)
    target.write_text(text.replace(old, new, 1))
    return target


def cases(tmp: Path):
    faulty = fault_fmu.build(tmp / "faulty")
    for kind in ("truncated binary", "not an ELF file", "wrong architecture", "missing function",
                 "crash in instantiate"):
        folder = tmp / kind.replace(" ", "_")
        folder.mkdir()
        fmu = _damaged(kind, folder, faulty)
        yield f"FMU: {kind}", ["validate", fmu], None
        yield f"FMU: {kind}", ["run", fault_fmu.system_file(folder, fmu), "-o", folder / "r.csv"], folder / "r.csv"
    system = fault_fmu.system_file(tmp, faulty, stop_time=0.1, step_size=0.01)
    for algorithm in ("gauss-seidel", "adaptive"):
        out = tmp / f"crash_{algorithm}.csv"
        yield (f"FMU: segfault in its step at 0.05 s, {algorithm}", ["run", system, "-p", "f.crash_at=0.05",
                                                                     "--algorithm", algorithm, "-o", out], out)
    sweep, optimization = ROOT / "systems/lev_corner_sweep.toml", ROOT / "systems/lev_split_carrier_optimize.toml"
    lev = ROOT / "systems/lev_quarter.toml"
    for label, file, old, new in (
            ("sweep: misspelled parameter", sweep, '"car.d_bw" =', '"car.d_bww" ='),
            ("sweep: a string in a number list", sweep, "[800.0, 1000.0, 1300.0]", '[800.0, "x", 1300.0]'),
            ("sweep: a value outside the parameter's range", sweep, "[800.0, 1000.0, 1300.0]", "[800.0, -5.0]"),
            ("optimization: misspelled objective", optimization, '"tire.dynamic.rms"', '"tire.dynamic.rsm"'),
            ("optimization: misspelled constraint", optimization, '"body.rms" =', '"body.rmss" ='),
            ("optimization: bounds min > max", optimization, "min = 0.3, max = 3.0", "min = 3.0, max = 0.3")):
        command = "sweep" if file == sweep else "optimize"
        out = tmp / label.split(":")[1].strip().replace(" ", "_")
        yield label, [command, lev, edited(file, tmp / f"{out.name}.toml", old, new), "-o", out, "--workers", "1"], out
    yield "CLI: an abbreviated option (--stop 3)", ["run", lev, "--stop", "3", "-o", tmp / "abbrev.csv"], tmp / "abbrev.csv"
    resumed = tmp / "resumed"
    small = edited(sweep, tmp / "small.toml", "stop_time = 20.0", "stop_time = 0.05")
    subprocess.run([sys.executable, "-m", "orchestrator.cli", "sweep", lev, small, "-o", resumed, "--workers", "1"],
                   capture_output=True, cwd=ROOT, check=True, timeout=900)
    heavier = edited(lev, tmp / "lev_heavier.toml", "m = 191.0", "m = 200.0")
    yield ("sweep: rerun into the folder of another system (body.m changed)",
           ["sweep", heavier, small, "-o", resumed, "--workers", "1"], None)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.parse_args()
    print("| bad input | command | exit | what it printed (stderr) | output written |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for n, (label, args, out) in enumerate(cases(tmp)):
            code, lines = cosim(args, tmp / f"cache{n}")
            shown = " / ".join(line.replace(str(tmp) + "/", "").replace("|", "\\|") for line in lines[:3])
            if len(lines) > 3:
                shown += f" (+{len(lines) - 3} lines)"
            written = "-" if out is None else ("yes" if Path(out).exists() else "no")
            print(f"| {label} | `cosim {args[0]}` | {code} | {shown} | {written} |", flush=True)


if __name__ == "__main__":
    main()
