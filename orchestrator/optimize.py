"""`cosim optimize`: minimize a criterion over bounded parameters, subject to bounds on others.

scipy's differential evolution proposes a population per generation; the population is
evaluated in parallel on Dask through its ``workers=`` map: the map runs the whole population as
one batch of sweep points (the sweep's Evaluator: shipped FMUs, reset between points) and then
applies scipy's function to each member, which only looks the result up. Constraints enter as a
static penalty, ``f = J + penalty * |J_ref| * sum of relative violations``, so infeasible designs
rank behind feasible ones of similar objective; the reported optimum says whether it is feasible.

Every evaluated point is kept as in a sweep (``points/``, ``signals/``, ``criteria.csv`` with
its role: reference, evolution or grid, and its generation). A rerun of the same files resumes:
the optimizer, seeded, proposes the same points and finds them done. Only the same files on the
same system resume (orchestrator.fingerprint: a folder of another system, problem or optimizer
setting is refused with what differs; ``restart=True``, ``--restart``, computes it anew).

The criteria come from time-domain simulation (``TimeDomain``). A faster objective (spectral
RMS from a frequency-domain analysis of the linearized system, say) plugs in as another
evaluator with the same ``evaluate(points) -> rows`` interface."""

from __future__ import annotations

import itertools
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from cosim.errors import CosimError

from . import fingerprint, metadata, study_check, sweep_store
from .cluster import close_local
from .optimize_file import REFERENCE, Problem
from .run import prepare
from .sweep import Evaluator, row, start_client
from .sweep_file import Point

FAILED = 1e12  # fitness of a point whose simulation failed, in reference objective units


class OptimizationError(CosimError):
    """The optimization cannot go on: a criterion it needs is not in the results, the reference failed."""


class TimeDomain:
    """Criteria of points by simulation on Dask, kept in the sweep dataset of ``out``."""

    def __init__(self, system, problem: Problem, out: Path, client):
        swaps = {**problem.fixed, **(problem.reference or {})}
        models = {str(v) for k, v in swaps.items() if k.endswith(".model")}
        values = {v for v in swaps.values() if isinstance(v, str)}
        self.evaluator = Evaluator(system, client, problem.options, models, values)
        sweep_store.quarantine(out)  # a damaged part's points are evaluated again
        self.writer = sweep_store.Writer(out, self.evaluator.options["record"], flush_seconds=math.inf,
                                         flush_points=10**9)
        done = sweep_store.read_points(out)
        self.rows = {r["point"]: r for r in done.to_dict("records")}

    def evaluate(self, points: list[Point], role: str, generation: int) -> list[dict]:
        """Rows of ``points`` (criteria, status), simulating only those not evaluated before."""
        todo, seen = [], set()
        for p in points:
            if p.id not in self.rows and p.id not in seen:
                seen.add(p.id)
                todo.append(p)
        by_id = {p.id: p for p in todo}
        swept = list(points[0].values) if points else []

        def finished(result):
            entry = {"role": role, "generation": generation, **row(by_id[result["point"]], swept, result)}
            self.writer.add(entry, result.get("signals"))
            self.rows[entry["point"]] = entry

        if todo:
            self.evaluator.run([(p.id, p.overrides) for p in todo], finished)
            self.writer.flush()  # a generation is on disk before the next starts
        return [self.rows[p.id] for p in points]


@dataclass
class Outcome:
    x: dict
    row: dict
    fitness: float
    feasible: bool
    evaluations: int  # simulated by this optimization (reference and grid excluded)
    generations: int
    converged: bool
    message: str
    reference: dict | None
    grid_best: dict | None
    table: pd.DataFrame
    history: pd.DataFrame


class Optimization:
    def __init__(self, problem: Problem, evaluator, stream=None):
        self.problem, self.evaluator = problem, evaluator
        self.names = list(problem.bounds)
        self.stream = stream if stream is not None else sys.stderr
        self.reference = None
        self.generation = 0
        self.evolution: list[str] = []  # point ids in the order the optimizer asked for them

    def point(self, x) -> Point:
        values = {n: float(v) for n, v in zip(self.names, x)}
        return Point(values, {**self.problem.fixed, **values})

    # ------------------------------------------------------------------ scoring

    def limits(self) -> dict:
        out = {}
        for name, pair in self.problem.constraints.items():
            out[name] = tuple(self.reference[name] if bound == REFERENCE else bound for bound in pair)
        return out

    def _criterion(self, entry, name):
        if name not in entry or entry[name] is None or (isinstance(entry[name], float) and math.isnan(entry[name])):
            known = sorted(k for k, v in entry.items() if isinstance(v, float) and k not in self.names)
            raise OptimizationError(f"criterion '{name}' is not in the results (criteria: {', '.join(known)})")
        return float(entry[name])

    def score(self, entry) -> tuple[float, bool]:
        """(penalized objective, feasible) of an evaluated point."""
        scale = abs(self.reference[self.problem.objective]) if self.reference else 1.0
        scale = scale or 1.0
        if entry["status"] != "ok":
            return FAILED * scale, False
        objective = self._criterion(entry, self.problem.objective)
        violation = 0.0
        for name, (lo, hi) in self.limits().items():
            g = self._criterion(entry, name)
            if hi is not None and g > hi:
                violation += (g - hi) / (abs(hi) or 1.0)
            if lo is not None and g < lo:
                violation += (lo - g) / (abs(lo) or 1.0)
        return objective + self.problem.penalty * scale * violation, violation == 0.0

    # ------------------------------------------------------------------ the run

    def _reference(self):
        if self.problem.reference is None:
            return
        point = Point({}, dict(self.problem.reference))
        entry = self.evaluator.evaluate([point], "reference", -1)[0]
        if entry["status"] != "ok":
            raise OptimizationError(f"the reference point failed: {entry.get('error')}")
        self.reference = entry
        self._criterion(entry, self.problem.objective)
        for name in self.problem.constraints:
            self._criterion(entry, name)

    def _map(self, func, population):
        """scipy's ``workers``: the whole population simulated as one batch, then ``func`` per member."""
        population = [np.asarray(x) for x in population]
        points = [self.point(x) for x in population]
        self.evaluator.evaluate(points, "evolution", self.generation)
        self.evolution += [p.id for p in points]
        self.generation += 1
        return [func(x) for x in population]

    def fitness(self, x) -> float:
        return self.score(self.evaluator.rows[self.point(x).id])[0]

    def _progress(self, xk, convergence=0.0):
        entry = self.evaluator.rows[self.point(xk).id]
        fit, feasible = self.score(entry)
        at = ", ".join(f"{n} = {v:.5g}" for n, v in zip(self.names, xk))
        print(f"generation {self.generation - 1}/{self.problem.maxiter}: best {self.problem.objective} = "
              f"{entry.get(self.problem.objective, float('nan')):.6g} ({'feasible' if feasible else 'infeasible'}, "
              f"fitness {fit:.6g}) at {at}; {len(set(self.evolution))} points evaluated; "
              f"population spread {1.0 / convergence if convergence else float('inf'):.3g} of tol", file=self.stream,
              flush=True)

    def grid(self) -> dict | None:
        n = self.problem.grid
        if n < 2:
            return None
        axes = [np.linspace(lo, hi, n) for lo, hi in self.problem.bounds.values()]
        points = [self.point(x) for x in itertools.product(*axes)]
        rows = self.evaluator.evaluate(points, "grid", -1)
        best = min(rows, key=lambda r: (not self.score(r)[1], self.score(r)[0]))
        return best

    def run(self) -> Outcome:
        from scipy.optimize import differential_evolution

        self._reference()
        p = self.problem
        t0 = time.perf_counter()
        result = differential_evolution(self.fitness, bounds=list(p.bounds.values()), workers=self._map,
                                        updating="deferred", rng=p.seed, popsize=p.popsize, maxiter=p.maxiter,
                                        tol=p.tol, polish=False, init="latinhypercube", callback=self._progress)
        elapsed = time.perf_counter() - t0
        best_point = self.point(result.x)
        entry = self.evaluator.rows[best_point.id]
        fit, feasible = self.score(entry)
        grid_best = self.grid()
        table = self.table()
        history = self.history(table)
        print(f"differential evolution: {result.message} after {result.nit} generations, "
              f"{len(set(self.evolution))} points ({elapsed:.1f} s)", file=self.stream, flush=True)
        return Outcome(best_point.values, entry, fit, feasible, len(set(self.evolution)), int(result.nit),
                       bool(result.success), str(result.message), self.reference, grid_best, table, history)

    def table(self) -> pd.DataFrame:
        frame = pd.DataFrame(list(self.evaluator.rows.values()))
        scores = [self.score(r) for r in self.evaluator.rows.values()]
        frame["fitness"] = [s[0] for s in scores]
        frame["feasible"] = [s[1] for s in scores]
        return frame

    def history(self, table: pd.DataFrame) -> pd.DataFrame:
        """Per generation: the best fitness and the best feasible objective found so far."""
        evo = table[table["role"] == "evolution"].sort_values("generation")
        rows, best, best_feasible, count = [], math.inf, math.inf, 0
        for generation, group in evo.groupby("generation"):
            count += len(group)
            best = min(best, group["fitness"].min())
            feasible = group[group["feasible"]]
            if len(feasible):
                best_feasible = min(best_feasible, feasible[self.problem.objective].min())
            rows.append({"generation": int(generation), "points": count, "best_fitness": best,
                         f"best_feasible_{self.problem.objective}": best_feasible,
                         "population_median_fitness": float(group["fitness"].median())})
        return pd.DataFrame(rows)


def optimize(system, problem: Problem, out: str | Path, *, workers: int = 2, scheduler=None,
             client=None, stream=None, restart: bool = False) -> Outcome:
    """Run the optimization into ``out`` (resumes there) and write its tables, figures and page.

    The problem is checked against the system first (orchestrator.study_check): its names,
    values, bounds, objective and constraints; one that does not fit raises StudyCheckError
    naming every problem before a worker starts or ``out`` is made. A folder that holds the
    results of another system or problem raises ResumeError (orchestrator.fingerprint) before
    anything in it changes; ``restart=True`` removes its results (once the client is up) and
    evaluates every point again."""
    system, source = prepare(system)
    study_check.check_optimization(system, problem)
    out = Path(out)
    mark = fingerprint.of_optimization(system, problem)
    if not restart:
        fingerprint.check(out, mark)
    own = client is None
    cluster = None
    if own:  # before the folder is made: a scheduler that cannot run the points leaves nothing behind
        client, cluster = start_client(scheduler, workers)
    ended = False
    try:
        if restart:
            fingerprint.clear(out)
        out.mkdir(parents=True, exist_ok=True)
        fingerprint.write(out, mark)  # before any result
        evaluator = TimeDomain(system, problem, out, client)
        outcome = Optimization(problem, evaluator, stream).run()
        ended = True
    finally:
        if own:
            client.close()
            if cluster is not None:
                close_local(cluster, abandoned=not ended)  # interrupted: its evaluations in flight are given up
    info = {"system": system.name, "system_file": str(source) if source else None,
            "system_sha256": metadata.system_hash(system),
            "optimization_file": str(problem.source) if problem.source else None,
            "objective": problem.objective, "bounds": problem.bounds, "fixed": problem.fixed,
            "constraints": problem.constraints, "reference": problem.reference, "options": evaluator.evaluator.options,
            "optimizer": {"method": "scipy.optimize.differential_evolution", "seed": problem.seed,
                          "popsize": problem.popsize, "maxiter": problem.maxiter, "tol": problem.tol,
                          "penalty": problem.penalty, "polish": False},
            "result": {"x": outcome.x, "fitness": outcome.fitness, "feasible": outcome.feasible,
                       "converged": outcome.converged, "message": outcome.message,
                       "generations": outcome.generations, "evaluations": outcome.evaluations},
            "versions": metadata.versions(), "command": sys.argv[:],
            "meta": {**metadata.describe(system),  # parameters, models, experiment, date: the report's header
                     "units": evaluator.evaluator.units([problem.fixed, problem.reference or {}])}}
    (out / "optimization.json").write_text(json.dumps(info, indent=1, default=str))
    from . import optimize_report  # matplotlib and scipy.signal: 2.6 s, not for a refused problem or folder

    optimize_report.write(out, problem, outcome)
    return outcome
