"""Sweep and optimization files are checked against their system before a worker starts: every
problem one line, exit 2, no output folder (docs/sweeps.md's promise)."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim.errors import CosimError
from orchestrator import cli, optimize, optimize_file, sweep, sweep_file
from orchestrator.study_check import StudyCheckError

ROOT = Path(__file__).resolve().parents[1]
SYSTEM = ROOT / "systems" / "lev_quarter.toml"
SWEEP = (ROOT / "systems" / "lev_corner_sweep.toml").read_text()
OPTIMIZATION = (ROOT / "systems" / "lev_split_carrier_optimize.toml").read_text()


def cosim(capsys, *args):
    """(exit code, stdout, stderr) of `cosim` in this process."""
    code = cli.main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def _refused(capsys, tmp_path, command, text, name, edit, messages):
    """`cosim <command>` on ``text`` with ``edit`` (old, new) applied, written as ``name``: exit 2, one
    line per problem each naming its message, no traceback, no output folder.  (lines, stdout)."""
    old, new = edit
    assert old in text
    (tmp_path / name).write_text(text.replace(old, new))
    code, out, err = cosim(capsys, command, SYSTEM, tmp_path / name, "-o", tmp_path / "out")
    lines = err.strip().splitlines()
    assert code == 2 and "Traceback" not in err, err
    assert len(lines) == len(messages), lines
    for line, message in zip(lines, messages):
        assert message in line, lines
    assert not (tmp_path / "out").exists()
    return lines, out


SWEEP_CASES = {
    "misspelled parameter": (('"car.d_bw" = [', '"car.d_bww" = ['),
                             ["'car.d_bww': component 'car': no variable 'd_bww' to set (did you mean 'd_bw'?)"]),
    "a string among numbers": (("[800.0, 1000.0, 1300.0]", '[800.0, "x"]'), ["'car.d_bw': component 'car': "
                                                                             "'d_bw' is Real, got 'x'"]),
    "outside the declared range": (("1300.0]", "-1300.0]"), ["'d_bw' = -1300.0 is outside its allowed range [0.0, "]),
    "a recorded signal that is not there": (('"tire.tire.F"]', '"tire.tire.G"]'),
                                            ["[sweep] record 'tire.tire.G': 'tire.tire.G': component 'tire' has no connector 'tire.G'"]),
    "a variant's misspelled parameter": (('"car.m_a" = 11.0', '"car.m_aa" = 11.0'),
                                         ["s.toml with car.model = 'SplitCarrier': 'car.m_aa': component 'car': "
                                          "no variable 'm_aa' to set (did you mean 'm_a'?)"]),
    "an unknown model": (('"car.model" = "SplitCarrier"', '"car.model" = "SplitCarier"'), ["no model named"]),
    "two problems": (('"car.d_bw" = [800.0, 1000.0, 1300.0]', '"car.d_bww" = [800.0]\n"car.c_bw" = [1e12]'),
                     ["'car.d_bww'", "'c_bw' = 1000000000000.0 is outside"]),
}


@pytest.mark.parametrize("case", SWEEP_CASES)
def test_a_sweep_file_that_does_not_fit_its_system_is_refused_before_it_runs(case, tmp_path, capsys):
    lines, out = _refused(capsys, tmp_path, "sweep", SWEEP, "s.toml", *SWEEP_CASES[case])
    assert all(line.startswith(f"cosim: {tmp_path / 's.toml'}") for line in lines)
    assert out == ""


OPTIMIZATION_CASES = {
    "misspelled parameter": (('"car.k" = {', '"car.kk" = {'), ["'car.kk': component 'car': no variable 'kk' to set "
                                                               "(did you mean 'k'?)"]),
    "misspelled objective": (('objective = "tire.dynamic.rms"', 'objective = "tire.dynamc.rms"'),
                             ["[optimize] objective: 'tire.dynamc.rms' is not a criterion of this system "
                              "(did you mean 'tire.dynamic.rms'?)"]),
    "misspelled constraint": (('"body.rms" = { max', '"body.rsm" = { max'),
                              ["[constraints] 'body.rsm': 'body.rsm' is not a criterion"]),
    "a bound outside the declared range": (('max = 1000.0', 'max = 1e12'), ["'d_aw' = 1000000000000.0 is outside"]),
    "a fixed value of the wrong type": (('"car.m_b" = 189.0', '"car.m_b" = "heavy"'), ["'m_b' is Real, got 'heavy'"]),
}


@pytest.mark.parametrize("case", OPTIMIZATION_CASES)
def test_an_optimization_file_that_does_not_fit_its_system_is_refused_before_it_runs(case, tmp_path, capsys):
    _, out = _refused(capsys, tmp_path, "optimize", OPTIMIZATION, "o.toml", *OPTIMIZATION_CASES[case])
    assert "successfully" not in out


# A scheduler address nothing listens on: a run that got as far as connecting would fail there with
# another error, so the study-check error shows the check came before any worker or cluster.
NOWHERE = "tcp://127.0.0.1:9"


def test_a_sweep_run_from_python_is_checked_before_a_worker_starts(tmp_path):
    (tmp_path / "s.toml").write_text(SWEEP.replace('"car.d_bw" = [', '"car.d_bww" = ['))
    with pytest.raises(StudyCheckError) as info:
        sweep.run_sweep(SYSTEM, sweep_file.read(tmp_path / "s.toml"), tmp_path / "out", scheduler=NOWHERE,
                        progress=False)
    assert isinstance(info.value, CosimError)
    assert info.value.problems == [f"{tmp_path / 's.toml'}: 'car.d_bww': component 'car': no variable 'd_bww' "
                                   "to set (did you mean 'd_bw'?)"]
    assert not (tmp_path / "out").exists()


def test_an_optimization_run_from_python_is_checked_before_a_worker_starts(tmp_path):
    (tmp_path / "o.toml").write_text(OPTIMIZATION.replace('objective = "tire.dynamic.rms"',
                                                          'objective = "tire.dynamc.rms"'))
    with pytest.raises(StudyCheckError) as info:
        optimize.optimize(SYSTEM, optimize_file.read(tmp_path / "o.toml"), tmp_path / "out", scheduler=NOWHERE)
    assert isinstance(info.value, CosimError)
    [line] = info.value.problems
    assert line.startswith(f"{tmp_path / 'o.toml'}: [optimize] objective: 'tire.dynamc.rms' is not a criterion "
                           "of this system (did you mean 'tire.dynamic.rms'?) (criteria: ")
    assert "tire.dynamic.rms" in line.split("(criteria: ")[1].split(", ")  # what is allowed, named
    assert not (tmp_path / "out").exists()
