"""The CLI's forms a user types: several values after one flag, a system converted between TOML
and SSP and back to the same system, `cosim info`'s table (the at-rest check's verdict printed:
tests/test_orchestrator_cli.py::test_run_check_rest_names_the_corner_that_does_not_start_at_rest)."""

from __future__ import annotations

import pandas as pd
from test_orchestrator_cli import SYSTEM, cosim, cosim_here

from cosim.systems.load import load_system
from cosim.systems.toml_file import to_dict


def test_record_takes_several_values_after_one_flag_and_still_repeats(tmp_path):
    res = cosim("run", SYSTEM, "--stop-time", "0.05", "--record", "body.body.a", "tire.tire.F", "--record",
                "car.travel", "-o", tmp_path / "r.csv")
    assert res.returncode == 0, res.stderr
    assert list(pd.read_csv(tmp_path / "r.csv").columns) == ["time", "body.body.a", "tire.tire.F", "car.travel"]


def test_toml_to_ssp_and_back_is_the_same_system(tmp_path):
    res = cosim("convert", SYSTEM, "-o", tmp_path / "qc.ssp")
    assert res.returncode == 0, res.stderr
    res = cosim("convert", tmp_path / "qc.ssp", "-o", tmp_path / "qc.toml")
    assert res.returncode == 0, res.stderr
    assert to_dict(load_system(tmp_path / "qc.toml")) == to_dict(load_system(SYSTEM))
    bad = cosim_here("convert", SYSTEM, "-o", tmp_path / "qc.xml")  # in this process: a refusal before any work
    assert bad.returncode == 2 and "must end in .ssp or .toml" in bad.stderr and not (tmp_path / "qc.xml").exists()


def test_info_columns_are_aligned_on_long_defaults(evaluation_fmus):
    info = cosim("info", evaluation_fmus["Road"])  # the session's Road FMU (`cosim export`: test_master_and_cli)
    assert info.returncode == 0, info.stderr
    table = [line for line in info.stdout.splitlines() if line.startswith("  ")]
    head = table[0]
    assert head.split() == ["name", "causality", "type", "unit", "start", "range", "description"]
    starts = [head.index(c) for c in ("causality", "type ", "unit", "start", "range", "description")]
    for line in table[1:]:  # every column starts where its heading does: no value runs into the next column
        assert all(line[s - 2:s] == "  " for s in starts), line
