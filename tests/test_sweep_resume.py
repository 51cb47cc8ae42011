"""A rerun resumes a results folder only when its results are of the same system and sweep
(orchestrator.fingerprint): one parameter, one FMU archive or the sweep's values changed is
refused with one line and exit 2, the folder untouched; a folder from before the fingerprint is
refused the same way; the same FMU zipped again (new dates, the same members) still resumes;
--restart computes the folder anew; a study's sweep rerun after a change computes anew and one
without reuses its results.

The points run the hand-written test FMU of fault_fmu.py: its output y is the time, so a point's
y.peak is the stop time."""

from __future__ import annotations

import hashlib
import json
import shutil
import zipfile
from pathlib import Path

import pandas as pd
import pytest
from fault_fmu import SOURCE, build
from test_orchestrator_cli import cosim

from cosim.systems import load_system
from orchestrator import fingerprint, sweep, sweep_file, sweep_store
from orchestrator.cluster import local_cluster
from orchestrator.fingerprint import ResumeError
from orchestrator.run import prepare
from orchestrator.studies import common

SWEEP = """[sweep]
mode = "list"
[parameters]
"f.step_delay" = [{values}]
"""


def system_text(fmu: Path, stop_time=0.1, crash_at=1e9) -> str:
    return f"""[experiment]
stop_time = {stop_time}
step_size = 0.01
[components.f]
fmu = "{fmu}"
[components.f.parameters]
crash_at = {crash_at}
"""


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    return build(tmp_path_factory.mktemp("faulty"))


@pytest.fixture(scope="module")
def client():
    from dask.distributed import Client

    with local_cluster(1) as cluster, Client(cluster) as c:
        yield c


@pytest.fixture
def study(tmp_path, fmu, client):
    """A finished sweep of three points in tmp_path/out; (system file, sweep file, out)."""
    system, plan = tmp_path / "faulty.toml", tmp_path / "sweep.toml"
    system.write_text(system_text(fmu))
    plan.write_text(SWEEP.format(values="0.0, 1e-5, 2e-5"))
    table = sweep.run_sweep(system, sweep_file.read(plan), tmp_path / "out", client=client, progress=False)
    assert (table["status"] == "ok").all() and table["f.y.peak"].tolist() == pytest.approx([0.1] * 3, abs=1e-12)
    return system, plan, tmp_path / "out"


def snapshot(folder: Path) -> dict:
    """Every file of ``folder``: (size, modification time, sha256), by path."""
    return {p.relative_to(folder).as_posix(): (p.stat().st_size, p.stat().st_mtime_ns,
                                               hashlib.sha256(p.read_bytes()).hexdigest())
            for p in sorted(folder.rglob("*")) if p.is_file()}


def refused(system, plan, out, *expected):
    """`cosim sweep` into ``out``: exit 2, one line naming the folder, each of ``expected`` and
    what to do; nothing in ``out`` changed."""
    before = snapshot(out)
    res = cosim("sweep", system, plan, "-o", out, "--workers", "1")
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1, res.stderr
    line = lines[0]
    assert line.startswith(f"cosim: {out}: ") and "not resumed" in line and "--restart" in line, line
    for text in expected:
        assert text in line, line
    assert snapshot(out) == before
    return line


def test_a_changed_parameter_is_refused_naming_it(study, fmu):
    system, plan, out = study
    system.write_text(system_text(fmu, crash_at=0.05))
    refused(system, plan, out, "the system differs", "parameter 'f.crash_at' 1000000000.0 then, 0.05 now")


def test_a_changed_experiment_is_refused_naming_it(study, fmu):
    system, plan, out = study
    system.write_text(system_text(fmu, stop_time=0.2))
    refused(system, plan, out, "the system differs", "experiment.stop_time 0.1 then, 0.2 now")


def test_a_changed_fmu_archive_is_refused_naming_the_component(study, tmp_path):
    system, plan, out = study
    fmu = Path(system.read_text().split('fmu = "')[1].split('"')[0])
    changed = tmp_path / "changed.fmu"
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(changed, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":  # one default changed: another model
                data = data.replace(b'<Real start="0"/></ScalarVariable>\n    <ScalarVariable name="crash_at"',
                                    b'<Real start="1"/></ScalarVariable>\n    <ScalarVariable name="crash_at"')
                assert data != src.read(info)
            dst.writestr(info.filename, data)
    system.write_text(system_text(changed))
    refused(system, plan, out, "the system differs (component 'f': its FMU)")


def test_the_same_fmu_zipped_again_resumes_without_computing(study, tmp_path, client):
    """Exporting a model again writes the same members with new dates: the members decide."""
    system, plan, out = study
    fmu = Path(system.read_text().split('fmu = "')[1].split('"')[0])
    again = tmp_path / "again.fmu"
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(again, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            dst.writestr(zipfile.ZipInfo(info.filename, date_time=(2001, 2, 3, 4, 5, 6)), src.read(info))
    assert again.read_bytes() != fmu.read_bytes()
    system.write_text(system_text(again))
    parts = sweep_store.parts(out, "points")
    table = sweep.run_sweep(system, sweep_file.read(plan), out, client=client, progress=False)
    assert sweep_store.parts(out, "points") == parts and len(table) == 3


def test_changed_sweep_values_are_refused_naming_the_points(study):
    system, plan, out = study
    plan.write_text(SWEEP.format(values="0.0, 1e-5, 3e-5, 4e-5"))
    refused(system, plan, out, "the sweep differs (its points (2 added, 1 removed))")


def test_a_folder_from_before_the_fingerprint_is_refused_as_unverifiable(study):
    system, plan, out = study
    (out / fingerprint.FILE).unlink()
    refused(system, plan, out, f"holds results without a {fingerprint.FILE}", "cannot be verified")


def test_in_python_the_refusal_is_a_resume_error_before_a_client_starts(study, fmu):
    system, plan, out = study
    system.write_text(system_text(fmu, crash_at=0.05))
    before = snapshot(out)
    with pytest.raises(ResumeError, match="parameter 'f.crash_at'") as info:  # no client: none is started
        sweep.run_sweep(system, sweep_file.read(plan), out, scheduler="tcp://127.0.0.1:9", progress=False)
    assert info.value.folder == out and snapshot(out) == before


def test_restart_computes_the_folder_anew_for_the_new_system(study, fmu, client):
    system, plan, out = study
    (out / "notes.txt").write_text("mine")
    system.write_text(system_text(fmu, stop_time=0.2))
    table = sweep.run_sweep(system, sweep_file.read(plan), out, client=client, progress=False, restart=True)
    assert table["f.y.peak"].tolist() == pytest.approx([0.2] * 3, abs=1e-12)  # y = t: the new stop time
    assert len(sweep_store.read_points(out)) == 3 and len(sweep_store.parts(out, "points")) == 1
    assert (out / "notes.txt").read_text() == "mine"  # not a sweep's file: left alone
    mark = fingerprint.of_sweep(prepare(system)[0], sweep_file.read(plan))
    assert json.loads((out / fingerprint.FILE).read_text()) == mark  # the new system's


def test_a_study_rerun_reuses_identical_results_and_computes_a_changed_model_anew(tmp_path, fmu, client, capsys):
    """studies.common.sweep (what `cosim study` runs): the same system twice runs nothing the
    second time; the model's FMU changed in place (y = 2 t now) computes the folder anew, with a
    line saying why, and equals a fresh run."""
    model = tmp_path / "model.fmu"
    shutil.copy(fmu, model)
    path = tmp_path / "faulty.toml"
    path.write_text(system_text(model))

    def run(folder):
        return common.sweep(load_system(path), tmp_path / folder, 1, variants={"a": {}},
                            parameters={"f.step_delay": [0.0, 1e-5]}, step_size=0.005, client=client)

    first = run("s")
    assert first["f.y.peak"].tolist() == pytest.approx([0.1, 0.1], abs=1e-12)  # y = t
    parts = sweep_store.parts(tmp_path / "s", "points")
    again = run("s")
    assert sweep_store.parts(tmp_path / "s", "points") == parts  # nothing run again
    pd.testing.assert_frame_equal(first, again)
    assert "computing it anew" not in capsys.readouterr().out

    doubled = build(tmp_path / "doubled", SOURCE.replace("? s->time :", "? 2 * s->time :"))
    shutil.copy(doubled, model)  # the model changed since, same file
    changed = run("s")
    out = capsys.readouterr().out
    assert f"{tmp_path / 's'}: holds results of another sweep: the system differs (component 'f': its FMU): " \
           "computing it anew" in out
    assert changed["f.y.peak"].tolist() == pytest.approx([0.2, 0.2], abs=1e-12)  # y = 2 t at 0.1 s
    fresh = run("fresh")
    cols = ["point", "status", "f.y.peak", "f.y.rms"]
    pd.testing.assert_frame_equal(changed[cols], fresh[cols])
