"""FMI call fuzzing of every exported FMU, each run outside the test process so a crash or a hang is a failure,
not the end (tests/fuzz_client.py: one fuzzer process per worker, a new one after a crash).

bench/fuzz_fmi.py drives a fuzzed and a shadow instance with hypothesis state machines over the raw
FMI 2.0 functions; a longer campaign is `python bench/fuzz_fmi.py FMU --examples 2000 --random`."""

from __future__ import annotations

from pathlib import Path

import pytest

import fmus
import shared_fmus

ROOT = Path(__file__).resolve().parents[1]
FUZZ = ROOT / "bench" / "fuzz_fmi.py"
EXAMPLES = 15
# The longest campaign measured takes 3.2 s with the interpreter's start (RoadVariableSpeed, ME, FMI
# 2.0, 15 sequences; every FMU, both kinds and versions, on an idle machine). The fuzzer calls a run
# a hang, dumping its stack and exiting, after HANG_S per sequence: 300 s for 15 sequences, 160 s
# for FMI 3.0's 8, above 50 x that; the timeout of the wait for a summary only bounds a fuzzer that
# cannot even do that, so it comes after it.
HANG_S = 20


@pytest.mark.parametrize("kind", ["CS", "ME"])
@pytest.mark.parametrize("name", fmus.names())
def test_fmi_calls_in_any_order_never_crash_hang_or_return_nan(name, kind, fuzzers):
    path = shared_fmus.fmu(name)
    code, summary, stderr = fuzzers[FUZZ].run(path, kind, EXAMPLES, HANG_S, timeout=HANG_S * EXAMPLES + 300)
    assert summary is not None, f"the fuzzer died (exit {code}): {stderr[-3000:]}"
    assert summary["failure"] is None, stderr[-6000:]
    assert code == 0
    # it did explore: illegal calls were made and each one was recovered from
    assert summary["sequences"] >= EXAMPLES and summary["illegal_calls"] > 50
    assert summary["recoveries"] >= summary["illegal_calls"]
