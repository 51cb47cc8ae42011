"""`cosim run` and `cosim report` driven as a user types them: results, metadata, error paths."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from browser_support import browser, check_page  # noqa: F401  (browser: a fixture of this module)

ROOT = Path(__file__).resolve().parent.parent
SYSTEM = ROOT / "systems" / "quarter_car.toml"


def cosim(*args, cwd=None):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd or ROOT, env=env, timeout=600)


def cosim_here(*args, cwd=None):
    """`cosim ARGS` in this process (cli.main, what the executable calls), as ``cosim`` returns it:
    for what a command says and does, without a process's start-up (0.3-0.5 s each; the
    executable's own exit is test_the_cosim_command_exits_with_mains_code_after_its_output_and_exit_handlers's)."""
    import contextlib
    import io

    from orchestrator import cli

    out, err = io.StringIO(), io.StringIO()
    here = os.getcwd()
    try:
        os.chdir(cwd or ROOT)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = cli.main([str(a) for a in args])
            except SystemExit as exc:  # argparse: --help, a usage error
                code = exc.code
    finally:
        os.chdir(here)
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    res = cosim("run", SYSTEM, "--stop-time", "1", "-p", "car.d_bw=2000", "-p", "road.sweep.f_end=10",
                "-o", out / "r.parquet")
    assert res.returncode == 0, res.stderr
    return out, res


def test_run_writes_results_and_the_metadata_to_reproduce_them(run_dir):
    out, res = run_dir
    frame = pd.read_parquet(out / "r.parquet")
    assert frame["time"].iloc[-1] == pytest.approx(1.0) and len(frame) == 1001
    assert "body.body.a" in frame and "r.parquet" in res.stdout
    meta = json.loads((out / "r.meta.json").read_text())
    import hashlib
    assert meta["system_file_sha256"] == hashlib.sha256(SYSTEM.read_bytes()).hexdigest()
    assert set(meta["fmu_guids"]) == {"road", "tire", "car", "body"}
    assert all(g.startswith("{") or len(g) > 8 for g in meta["fmu_guids"].values())
    assert meta["parameters"]["car.d_bw"] == 2000 and meta["overrides"] == {"car.d_bw": 2000, "road.sweep.f_end": 10}
    assert meta["seeds"] == {} and "fmpy" in meta["versions"] and "numpy" in meta["versions"]
    assert "run" in meta["command"] and meta["experiment"]["stop_time"] == 1.0


def test_the_metadata_names_the_libraries_that_made_the_results_and_the_commit(run_dir):
    """The versions are those of the modules the run imported (the Parquet writer's too, pyarrow;
    sympy's when it exported a model first), none of a library no run uses (Dask, Matplotlib); the
    commit and the uncommitted-changes flag are git's."""
    import fmpy
    import numpy
    import pyarrow

    from cosim import __version__

    out, _ = run_dir
    versions = json.loads((out / "r.meta.json").read_text())["versions"]
    assert {k: versions[k] for k in ("cosim-ride", "fmpy", "numpy", "pyarrow")} == {
        "cosim-ride": __version__, "fmpy": fmpy.__version__, "numpy": numpy.__version__,
        "pyarrow": pyarrow.__version__}
    assert not {"dask", "distributed", "matplotlib"} & set(versions), versions
    git = ["git", "-C", str(ROOT)]
    head = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True,
                          check=False).stdout.strip() or None  # None: not a git checkout
    assert versions.get("git") == head
    if head:
        changed = subprocess.run([*git, "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                                 text=True, check=True).stdout.strip()
        assert versions["git_dirty"] == bool(changed)


EXIT_CHILD = """
import atexit, ctypes, sys, weakref
from orchestrator import cli
atexit.register(print, "atexit handler ran")
class Held: pass
held = Held()
weakref.finalize(held, print, "finalizer ran")
ctypes.CDLL(None).printf(b"printed by C\\n")  # as an FMU's own printf: buffered by C's stdio
cli.command(sys.argv[1:])
"""


@pytest.mark.parametrize("args, code", [(("run", SYSTEM, "--stop-time", "0.01", "--record", "car.travel"), 0),
                                        (("run", "no-such-system.toml"), 2)])
def test_the_cosim_command_exits_with_mains_code_after_its_output_and_exit_handlers(tmp_path, args, code):
    """cli.command (the `cosim` executable) skips the interpreter's teardown: the exit code is
    main()'s, everything printed arrives (what C printed too: os._exit flushes no C stream), the
    exit handlers and finalizers (temporary folders) run."""
    out = tmp_path / "r.csv"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}  # which unbuffers C's stdout too
    proc = subprocess.run([sys.executable, "-c", EXIT_CHILD, *map(str, args), "-o", str(out)], capture_output=True,
                          text=True, cwd=ROOT, timeout=600, check=False, env=env)
    assert proc.returncode == code, proc.stderr
    lines = proc.stdout.splitlines()
    assert "printed by C" in lines, lines
    lines.remove("printed by C")
    assert sorted(lines[-2:]) == ["atexit handler ran", "finalizer ran"], lines  # printed by the handlers
    if code == 0:
        assert lines[0].startswith(f"{out}: 11 rows x 1 signals") and len(pd.read_csv(out)) == 11
    else:
        assert "no-such-system.toml" in proc.stderr and not out.exists()


def test_the_written_system_reruns_to_the_same_results(run_dir, tmp_path):
    out, _ = run_dir
    res = cosim("run", out / "r.system.toml", "-o", tmp_path / "again.csv")
    assert res.returncode == 0, res.stderr
    again = pd.read_csv(tmp_path / "again.csv")
    first = pd.read_parquet(out / "r.parquet")
    assert again["body.body.a"].to_numpy() == pytest.approx(first["body.body.a"].to_numpy(), rel=1e-9, abs=1e-12)


@pytest.fixture(scope="module")
def run_report(run_dir):
    out, _ = run_dir
    return out, cosim("report", out / "r.parquet", "-o", out / "rep")


def test_report_of_a_run_makes_pngs_and_one_html_page(run_report):
    out, res = run_report
    assert res.returncode == 0, res.stderr
    assert {"signals.png", "response.png", "response.csv", "index.html"} <= {p.name for p in (out / "rep").iterdir()}
    page = (out / "rep" / "index.html").read_text()
    assert "signals.png" in page and "response.png" in page and "r.meta.json" in page and "r.system.toml" in page


def test_run_extrapolation_goes_into_the_written_system(tmp_path):
    res = cosim_here("run", SYSTEM, "--stop-time", "0.1", "--extrapolation", "past-outputs", "-o", tmp_path / "r.csv")
    assert res.returncode == 0, res.stderr
    assert 'extrapolation = "past-outputs"' in (tmp_path / "r.system.toml").read_text()
    assert json.loads((tmp_path / "r.meta.json").read_text())["experiment"]["extrapolation"] == "past-outputs"


@pytest.mark.parametrize("args, message", [
    (["run", "no/such/system.toml"], "no such system file"),
    (["run", SYSTEM, "-p", "car.d_bw"], "must be 'component.variable=value'"),
    (["run", SYSTEM, "-p", "car.nonsense=1"], "no variable 'nonsense'"),
    (["run", SYSTEM, "-p", "wheel.c=1"], "no component named 'wheel'"),
    (["run", SYSTEM, "-p", "car.d_bw=-5"], "outside its allowed range"),
    (["run", SYSTEM, "-p", "car.model=NoSuchCorner"], "no model named 'NoSuchCorner'"),
    (["run", SYSTEM, "--algorithm", "euler"], "unknown algorithm 'euler'"),
    (["run", SYSTEM, "--extrapolation", "cubic"], "unknown extrapolation 'cubic'"),
    (["run", SYSTEM, "--stop-time", "0.0005", "--step", "0.001"], "not a whole number"),
    (["run", SYSTEM, "-o", "results/x.txt"], "must end in .parquet or .csv"),
    (["report", "no/such/results.parquet"], "not a run's results"),
    (["sweep", SYSTEM, "no/such/sweep.toml"], "no such sweep file"),
    (["sweep", "no/such/system.toml", ROOT / "systems" / "lev_corner_sweep.toml"], "no such system file"),
    (["study", "lev", "--step", "0.0007", "--duration", "1", "-o", "{tmp}/lev"], "not a whole number"),
])
def test_user_errors_exit_2_with_a_one_line_reason(args, message, tmp_path):
    """In this process: the reason is main()'s (each command is run as a user types it elsewhere in
    this file and in test_orchestrator_sweep, test_optimize, test_studies_*)."""
    res = cosim_here(*[str(a).replace("{tmp}", str(tmp_path)) for a in args])
    assert res.returncode == 2
    assert message in res.stderr, res.stderr
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr


@pytest.mark.parametrize("command", ["run", "sweep", "report", "study"])
def test_help_has_an_example(command):
    res = cosim_here(command, "--help")
    assert res.returncode == 0 and "example: cosim " + command in res.stdout


def test_run_check_rest_names_the_corner_that_does_not_start_at_rest(tmp_path):
    """The verdict is printed and the run goes on; a corner that moves at t0 (tire.F_static 4000 N, the
    corner weighs 4315 N) is named with its derivative and nothing is written (the check is at t0:
    0.01 s runs show it)."""
    ok = cosim("run", SYSTEM, "--check-rest", "--stop-time", "0.01", "-o", tmp_path / "ok.parquet")
    assert ok.returncode == 0, ok.stderr
    assert "at rest on flat roads" in ok.stdout and (tmp_path / "ok.parquet").is_file()
    bad = cosim_here("run", SYSTEM, "--check-rest", "-p", "tire.F_static=4000", "--stop-time", "0.01",
                     "-o", tmp_path / "bad.parquet")  # in this process: the refusal is main()'s
    assert bad.returncode == 2
    assert "does not start at rest on a flat road (car: der(hub.v) = -7.87" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "bad.parquet").exists()


def test_export_help_lists_the_registered_models():
    from cosim.modeling import registry

    res = cosim_here("export", "--help")
    assert res.returncode == 0
    text = " ".join(res.stdout.split())  # argparse wraps the list
    assert all(name in text for name in registry.names()) and "Tire" in text


def test_the_run_report_loads_its_images_and_links_in_chromium(run_report, browser):  # noqa: F811
    out, res = run_report
    assert res.returncode == 0, res.stderr
    problems = check_page(browser, "run report", out / "rep" / "index.html", out)
    assert not problems, "\n".join(problems)
