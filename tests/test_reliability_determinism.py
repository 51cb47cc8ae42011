"""Same system, same seed: bit-identical results across runs, the Python and the compiled loop, and Dask
sweeps on one or two workers (whose points match a run in this process)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cosim.simulation.simulate import simulate
from cosim.systems import build, load_system, resolve
from orchestrator import overrides as _overrides
from orchestrator import run as _run
from orchestrator import sweep_file
from orchestrator.cluster import local_cluster
from orchestrator.sweep import run_sweep
from orchestrator.sweep_store import point_frame

ROOT = Path(__file__).resolve().parents[1]
LEV = ROOT / "systems" / "lev_quarter.toml"  # ISO 8608 class D random road (seeded) and the evaluation FMU
STOP = 0.5


def bits(frame: pd.DataFrame) -> np.ndarray:
    return np.ascontiguousarray(frame.to_numpy(dtype=float)).view(np.uint64)


@pytest.fixture(scope="module")
def resolved(fmu_dir):
    system = load_system(LEV)
    system.experiment.stop_time = STOP
    return resolve(build(system, fmu_dir))


def test_two_runs_are_bit_identical_and_the_seed_matters(resolved, fmu_dir):
    first, second = simulate(resolved), simulate(resolved)
    assert list(first.columns) == list(second.columns) and len(first) == round(STOP / 1e-3) + 1
    assert np.array_equal(bits(first), bits(second))
    other = load_system(LEV)
    other.experiment.stop_time = STOP
    other.components["road"].parameters["random.seed"] = 2
    reseeded = simulate(resolve(build(other, fmu_dir)))
    assert not np.array_equal(bits(first), bits(reseeded))  # the road is random: the seed must show


def test_python_loop_and_compiled_loop_are_bit_identical(resolved):
    compiled, python = simulate(resolved, fast=True), simulate(resolved, fast=False)
    assert np.array_equal(bits(compiled), bits(python))


SWEEP = f"""
[sweep]
mode = "list"
stop_time = {STOP}
record = ["body.body.a", "tire.tire.F"]
[parameters]
"car.d_bw" = [800.0, 1300.0]
"road.random.seed" = [1, 7]
"""


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    from dask.distributed import Client

    folder = tmp_path_factory.mktemp("determinism")
    (folder / "sweep.toml").write_text(SWEEP)
    plan = sweep_file.read(folder / "sweep.toml")
    out = {1: folder / "w1", 2: folder / "w2"}
    # one cluster, scaled from one worker to two between the sweeps (a cluster started and
    # stopped for each cost 2-3 s more); the second sweep's points run on the first sweep's
    # worker as well as on a new one
    cluster = local_cluster(1)
    try:
        with Client(cluster) as client:
            run_sweep(LEV, plan, out[1], client=client, progress=False)
            cluster.scale(2)
            client.wait_for_workers(2, timeout=600)  # a guard: the new worker says when it is up
            run_sweep(LEV, plan, out[2], client=client, progress=False)
    finally:
        cluster.close()
    return plan, out


def test_sweep_points_are_bit_identical_on_one_and_two_workers_and_in_process(sweeps):
    plan, out = sweeps
    for point in plan.points:
        one, two = point_frame(out[1], point.id), point_frame(out[2], point.id)
        assert list(one.columns) == list(two.columns)
        assert np.array_equal(bits(one), bits(two)), point.id
        here = _run.run(LEV, overrides=_overrides.parse([f"{k}={v}" for k, v in point.overrides.items()]),
                        stop_time=STOP, record=list(one.columns[1:]), progress=False).frame
        assert np.array_equal(bits(here), bits(one)), point.id
    first, last = (point_frame(out[1], p.id) for p in (plan.points[0], plan.points[-1]))
    assert not np.array_equal(bits(first), bits(last))
