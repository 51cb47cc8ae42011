"""System files from anywhere: broken TOML and SSP inputs give one line and exit 2, and nothing is written
outside the output folder (or the SSP extraction cache)."""

from __future__ import annotations

import io
import stat
import zipfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cosim.systems import load_system
from cosim.systems.ssp import write_ssp
from orchestrator import cli

ROOT = Path(__file__).resolve().parents[1]
QUARTER_CAR = ROOT / "systems" / "quarter_car.toml"


@pytest.fixture(scope="module")
def ssp_folder(tmp_path_factory, fmu_dir):
    return write_ssp(load_system(QUARTER_CAR), tmp_path_factory.mktemp("ssp") / "qc", fmu_dir)


def files_under(root: Path) -> set[Path]:
    return {p for p in root.rglob("*")}


@pytest.fixture(scope="module")
def home(tmp_path_factory, ssp_folder, fmu_dir):
    """A HOME of this module's own, shared by its cases, and every case still sees what a run writes
    into it outside the cache.  Its FMU cache starts with the quarter car's FMUs the session exported
    into ``fmu_dir`` for ``ssp_folder`` (by name, with their source records: the cache's layout for a
    folder set up by a test session), so no case exports them again: the first case to reach an
    export paid 4-12 s for it (12-25 s per case with a HOME per case)."""
    import shutil

    home = tmp_path_factory.mktemp("home")
    cache = home / ".cache" / "cosim" / "fmus"
    cache.mkdir(parents=True)
    for spec in load_system(QUARTER_CAR).components.values():
        shutil.copy2(Path(fmu_dir) / f"{spec.model}.fmu", cache)
    shutil.copytree(Path(fmu_dir) / ".by-source", cache / ".by-source")
    return home


def run_cli(tmp_path, home, system, capsys, monkeypatch, *extra):
    """`cosim run` in-process with ``home`` as HOME; returns (exit code, stderr) and checks nothing
    escaped the output folder (nothing new in ``tmp_path`` or ``home`` but the output and the cache)."""
    monkeypatch.setenv("HOME", str(home))
    out = tmp_path / "out"
    before = files_under(tmp_path) | files_under(home)
    code = cli.main(["run", str(system), "-o", str(out / "r.csv"), *extra])
    err = capsys.readouterr().err
    cache = home / ".cache" / "cosim"
    written = {p for p in (files_under(tmp_path) | files_under(home)) - before
               if out not in p.parents and p != out and cache not in p.parents and p not in (home / ".cache", cache)}
    assert not written, f"written outside the output folder: {sorted(map(str, written))}"
    assert not (tmp_path.parent / "escaped.txt").exists() and not Path("/tmp/cosim-escaped.txt").exists()
    return code, err


def assert_one_line(code, err, message):
    assert code == 2, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert message in err, err


TOML_CASES = {
    "truncated": (lambda t: t[: t.index('model = "QuarterCar"') + 12], "not valid TOML"),
    "duplicate component": (lambda t: t + '\n[components.car]\nmodel = "QuarterCar"\n', "not valid TOML"),
    "not utf-8": (lambda t: t.replace("quarter-car", "quarter-\udcff-car"), "not UTF-8"),
    "infinite stop time": (lambda t: t.replace("stop_time = 5.0", "stop_time = inf"), "stop_time must be a finite"),
    "huge stop time": (lambda t: t.replace("stop_time = 5.0", "stop_time = 1e300"), "steps (at most 1e+10)"),
    "overflowing number": (lambda t: t.replace("stop_time = 5.0", "stop_time = 1e999"), "stop_time must be a finite"),
    "tiny step": (lambda t: t.replace("step_size = 0.001", "step_size = 1e-300"), "steps (at most 1e+10)"),
    "text for a number": (lambda t: t.replace("stop_time = 5.0", 'stop_time = "five"'), "must be a finite number"),
    "NaN parameter": (lambda t: t.replace('model = "QuarterCar"', 'model = "QuarterCar"\nparameters = { c_bw = nan }'),
                      "'c_bw' = nan is not a finite number"),
    "huge parameter": (lambda t: t.replace('model = "QuarterCar"', 'model = "QuarterCar"\nparameters = { c_bw = 1e308 }'),
                       "outside its allowed range"),
    "huge integer": (lambda t: t.replace('model = "QuarterCar"',
                                         'model = "QuarterCar"\nparameters = { "solver.method" = 99999999999 }'),
                     "outside its allowed range"),
    "components not a table": (lambda t: "components = 5\n" + t.split("[components.road]")[0], "must be a table"),
    "connection not a table": (lambda t: "connections = [1, 2]\n" + t.split("[[connections]]")[0],
                               "connection 1 must be a table"),
    "connector not a string": (lambda t: t.replace('from = "road.FL.z"', "from = 5"), "'from' must be a string"),
    "missing component": (lambda t: t.replace('from = "car.mount.F"', 'from = "chassis.mount.F"'),
                          "no component named 'chassis'"),
    "missing FMU": (lambda t: t.replace('model = "Tire"', 'fmu = "/nonexistent/Tire.fmu"'), "does not exist"),
    "absolute path to a non-FMU": (lambda t: t.replace('model = "Tire"', 'fmu = "/etc/hostname"'), "is not an FMU"),
    "output into its own input": (lambda t: t + '\n[[connections]]\nfrom = "car.travel"\nto = "car.arb.F"\n',
                                  "unit mismatch, m cannot be converted to N"),
}


@pytest.mark.parametrize("case", TOML_CASES)
def test_broken_toml_is_one_line_exit_2(case, tmp_path, home, capsys, monkeypatch):
    mutate, message = TOML_CASES[case]
    system = tmp_path / "system.toml"
    system.write_bytes(mutate(QUARTER_CAR.read_text()).encode("utf-8", "surrogateescape"))
    assert_one_line(*run_cli(tmp_path, home, system, capsys, monkeypatch), message)


def test_a_cycle_through_direct_feedthrough_is_named(tmp_path, home, capsys, monkeypatch):
    """Two tires whose forces drive each other's hub: every output depends on the other's input."""
    text = (QUARTER_CAR.read_text() + '\n[components.tire2]\nmodel = "Tire"\n'
            '[[connections]]\nfrom = "tire.tire.deflection"\nto = "tire2.hub.z"\n'
            '[[connections]]\nfrom = "tire2.tire.deflection"\nto = "tire2.road.z"\n')
    text = text.replace('from = "car.hub.z"\nto = "tire.hub.z"', 'from = "tire2.tire.deflection"\nto = "tire.hub.z"')
    system = tmp_path / "loop.toml"
    system.write_text(text)
    assert_one_line(*run_cli(tmp_path, home, system, capsys, monkeypatch), "algebraic loop")


def _archive(folder: Path, target: Path, extra=(), skip=()):
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as zf:
        for p in sorted(folder.rglob("*")):
            arc = str(p.relative_to(folder))
            if p.is_file() and arc not in skip:
                zf.write(p, arc)
        for item in extra:
            item(zf)
    return target


def _symlink(zf):
    info = zipfile.ZipInfo("resources/link.fmu")
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    zf.writestr(info, "/etc/passwd")


def _bomb(zf):
    zf.writestr("resources/bomb.bin", b"\0" * (8 << 20))  # 8 MiB of zeros, a few KiB compressed


def _duplicate(zf):
    zf.writestr("SystemStructure.ssd", "<x/>")


SSP_CASES = {
    "truncated archive": (lambda a: a.write_bytes(a.read_bytes()[: len(a.read_bytes()) // 2]), "not a zip archive"),
    "damaged archive": (lambda a: a.write_bytes(a.read_bytes()[:200] + b"\0" * 4000 + a.read_bytes()[4200:]),
                        "damaged or truncated archive"),
    "entry escaping": ("../../escaped.txt", "would be extracted outside"),
    "absolute entry": ("/tmp/cosim-escaped.txt", "would be extracted outside"),
    "symbolic link": (_symlink, "is a symbolic link"),
    "zip bomb": (_bomb, "bytes uncompressed (COSIM_SSP_MAX_BYTES)"),
    "duplicate entry": (_duplicate, "appears twice"),
}


@pytest.mark.parametrize("case", SSP_CASES)
def test_broken_ssp_archive_is_one_line_exit_2(case, tmp_path, home, ssp_folder, capsys, monkeypatch):
    how, message = SSP_CASES[case]
    monkeypatch.setenv("COSIM_SSP_MAX_BYTES", str(4 << 20))
    archive = tmp_path / "in" / "qc.ssp"
    archive.parent.mkdir()
    if isinstance(how, str):
        _archive(ssp_folder, archive, [lambda zf: zf.writestr(how, "gotcha")])
    elif case in ("truncated archive", "damaged archive"):
        _archive(ssp_folder, archive)
        how(archive)
    else:
        _archive(ssp_folder, archive, [how])
    assert_one_line(*run_cli(tmp_path, home, archive, capsys, monkeypatch), message)


def _edit_ssd(old, new, count=1):
    def edit(folder: Path):
        ssd = folder / "SystemStructure.ssd"
        text = ssd.read_text()
        assert old in text, old
        ssd.write_text(text.replace(old, new, count))
    return edit


def _edit_ssv(old, new):
    def edit(folder: Path):
        ssv = folder / "resources" / "road.ssv"
        ssv.write_text(ssv.read_text().replace(old, new))
    return edit


def _prologue(doctype):
    def edit(folder: Path):
        ssd = folder / "SystemStructure.ssd"
        head, _, body = ssd.read_text().partition("?>")
        ssd.write_text(head + "?>" + doctype + body)
    return edit


SSD_CASES = {
    "not XML": (lambda f: (f / "SystemStructure.ssd").write_text("<ssd:System"), "is not XML"),
    "billion laughs": (_prologue('<!DOCTYPE x [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;">'
                                 '<!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;">]>'), "declares XML entities"),
    "external entity": (_prologue('<!DOCTYPE x [<!ENTITY e SYSTEM "file:///etc/passwd">]>'), "declares XML entities"),
    "schema violation": (_edit_ssd("ssd:Elements>", "ssd:Elementz>", -1), "not valid SSP 1.0: Failed to validate"),
    "duplicate component": (_edit_ssd('name="tire"', 'name="road"'), "two components are named 'road'"),
    "huge number": (_edit_ssd('stopTime="5.0"', 'stopTime="1e999"'), "stop_time must be a finite number"),
    "text for a number": (_edit_ssd('stopTime="5.0"', 'stopTime="soon"'),
                          "'soon' is not a valid value of the atomic type 'xs:double'"),
    "missing parameter file": (lambda f: (f / "resources" / "road.ssv").unlink(), "parameter file"),
    "bad parameter value": (_edit_ssv('<ssv:Real value="20.0"', '<ssv:Real value="fast"'),
                            "(resources/road.ssv): not valid SSP 1.0"),
    "component is the SSD itself": (_edit_ssd('source="resources/tire.fmu"', 'source="SystemStructure.ssd"'),
                                    "is not an FMU"),
    "missing FMU": (lambda f: (f / "resources" / "car.fmu").unlink(), "does not exist"),
}


@pytest.mark.parametrize("case", SSD_CASES)
def test_broken_ssd_folder_is_one_line_exit_2(case, tmp_path, home, ssp_folder, capsys, monkeypatch):
    import shutil

    edit, message = SSD_CASES[case]
    folder = tmp_path / "in" / "qc"
    shutil.copytree(ssp_folder, folder)
    edit(folder)
    assert_one_line(*run_cli(tmp_path, home, folder, capsys, monkeypatch), message)


@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck), database=None, derandomize=True)
@given(cut=st.integers(0, 10_000), flips=st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)),
                                                    max_size=6))
def test_random_damage_to_a_toml_file_never_gives_a_traceback(cut, flips, tmp_path_factory):
    """Truncate and flip bytes anywhere: the run either works or stops with one line and exit 2."""
    import contextlib

    tmp = tmp_path_factory.mktemp("damaged")
    data = bytearray(QUARTER_CAR.read_bytes())
    data = data[: max(1, len(data) - cut % len(data))] if cut % 3 == 0 else data
    for pos, byte in flips:
        data[pos % len(data)] = byte
    system = tmp / "system.toml"
    system.write_bytes(bytes(data))
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = cli.main(["run", str(system), "--stop-time", "0.002", "--record", "car.travel",
                         "-o", str(tmp / "out" / "r.csv")])
    assert code in (0, 2), err.getvalue()
    assert "Traceback" not in err.getvalue() and len(err.getvalue().strip().splitlines()) <= 1, err.getvalue()
