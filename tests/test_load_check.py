"""Damaged FMU binaries are found in a child process: `cosim validate` lists the cause (exit 1),
`cosim run` says it in one line (exit 2), and neither process dies with the library."""

from __future__ import annotations

import zipfile
from pathlib import Path

import fmpy
import pytest

import fault_fmu
from orchestrator import cli

MEMBER = f"binaries/{fmpy.platform}/Faulty{fmpy.sharedLibraryExtension}"


def _with_binary(fmu: Path, target: Path, change) -> Path:
    """A copy of ``fmu`` whose binary is ``change(binary bytes)``."""
    with zipfile.ZipFile(fmu) as zf:
        items = {name: zf.read(name) for name in zf.namelist()}
    items[MEMBER] = change(items[MEMBER])
    with zipfile.ZipFile(target, "w") as zf:
        for name, data in items.items():
            zf.writestr(name, data)
    return target


def _machine(code: int):
    def change(data: bytes) -> bytes:
        return data[:18] + code.to_bytes(2, "little") + data[20:]
    return change


@pytest.fixture(scope="module")
def faulty(tmp_path_factory):
    return fault_fmu.build(tmp_path_factory.mktemp("faulty"))


def _damaged(kind, folder: Path, faulty: Path) -> Path:
    if kind == "truncated binary":
        return _with_binary(faulty, folder / "t.fmu", lambda b: b[: len(b) // 2])
    if kind == "not an ELF file":
        return _with_binary(faulty, folder / "n.fmu", lambda b: b"#!/bin/sh\necho not a library\n")
    if kind == "wrong architecture":
        return _with_binary(faulty, folder / "a.fmu", _machine(183 if fmpy.platform_tuple.startswith("x86_64") else 62))
    if kind == "missing function":
        return fault_fmu.build(folder, fault_fmu.SOURCE.replace("fmi2DoStep(", "fmi2DoStepRenamed("))
    if kind == "crash in instantiate":
        return fault_fmu.build(folder, fault_fmu.SOURCE.replace("S *s = calloc(1, sizeof(S));",
                                                                "S *s = 0; s->time = 1;", 1))
    raise AssertionError(kind)


# kind -> what the one line says (the cause, as the ELF header, the loader or the child's exit shows it)
CASES = {
    "truncated binary": "truncated (",
    "not an ELF file": "not an ELF file",
    "wrong architecture": "(wrong architecture)",
    "missing function": "missing function fmi2DoStep (FMI 2.0 Co-Simulation)",
    "crash in instantiate": "crashes on instantiate (" + MEMBER + ") with signal 11 (SIGSEGV)",
}


@pytest.mark.parametrize("kind", CASES)
def test_validate_lists_a_damaged_binary_as_a_problem(kind, tmp_path, faulty, capsys, monkeypatch):
    monkeypatch.setenv("COSIM_CACHE", str(tmp_path / "cache"))
    fmu = _damaged(kind, tmp_path, faulty)
    code = cli.main(["validate", str(fmu)])
    out = capsys.readouterr().out.splitlines()
    assert code == 1, out
    assert any(CASES[kind] in line and line.startswith(f"{fmu}: ") for line in out), out
    assert out[-1].endswith("problem(s)"), out


@pytest.mark.parametrize("kind", ["truncated binary", "crash in instantiate"])
def test_run_names_the_fmu_and_the_cause_in_one_line(kind, tmp_path, faulty, capsys, monkeypatch):
    monkeypatch.setenv("COSIM_CACHE", str(tmp_path / "cache"))
    fmu = _damaged(kind, tmp_path, faulty)
    system = fault_fmu.system_file(tmp_path, fmu)
    code = cli.main(["run", str(system), "-o", str(tmp_path / "out" / "r.csv")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert str(fmu.resolve()) in err[0] and CASES[kind] in err[0], err
    assert not (tmp_path / "out").exists()


def test_a_sound_binary_is_checked_once_per_content(tmp_path, faulty, monkeypatch):
    """The second check of the same binary (another process: the in-process memory cleared) needs
    no child: its content hash is in the cache."""
    from cosim.simulation import load_check

    monkeypatch.setenv("COSIM_CACHE", str(tmp_path / "cache"))
    load_check.check(faulty)
    assert len(list((tmp_path / "cache" / "loads").glob("*.ok"))) == 1
    load_check._passed.clear()
    monkeypatch.setattr(load_check, "_probe", lambda path: pytest.fail("checked again in a child"))
    load_check.check(faulty)


def test_the_required_functions_are_the_standards_headers():
    """FMI 2.0: 25 common functions, 10 for Model Exchange, 9 for Co-Simulation (fmi2Functions.h,
    FMI 2.0.x section 2.1 and 3.2, 4.2); FMI 3.0 Co-Simulation adds fmi3DoStep to the common ones."""
    from cosim.simulation.load_check import required_functions

    fmi2 = required_functions("2.0")
    assert (len(fmi2["common"]), len(fmi2["ME"]), len(fmi2["CS"])) == (25, 10, 9)
    assert "fmi2DoStep" in fmi2["CS"] and "fmi2Instantiate" in fmi2["common"]
    fmi3 = required_functions("3.0")
    assert "fmi3DoStep" in fmi3["CS"] and "fmi3InstantiateCoSimulation" in fmi3["CS"]
    assert "fmi3InstantiateCoSimulation" not in fmi3["common"]


def test_an_archive_that_passed_is_known_by_its_content_without_reading_its_binary(tmp_path, faulty, monkeypatch):
    """Given the archive's sha256 (the unpacked folders are named by it), a new process finds the
    archive's stamp and neither unzips its binary nor starts a child; a changed archive is checked."""
    from cosim.simulation import load_check, unpacked

    monkeypatch.setenv("COSIM_CACHE", str(tmp_path / "cache"))
    load_check._passed.clear()  # as in a new process
    load_check.check(faulty, archive=unpacked.digest(faulty))
    load_check._passed.clear()
    with monkeypatch.context() as m:
        m.setattr(load_check.zipfile, "ZipFile", lambda *_: pytest.fail("the binary was read again"))
        m.setattr(load_check, "_probe", lambda path: pytest.fail("checked again in a child"))
        load_check.check(faulty, archive=unpacked.digest(faulty))
    damaged = _damaged("truncated binary", tmp_path, faulty)
    with pytest.raises(load_check.FMUError, match="truncated"):
        load_check.check(damaged, archive=unpacked.digest(damaged))
