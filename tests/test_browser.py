"""The report in a real browser (`make test-browser`, deselected from `make test`).

Headless Chromium opens reports/index.html and a `--quick` compare report, and each page must
show every image (loaded, non-zero size), log no console error, exception or failed load, and
hold the at-a-glance figure and its verdicts on the first screen (1280 x 900). Every example
study in examples/studies/ runs with `--quick`: its first screen (1280 x 1000) holds the verdict
block (id "verdict") and, for a study that pairs controllers with a baseline (a grid study, and
a tune: each tuned controller against its defaults), the forest plot (figure id "forest-plot");
a stress search's verdict is its worst case and a fit's its closest readings, which have no
baseline to draw a ratio to. No text of any of its SVG figures (nor of the quick compare's) is
clipped (each text element's box, as Chromium lays it out, lies inside its figure's box).
Screenshots of the first screens are saved under reports/screenshots/ (`study-<example>.png`
for the studies); `make test-browser` is the only target that writes them.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

import pytest

from tests.helpers.headless import HEIGHT, WIDTH, Browser, chromium
from workbench.cli.main import main

pytestmark = pytest.mark.browser
ROOT = Path(__file__).resolve().parent.parent
# the report to check; the committed one by default (another directory for a local check)
REPORT = Path(os.environ.get("AUV_REPORT_DIR", ROOT / "reports"))
SHOTS = ROOT / "reports" / "screenshots"

IMAGES = """Array.from(document.images).map(i => ({src: i.getAttribute('src'),
  complete: i.complete, width: i.naturalWidth, height: i.naturalHeight}))"""
EXAMPLES = sorted((ROOT / "examples" / "studies").glob("*.toml"))
PAIRED = ("grid", "tune")  # the kinds of study whose verdict is a paired ratio to a baseline
STUDY_SCREEN = 1000  # px: the first screen of a study report
STUDY_FIRST = """(() => { const r = id => { const e = document.getElementById(id);
  if (!e) return null; const b = e.getBoundingClientRect(); return [b.top, b.bottom]; };
  return {verdict: r('verdict'), forest: r('forest-plot'), scroll: window.scrollY}; })()"""
SVG_TEXT = """(() => { const root = document.documentElement;
  const box = root.getBoundingClientRect(); const out = []; let n = 0;
  for (const t of document.querySelectorAll('text')) {
    const r = t.getBoundingClientRect();
    if (!t.textContent.trim() || (r.width === 0 && r.height === 0)) continue;
    n += 1;
    if (r.left < box.left - 1 || r.right > box.right + 1 || r.top < box.top - 1
        || r.bottom > box.bottom + 1)
      out.push([t.textContent.slice(0, 60), r.left, r.right, r.top, r.bottom]); }
  return {root: root.tagName, box: [box.left, box.right, box.top, box.bottom], texts: n,
          clipped: out}; })()"""
FIRST_SCREEN = """(() => { const r = e => e ? e.getBoundingClientRect() : null;
  const f = r(document.getElementById('glance-figure'));
  const v = r(document.querySelector('#glance .verdicts'));
  return {fig: f && [f.top, f.bottom, f.width], verdicts: v && [v.top, v.bottom],
          scroll: window.scrollY, height: window.innerHeight}; })()"""


@pytest.fixture(scope="module")
def browser():
    exe = chromium()
    if exe is None:
        pytest.fail("chromium is not installed (make test-browser installs it with apt-get)")
    b = Browser(exe)
    yield b
    b.close()


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("browser") / "reports"
    assert main(["compare", "--quick", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module", params=[p.stem for p in EXAMPLES])
def study_report(request, tmp_path_factory) -> tuple[str, Path]:
    out = tmp_path_factory.mktemp(f"study-{request.param}") / "report"
    path = ROOT / "examples" / "studies" / f"{request.param}.toml"
    assert main(["study", str(path), "--quick", "--jobs", "2", "--out", str(out)]) == 0
    return request.param, out


def kind(example: str) -> str:
    """ "grid" for a study of cells, else its search's use ("tune", "stress", "fit")."""
    data = tomllib.loads((ROOT / "examples" / "studies" / f"{example}.toml").read_text())
    return str(data["search"]["use"]) if "search" in data else "grid"


def svg_clipping(browser: Browser, svg: Path) -> dict:
    """Chromium's own layout of one SVG file: the texts whose box leaves the figure's box."""
    browser.open(svg)
    return browser.evaluate(SVG_TEXT)


def check_page(browser: Browser, index: Path, shot: str) -> None:
    assert index.is_file(), index
    browser.open(index)
    images = browser.evaluate(IMAGES)
    assert len(images) >= 5, images
    broken = [i["src"] for i in images if not (i["complete"] and i["width"] > 0 and i["height"])]
    assert broken == [], f"images not loaded: {broken}"
    assert browser.problems() == []
    screen = browser.evaluate(FIRST_SCREEN)
    browser.screenshot(SHOTS / shot)
    assert screen["fig"] is not None, "no at-a-glance figure (id glance-figure)"
    top, bottom, width = screen["fig"]
    assert screen["scroll"] == 0 and top >= 0 and bottom <= HEIGHT and width >= 400, screen
    v_top, _ = screen["verdicts"]
    assert v_top < HEIGHT - 100, screen  # the verdict sentences start on the first screen
    details = browser.evaluate("document.querySelectorAll('details').length")
    assert details > 0  # long per-cell tables fold


def test_committed_report_in_chromium(browser: Browser) -> None:
    check_page(browser, REPORT / "index.html", "index.png")


def test_quick_report_in_chromium(browser: Browser, quick_report: Path) -> None:
    check_page(browser, quick_report / "index.html", "quick.png")


def test_the_checks_catch_a_broken_page(browser: Browser, tmp_path: Path) -> None:
    """The same checks fail on a page with a missing figure and a script error."""
    (tmp_path / "index.html").write_text(
        '<!DOCTYPE html><html><body><img src="figures/missing.svg">'
        "<script>console.error('boom'); undefinedFunction();</script></body></html>"
    )
    browser.open(tmp_path / "index.html")
    images = browser.evaluate(IMAGES)
    assert images and images[0]["width"] == 0
    problems = browser.problems()
    assert any("boom" in p for p in problems) and any("exception" in p for p in problems)
    assert any("missing.svg" in p or "ERR_FILE_NOT_FOUND" in p for p in problems), problems


def test_study_first_screen_holds_the_verdict_and_forest_plot(
    browser: Browser, study_report: tuple[str, Path]
) -> None:
    name, out = study_report
    metrics = {"width": WIDTH, "height": STUDY_SCREEN, "deviceScaleFactor": 1, "mobile": False}
    browser.call("Emulation.setDeviceMetricsOverride", metrics)
    try:
        browser.open(out / "index.html")
        assert browser.problems() == []
        images = browser.evaluate(IMAGES)
        broken = [i["src"] for i in images if not (i["complete"] and i["width"] > 0)]
        assert images and broken == [], broken
        screen = browser.evaluate(STUDY_FIRST)
        browser.screenshot(SHOTS / f"study-{name}.png")
    finally:
        browser.call("Emulation.setDeviceMetricsOverride", {**metrics, "height": HEIGHT})
    assert screen["scroll"] == 0
    assert screen["verdict"] is not None, "no verdict block (id verdict)"
    v_top, _ = screen["verdict"]
    assert 0 <= v_top < STUDY_SCREEN - 100, screen  # the verdict starts on the first screen
    if kind(name) not in PAIRED:
        return
    assert screen["forest"] is not None, "no forest plot (figure id forest-plot)"
    f_top, f_bottom = screen["forest"]
    # the forest plot is on it too: all of it, or at least 300 px of it
    assert f_top >= 0 and (f_bottom <= STUDY_SCREEN or f_top <= STUDY_SCREEN - 300), screen


def test_no_text_of_a_study_figure_is_clipped(
    browser: Browser, study_report: tuple[str, Path]
) -> None:
    _, out = study_report
    svgs = sorted((out / "figures").glob("*.svg"))
    assert svgs, "the study report has SVG figures"
    for svg in svgs:
        seen = svg_clipping(browser, svg)
        assert seen["root"].lower() == "svg" and seen["texts"] > 0, (svg.name, seen)
        assert seen["clipped"] == [], (svg.name, seen["box"], seen["clipped"])


def test_no_text_of_a_compare_figure_is_clipped(browser: Browser, quick_report: Path) -> None:
    svgs = sorted((quick_report / "figures").glob("*.svg"))
    assert len(svgs) >= 5
    clipped = {}
    for svg in svgs:
        seen = svg_clipping(browser, svg)
        if seen["clipped"]:
            clipped[svg.name] = seen["clipped"]
    assert clipped == {}


def test_the_clipping_check_sees_a_clipped_text(browser: Browser, tmp_path: Path) -> None:
    svg = tmp_path / "clipped.svg"
    svg.write_text(
        '<svg xmlns="http://www.w3.org/2000/svg" width="200pt" height="100pt" '
        'viewBox="0 0 200 100"><text x="150" y="50" style="font: 12px sans-serif">'
        'a title that runs off the edge</text><text x="10" y="30">inside</text></svg>'
    )
    seen = svg_clipping(browser, svg)
    assert seen["texts"] == 2
    assert [c[0] for c in seen["clipped"]] == ["a title that runs off the edge"]
