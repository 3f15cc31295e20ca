"""The report's page (issue 22): the headline figure first, the trio of crops with error maps where per-vertex
goes wrong, region crops at one width, plots as inline SVG; and, in headless Chromium at 1400 px wide, the
headline figure on the first screen, every picture decoded, no table wider than its box."""
import re

import numpy as np
import pytest

from reports import pictures
from tests import browser


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """A small sweep of the built-in car: two levels, one sampling, 160x90, short timing."""
    from bench.sweep import RunConfig, run_sweep
    from bench.timing import TimingPlan
    out = tmp_path_factory.mktemp("page") / "run"
    config = RunConfig.quick(model="builtin:car", levels=(0.25, 1.0), sizes=[(160, 90)], out=out, samplings=("1",),
                             check_factor=0, plan=TimingPlan(warmup=1, budget=0.05), total_budget=0.5)
    from reports.html import build_report
    folder = run_sweep(config, log=lambda *a: None)
    build_report(folder)
    return folder


def _data_uris(fragment: str) -> list[str]:
    return re.findall(r'src="(data:image/png;base64,[^"]+)"', fragment)


def _width(uri: str) -> int:
    import base64
    import io

    from PIL import Image
    return Image.open(io.BytesIO(base64.b64decode(uri.split(",", 1)[1]))).width


def test_headline_figure_comes_first_as_inline_svg(small_run):
    html = (small_run / "report.html").read_text()
    title, answer_table = html.index("<h1>"), html.index('<table id="answer-160x90"')
    headline = html.index('<figure class="headline" id="headline-160x90">')
    assert title < headline < answer_table
    figure = html[headline:html.index("</figure>", headline)]
    assert "<svg" in figure and "How to read it" in figure and "<?xml" not in figure
    assert "Pareto front" in figure and "pick for" in figure  # the legend's text is text, not paths
    # The first sentences follow the table, each with its details folded under <details>.
    assert html.index('<div class="sentences">') > answer_table
    assert html.index("<summary>details</summary>") > html.index('<div class="sentences">')
    # Every other plot is inline SVG too; the report holds no link to anything outside it.
    plots = html[html.index("<h2>Plots</h2>"):html.index("<h2>Pictures</h2>")]
    assert plots.count("<svg") >= 3 and "data:image/png" not in plots
    assert "http://" not in html.replace("http-equiv", "") and "https://" not in html


def test_where_per_vertex_goes_wrong_shows_the_trio_and_error_maps(small_run):
    html = (small_run / "report.html").read_text()
    start = html.index('<h2 id="where-vertex-fails">')
    section = html[start:html.index("<h2", start + 10)]
    uris = _data_uris(section)
    assert len(uris) == 5  # reference, per-vertex, per-fragment, and the two error maps
    assert min(_width(u) for u in uris) >= 256  # enlarged to at least 256 px wide
    assert "1 &minus; SSIM" in section and section.count("<svg") == 1  # the colour bar


def test_region_crops_are_one_width_and_large(small_run):
    html = (small_run / "report.html").read_text()
    start = html.index("<h2>Regions of the model</h2>")
    section = html[start:html.index("<h2>Cost model</h2>")]
    widths = {}
    for block in re.split(r"<h3>", section)[1:]:
        name = block.split(" ", 1)[0]
        widths[name] = [_width(u) for u in _data_uris(block)]
    shown = {name: w for name, w in widths.items() if w}
    assert shown, widths
    assert all(min(w) >= 200 for w in shown.values()), shown
    if "headlights" in shown and "taillights" in shown:
        assert min(shown["headlights"]) >= pictures.CROP_WIDTH


def test_error_map_is_zero_for_the_same_picture_and_window_sizes():
    rng = np.random.default_rng(3)
    a = rng.random((40, 60, 3))
    assert np.allclose(pictures.error_map(a, a), 0)
    assert pictures.error_map(a, a[::-1]).max() > 0.1
    win = pictures.Window.around((5, 58), 16, a.shape)
    assert (win.row, win.col, win.side) == (0, 44, 16) and win.zoom == 16  # kept inside, 16 x 16 >= 256
    assert win.cut(a).shape == (256, 256, 3)
    mask = np.zeros((40, 60), bool)
    mask[2:10, 50:58] = True
    out = win.outlined(a, mask)
    assert np.all(out[2 * 16, 6 * 16 + 5] == pictures.OUTLINE)  # the mask's top edge, enlarged, drawn


@pytest.mark.slow
@pytest.mark.skipif(browser.CHROMIUM is None, reason=browser.SKIP_REASON)
def test_report_in_chromium_at_1400_px(small_run, tmp_path):
    found = browser.probe(small_run / "report.html", """
      var f = document.querySelector('figure.headline svg').getBoundingClientRect();
      result = layout();
      result.headline = {top: f.top + window.scrollY, bottom: f.bottom + window.scrollY, width: f.width};
    """, tmp_path)
    assert found["errors"] == []
    assert found["headline"]["bottom"] <= 1000 and found["headline"]["width"] > 600, found["headline"]
    assert found["images"] and all(i["natural"] > 0 and i["naturalHeight"] > 0 for i in found["images"])
    assert found["overflowing"] == [], found["overflowing"]
    assert found["width"] <= found["window"]  # no horizontal scrolling of the page
