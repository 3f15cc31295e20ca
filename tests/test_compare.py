"""`shadebench compare` and `gate --html` (issue 22): on made-up runs with known answers (same, a slower
fragment, another machine, changed accuracy), and on real sweeps: the same code twice is the same within noise in
every case; a slowed fragment shader is slower in the fragment rows at the original level, in Chromium too."""
import html as html_text
import json
import re

import numpy as np
import pytest

from bench.cli import main
from bench.gate import make_baseline
from tests import browser
from tests.real_runs import LEVELS, SLOW
from tests.test_bench_gate import pair, results, row


def _verdicts(page) -> dict:
    """(case, mode) -> the verdict word of the page's case table."""
    text = page.read_text()
    table = text[text.index('<table id="cases">'):]
    table = table[:table.index("</table>")]
    out = {}
    for tr in re.findall(r"<tr data-case=.*?</tr>", table, flags=re.S):
        case = html_text.unescape(re.search(r'data-case="([^"]*)"', tr).group(1))
        mode = re.search(r'data-mode="([^"]*)"', tr).group(1)
        cells = re.findall(r"<td[^>]*>(.*?)</td>", tr, flags=re.S)
        out[(case, mode)] = cells[5]
    return out


def test_the_same_run_is_the_same_within_noise(tmp_path, capsys):
    old = results(tmp_path / "old", pair() + pair("25%"))
    new = results(tmp_path / "new", pair() + pair("25%"))
    out = tmp_path / "compare.html"
    assert main(["compare", str(old), str(new), "--out", str(out)]) == 0
    assert str(out) in capsys.readouterr().out
    verdicts = _verdicts(out)
    assert len(verdicts) == 4 and set(verdicts.values()) == {"same within noise"}
    page = out.read_text()
    assert "The answer, side by side" in page and "4 same within noise" in page
    assert "no case changed" in page and "http://" not in page.replace("http-equiv", "")


def test_a_slower_fragment_is_slower_and_changed_accuracy_shows(tmp_path):
    old = results(tmp_path / "old", pair() + pair("25%"))
    slow = row(cal=[c * 1.3 for c in row()["calibration_ratios"]], ratios=[r * 1.3 for r in row()["ratios"]])
    worse = row("25%", "vertex", ssim_highlight_ref=0.8)
    new = results(tmp_path / "new", [row("original", "vertex"), slow, worse, row("25%")])
    out = tmp_path / "compare.html"
    assert main(["compare", str(old), str(new), "--out", str(out)]) == 1  # the gate's verdict: fail
    verdicts = _verdicts(out)
    assert verdicts[("original 1 v0 64x32", "fragment")] == "slower"
    assert verdicts[("original 1 v0 64x32", "vertex")] == "same within noise"
    page = out.read_text()
    assert "1 case(s) changed" in page and "<h3>25% 1 v0 64x32</h3>" in page
    assert "ssim_highlight_ref [vertex]" in page


def test_a_baseline_against_a_run(tmp_path):
    base = results(tmp_path / "base", pair() + pair("25%"))
    make_baseline(base, tmp_path / "baseline.json")
    new = results(tmp_path / "new", pair() + pair("25%"))
    out = tmp_path / "compare.html"
    assert main(["compare", str(tmp_path / "baseline.json"), str(new), "--out", str(out)]) == 0
    assert "a baseline" in out.read_text()
    # NEW must be a run folder.
    assert main(["compare", str(new), str(tmp_path / "baseline.json"), "--out", str(out)]) == 2


def test_another_machine_is_refused_in_one_line_unless_asked(tmp_path, capsys):
    old = results(tmp_path / "old", pair())
    gpu = results(tmp_path / "gpu", pair(), renderer="NVIDIA H100 PCIe/PCIe/SSE2")
    out = tmp_path / "compare.html"
    assert main(["compare", str(old), str(gpu), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "different machines or renderers" in err and "--across-machines" in err
    assert not out.exists()
    assert main(["compare", str(old), str(gpu), "--out", str(out), "--across-machines"]) == 0
    assert "Across machines:" in out.read_text() and "NVIDIA H100" in out.read_text()


def test_gate_html_writes_the_page_beside_gate_json(tmp_path):
    base = results(tmp_path / "base", pair())
    make_baseline(base, tmp_path / "baseline.json")
    current = results(tmp_path / "cur", pair())
    assert main(["gate", "--baseline", str(tmp_path / "baseline.json"), "--current", str(current), "--html"]) == 0
    assert (current / "gate.json").exists() and (current / "compare.html").exists()
    gate = json.loads((current / "gate.json").read_text())
    labels = {c["case"] for c in gate["checks"]}
    assert set(case for case, _ in _verdicts(current / "compare.html")) == labels  # one name for a case


# Real sweeps (tests/real_runs.py): runs 1 and 2 of the same code, run 3 with a slower fragment shader -------------
#: The slowdown is about 20% (1.13x at least, on CI's slower machine): a tolerance of 5% leaves room for its
#: interval, as docs/MEASUREMENTS.md, Gate budget and tolerance, has it (with 0.05 the gate found +9% with no
#: false alarm).
TOLERANCE = ("--time-tolerance", "0.05")


@pytest.fixture
def three_runs(real_runs):
    return real_runs[0], real_runs[1], real_runs[2]


@pytest.mark.slow
def test_two_runs_of_the_same_code_are_the_same_within_noise(three_runs, tmp_path):
    first, second, _ = three_runs
    out = tmp_path / "same.html"
    assert main(["compare", str(first), str(second), "--out", str(out)]) == 0
    verdicts = _verdicts(out)
    assert len(verdicts) == 2 * 3 * len(LEVELS)
    assert set(verdicts.values()) == {"same within noise"}, verdicts
    assert "no case changed" in out.read_text()  # the pictures are deterministic


@pytest.mark.slow
def test_a_slowed_fragment_shader_is_slower_at_the_original_level(three_runs, tmp_path, capsys):
    from bench.results.document import read_results
    first, _, slow = three_runs
    out = tmp_path / "slow.html"
    assert main(["compare", str(first), str(slow), "--out", str(out), *TOLERANCE]) == 1  # slower: the gate's fail
    per = [{r.view_name: r.timing.frame_per_calibration for r in read_results(run).rows
            if r.lod == "original" and r.mode == "fragment"} for run in (first, slow)]
    with capsys.disabled():  # the slowdown as measured here (tests/real_runs.SLOW)
        print(f"\nslow_fragment({SLOW}), the original's fragment frame over the calibration draw, slow / first: "
              + ", ".join(f"{view} {per[1][view] / per[0][view]:.2f}x" for view in per[0]))
    verdicts = _verdicts(out)
    original = {case: v for (case, mode), v in verdicts.items() if case.startswith("original ") and mode == "fragment"}
    assert len(original) == 3 and set(original.values()) == {"slower"}, verdicts
    assert "this run had test-only switches on" in out.read_text()


@pytest.mark.slow
@pytest.mark.skipif(browser.CHROMIUM is None, reason=browser.SKIP_REASON)
def test_the_compare_page_in_chromium_shows_the_slower_verdict(three_runs, tmp_path):
    first, _, slow = three_runs
    out = tmp_path / "slow.html"
    assert main(["compare", str(first), str(slow), "--out", str(out), *TOLERANCE]) == 1
    found = browser.probe(out, """
      result = layout();
      result.slower = Array.prototype.filter.call(document.querySelectorAll('#cases tbody tr'), function (tr) {
        return tr.dataset.mode === 'fragment' && tr.dataset.lod === 'original'
               && tr.querySelector('td.verdict').textContent.trim() === 'slower'
               && getComputedStyle(tr.querySelector('td.verdict')).backgroundColor !== 'rgba(0, 0, 0, 0)';
      }).length;
    """, tmp_path)
    assert found["errors"] == [] and found["slower"] == 3
    assert found["overflowing"] == [] and found["width"] <= found["window"]
    assert all(i["natural"] > 0 for i in found["images"])


@pytest.mark.slow
@pytest.mark.skipif(browser.CHROMIUM is None, reason=browser.SKIP_REASON)
def test_a_real_report_in_chromium_has_the_headline_on_the_first_screen(three_runs, tmp_path):
    first, _, _ = three_runs
    found = browser.probe(first / "report.html", """
      var f = document.querySelector('figure.headline svg').getBoundingClientRect();
      result = layout();
      result.headline_bottom = f.bottom + window.scrollY;
    """, tmp_path)
    assert found["errors"] == [] and found["headline_bottom"] <= 1000
    assert found["images"] and all(i["natural"] > 0 for i in found["images"])
    assert found["overflowing"] == []
    assert np.median([i["natural"] for i in found["images"]]) >= 256
