"""The report: opened in headless Chromium, hostile names escaped, an interrupted run's missing cases; the
pictures under renders/ decoded and checked against the numbers the results hold for them."""
import html as html_text
import json
import shutil
import subprocess

import numpy as np
import pytest

from bench.cli import main
from bench.results.schema import SCHEMA_VERSION, render_name
from tests.typed import read_raw

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
SMALL = ["--levels", "0.25,1,4", "--sizes", "96x64", "--rounds", "6", "--budget", "0.001", "--samples", "1"]


@pytest.fixture(scope="module")
def hostile_run(tmp_path_factory):
    """A run of a model whose part name is an HTML injection attempt."""
    root = tmp_path_factory.mktemp("hostile")
    name = "<img src=x onerror=alert(1)>"
    p = {"alias": name, "vertices": [0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0.3], "indices": [0, 1, 2, 1, 3, 2],
         "Kd": [0.6, 0.6, 0.6], "Ks": [0.5, 0.5, 0.5], "Ns": 20}
    model = root / "<b onmouseover=alert(2)>.json"
    model.write_text(json.dumps(p))
    out = root / "out"
    assert main(["run", "--model", str(model), "--out", str(out), *SMALL]) == 0
    return out, name


def test_report_files(hostile_run):
    out, _ = hostile_run
    html = (out / "report.html").read_text()
    assert "The answer" in html and "All results" in html and "LOD ladder" in html and "Environment" in html
    assert "http://" not in html.replace("http-equiv", "") and "https://" not in html
    assert "data:image/png;base64," in html
    assert (out / "summary.md").read_text().startswith("# shadebench:")


def test_hostile_names_are_escaped(hostile_run):
    out, name = hostile_run
    html = (out / "report.html").read_text()
    # The model name (the file's stem) and the part name both come from the file.
    assert "<b onmouseover" not in html and "&lt;b onmouseover=alert(2)&gt;" in html
    assert "<img src=x" not in html and "&lt;img src=x onerror=alert(1)&gt;" in html


@pytest.mark.slow  # a headless Chromium started for one page
@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install chromium; .ci/run does)")
def test_report_in_a_real_browser(hostile_run, tmp_path):
    out, _ = hostile_run
    profile = tmp_path / "profile"
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={profile}",
             "--proxy-server=127.0.0.1:9", "--enable-logging=stderr", "--v=0"]
    # The page checks itself: console errors are caught, images must have decoded, the answer and tables must be
    # there. --dump-dom prints the DOM after the script below (injected through a copy of the page) has run.
    page = (out / "report.html").read_text()
    probe = """<script>
    window.__errors = [];
    window.addEventListener('error', function (e) { window.__errors.push(String(e.message)); });
    var origError = console.error; console.error = function () { window.__errors.push([].join.call(arguments, ' ')); };
    window.addEventListener('load', function () {
      var imgs = Array.prototype.slice.call(document.images);
      var bad = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); }).length;
      var answer = document.querySelector('.answer');
      var result = {images: imgs.length, undecoded: bad, errors: window.__errors,
                    widths: imgs.map(function (i) { return i.naturalWidth; }),
                    answer: !!document.getElementById('answer-96x64'), results: !!document.getElementById('results'),
                    answer_rows: document.querySelectorAll('#answer-96x64 tr').length,
                    headings: Array.prototype.map.call(document.querySelectorAll('h2'),
                                                       function (h) { return h.textContent; }),
                    answer_text: answer ? answer.textContent : null,
                    title: document.title, tables: document.querySelectorAll('table').length};
      var pre = document.createElement('pre'); pre.id = 'probe'; pre.textContent = JSON.stringify(result);
      document.body.appendChild(pre);
    });
    </script>"""
    probed = tmp_path / "probed.html"
    probed.write_text(page.replace("<head>", "<head>" + probe, 1))
    dom = subprocess.run([CHROMIUM, *flags, "--dump-dom", probed.as_uri()], capture_output=True, text=True,
                         timeout=120)
    start = dom.stdout.find('<pre id="probe">')
    assert start >= 0, dom.stderr[-2000:]
    probe_text = dom.stdout[start + len('<pre id="probe">'):dom.stdout.find("</pre>", start)]
    result = json.loads(html_text.unescape(probe_text))
    assert result["errors"] == []
    # Every picture decoded: as many <img> as data URIs in the file, each with its width in pixels.
    assert result["images"] == page.count('src="data:image/png;base64,') >= 5 and result["undecoded"] == 0
    assert len(result["widths"]) == result["images"] and min(result["widths"]) > 0
    assert 96 in result["widths"]  # the 96x64 pictures at their own size
    assert result["answer"] and result["results"] and result["tables"] >= 5
    assert result["headings"][:1] == ["The answer"] and "LOD ladder" in result["headings"]
    # The browser shows the answer that answer.json holds: each sentence, the names in it unescaped once.
    answer = json.loads((out / "answer.json").read_text())
    (size,) = answer["sizes"]
    assert result["answer_rows"] == 1 + len(size["targets"])
    shown = " ".join(result["answer_text"].split())
    assert answer["sentences"] and all(" ".join(s.split()) in shown for s in answer["sentences"])
    assert "<b onmouseover=alert(2)>" in result["title"]  # the model's name as text: escaped in HTML, not lost


def png_bytes(path):
    from PIL import Image
    return np.asarray(Image.open(path).convert("RGB"), dtype=np.float64) / 255


def test_the_pictures_in_renders_are_the_ones_the_results_describe(hostile_run):
    """Decode every picture and recompute from it what the results say of it. With one sample a pixel the GL
    pictures are 8-bit, so their PNGs are exact and the metrics agree to float precision; the reference is
    float64, its PNG rounded to 8 bits, so metrics against it agree to what that rounding allows."""
    from bench import metrics
    out, _ = hostile_run
    doc = read_raw(out)
    renders = out / "renders"
    rows = {(r["lod"], r["view"], r["mode"]): r for r in doc["rows"]}
    assert {(r["sampling"], r["width"], r["height"]) for r in doc["rows"]} == {("1", 96, 64)}
    references = {e["view"]: e for e in doc["references"]}
    differing = 0
    for view in sorted({r["view"] for r in doc["rows"]}):
        name = dict(view=view, size=(96, 64))
        reference = png_bytes(renders / render_name("reference", **name))
        highlights = png_bytes(renders / render_name("highlights", **name))[..., 0] > 0.5
        everything = png_bytes(renders / render_name("region", region="all", **name))[..., 0] > 0.5
        assert highlights.sum() == references[view]["pixels"] > 0
        for lod in sorted({r["lod"] for r in doc["rows"]}):
            vertex_row, fragment_row = rows[(lod, view, "vertex")], rows[(lod, view, "fragment")]
            pictures = {mode: png_bytes(renders / render_name(mode, lod=lod, sampling="1", **name))
                        for mode in ("vertex", "fragment")}
            for mode, row in (("vertex", vertex_row), ("fragment", fragment_row)):
                assert row["highlight_pixels"] == highlights.sum()
                assert row["regions"]["all"]["pixels"] == everything.sum()
                assert abs(metrics.ssim(pictures[mode], reference) - row["ssim_ref"]) < 2e-3, (lod, view, mode)
            pair = metrics.ssim_map(pictures["vertex"], pictures["fragment"])
            assert vertex_row["ssim_pair"] == fragment_row["ssim_pair"]
            assert pair.mean() == pytest.approx(vertex_row["ssim_pair"], abs=1e-6)
            assert pair[highlights].mean() == pytest.approx(vertex_row["ssim_highlight_shading"], abs=1e-6)
            # Where the results say the two modes differ, the pictures differ, and the other way round.
            assert np.array_equal(pictures["vertex"], pictures["fragment"]) == (vertex_row["ssim_pair"] == 1.0)
            differing += vertex_row["ssim_pair"] < 1.0
            heatmap = metrics.difference_heatmap(pictures["vertex"], pictures["fragment"])
            diff = png_bytes(renders / render_name("diff", lod=lod, sampling="1", **name))
            assert np.abs(diff - heatmap).max() <= 0.5 / 255 + 1e-9
    assert differing > 0  # per-vertex and per-fragment differ somewhere, or the comparison above proves little


def test_report_of_an_interrupted_run_lists_missing_cases(hostile_run, tmp_path, capsys):
    out, _ = hostile_run
    partial = tmp_path / "partial"
    shutil.copytree(out, partial)
    doc = json.loads((partial / "results.json").read_text())
    doc["rows"] = doc["rows"][:5]
    doc["finished"] = None
    (partial / "results.json").write_text(json.dumps(doc))
    assert main(["report", str(partial)]) == 0
    html = (partial / "report.html").read_text()
    assert "This run is incomplete: 13 planned case(s) are missing" in html
    assert "13 planned case(s) missing" in (partial / "summary.md").read_text()


@pytest.mark.parametrize("content, says", [("{", "not a readable gate file"), ("[1, 2]", "not a gate file")])
def test_a_damaged_gate_file_is_left_out_of_the_report_with_a_warning(hostile_run, tmp_path, capsys, content, says):
    out, _ = hostile_run
    folder = tmp_path / "gated"
    shutil.copytree(out, folder)
    (folder / "gate.json").write_text(content)
    assert main(["report", str(folder)]) == 0
    (warning,) = capsys.readouterr().err.splitlines()
    assert warning.startswith(f"shadebench: warning: {folder / 'gate.json'}: {says}")
    assert warning.endswith("the report leaves the gate's verdict out")
    assert "Gate:" not in (folder / "summary.md").read_text()


def test_report_of_a_folder_without_results(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "no results file" in capsys.readouterr().err


@pytest.mark.parametrize("content, message", [
    ({"schema_version": SCHEMA_VERSION, "rows": [{"model": "m", "lod": "original"}]},
     r"rows\[0\] lacks mode, sampling"),
    ({"schema_version": SCHEMA_VERSION, "rows": {"a": 1}}, "'rows' must be a list"),
    ({"schema_version": SCHEMA_VERSION, "rows": [], "environment": "llvmpipe"}, "'environment' must be an object"),
])
def test_damaged_results_are_one_line_for_report_gate_and_baseline(content, message, tmp_path, capsys):
    (tmp_path / "results.json").write_text(json.dumps(content))
    for argv in (["report", str(tmp_path)], ["baseline", "--from", str(tmp_path), "--out", str(tmp_path / "b.json")],
                 ["gate", "--baseline", str(tmp_path / "results.json"), "--current", str(tmp_path)]):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("shadebench: error:"), err


def test_an_empty_run_still_reports(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "results.json").write_text(json.dumps({"schema_version": SCHEMA_VERSION, "rows": []}))
    assert main(["report", str(run)]) == 0
    assert "no finished case" in json.loads((run / "answer.json").read_text())["note"]
    assert main(["baseline", "--from", str(run), "--out", str(tmp_path / "b.json")]) == 2
    assert "not finished" in capsys.readouterr().err


def test_outputs_follow_the_umask_and_markdown_escapes_the_model_name(hostile_run):
    import stat
    out, _ = hostile_run
    for name in ("report.html", "summary.md", "answer.json", "results.json", "results.csv", "regions.csv",
                 "renders/reference_v0_96x64.png"):
        assert stat.S_IMODE((out / name).stat().st_mode) & 0o044 == 0o044, name  # group and others may read
    assert "&lt;b onmouseover=alert(2)&gt;" in (out / "summary.md").read_text().splitlines()[0]


def test_a_bug_is_a_traceback_with_exit_1_not_a_bad_input_line(monkeypatch, tmp_path, capsys):
    # A ValueError from deep inside a library (numpy's, say) is not the user's bad input: it must not print as
    # one "error:" line with exit 2, but show its traceback and say it is a bug.
    import reports.html

    def broken(folder):
        raise ValueError("operands could not be broadcast together with shapes (3,) (4,)")
    monkeypatch.setattr(reports.html, "build_report", broken)
    assert main(["report", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "could not be broadcast" in err and "this is a bug in shadebench" in err
    assert "shadebench: error:" not in err


def test_write_atomic_makes_the_folder_and_leaves_nothing_behind_when_writing_fails(tmp_path, monkeypatch):
    import os
    from bench.results import files
    target = tmp_path / "new" / "answer.json"
    files.write_atomic(target, b"first")
    assert target.read_bytes() == b"first" and os.listdir(target.parent) == ["answer.json"]

    def full_disk(*args):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(files.os, "replace", full_disk)
    with pytest.raises(OSError, match="No space left"):
        files.write_atomic(target, b"second")
    assert target.read_bytes() == b"first" and os.listdir(target.parent) == ["answer.json"]  # no .tmp left


@pytest.mark.parametrize("span, counts, shown", [
    ((3e4, 6.5e5), True, ["50k", "100k", "200k", "500k"]),  # 1.3 decades: 1, 2 and 5 of each
    ((5e3, 4e6), True, ["10k", "100k", "1M"]),  # 2.9 decades: the decades alone
    ((6.0, 110.0), False, ["10", "20", "50", "100"]),  # frame times in ms
    ((3.1, 5.8), False, ["4", "5"]),  # within a decade: every digit
])
def test_a_log_axis_is_labelled_in_plain_text_and_never_crowded(span, counts, shown):
    # The charts' log axes (reports.plots.log_axis): plain labels, no TeX (matplotlib's 4x10^4 took most of a
    # chart's time), and few enough that a third of the report's width holds them.
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from reports.plots import log_axis
    fig, ax = plt.subplots(figsize=(3.2, 3.0))
    ax.plot(span, (1, 2))
    log_axis(ax.xaxis, counts=counts)
    ax.set_xlim(*span)
    fig.canvas.draw()
    ticks = sorted(ax.xaxis.get_majorticklabels() + ax.xaxis.get_minorticklabels(), key=lambda t: t.get_position()[0])
    labels = [t.get_text() for t in ticks if t.get_text() and span[0] <= t.get_position()[0] <= span[1]]
    plt.close(fig)
    assert labels == shown
