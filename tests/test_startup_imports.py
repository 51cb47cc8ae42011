"""`cosim run` imports what the command uses (issue 29): a time-domain run of a system whose every
component is an FMU file loads no pandas (nor pyarrow's compute layer under it, nor its file systems:
the results go to a local file), no scipy or sympy, no Dask, neither the model registry (its
entry-point scan) nor the exporter, no installed distribution's metadata (importlib.metadata) and not
the frequency-domain layer (cosim.analysis, whose commands share the parser). The run is made in a
fresh interpreter, since this one has imported everything the other tests needed; what it costs is
bench/startup.py's to measure."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd

from cosim.systems import load_system
from cosim.systems.ssp import write_ssp

ROOT = Path(__file__).resolve().parents[1]
NOT_NEEDED = ("pandas", "pyarrow.compute", "pyarrow.fs", "scipy", "sympy", "dask", "distributed", "matplotlib",
              "cosim.modeling.registry", "cosim.modeling.exporter", "importlib.metadata", "cosim.analysis")
CHILD = """
import json, sys
from orchestrator import cli
code = cli.main(sys.argv[1:])
print(json.dumps({"code": code, "loaded": [m for m in %r if m in sys.modules]}))
"""


def test_a_run_of_fmu_files_loads_no_table_library_registry_or_exporter(tmp_path, fmu_dir):
    ssp = write_ssp(load_system(ROOT / "systems" / "quarter_car.toml"), tmp_path / "qc.ssp", fmu_dir)
    out = tmp_path / "run.parquet"
    proc = subprocess.run([sys.executable, "-c", CHILD % (NOT_NEEDED,), "run", str(ssp), "--stop-time", "0.01",
                           "--record", "car.travel", "-o", str(out)], capture_output=True, text=True, timeout=300,
                          cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report == {"code": 0, "loaded": []}, report
    # the file written without pandas reads back as the run: 11 rows, t = n h, the one signal asked for
    frame = pd.read_parquet(out)
    assert list(frame.columns) == ["time", "car.travel"]
    assert frame["time"].tolist() == [n * 1e-3 for n in range(11)]


def test_the_results_file_is_the_one_pyarrow_parquet_writes(tmp_path):
    """write_results calls pyarrow's Parquet writer without pyarrow.parquet (which imports every file
    system): the file is byte for byte what pyarrow.parquet.write_table(use_dictionary=False) writes."""
    import numpy as np
    import pyarrow.parquet as pq

    from cosim.simulation.simulate import Recorded, write_results

    time = 0.25 + np.arange(1001) * 1e-3
    data = np.asfortranarray(np.column_stack([np.sin(time), np.exp(-time), np.full_like(time, np.nan)]))
    keys = ["body.body.a", "car.travel", "tire.lift"]
    ours = write_results(Recorded(keys, time, data), tmp_path / "ours.parquet")
    pq.write_table(pq.read_table(ours), tmp_path / "theirs.parquet", use_dictionary=False)
    assert ours.read_bytes() == (tmp_path / "theirs.parquet").read_bytes()
    back = pd.read_parquet(ours)
    assert list(back.columns) == ["time", *keys] and np.array_equal(back["time"].to_numpy(), time)
    assert np.array_equal(back[keys].to_numpy(), data, equal_nan=True)



def test_a_pyarrow_whose_private_writer_changed_still_writes_the_same_file(tmp_path, monkeypatch):
    """The writer write_results calls is pyarrow's private API: where it no longer takes these
    arguments, the public pyarrow.parquet.write_table writes the file, byte for byte the same."""
    import numpy as np

    from cosim.simulation import simulate
    from cosim.simulation.simulate import Recorded, write_results

    time = np.arange(101) * 1e-2
    data = np.asfortranarray(np.column_stack([np.cos(time), time**2]))
    keys = ["body.body.a", "car.travel"]
    before = write_results(Recorded(keys, time, data), tmp_path / "private.parquet").read_bytes()

    def changed(path, schema):
        raise TypeError("__init__() got an unexpected keyword argument 'writer_engine_version'")

    monkeypatch.setattr(simulate, "_parquet_writer", changed)
    assert write_results(Recorded(keys, time, data), tmp_path / "public.parquet").read_bytes() == before
