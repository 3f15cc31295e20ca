"""The report: opened in headless Chromium, hostile names escaped, an interrupted run's missing cases."""
import json
import shutil
import subprocess
import sys

import pytest

from bench.cli import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
SMALL = ["--lods", "0.25,1,4", "--sizes", "96x64", "--frames", "2", "--seconds", "0", "--samples", "1"]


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
      var result = {images: imgs.length, undecoded: bad, errors: window.__errors,
                    answer: !!document.getElementById('answer-96x64'), results: !!document.getElementById('results'),
                    tables: document.querySelectorAll('table').length};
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
    result = json.loads(dom.stdout[start + len('<pre id="probe">'):dom.stdout.find("</pre>", start)]
                        .replace("&quot;", '"'))
    assert result["errors"] == []
    assert result["images"] >= 5 and result["undecoded"] == 0
    assert result["answer"] and result["results"] and result["tables"] >= 5
    shot = tmp_path / "report.png"
    subprocess.run([CHROMIUM, *flags, "--window-size=1300,2000", f"--screenshot={shot}", (out / "report.html").as_uri()],
                   capture_output=True, timeout=120)
    assert shot.exists() and shot.stat().st_size > 10_000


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


def test_report_of_a_folder_without_results(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "no results file" in capsys.readouterr().err


@pytest.mark.parametrize("content, message", [
    ({"schema_version": 3, "rows": [{"model": "m", "lod": "original"}]}, r"rows\[0\] lacks mode, sampling"),
    ({"schema_version": 3, "rows": {"a": 1}}, "'rows' must be a list"),
    ({"schema_version": 3, "rows": [], "environment": "llvmpipe"}, "'environment' must be an object"),
])
def test_damaged_results_are_one_line_for_report_gate_and_baseline(content, message, tmp_path, capsys):
    (tmp_path / "results.json").write_text(json.dumps(content))
    for argv in (["report", str(tmp_path)], ["baseline", "--from", str(tmp_path), "--out", str(tmp_path / "b.json")],
                 ["gate", "--baseline", str(tmp_path / "results.json"), "--current", str(tmp_path)]):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("shadebench: error:"), err


def test_an_empty_run_still_reports(tmp_path, capsys):
    (tmp_path / "results.json").write_text(json.dumps({"schema_version": 3, "rows": []}))
    assert main(["report", str(tmp_path)]) == 0
    assert "no finished case" in json.loads((tmp_path / "answer.json").read_text())["note"]
    assert main(["baseline", "--from", str(tmp_path), "--out", str(tmp_path / "b.json")]) == 2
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
