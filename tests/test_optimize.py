"""`cosim optimize` on a Dask LocalCluster: seed 002's split carrier (k, d_aw) minimizing the dynamic
tire load with the body acceleration at most the 2M car's, on short runs: the optimum is feasible,
is the best evaluated point, beats a grid over the same bounds; every point is kept; a rerun
resumes without simulating; the penalty is what the docs say; bad files are named."""

from __future__ import annotations

import io
import json
import tomllib

import pandas as pd
import pytest
from browser_support import browser, check_page  # noqa: F401  (browser: a fixture of this module)
from test_orchestrator_cli import ROOT, cosim, cosim_here

from orchestrator import optimize, optimize_file, sweep_store
from orchestrator.cluster import local_cluster
from orchestrator.study_check import StudyCheckError

SYSTEM = ROOT / "systems" / "lev_quarter.toml"


def problem(**head):
    data = tomllib.loads((ROOT / "systems" / "lev_split_carrier_optimize.toml").read_text())
    data["optimize"].update({"stop_time": 2.0, "popsize": 4, "maxiter": 4, "grid": 3, **head})
    return optimize_file.parse(data)


@pytest.fixture(scope="module")
def client():
    from dask.distributed import Client

    with local_cluster(2) as cluster, Client(cluster) as c:
        yield c


@pytest.fixture(scope="module")
def optimized(client, tmp_path_factory):
    out = tmp_path_factory.mktemp("opt")
    stream = io.StringIO()
    outcome = optimize.optimize(SYSTEM, problem(), out, client=client, stream=stream)
    return out, outcome, stream.getvalue()


def test_the_optimum_is_feasible_and_the_best_evaluated_point(optimized):
    _, res, _ = optimized
    assert res.feasible and res.row["status"] == "ok"
    assert res.row["body.rms"] <= res.reference["body.rms"]  # the constraint: at most the 2M car's
    evo = res.table[res.table["role"] == "evolution"]
    assert res.fitness == evo["fitness"].min()
    assert 0.3 <= res.x["car.k"] <= 3.0 and 20.0 <= res.x["car.d_aw"] <= 1000.0


def test_the_optimum_beats_the_grid_over_the_same_bounds(optimized):
    _, res, _ = optimized
    grid = res.table[res.table["role"] == "grid"]
    assert len(grid) == 9 and sorted(set(grid["car.k"])) == pytest.approx([0.3, 1.65, 3.0], rel=1e-15)
    assert res.row["tire.dynamic.rms"] < grid[grid["feasible"]]["tire.dynamic.rms"].min()
    assert res.row["tire.dynamic.rms"] < res.reference["tire.dynamic.rms"]  # seed 002: the 3M car lowers it


def test_every_point_is_kept_and_a_line_per_generation(optimized):
    out, res, log = optimized
    stored = sweep_store.read_points(out)
    assert len(stored) == res.evaluations + 1 + 9  # evolution, the reference, the grid
    assert set(stored["role"]) == {"reference", "evolution", "grid"}
    assert sweep_store.read_signals(out).groupby("point").size().eq(401).all()  # 2 s at 5 ms
    lines = [line for line in log.splitlines() if line.startswith("generation ")]
    assert len(lines) == res.generations == 4 and "tire.dynamic.rms" in lines[0]
    assert {"convergence.png", "design_space.png", "optimum.csv", "history.csv", "index.html"} <= \
        {p.name for p in out.iterdir()}
    table = pd.read_csv(out / "optimum.csv").set_index("quantity")
    assert table.loc["car.k", "optimum"] == pytest.approx(res.x["car.k"], rel=1e-12)


def test_the_penalty_is_the_relative_violation_times_the_reference_objective(optimized):
    _, res, _ = optimized
    p = problem()
    limit, j_ref = res.reference["body.rms"], res.reference["tire.dynamic.rms"]
    for _, r in res.table[res.table["status"] == "ok"].iterrows():
        violation = max(0.0, (r["body.rms"] - limit) / limit)
        assert r["fitness"] == pytest.approx(r["tire.dynamic.rms"] + p.penalty * j_ref * violation, rel=1e-12)
        assert r["feasible"] == (violation == 0.0)


def test_a_rerun_resumes_without_simulating(optimized, client):
    out, res, _ = optimized
    parts = sweep_store.parts(out, "points")
    again = optimize.optimize(SYSTEM, problem(), out, client=client, stream=io.StringIO())
    assert sweep_store.parts(out, "points") == parts  # nothing new was written
    assert again.x == res.x and again.fitness == res.fitness


@pytest.mark.parametrize("change, said, typed", [
    ({"penalty": 20.0}, "the optimization differs (optimizer.penalty 10.0 then, 20.0 now)", True),
    ({"stop_time": 3.0}, "the optimization differs (options.stop_time 2.0 then, 3.0 now)", False),
])
def test_a_rerun_of_another_problem_is_refused_in_one_line_and_the_folder_untouched(optimized, change, said, typed,
                                                                                    tmp_path):
    """typed: `cosim optimize` as a user types it (a process); else cli.main in this process."""
    out, _, _ = optimized
    before = {p: (p.stat().st_mtime_ns, p.stat().st_size) for p in out.rglob("*") if p.is_file()}
    data = tomllib.loads((ROOT / "systems" / "lev_split_carrier_optimize.toml").read_text())
    data["optimize"].update({"stop_time": 2.0, "popsize": 4, "maxiter": 4, "grid": 3, **change})
    (tmp_path / "o.toml").write_text(toml_text(data))
    assert optimize_file.read(tmp_path / "o.toml").objective == problem().objective
    res = (cosim if typed else cosim_here)("optimize", SYSTEM, tmp_path / "o.toml", "-o", out)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1, res.stderr
    assert lines[0].startswith(f"cosim: {out}: holds results of another optimization: ") and said in lines[0], lines
    assert "--restart" in lines[0]
    assert {p: (p.stat().st_mtime_ns, p.stat().st_size) for p in out.rglob("*") if p.is_file()} == before


def toml_text(data: dict) -> str:
    """The optimization file of ``data`` (tables of scalars and inline tables)."""
    def value(v):
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        return json.dumps(v)

    lines = []
    for table, body in data.items():
        lines.append(f"[{table}]")
        lines += [f'"{k}" = {value(v)}' for k, v in body.items()]
    return "\n".join(lines) + "\n"


def test_an_objective_that_is_not_a_criterion_is_named_before_anything_runs(client, tmp_path):
    with pytest.raises(StudyCheckError, match="objective: 'tire.nope' is not a criterion of this system"):
        optimize.optimize(SYSTEM, problem(objective="tire.nope"), tmp_path / "out", client=client,
                          stream=io.StringIO())
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("text, message", [
    ('[optimize]\nobjective = "body.rms"', "names no parameter to optimize"),
    ('[optimize]\n[parameters]\n"car.k" = { min = 1.0, max = 2.0 }', "needs objective"),
    ('[optimize]\nobjective = "x"\n[parameters]\n"car.k" = { min = 2.0, max = 1.0 }', "must be above min"),
    ('[optimize]\nobjective = "x"\npop = 3\n[parameters]\n"car.k" = { min = 1.0, max = 2.0 }', "unknown key(s) pop"),
    ('[optimize]\nobjective = "x"\n[parameters]\n"car.k" = { min = 1.0, max = 2.0 }\n[constraints]\n"b" = { max = "ref" }',
     "must be a finite number"),
])
def test_bad_optimization_files_are_named(tmp_path, text, message):
    (tmp_path / "o.toml").write_text(text)
    res = cosim_here("optimize", SYSTEM, tmp_path / "o.toml", "-o", tmp_path / "out")  # `cosim optimize` as typed: the rerun test
    assert res.returncode == 2 and message in res.stderr and "Traceback" not in res.stderr, res.stderr
    assert str(tmp_path / "o.toml") in res.stderr


def test_a_missing_system_file_is_named(tmp_path):
    res = cosim_here("optimize", tmp_path / "nope.toml", ROOT / "systems" / "lev_split_carrier_optimize.toml")
    assert res.returncode == 2 and "nope.toml: no such system file" in res.stderr, res.stderr


def test_the_optimization_page_loads_its_images_and_links_in_chromium(optimized, browser):  # noqa: F811
    out, _, _ = optimized
    problems = check_page(browser, "optimize", out / "index.html", out)
    assert not problems, "\n".join(problems)
