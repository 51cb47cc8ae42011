"""Model descriptions read once per archive content (cosim/systems/descriptions.py): what is
loaded from the cache is what FMPy parses, object for object; a changed archive, a damaged file
or another FMPy parses again; no cache folder to write costs the parse only."""

from __future__ import annotations

import pickle
import shutil
import zipfile

import fmpy
import pytest
from fmpy import read_model_description

from cosim.systems import descriptions


def same(a, b) -> bool:
    """The same object graph: every attribute of every variable, unit, type and interface."""
    return pickle.dumps(a, protocol=pickle.HIGHEST_PROTOCOL) == pickle.dumps(b, protocol=pickle.HIGHEST_PROTOCOL)


def filed(cache):
    return sorted((cache / descriptions.FOLDER).glob("*.pickle"))


def test_a_filed_description_is_what_fmpy_parses(core_fmus, tmp_path, monkeypatch):
    path = core_fmus["Tire"]
    parsed = read_model_description(str(path))
    first = descriptions.read(path, tmp_path)
    assert same(first, parsed) and len(filed(tmp_path)) == 1
    monkeypatch.setattr(descriptions, "read_model_description", lambda *_: pytest.fail("parsed again"))
    loaded = descriptions.read(path, tmp_path)
    assert same(loaded, parsed) and loaded is not first  # a new object each call
    assert [v.name for v in loaded.modelVariables] == [v.name for v in parsed.modelVariables]


def test_a_changed_archive_a_damaged_file_or_another_fmpy_is_parsed_again(core_fmus, tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    path = shutil.copy(core_fmus["Tire"], tmp_path / "Tire.fmu")
    descriptions.read(path, cache)
    (file,) = filed(cache)
    file.write_bytes(file.read_bytes()[:50])  # cut short
    assert same(descriptions.read(path, cache), read_model_description(str(path)))
    assert filed(cache) == [file] and pickle.loads(file.read_bytes())[0][2] == descriptions.content_digest(path)

    with zipfile.ZipFile(path, "a") as zf:  # other bytes: another key, another file
        zf.writestr("documentation/changed.txt", "changed\n")
    assert same(descriptions.read(path, cache), read_model_description(str(path)))
    assert len(filed(cache)) == 2

    parses = []
    monkeypatch.setattr(descriptions, "read_model_description", lambda p: parses.append(p) or read_model_description(p))
    monkeypatch.setattr(fmpy, "__version__", "0.0.0-another")
    descriptions.read(path, cache)
    assert parses == [str(path)]  # filed by another FMPy: parsed again


def test_without_a_cache_folder_to_write_the_description_is_parsed(core_fmus, tmp_path):
    blocked = tmp_path / "a-file"
    blocked.write_text("not a folder\n")
    path = core_fmus["QuarterCar"]
    assert same(descriptions.read(path, blocked), read_model_description(str(path)))


def test_an_archive_that_is_not_an_fmu_raises_as_fmpy_does(tmp_path):
    bad = tmp_path / "bad.fmu"
    with zipfile.ZipFile(bad, "w") as zf:
        zf.writestr("readme.txt", "no model description\n")
    with pytest.raises(Exception, match="modelDescription.xml"):
        descriptions.read(bad, tmp_path / "cache")
    assert not filed(tmp_path / "cache")
