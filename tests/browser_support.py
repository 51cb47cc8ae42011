"""Opening a results page in a real browser (Debian's headless Chromium, driven by playwright) and
saying what is wrong with it: shared by the modules that write pages (each checks the pages it makes
for its own tests, so no page is made only to be opened; tests/test_report_browser.py checks the
check).  Without the browser or playwright the page tests are skipped and say which one is missing."""

from __future__ import annotations

import shutil
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

BROWSER = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome") if shutil.which(n)), None)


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
