"""Every kind of page the commands write, opened in a real browser (Debian's headless Chromium, driven
by playwright, tests/browser_support.py): on each page every image loads (decoded, width > 0), every
link is relative, stays inside the results folder and names a file or folder that exists, and the
console shows no error.  Without the browser or playwright the tests are skipped and say which one is
missing.

Each page is checked where it is made for other tests: `cosim report` of a run in
test_orchestrator_cli, of a sweep in test_orchestrator_sweep, the optimization's page in test_optimize.
Here: that the check finds what it looks for, and the page of `cosim study lev` on the shortest runs
(1 s quarter car, 0.5 s full vehicle:
the pages of --duration 1 and 2 have the same figures and links, compared on the written HTML), the command run in this process (cli.main, as the `cosim` executable
calls it; `cosim study` runs as typed in tests/test_studies_*.py)."""

from __future__ import annotations

import contextlib
import io

import pytest
from browser_support import browser, check_page  # noqa: F401  (browser: the module's fixture)

from orchestrator import cli

STUDY_S = 1.0  # [s] cosim study lev --duration


@pytest.fixture(scope="module")
def lev_pages(tmp_path_factory):
    out = tmp_path_factory.mktemp("lev")
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = cli.main(["study", "lev", "--duration", str(STUDY_S), "-o", str(out), "--workers", "1"])
    assert code == 0, err.getvalue()
    pages = sorted(out.rglob("index.html"))
    assert pages, f"cosim study lev wrote no index.html in {out}"
    return out, pages


def test_the_check_finds_a_broken_image_a_link_out_an_error(browser, tmp_path):  # noqa: F811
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


def test_the_lev_study_pages_load_their_images_and_links_in_chromium(browser, lev_pages):  # noqa: F811
    out, pages = lev_pages
    problems = []
    for index in pages:
        problems += check_page(browser, f"study lev {index.parent.relative_to(out)}", index, out)
    assert not problems, "\n".join(problems)
