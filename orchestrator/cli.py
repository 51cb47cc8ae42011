"""The `cosim` command: export, inspect and validate FMUs; run, sweep and report systems; run the studies;
the frequency-domain commands (analysis_cli.py)."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

EXAMPLES = {
    "export": "cosim export QuarterCar Tire -o build/fmus --fmi 2,3",
    "info": "cosim info build/fmus/QuarterCar.fmu",
    "validate": "cosim validate build/fmus/QuarterCar.fmu",
    "study": "cosim study lev -o results/lev",
    "run": "cosim run systems/quarter_car.toml --stop-time 2 -p car.d_bw=2000 -o results/run.parquet",
    "sweep": "cosim sweep systems/lev_quarter.toml systems/lev_corner_sweep.toml -o results/sweep --workers 2",
    "report": "cosim report results/sweep",
    "optimize": "cosim optimize systems/lev_quarter.toml systems/lev_split_carrier_optimize.toml -o results/lev_optimize",
    "leaf": "cosim leaf van-front --rate 136.7",
    "convert": "cosim convert systems/quarter_car.toml -o build/quarter_car.ssp",
}


def _export(args):
    from cosim.modeling import registry

    versions = _fmi_versions(args.fmi)
    names = args.models or registry.names()
    for name in names:
        for version in versions:
            t0 = time.perf_counter()
            res = registry.export_model(name, out_dir=args.output, force=args.force, fmi_version=version)
            state = "built" if res.rebuilt else "up to date"
            print(f"{res.path}  FMI {version}.0  {state}  {res.path.stat().st_size / 1024:.0f} KiB  "
                  f"{time.perf_counter() - t0:.2f} s")
    return 0


def _fmi_versions(text):
    """'2', '3' or '2,3' -> (2,), (3,), (2, 3)."""
    from cosim.errors import ExportError
    from cosim.modeling.exporter import FMI_VERSIONS

    try:
        versions = tuple(dict.fromkeys(int(v) for v in text.split(",")))
    except ValueError:
        versions = ()
    if not versions or any(v not in FMI_VERSIONS for v in versions):
        raise ExportError(f"--fmi {text!r}: give 2, 3 or 2,3")
    return versions


def _convert(args):
    """A system file in the other form: TOML -> SSP (FMUs built and packed in) or SSP -> TOML."""
    from cosim.errors import SystemDescriptionError
    from cosim.systems.load import load_system
    from cosim.systems.ssp import write_ssp
    from cosim.systems.toml_file import write_toml

    out = Path(args.output)
    writers = {".ssp": write_ssp, ".toml": write_toml}
    if out.suffix not in writers:
        raise SystemDescriptionError(f"{out}: the converted system must end in .ssp or .toml")
    system = load_system(args.system)
    out.parent.mkdir(parents=True, exist_ok=True)
    writers[out.suffix](system, out)
    print(f"{out}: {system.name}, {len(system.components)} components, written from {args.system}")
    return 0


def _info(args):
    from orchestrator import fmu_inspect

    print("\n".join(fmu_inspect.info_lines(args.fmu)))
    return 0


def _validate(args):
    from cosim.errors import FMUError
    from orchestrator import fmu_inspect

    try:
        path = fmu_inspect.open_fmu(args.fmu)
        md = fmu_inspect.description(path)
    except FMUError as exc:  # validation's answer: a problem, exit 1
        print(f"cosim: {exc}", file=sys.stderr)
        return 1
    problems = fmu_inspect.problems(path, md)
    for p in problems:
        print(f"{args.fmu}: {p}")
    print(f"{args.fmu}: {'valid' if not problems else f'{len(problems)} problem(s)'}")
    return 1 if problems else 0


def _study(args):
    if args.name != "quarter-car":
        from orchestrator.studies import registry

        return registry.run(args)
    from orchestrator.studies import quarter_car

    print("Quarter-car frequency response from the exported FMUs (Jacobi master, 1 ms) vs two-mass theory")
    t0 = time.perf_counter()
    rows = quarter_car.run(Path(args.output), step_size=args.step or 1e-3)
    print(quarter_car.table(rows))
    worst = max(abs(r.body_error) for r in rows)
    print(f"largest body-acceleration error {100 * worst:.3f} %; results in {Path(args.output) / 'quarter_car_response.csv'}"
          f" ({time.perf_counter() - t0:.1f} s)")
    return 0


def _run(args):
    from orchestrator import overrides, run

    output = args.output
    if Path(output).suffix not in (".parquet", ".csv"):
        print(f"cosim: output '{output}' must end in .parquet or .csv", file=sys.stderr)
        return 2
    if args.check_rest:
        from cosim.simulation.equilibrium import check_at_rest

        check_at_rest(run.prepare(args.system, overrides.parse(args.parameter))[0])
        print(f"{args.system}: at rest on flat roads (every state derivative at t0 below 1e-6); running")
    res = run.run(args.system, overrides=overrides.parse(args.parameter), start_time=args.start_time,
                  stop_time=args.stop_time, step_size=args.step, compile_missing=args.compile, algorithm=args.algorithm,
                  extrapolation=args.extrapolation, record=args.record or None,
                  output_interval=args.output_interval, output=output)
    print(f"{res.path}: {len(res.recorded)} rows x {len(res.recorded.keys)} signals "
          f"({res.meta['elapsed_s']:.1f} s); metadata in {res.path.with_name(res.path.stem + '.meta.json')}")
    if "stopped" in res.meta:  # an FMU ended the simulation early, as it may
        print(f"  {res.meta['stopped']}")
    crit = res.criteria
    for key in ("body.weighted_rms", "body.rms", "tire.dynamic.rms", "driver.weighted_rms", "middle.weighted_rms",
                "rear.weighted_rms", "K_ges"):
        if key in crit:
            print(f"  {key} = {crit[key]:.4g}")
    return 0


def _sweep(args):
    from orchestrator import sweep_file

    plan = sweep_file.read(args.sweep)
    if not Path(args.system).is_file():  # a user error: one line and exit 2, before Dask is imported (0.9 s CPU)
        print(f"cosim: {args.system}: no such system file", file=sys.stderr)
        return 2
    from orchestrator import sweep

    t0 = time.perf_counter()
    table = sweep.run_sweep(args.system, plan, args.output, workers=args.workers, scheduler=_scheduler(args),
                            retry_failed=args.retry_failed, restart=args.restart)
    failed = table[table["status"] != "ok"]
    print(f"{args.output}: {len(table)} points, {len(failed)} failed ({time.perf_counter() - t0:.1f} s); "
          f"table in {Path(args.output) / 'criteria.csv'}")
    for _, row in failed.iterrows():
        print(f"  point {row['point']} failed: {row['error']}")
    return 3 if len(failed) else 0


def _optimize(args):
    from orchestrator import optimize_file

    problem = optimize_file.read(args.optimization)
    if not Path(args.system).is_file():  # before Dask is imported, as in _sweep
        print(f"cosim: {args.system}: no such system file", file=sys.stderr)
        return 2
    from orchestrator import optimize

    res = optimize.optimize(args.system, problem, args.output, workers=args.workers, scheduler=_scheduler(args),
                            restart=args.restart)
    at = ", ".join(f"{k} = {v:.6g}" for k, v in res.x.items())
    print(f"{args.output}: {problem.objective} = {res.row[problem.objective]:.6g} at {at} "
          f"({'feasible' if res.feasible else 'INFEASIBLE'}, {'converged' if res.converged else 'NOT converged'}, "
          f"{res.evaluations} points, {res.generations} generations); report in {Path(args.output) / 'index.html'}")
    if res.grid_best is not None:
        print(f"  best of the {problem.grid}-per-parameter grid: {problem.objective} = "
              f"{res.grid_best[problem.objective]:.6g}")
    return 0 if res.converged and res.feasible else 3


def _report(args):
    from orchestrator import report_input

    report_input.kind(Path(args.results))  # a path that is no results: refused before the plotting imports
    from orchestrator import report

    path = report.report(args.results, args.output)
    print(f"report: {path}")
    return 0


def _leaf(args):
    from fmus.leaf_spring import equivalent_rate
    from fmus.vehicles import van

    geometry, ratio, rate, travel = {
        "van-front": (van.FRONT_GEOMETRY, van.ASSUMED["front_leaf_motion_ratio"], van.FRONT_LEAF_RATE, van.SEED["front_stops"]),
        "van-rear": (van.REAR_GEOMETRY, 1.0, None, van.SEED["rear_stops"]),
    }[args.suspension]
    if args.rate is not None:
        rate = args.rate * 1e3
    if rate is None:  # the rear van leaf is given by its parabolic geometry
        from fmus.leaf_spring import parabolic_rate

        leaf = van.ASSUMED["rear_leaf"]
        rate = parabolic_rate(leaf["E"], leaf["n"], leaf["width"], van.REAR_LEAF_THICKNESS, leaf["span"],
                              leaf["clamp"], leaf["clamp_factor"])
    if args.travel:
        travel = tuple(x / 1e3 for x in args.travel)
    # the leaf's geometry carries its motion ratio (the leaf end on the arm), so the rate given is the
    # leaf's own: multiplying it by MR^2 here as well would apply the ratio twice
    res = equivalent_rate(rate, geometry, travel)
    print(f"{args.suspension}: leaf rate {rate / 1e3:.3f} N/mm, leaf motion ratio {res.leaf_motion_ratio:.3f} "
          f"(van: {ratio:.3f}), leaf wheel rate {res.leaf_design_rate / 1e3:.3f} N/mm; "
          f"equivalent coil spring {res.spring_rate / 1e3:.3f} N/mm at installed motion ratio {res.motion_ratio:.4f} "
          f"(k_wheel / MR^2 alone: {res.formula_rate / 1e3:.3f} N/mm)")
    print(res.table())
    ok = abs(res.design_error) < 0.005 and abs(res.max_error) < 0.04
    print(f"wheel-rate error: {100 * res.design_error:.3f} % at design (limit 0.5 %), "
          f"{100 * res.max_error:.3f} % largest over {1e3 * travel[0]:.0f}..{1e3 * travel[1]:.0f} mm (limit 4 %): "
          f"{'within' if ok else 'OUTSIDE'} seed 000's limits")
    return 0 if ok else 1


class _ExportHelp(argparse.HelpFormatter):
    """`cosim export -h` lists the registered models: the registry's entry-point scan costs a few
    tenths of a second, which no other command should pay."""

    def _get_help_string(self, action):
        text = super()._get_help_string(action)
        if action.dest == "models":
            from cosim.modeling import registry

            text += "; registered: " + ", ".join(registry.names()).replace("%", "%%")
        return text


def _cluster_options(parser):
    """Where the points run: local worker processes, or a running scheduler (docs/sweeps.md)."""
    parser.add_argument("--workers", type=int, default=2, help="local Dask worker processes (default 2)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="address of a running Dask scheduler (e.g. tls://10.0.0.5:8786)")
    where.add_argument("--scheduler-file", metavar="FILE",
                       help="the file a running Dask scheduler wrote (dask scheduler --scheduler-file, "
                            "dask-jobqueue, dask-mpi)")
    parser.add_argument("--tls-ca-file", metavar="PEM", help="TLS: the CA that signed the scheduler's certificate "
                        "(default: Dask's configuration, distributed.comm.tls.*)")
    parser.add_argument("--tls-cert", metavar="PEM", help="TLS: this client's certificate")
    parser.add_argument("--tls-key", metavar="PEM", help="TLS: this client's private key")


def _scheduler(args):
    """The running scheduler the command's options name, or None (a local cluster)."""
    from orchestrator.cluster import Scheduler

    tls = [args.tls_ca_file, args.tls_cert, args.tls_key]
    if not (args.scheduler or args.scheduler_file):
        if any(tls):
            from orchestrator.cluster import ClusterError

            raise ClusterError("--tls-ca-file/--tls-cert/--tls-key are for a running scheduler: "
                               "give --scheduler or --scheduler-file")
        return None
    return Scheduler(address=args.scheduler, file=Path(args.scheduler_file) if args.scheduler_file else None,
                     **{k: Path(v) if v else None for k, v in zip(("tls_ca_file", "tls_cert", "tls_key"), tls)})


class Parser(argparse.ArgumentParser):
    """A command's parser whose options are added when it is first used (its arguments parsed or its
    help shown), by ``options(parser)``: options whose choices or help name what a module defines
    (the algorithms, the analysis excitations) import it only for the command that needs it, not for
    every `cosim` start."""

    def __init__(self, *args, options=None, **kwargs):
        super().__init__(*args, **kwargs)
        self._options = options

    def _complete(self):
        if self._options is not None:
            options, self._options = self._options, None
            options(self)

    def parse_known_args(self, args=None, namespace=None):
        self._complete()
        return super().parse_known_args(args, namespace)

    def format_usage(self):
        self._complete()
        return super().format_usage()

    def format_help(self):
        self._complete()
        return super().format_help()


def _run_options(r):
    from cosim.systems.spec import ALGORITHMS, EXTRAPOLATIONS

    r.add_argument("system", help="system file")
    r.add_argument("--start-time", type=float, help="start time [s] (default: the system's experiment)")
    r.add_argument("--stop-time", type=float, help="stop time [s] (default: the system's experiment)")
    r.add_argument("--step", type=float, help="communication step [s]")
    r.add_argument("--algorithm", help=f"{', '.join(ALGORITHMS)} (default: the system's experiment)")
    r.add_argument("--extrapolation", help=f"input rates over a step: {', '.join(EXTRAPOLATIONS)} (default: the "
                   "system's experiment; unset there, output derivatives when every connected FMU gives them, "
                   "else past outputs)")
    r.add_argument("-p", "--parameter", action="append", metavar="COMP.VAR=VALUE",
                   help="set a parameter (repeatable); COMP.model=NAME swaps a built-in model")
    r.add_argument("--record", action="extend", nargs="+", metavar="COMP.VAR",
                   help="signals to keep, several after one flag or the flag repeated (default: all outputs)")
    r.add_argument("--output-interval", type=float, help="sampling of the results [s] (default: every step)")
    r.add_argument("--compile", action="store_true",
                   help="build a missing binary for this platform from the FMU's sources (needs cmake)")
    r.add_argument("--check-rest", action="store_true",
                   help="first check that the system starts at rest with its roads made flat; name what moves")
    r.add_argument("-o", "--output", default="results/run.parquet", help="results file, .parquet or .csv "
                   "(default results/run.parquet); metadata goes beside it")


def build_parser():
    """Every command and its options; a command's own modules are imported when it runs."""
    # allow_abbrev=False everywhere: a prefix (--stop) must not be taken for an option (--stop-time)
    p = Parser(prog="cosim", description="FMI co-simulation toolkit for vehicle ride studies", allow_abbrev=False)
    sub = p.add_subparsers(dest="command", required=True)

    def command(name, fn, help_text, options=None):
        sp = sub.add_parser(name, help=help_text, description=help_text, epilog=f"example: {EXAMPLES[name]}",
                            allow_abbrev=False, options=options)
        sp.set_defaults(fn=fn)
        return sp

    e = command("export", _export, "export component models as FMI 2.0 and/or 3.0 FMUs (CS and ME)")
    e.formatter_class = _ExportHelp  # the registry is scanned for `cosim export -h` only, not for every command
    e.add_argument("models", nargs="*", metavar="MODEL", help="model names (default: all)")
    e.add_argument("--fmi", default="2", metavar="VERSIONS",
                   help="FMI version(s): 2, 3 or 2,3 (default 2); FMI 3.0 FMUs go to OUTPUT/fmi3/")
    e.add_argument("-o", "--output", default="build/fmus", help="output folder (default: build/fmus)")
    e.add_argument("--force", action="store_true", help="rebuild even if the FMU is up to date")
    i = command("info", _info, "show an FMU's variables, units and capabilities")
    i.add_argument("fmu")
    v = command("validate", _validate, "validate an FMU with FMPy; exit 1 if it has problems")
    v.add_argument("fmu")
    lf = command("leaf", _leaf, "equivalent coil spring of a leaf suspension and the wheel-rate check of seed 000")
    lf.add_argument("suspension", choices=["van-front", "van-rear"], help="suspension geometry (fmus/vehicles/van.py)")
    lf.add_argument("--rate", type=float, help="measured leaf rate [N/mm] (default: the van's)")
    lf.add_argument("--travel", type=float, nargs=2, metavar=("REBOUND", "BUMP"),
                    help="wheel travel range [mm] (default: the bump-stop limits)")
    from orchestrator.studies import registry

    s = command("study", _study, "run a study on built-in defaults (the seed papers' settings)")
    s.add_argument("name", choices=["quarter-car", *registry.STUDIES],
                   help="quarter-car: frequency response vs theory; " + "; ".join(
                       f"{k}: {v}" for k, v in registry.STUDIES.items()))
    s.add_argument("-o", "--output", default="results", help="results folder (default: results)")
    s.add_argument("--step", type=float, default=None, help="communication step [s] (default 0.001)")
    s.add_argument("--duration", type=float, default=None,
                   help="simulated time of each random-road run [s] (default: the seed's)")
    s.add_argument("--workers", type=int, default=2, help="Dask workers for the study's sweeps (default 2)")
    command("run", _run, "simulate a system (.toml, .ssp or SSD folder); write results and metadata", _run_options)
    w = command("sweep", _sweep, "run a parameter sweep on Dask; exit 3 if some points failed")
    w.add_argument("system", help="system file")
    w.add_argument("sweep", help="sweep file (TOML: [sweep], [parameters], [variants.NAME])")
    w.add_argument("-o", "--output", default="results/sweep", help="results folder (default results/sweep); "
                   "rerun to resume: finished points are kept (only for the same system and sweep)")
    _cluster_options(w)
    w.add_argument("--retry-failed", action="store_true", help="rerun points that failed before")
    w.add_argument("--restart", action="store_true", help="remove the folder's sweep results first and compute "
                   "every point again (a folder of another system or sweep is otherwise refused)")
    op = command("optimize", _optimize, "minimize a criterion over bounded parameters (differential evolution "
                 "on Dask); exit 3 if not converged or infeasible")
    op.add_argument("system", help="system file")
    op.add_argument("optimization", help="optimization file (TOML: [optimize], [parameters], [fixed], "
                    "[constraints], [reference])")
    op.add_argument("-o", "--output", default="results/optimize", help="results folder (default results/optimize); "
                    "rerun to resume: evaluated points are kept (only for the same system and problem)")
    _cluster_options(op)
    op.add_argument("--restart", action="store_true", help="remove the folder's results first and evaluate "
                    "every point again (a folder of another system or problem is otherwise refused)")
    cv = command("convert", _convert, "write a system file in the other form: TOML as SSP or SSP as TOML")
    cv.add_argument("system", help="system file (.toml, .ssp or SSD)")
    cv.add_argument("-o", "--output", required=True, help="the file to write, FILE.ssp or FILE.toml")
    rp = command("report", _report, "plots (PNG) and an HTML page of a run's results or a sweep folder")
    rp.add_argument("results", help="a run's .parquet/.csv or a sweep folder")
    rp.add_argument("-o", "--output", help="report folder (default: beside the results)")
    from orchestrator import analysis_cli

    analysis_cli.register(sub)  # linearize, modes, bode, spectral
    return p


def main(argv=None):
    # one BLAS thread unless the user asks for more (as Dask does for its workers): the matrices here
    # are small (a linearized vehicle has tens of states), and OpenBLAS's pool, started when numpy is
    # first imported, spins its threads for 0.1 s CPU per process, a one-step run's third.  Only
    # before that import (the `cosim` command), so a program calling main() keeps its environment
    if "numpy" not in sys.modules:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from cosim.errors import CosimError

    args = build_parser().parse_args(argv)
    try:
        return args.fn(args)
    except CosimError as exc:  # a study file's check (study_check.StudyCheckError) names every problem, one line each
        for problem in getattr(exc, "problems", None) or [str(exc).splitlines()[0]]:
            print(f"cosim: {problem}", file=sys.stderr)
        return 2
    except (OSError, ValueError) as exc:  # a file we cannot read or write, a value we cannot use
        print(f"cosim: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cosim: interrupted (a sweep resumes where it stopped when run again)", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug, not the user's input: still one line; python -X dev shows the traceback
        if sys.flags.dev_mode:
            raise
        print(f"cosim: internal error, {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''} "
              "(a bug: please report it with the command; python -X dev -m orchestrator.cli shows where)",
              file=sys.stderr)
        return 70  # EX_SOFTWARE: apart from a refused input (2)


def command(argv=None):
    """The `cosim` executable: main(), then the process ends without the interpreter tearing down
    every module and object (numpy, pyarrow, the FMUs' libraries: 0.05 s CPU after a one-step run,
    measured with os.times) once its output is flushed and the exit handlers (atexit, weakref.finalize:
    temporary folders, logging) have run.  With a thread still running, a profiler or tracer
    attached (it reports after the program), or output that cannot be flushed, it exits the
    ordinary way, as `python -m orchestrator.cli` always does."""
    import atexit
    import threading

    code = main(argv)
    code = 0 if code is None else code
    if threading.active_count() > 1 or sys.getprofile() is not None or sys.gettrace() is not None:
        sys.exit(code)
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):  # a closed pipe, say: Python's own exit reports it
        sys.exit(code)
    atexit._run_exitfuncs()  # once: from here on the process only ends
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
    _flush_c_streams()  # what an FMU printed with C's stdio, which os._exit would drop
    os._exit(code)


def _flush_c_streams():
    import ctypes

    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no C library to ask (not a POSIX system): nothing buffered by it here
        pass


if __name__ == "__main__":  # python -m orchestrator.cli: the ordinary exit, for what runs it (cProfile, -m pdb)
    sys.exit(main())
