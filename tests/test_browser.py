"""The rendered book, checked in headless Chromium.

For every page of the table of contents: it loads; it shows at least as many loaded
images as it declares (a chapter's ``"dbc_lite": {"figures": N}`` metadata), and every
image loads (natural width > 0); no table cell reads NaN;
internal links point to files that exist (and to anchors that exist in them); math is
typeset by MathJax; and every hidden solution opens on click. A screenshot of each page
is saved under ``_build/screenshots/``.

Needs Debian's ``chromium`` and ``chromium-driver`` (``make browser-deps`` installs them)
and a built book: under ``make test`` the staged, executed book of ``test_book.py``;
run alone, this module builds the staged book itself.
"""

import functools
import json
import http.server
import re
import shutil
import sys
import threading
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest
import yaml

sys.path.insert(0, str(Path(__file__).parent))
from stage_book import ROOT, build_once  # noqa: E402

webdriver = pytest.importorskip("selenium.webdriver")
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.support.ui import WebDriverWait  # noqa: E402

STAGE = ROOT / "_stage" / "book"
HTML = STAGE / "_build" / "html"
SCREENSHOTS = ROOT / "_build" / "screenshots"
CHROMIUM = shutil.which("chromium")
CHROMEDRIVER = shutil.which("chromedriver")

pytestmark = [
    pytest.mark.slow,
    pytest.mark.xdist_group("book"),  # after test_book's build, in the same worker
    pytest.mark.skipif(not (CHROMIUM and CHROMEDRIVER),
                       reason="chromium and chromedriver are not installed "
                              "(make browser-deps installs them)"),
]


def toc_pages() -> list[str]:
    toc = yaml.safe_load((ROOT / "_toc.yml").read_text())
    pages = [toc["root"]]
    for part in toc.get("parts", []):
        pages += [chapter["file"] for chapter in part["chapters"]]
    return pages


@pytest.fixture(scope="module")
def site():
    if build_once(STAGE).returncode != 0:  # test_book_builds_without_warnings says why
        pytest.fail("the staged book does not build")
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(HTML))
    handler.log_message = lambda *args: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()


@pytest.fixture(scope="module")
def browser():
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ["--headless", "--no-sandbox", "--disable-gpu",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run", "--window-size=1280,1600"]:
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver.set_page_load_timeout(60)
    yield driver
    driver.quit()


def min_images(page: str) -> int:
    """The figures a page must show: a chapter's declared count, else none."""
    notebook = ROOT / f"{page}.ipynb"
    if notebook.exists():
        return json.loads(notebook.read_text())["metadata"]["dbc_lite"]["figures"]
    return 0


def _internal_target(page: Path, href: str) -> tuple[Path, str] | None:
    url = urlparse(href)
    if url.scheme in ("http", "https") and url.hostname not in ("127.0.0.1", "localhost"):
        return None
    if url.scheme in ("mailto", "javascript", "data"):
        return None
    if url.scheme in ("http", "https"):
        target = HTML / unquote(url.path).lstrip("/")
    else:
        target = (page.parent / unquote(url.path)).resolve() if url.path else page
    if target.is_dir():
        target = target / "index.html"
    return target, url.fragment


# Tables and code blocks shown on the page that are wider than their box: a table wider
# than the text column or than the scroll box it sits in, a code block whose lines run past
# its own width, a displayed equation wider than the column (the reader would have to
# scroll sideways to read any of them). Issue 38 counted
# 37 of 73 tables and 60 code blocks so at 1280 px; a scroll box is no longer enough.
OVERFLOWING = """
const main = document.querySelector('.bd-article') || document.querySelector('main')
  || document.body;
const column = main.getBoundingClientRect();
const label = e => e.textContent.trim().replace(/\\s+/g, ' ').slice(0, 40);
const out = [];
let tables = 0, code = 0;
const shown = e => e.offsetParent && e.getBoundingClientRect().width > 0;
for (const t of main.querySelectorAll('table')) {
  if (!shown(t)) continue;
  tables += 1;
  let box = t.parentElement;
  while (box !== main && !['auto', 'scroll', 'hidden'].includes(getComputedStyle(box).overflowX))
    box = box.parentElement;
  const room = box === main ? column.width : box.clientWidth;
  const right = box === main ? column.right : box.getBoundingClientRect().right;
  if (t.getBoundingClientRect().width > room + 1 || right > column.right + 1)
    out.push('table: ' + label(t.querySelector('th, td') || t));
}
for (const math of main.querySelectorAll('mjx-container[display="true"]')) {
  if (!shown(math)) continue;  // a displayed equation wider than the column scrolls
  if (math.scrollWidth > math.clientWidth + 1
      || math.getBoundingClientRect().right > column.right + 1)
    out.push('equation: ' + label(math));
}
for (const pre of main.querySelectorAll('pre')) {
  if (!shown(pre)) continue;
  code += 1;
  if (pre.scrollWidth > pre.clientWidth + 1
      || pre.getBoundingClientRect().right > column.right + 1)
    out.push('code: ' + label(pre));
}
return [out, tables, code];
"""


def overflowing(browser) -> str:
    """The tables and code blocks on the open page that are wider than their box, as an
    assertion message; empty where none is."""
    wide, tables, code = browser.execute_script(OVERFLOWING)
    return (f"{len(wide)} of its {tables} tables and {code} code blocks are wider than "
            f"their box: {wide}") if wide else ""


@pytest.mark.parametrize("page", toc_pages())
def test_page_in_browser(page, site, browser):
    html_file = HTML / f"{page}.html"
    assert html_file.exists(), f"{page}.html was not built"
    browser.get(f"{site}/{page}.html")
    wait = WebDriverWait(browser, 30)
    wait.until(lambda d: d.execute_script("return document.readyState") == "complete")
    assert "404" not in browser.title and browser.title.strip()

    # Every image loads.
    wait.until(lambda d: d.execute_script(
        "return Array.from(document.images).every(i => i.complete)"))
    broken = browser.execute_script(
        "return Array.from(document.images).filter(i => i.naturalWidth === 0).map(i => i.src)")
    assert not broken, f"images that did not load on {page}: {broken}"
    loaded = browser.execute_script(
        "return Array.from(document.images).filter(i => i.naturalWidth > 0"
        " && !i.closest('.navbar-brand, .logo')).length")
    assert loaded >= min_images(page), \
        f"{page} shows {loaded} images, it declares {min_images(page)}"

    # No table cell reads NaN (a missing value is shown as "—", with a note).
    nan_cells = browser.execute_script(
        "return Array.from(document.querySelectorAll('td, th'))"
        ".filter(c => /^\\s*(nan|NaN|None)\\s*$/.test(c.textContent)).length")
    assert nan_cells == 0, f"{nan_cells} table cells on {page} read NaN or None"

    # Internal links lead to existing pages and anchors.
    hrefs = browser.execute_script(
        "return Array.from(document.querySelectorAll('a[href]')).map(a => a.getAttribute('href'))")
    missing = []
    for href in hrefs:
        target = _internal_target(html_file, href)
        if target is None:
            continue
        path, fragment = target
        if not path.exists():
            missing.append(href)
        elif fragment and path.suffix == ".html" and not re.search(
                rf'id="{re.escape(fragment)}"', path.read_text(errors="replace")):
            missing.append(href)
    assert not missing, f"broken internal links on {page}: {sorted(set(missing))[:10]}"

    # Math is typeset wherever the page has any.
    if browser.find_elements(By.CSS_SELECTOR, ".math"):
        assert browser.execute_script("return typeof window.MathJax === 'object'"), \
            f"MathJax did not load on {page}"
        wait.until(lambda d: d.execute_script(
            "return document.querySelectorAll('mjx-container').length > 0"))
        raw = browser.execute_script(
            "return Array.from(document.querySelectorAll('.math'))"
            ".filter(m => !m.querySelector('mjx-container')).length")
        assert raw == 0, f"{raw} math elements on {page} were not typeset"

    # Hidden solutions (dropdowns and hidden code cells) open on click.
    hidden = browser.find_elements(By.CSS_SELECTOR, "details.sd-dropdown, details.hide")
    for details in hidden:
        assert details.get_attribute("open") is None, "a solution is visible before a click"
        summary = details.find_element(By.TAG_NAME, "summary")
        browser.execute_script("arguments[0].scrollIntoView({block: 'center'});", summary)
        summary.click()
        WebDriverWait(browser, 5).until(lambda d: details.get_attribute("open") is not None)
    if page.startswith("notebooks/"):
        assert hidden, f"{page} has no hidden solution to reveal"

    # Every table and code block fits its box at 1280 px (Table 1 once lost its last
    # columns). Checked with the solutions open.
    wide = overflowing(browser)

    # The whole page, top to bottom, so that a reader's view can be checked by eye.
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    browser.execute_script("window.scrollTo(0, 0);")
    height = browser.execute_script("return document.documentElement.scrollHeight")
    browser.set_window_size(1280, min(max(height, 800), 30000))
    browser.save_screenshot(str(SCREENSHOTS / (page.replace("/", "_") + ".png")))
    browser.set_window_size(1280, 1600)
    assert not wide, f"on {page} at 1280 px, {wide}"


def test_landing_page_fits_a_phone(site, browser):
    """The landing page at a phone's 390 px: no table or code block wider than its box,
    and nothing that makes the page itself scroll sideways."""
    # Headless Chromium keeps a window at least 500 px wide: the phone is emulated.
    phone = {"width": 390, "height": 844, "deviceScaleFactor": 1, "mobile": True}
    browser.execute_cdp_cmd("Emulation.setDeviceMetricsOverride", phone)
    try:
        browser.get(f"{site}/book/intro.html")
        WebDriverWait(browser, 30).until(
            lambda d: d.execute_script("return document.readyState") == "complete")
        wide = overflowing(browser)
        page_width = browser.execute_script(
            "return [document.documentElement.scrollWidth, window.innerWidth]")
        assert page_width[1] == 390, f"the emulated phone is {page_width[1]} px wide"
        height = browser.execute_script("return document.documentElement.scrollHeight")
        browser.execute_cdp_cmd("Emulation.setDeviceMetricsOverride",
                                {**phone, "height": min(max(height, 844), 30000)})
        SCREENSHOTS.mkdir(parents=True, exist_ok=True)
        browser.save_screenshot(str(SCREENSHOTS / "book_intro_390px.png"))
    finally:
        browser.execute_cdp_cmd("Emulation.clearDeviceMetricsOverride", {})
    assert not wide, f"on the landing page at 390 px, {wide}"
    assert page_width[0] <= page_width[1] + 1, \
        f"the landing page at 390 px is {page_width[0]} px wide: it scrolls sideways"
