"""``report.html`` of ``modalsuper demo --quick`` in a real browser (headless Chromium).

The page is opened through selenium and Debian's ``chromium`` + ``chromium-driver`` (``.ci/run``
installs them when missing) and checked as a reader would see it at 1280 px:

- every ``<img>`` loaded (``complete`` and ``naturalWidth > 0``), and every figure listed in
  ``summary.json`` is on the page;
- every link resolves: a local ``href`` names an existing file (and, with a ``#fragment`` into
  this page, an existing element), an anchor ``#id`` names an element of the page, and the
  ``src`` of every ``<video>``, ``<audio>`` and ``<source>`` (the motion video) names an existing
  file; links to other sites are not fetched (the test runs offline);
- every ``<video>`` loaded its metadata (``readyState >= 1``, no ``error``: the browser can
  play it);
- no horizontal overflow at 1280 px (``scrollWidth <= innerWidth``);
- a full-page screenshot is written next to the test's output, and its path printed.

`page_problems` does the checks and returns what is wrong as one line per problem; a second test
feeds it a copy of the report with a broken image, a dead link, a dead anchor, a missing video
and an overflowing block, so the checks are known to fail when they should.

Without Chromium the tests skip with the reason, except in CI (environment variable ``CI`` set),
where a missing browser is a failure: CI must run them.
"""

import json
import os
import shutil
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

pytestmark = pytest.mark.browser

#: Where Debian's packages put the browser and its driver.
CHROMIUM = ("/usr/bin/chromium", "chromium", "chromium-browser")
CHROMEDRIVER = ("/usr/bin/chromedriver", "chromedriver")
#: Viewport of the check, px.
WIDTH, HEIGHT = 1280, 900
#: Seconds to wait for the page and its images.
TIMEOUT_S = 60
#: The flags of a quiet, reproducible headless run (no network of its own, no first-run UI).
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage", f"--window-size={WIDTH},{HEIGHT}")


def _which(names):
    for n in names:
        p = shutil.which(n) if not os.path.isabs(n) else (n if os.access(n, os.X_OK) else None)
        if p:
            return p
    return None


def _unavailable(reason):
    """Skip with `reason`, or fail in CI (env ``CI`` set), where the browser test must run."""
    if os.environ.get("CI"):
        pytest.fail(f"{reason}; CI must run the browser test (.ci/run installs chromium and "
                    f"chromium-driver)", pytrace=False)
    pytest.skip(reason)


@pytest.fixture(scope="module")
def driver(tmp_path_factory):
    """Headless Chromium at 1280 px through selenium, a fresh profile; quit at the end."""
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        _unavailable("selenium is not installed (extra 'test')")
    browser, chromedriver = _which(CHROMIUM), _which(CHROMEDRIVER)
    if browser is None or chromedriver is None:
        _unavailable("headless Chromium is not installed (Debian: apt-get install chromium "
                     f"chromium-driver; found browser={browser}, driver={chromedriver})")
    opts = webdriver.ChromeOptions()
    opts.binary_location = browser
    for flag in FLAGS:
        opts.add_argument(flag)
    opts.add_argument(f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}")
    drv = webdriver.Chrome(options=opts, service=Service(executable_path=chromedriver))
    drv.set_page_load_timeout(TIMEOUT_S)
    try:
        yield drv
    finally:
        drv.quit()


@pytest.fixture(scope="module")
def demo_dir(tmp_path_factory, driver):
    """The output folder of ``modalsuper demo --quick`` (once per session, shared with test_demo)."""
    pytest.importorskip("gmsh", reason="the demo's horse needs the optional gmsh extra")
    from tests.test_demo import quick_demo

    return quick_demo(tmp_path_factory)[0]


def _videos_settled(drv):
    """True once every <video> has its metadata or an error (selenium wait condition)."""
    return drv.execute_script(
        "return Array.from(document.querySelectorAll('video'))"
        ".every(v => v.readyState >= 1 || v.error !== null);")


def _images_settled(drv):
    """True once every <img> finished loading or failing (selenium wait condition)."""
    return drv.execute_script(
        "return document.readyState === 'complete' && "
        "Array.from(document.images).every(i => i.complete);")


def open_page(drv, path):
    """Load `path` in `drv` and wait (selenium's WebDriverWait) until it and its images settled."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support import expected_conditions as EC
    from selenium.webdriver.support.ui import WebDriverWait

    drv.get(Path(path).resolve().as_uri())
    wait = WebDriverWait(drv, TIMEOUT_S)
    wait.until(EC.presence_of_element_located((By.TAG_NAME, "body")))
    wait.until(_images_settled)


def page_problems(drv, path):
    """Open `path` and list what a reader would find broken (empty: nothing).

    Returns
    -------
    problems : list of str
        One line per broken image, unresolved link or overflow.
    info : dict
        ``images`` (src of every <img>), ``links`` (every href as written), ``media`` (src
        of every <video>, <audio>, <source>), ``external``
        (links to other sites, not fetched), ``scroll_width``, ``inner_width`` (px).
    """
    path = Path(path).resolve()
    open_page(drv, path)
    imgs = drv.execute_script(
        "return Array.from(document.images).map(i => [i.getAttribute('src'), i.complete,"
        " i.naturalWidth]);")
    links = drv.execute_script(
        "return Array.from(document.querySelectorAll('a[href]')).map(a => a.getAttribute('href'));")
    media = drv.execute_script(
        "return Array.from(document.querySelectorAll('video[src], audio[src], source[src]'))"
        ".map(e => e.getAttribute('src'));")
    scroll_w, inner_w = drv.execute_script(
        "return [Math.max(document.documentElement.scrollWidth, document.body.scrollWidth),"
        " window.innerWidth];")
    problems, external = [], []
    for src, complete, natural_w in imgs:
        if not (complete and natural_w > 0):
            problems.append(f"image not loaded: {src!r} (complete={complete}, "
                            f"naturalWidth={natural_w})")
    for href in links + media:
        parts = urlsplit(href)
        if parts.scheme in ("http", "https", "mailto"):
            external.append(href)
            continue
        if parts.scheme not in ("", "file"):
            problems.append(f"link with an unexpected scheme: {href!r}")
            continue
        target = path if not parts.path else (
            Path(unquote(parts.path)) if parts.scheme == "file"
            else path.parent / unquote(parts.path)).resolve()
        if not target.exists():
            problems.append(f"link to a missing file: {href!r} ({target})")
        elif parts.fragment and target == path:
            frag = unquote(parts.fragment)
            found = drv.execute_script(
                "return document.getElementById(arguments[0]) !== null || "
                "document.getElementsByName(arguments[0]).length > 0;", frag)
            if not found:
                problems.append(f"anchor without a target: {href!r}")
    from selenium.webdriver.support.ui import WebDriverWait

    WebDriverWait(drv, TIMEOUT_S).until(_videos_settled)
    videos = drv.execute_script(
        "return Array.from(document.querySelectorAll('video')).map(v => [v.currentSrc ||"
        " v.getAttribute('src'), v.readyState, v.error && v.error.code]);")
    for src, state, error in videos:
        if state < 1 or error is not None:
            problems.append(f"video not loaded: {Path(urlsplit(src).path).name!r} "
                            f"(readyState={state}, error={error})")
    if scroll_w > inner_w:
        problems.append(f"horizontal overflow at {inner_w} px: the page is {scroll_w} px wide")
    info = dict(images=[i[0] for i in imgs], links=links, media=media, external=external,
                videos=[v[0] for v in videos],
                scroll_width=scroll_w, inner_width=inner_w)
    return problems, info


def full_page_screenshot(drv, png):
    """Write the whole page (not only the viewport) as PNG through the DevTools protocol."""
    import base64

    shot = drv.execute_cdp_cmd("Page.captureScreenshot",
                               {"format": "png", "captureBeyondViewport": True})
    png = Path(png)
    png.write_bytes(base64.b64decode(shot["data"]))
    return png


def test_report_in_chromium(driver, demo_dir, tmp_path, record_property):
    """Every figure loads, every link resolves, nothing overflows 1280 px; a screenshot."""
    summary = json.loads((demo_dir / "summary.json").read_text())
    problems, info = page_problems(driver, demo_dir / "report.html")
    assert driver.execute_script("return window.innerWidth;") == WIDTH
    assert summary["figures"], summary.get("figures_note")
    shown = {Path(s).name for s in info["images"]}
    missing = sorted(set(summary["figures"]) - shown)
    assert not missing, f"figures of summary.json not on the page: {missing}"
    assert not problems, "\n".join(problems)
    png = full_page_screenshot(driver, tmp_path / "report_1280.png")
    record_property("screenshot", str(png))
    print(f"screenshot of report.html at {WIDTH} px: {png}")
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_checks_catch_a_broken_page(driver, demo_dir, tmp_path):
    """A copy of the report with one fault of each kind: `page_problems` names each."""
    html = (demo_dir / "report.html").read_text()
    tmp_path = tmp_path / "copy"
    shutil.copytree(demo_dir, tmp_path)
    faults = ('<img alt="gone" src="figures/no_such_figure.png">'
              '<a href="no_such_file.h5">a dead link</a>'
              '<a href="#no-such-section">a dead anchor</a>'
              '<a id="here" href="#here">a live anchor</a>'
              '<a href="summary.json">a live link</a>'
              '<video controls src="no_such_motion.mp4"></video>'
              '<pre style="overflow:visible;white-space:pre">' + "x" * 400 + "</pre>")
    (tmp_path / "report.html").write_text(html.replace("</body>", faults + "</body>", 1))
    problems, info = page_problems(driver, tmp_path / "report.html")
    assert len(problems) == 6, "\n".join(problems)
    assert "no_such_figure.png" in problems[0]
    assert "no_such_file.h5" in problems[1]
    assert "#no-such-section" in problems[2]
    assert "no_such_motion.mp4" in problems[3]
    assert problems[4].startswith("video not loaded: 'no_such_motion.mp4'")
    assert problems[5].startswith("horizontal overflow at 1280 px")
    assert "figures/no_such_figure.png" in info["images"]
    assert {"#here", "summary.json"} <= set(info["links"])
