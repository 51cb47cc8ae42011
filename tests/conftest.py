"""Shared fixtures: the first components, exported once for all test processes (tests/shared_fmus.py)."""

import pytest
import shared_fmus

CORE_MODELS = ("Tire", "QuarterCar", "QuarterBody")


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fmus")


@pytest.fixture(scope="session")
def core_fmus():
    """name -> path of the exported FMU, from the export cache every test process shares."""
    return shared_fmus.fmus_of(CORE_MODELS)


@pytest.fixture(scope="session")
def evaluation_fmus():
    """name -> path of an Evaluation FMU, exported on first use (the vehicle one takes ~25 s cold)."""

    class Lazy(dict):
        def __missing__(self, name):
            self[name] = shared_fmus.fmu(name)
            return self[name]

    return Lazy()


def pytest_collection_modifyitems(config, items):
    """Tests that use a module-scoped fixture of their module run on one xdist worker (`--dist loadgroup`
    in pyproject.toml): the study, cluster or set of pages such a fixture makes is then made once, where
    plain load balancing splits a module over both workers and each makes it again."""
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        if info is None:
            continue
        shared = any(defs[-1].scope == "module" and defs[-1].baseid.split("::")[0] == item.nodeid.split("::")[0]
                     for defs in info.name2fixturedefs.values() if defs)
        if shared:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))


@pytest.fixture(scope="session")
def fuzzers():
    """script -> its long-lived fuzzer process on this worker (tests/fuzz_client.py), started on first use."""
    from fuzz_client import Fuzzer

    class Started(dict):
        def __missing__(self, script):
            self[script] = Fuzzer(script)
            return self[script]

    started = Started()
    yield started
    for fuzzer in started.values():
        fuzzer.close()
