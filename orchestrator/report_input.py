"""What `cosim report` was given: a run's results file or a sweep folder, told apart (and anything
else refused) before the plotting libraries are imported: matplotlib and scipy.signal are 1.9 s CPU
of the 2.1 s a refused path took when report.py checked it."""

from __future__ import annotations

from pathlib import Path

from cosim.errors import CosimError

RESULTS_SUFFIXES = (".parquet", ".csv")


class ReportError(CosimError):
    """The results to report on are missing or not ours."""


def kind(results: Path) -> str:
    """'sweep' for a sweep folder (one with criteria.parquet), 'run' for a run's results file."""
    if results.is_dir() and (results / "criteria.parquet").is_file():
        return "sweep"
    if results.is_file() and results.suffix in RESULTS_SUFFIXES:
        return "run"
    raise ReportError(f"{results}: not a run's results (.parquet/.csv) or a sweep folder (with criteria.parquet)")
