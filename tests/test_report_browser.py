"""Every page the commands write, opened in a real browser (Debian's headless Chromium, driven by
playwright): `cosim report` of a run and of a sweep, `cosim optimize` and `cosim study lev`, each on
the smallest input that still writes every part of its page (a page's figures and links do not depend
on how long the runs are: 1 s runs, a sweep of 2 x 2 points, an optimization of one generation).  On
each page every image loads (decoded, width > 0), every link is relative, stays inside the results
folder and names a file or folder that exists, and the console shows no error.  Without the browser
or playwright the test is skipped and says which one is missing.

The commands run in this process (cli.main, as the `cosim` executable calls it: a subprocess per
command cost each its start-up and imports, 2 s CPU for a report; tests/test_orchestrator_cli.py and
the others run each command as a user types it), the sweep and the optimization on one Dask cluster
(--scheduler) instead of one each."""

from __future__ import annotations

import contextlib
import io
import re
import shutil
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest
from test_orchestrator_cli import ROOT, SYSTEM

from orchestrator import cli

BROWSER = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome") if shutil.which(n)), None)
LEV = ROOT / "systems" / "lev_quarter.toml"
RUN_S = 1.0  # [s] every run; the page of a 1 s run has every figure, table and link of a 200 s one


def _short(name: str, path: Path, **changes) -> Path:
    """A shipped sweep or optimization file with a shorter run (and a smaller search), as ``path``."""
    text = (ROOT / "systems" / name).read_text()
    for key, value in changes.items():
        text, n = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value!r}", text)
        assert n == 1, f"{name} has no line {key} = ..."
    path.write_text(text)
    return path


def cosim(*args) -> tuple[int, str]:
    """`cosim ARGS` in this process: (exit code, what it printed to stderr)."""
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = cli.main([str(a) for a in args])
    return code, err.getvalue()


@pytest.fixture(scope="module")
def pages(browser, tmp_path_factory):
    from dask.distributed import Client

    from orchestrator.cluster import local_cluster

    root = tmp_path_factory.mktemp("pages")
    written = {}
    run = root / "run"
    code, err = cosim("run", SYSTEM, "--stop-time", RUN_S, "-o", run / "qc.parquet")
    assert code == 0, err
    code, err = cosim("report", run / "qc.parquet")
    assert code == 0, err
    written["run report"] = (run, run / "qc_report" / "index.html")

    # the corner swap (bars by variant) crossed with two dampings (criteria against d_bw): 4 points
    sweep_file = _short("lev_corner_sweep.toml", root / "sweep.toml", stop_time=RUN_S)
    sweep_file.write_text(sweep_file.read_text().replace("[800.0, 1000.0, 1300.0]", "[800.0, 1300.0]"))
    opt_file = _short("lev_split_carrier_optimize.toml", root / "opt.toml", stop_time=RUN_S, popsize=4, maxiter=1,
                      grid=2)
    with local_cluster(1) as cluster, Client(cluster):
        at = ("--scheduler", cluster.scheduler_address)
        code, err = cosim("sweep", LEV, sweep_file, "-o", root / "sweep", *at)
        assert code == 0, err
        code, err = cosim("optimize", LEV, opt_file, "-o", root / "opt", *at)
        assert code in (0, 3), err  # 3: not converged in 1 generation, the page is written
    code, err = cosim("report", root / "sweep")
    assert code == 0, err
    written["sweep report"] = (root / "sweep", root / "sweep" / "report" / "index.html")
    written["optimize"] = (root / "opt", root / "opt" / "index.html")

    code, err = cosim("study", "lev", "--duration", RUN_S, "-o", root / "lev", "--workers", "1")
    assert code == 0, err
    for index in sorted((root / "lev").rglob("index.html")):
        written[f"study lev {index.parent.relative_to(root / 'lev')}"] = (root / "lev", index)
    return written


def _inside(path: Path, folder: Path) -> bool:
    try:
        path.resolve().relative_to(folder.resolve())
        return True
    except ValueError:
        return False


def check_page(browser, what: str, index: Path, folder: Path) -> list[str]:
    """What is wrong with one page in the browser: console errors, failed requests, images not
    decoded, links absolute, leaving ``folder`` or naming nothing; no figure at all."""
    page = browser.new_page()
    errors = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("requestfailed", lambda r: errors.append(f"failed: {r.url}"))
    page.goto(index.as_uri(), wait_until="load")
    images = page.evaluate("[...document.images].map(i => [i.getAttribute('src'), i.complete, i.naturalWidth])")
    links = page.evaluate("[...document.querySelectorAll('a[href]')].map(a => [a.getAttribute('href'), a.href])")
    page.close()
    problems = [f"{what}: console: {e}" for e in errors]
    problems += [f"{what}: image {src} not loaded" for src, done, width in images if not (done and width > 0)]
    for href, url in links:
        target = Path(unquote(urlparse(url).path))
        if urlparse(href).scheme or href.startswith("/"):
            problems.append(f"{what}: link {href} is not relative")
        elif not target.exists():
            problems.append(f"{what}: link {href} -> {target} does not exist")
        elif not _inside(target, folder):
            problems.append(f"{what}: link {href} leaves the results folder {folder}")
    if not images:
        problems.append(f"{what}: no figure on the page")
    return problems


@pytest.fixture(scope="module")
def browser():
    if BROWSER is None:
        pytest.skip("no Chromium browser on PATH (apt-get install chromium; .ci/run installs it)")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright (pip install playwright) drives the browser")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=BROWSER, args=["--no-sandbox"])
        yield b
        b.close()


def test_the_check_finds_a_broken_image_a_link_out_an_error(browser, tmp_path):
    folder = tmp_path / "results"
    (folder / "report").mkdir(parents=True)
    (tmp_path / "outside.csv").write_text("x\n")
    index = folder / "report" / "index.html"
    index.write_text("<html><body><img src='missing.png'><a href='../../outside.csv'>out</a>"
                     "<a href='/etc/hostname'>abs</a><a href='gone.csv'>gone</a>"
                     "<script>console.error('boom')</script></body></html>")
    problems = "\n".join(check_page(browser, "bad", index, folder))
    for expected in ("image missing.png not loaded", "leaves the results folder", "/etc/hostname is not relative",
                     "gone.csv", "console: boom"):
        assert expected in problems, problems


def test_every_page_loads_its_images_and_links_in_chromium(browser, pages):
    problems = []
    for what, (folder, index) in pages.items():
        assert index.is_file(), f"{what}: {index} not written"
        problems += check_page(browser, what, index, folder)
    assert not problems, "\n".join(problems)
