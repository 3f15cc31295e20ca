"""Issue 20 at the command line: every path made absolute where it enters (a sweep from another folder with a
relative --out writes only there), every number and list of the CLI bounded, every way a command can end one line
(argparse's usage and its error line, or `shadebench: error: ...`, exit 2), SIGTERM an interrupt that keeps the
rows, and the case-work helper quiet when its parent goes."""
from __future__ import annotations

import os
import pickle
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bench.cli import main
from bench.results.schema import render_name
from tests.typed import read_raw

REPO = Path(__file__).resolve().parents[1]
#: The smallest sweep: 528 triangles, two levels, one sampling, 48x32, the fewest rounds the gate takes (sphere:12,
#: whose 25% decimates: sphere:8 is kept whole, so its 25% is the original, kept once).
TINY = ["--model", "builtin:sphere:12", "--levels", "0.25,1", "--sizes", "48x32", "--samples", "1", "--rounds", "6",
        "--budget", "0.001", "--total-budget", "0.001"]
SUITE = '[suite]\nsizes = [[48, 32]]\nsamples = ["1"]\nlevels = [1.0]\n[[model]]\nsource = "builtin:sphere:8"\n'


def _argparse_error(capsys, argv) -> str:
    """The error line of a refused argument (argparse prints its usage lines, then one error line; exit 2)."""
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    err = capsys.readouterr().err.rstrip("\n").splitlines()
    assert exit_info.value.code == 2
    assert err[0].startswith("usage: shadebench ") and all(line.startswith(" ") for line in err[1:-1]), err
    return err[-1]


def _one_line(capsys, argv, code: int = 2) -> str:
    """The one line a command ends with: `shadebench: error: ...` and its exit code."""
    assert main(argv) == code
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("shadebench: error: "), err
    return err[0]


# Family 1: paths ------------------------------------------------------------------------------------------------
def _checkout_status() -> set[str]:
    found = subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"], cwd=REPO, text=True,
                           capture_output=True)
    return set(found.stdout.splitlines()) if found.returncode == 0 else set()


def _files(folder: Path) -> set[Path]:
    return {p for p in folder.rglob("*") if p.is_file()}


def test_a_sweep_from_another_folder_writes_every_picture_under_its_relative_out(tmp_path, monkeypatch, capsys):
    # The per-case PNGs are written by the helper process (here beside the timing, as on a GPU): it used to start
    # in the checkout, so a relative --out put them in <checkout>/relout/renders/ and the report lost them.
    from bench.sweep import plan as sweep  # where the sweep calls free_core
    monkeypatch.setattr(sweep, "free_core", lambda *args: (True, "beside, for this test"))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    before = _checkout_status()
    assert main(["run", *TINY, "--out", "relout", "--quiet"]) == 0
    out = elsewhere / "relout"
    doc = read_raw(out)
    assert doc["case_work"]["beside_timing"] and len(doc["rows"]) == 2 * 3 * 2  # levels x views x modes
    wanted = {render_name(kind, lod=r["lod"], sampling=r["sampling"], view=r["view"], size=(r["width"], r["height"]))
              for r in doc["rows"] for kind in ("vertex", "fragment", "diff")}
    wanted |= {render_name(kind, view=v, size=(48, 32)) for v in range(3) for kind in ("reference", "highlights")}
    assert {p.name for p in (out / "renders").glob("*.png")} >= wanted
    assert {p.relative_to(tmp_path).parts[:2] for p in _files(tmp_path)} == {("elsewhere", "relout")}
    assert (out / "report.html").exists() and "relout" in capsys.readouterr().out
    new = [line for line in _checkout_status() - before if "relout" in line or line.endswith(".png")]
    assert not new and not (REPO / "relout").exists(), new


def test_the_helper_works_in_its_parents_folder_and_imports_this_checkout(tmp_path, monkeypatch):
    # A folder named bench/ in the working folder must not be imported by the child in place of this checkout's.
    from bench.helper import Helper
    (tmp_path / "bench").mkdir()
    (tmp_path / "bench" / "__init__.py").write_text("raise ImportError('the wrong bench package')\n")
    monkeypatch.chdir(tmp_path)
    helper = Helper()
    try:
        assert helper.submit(os.getcwd).result(timeout=60) == str(tmp_path)
    finally:
        helper.close()


def test_paths_on_the_command_line_are_absolute_where_they_enter(tmp_path, monkeypatch):
    from bench.cli import build_parser
    monkeypatch.chdir(tmp_path)
    args = build_parser().parse_args(["run", "--model", "car.zip", "--scene", "s.toml", "--out", "o"])
    assert (args.model, args.scene, args.out) == (str(tmp_path / "car.zip"), tmp_path / "s.toml", tmp_path / "o")
    assert build_parser().parse_args(["run"]).out == tmp_path / "out"  # the default too
    args = build_parser().parse_args(["gate", "--baseline", "b.json", "--current", "o"])
    assert (args.baseline, args.current) == (tmp_path / "b.json", tmp_path / "o")
    args = build_parser().parse_args(["render", "--mode", "vertex", "--out", "x.png", "--model", "builtin:car"])
    assert (args.out, args.model) == (tmp_path / "x.png", "builtin:car")
    assert build_parser().parse_args(["lod", "--model", "nissan-gtr"]).model == "nissan-gtr"  # a fetched name


def test_a_suite_file_and_its_paths_are_absolute_from_any_folder(tmp_path, monkeypatch):
    from bench.suite.file import load_suite
    from bench.suite.run import _task
    from bench.suite.slices import plan_slices
    (tmp_path / "scenes").mkdir()
    (tmp_path / "scenes" / "small.toml").write_text("resolution = [64, 48]\n")
    (tmp_path / "suite.toml").write_text(SUITE + 'scene = "scenes/small.toml"\n')
    monkeypatch.chdir(tmp_path)
    suite = load_suite("suite.toml")
    assert suite.path == tmp_path / "suite.toml"
    (first,) = plan_slices(suite, tmp_path / "out")
    task = _task(suite, first, "run", tmp_path / "cache")
    assert Path(task["folder"]).is_absolute() and task["config"].scene == tmp_path / "scenes" / "small.toml"


# Family 4: one line for every bad argument ----------------------------------------------------------------------
BAD_ARGUMENTS = [
    (["lod", "--levels", "inf"], r"argument --levels: --levels 'inf': --lod takes a level .* got 'inf'$"),
    (["lod", "--levels", ""], r"argument --levels: --levels takes comma-separated levels .*; got ''$"),
    (["lod", "--levels", "1099511627776"], r"at most x4096\); got '1099511627776'$"),
    (["run", "--levels", ""], r"argument --levels: --levels takes comma-separated levels .*; got ''$"),
    (["run", "--levels", ","], r"argument --levels: --levels takes comma-separated levels .*; got ','$"),
    (["run", "--levels", "1048576"], r"argument --levels: --levels '1048576': --lod takes a level .*at most x4096"),
    (["run", "--sizes", ""], r"argument --sizes: --sizes takes comma-separated WIDTHxHEIGHT .*; got ''$"),
    (["run", "--batch", "100000"], r"argument --batch: --batch takes at most 1,024, got '100000'$"),
    (["run", "--rounds", "1" + "0" * 400], r"--rounds takes at most 10,000, got '1000+'\.\.\. \(401 characters\)$"),
    (["run", "--rounds", "10001"], r"--rounds takes at most 10,000, got '10001'$"),
    (["run", "--sizes", "1" + "0" * 400 + "x32"], r"size must be 16\.\.16384 pixels a side, got '1000+'\.\.\. \(404 characters\)$"),
    (["render", "--mode", "vertex", "--out", "."], r"argument --out: .* is a folder; give a file name in it"),
    (["batches", "--json", "."], r"argument --json: .* is a folder; give a file name in it"),
    (["batches", "--json", "/proc/x.json"], r"argument --json: cannot write /proc/x.json: no file can be made in"),
    (["batches", "--batches", "1,100000"], r"argument --batches: --batches takes at most 1,024"),
    *[(["suite", "s.toml", "--out", "o", "--scheduler", address],
       r"argument --scheduler: --scheduler takes a Dask scheduler's address such as tcp://10.0.0.5:8786 .*; got "
       + re.escape(repr(address)) + r" \(.+\)$")
      for address in ("foo", "localhost", "tcp://", "notaurl:::", "inproc://x")],
    (["suite", "s.toml", "--out", "o", "--workers", "100000"], r"argument --workers: --workers takes a whole "
                                                                 r"number from 1 to \d+ .*, got '100000'$"),
]


@pytest.mark.parametrize("argv, message", BAD_ARGUMENTS, ids=[" ".join(a)[:60] for a, _ in BAD_ARGUMENTS])
def test_a_bad_argument_is_refused_by_the_parser_in_one_line(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    line = _argparse_error(capsys, argv)
    assert re.match(rf"shadebench {argv[0]}: error: ", line) and re.search(message, line), line
    assert not any(tmp_path.iterdir())  # nothing made: no empty --out left behind


def test_rounds_above_the_plans_old_maximum_raise_it():
    # TimingPlan's max_rounds (400) used to be raised after min_rounds was set, which the plan refused.
    from bench.cli.commands import timing_plan
    from bench.sweep import DEFAULT_PLAN
    plan = timing_plan(DEFAULT_PLAN, rounds=401)
    assert (plan.min_rounds, plan.max_rounds) == (401, 401)
    assert timing_plan(DEFAULT_PLAN, rounds=6).max_rounds == DEFAULT_PLAN.max_rounds


def test_a_batch_cut_to_fit_the_budget_is_a_warning_saying_why(tmp_path, capsys):
    assert main(["run", *TINY, "--batch", "64", "--no-report", "--quiet", "--out", str(tmp_path / "o")]) == 0
    batches = {r["batch"] for r in read_raw(tmp_path / "o")["rows"]}
    assert max(batches) < 64  # 0.001 s a case cannot hold rounds of 64 frames; 6 cases: 2 levels x 3 views
    (line,) = [x for x in capsys.readouterr().err.splitlines() if "--batch" in x]
    assert re.fullmatch(r"shadebench: warning: --batch 64: 6 of 6 case\(s\) ran with a batch of \d+( to \d+)?: a "
                        r"round may take at most --budget / --rounds = 0.000167 s, .*raise --budget for larger "
                        r"batches", line), line


# Family 4: one line for what the command finds -------------------------------------------------------------------
def test_a_scheduler_that_never_answers_is_one_line_and_leaves_out_unclaimed(tmp_path, monkeypatch, capsys):
    # A socket that accepts and never speaks: Dask's Client waits on it for ever, whatever its timeout.
    from bench.suite import cluster as suite  # where the cluster reads CONNECT_TIMEOUT
    monkeypatch.setattr(suite, "CONNECT_TIMEOUT", 1)
    (tmp_path / "s.toml").write_text(SUITE)
    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen(4)
    address = f"tcp://127.0.0.1:{silent.getsockname()[1]}"
    try:
        started = time.monotonic()
        line = _one_line(capsys, ["suite", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"),
                                  "--scheduler", address])
    finally:
        silent.close()
    assert time.monotonic() - started < 30
    assert line == (f"shadebench: error: --scheduler {address}: no Dask scheduler answers there (no answer in 1 s); "
                    "start one with `dask scheduler` and its workers with `dask worker ADDRESS --resources GPU=1 "
                    "--nthreads 1`")
    assert not (tmp_path / "out").exists()  # a rerun needs no --resume


def test_a_picture_over_the_free_memory_is_refused_before_the_model_is_read(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("SHADEBENCH_MEMORY_BYTES", "1M")
    line = _one_line(capsys, ["render", "--mode", "vertex", "--model", str(tmp_path / "absent.zip"), "--size",
                              "640x360", "--out", str(tmp_path / "x.png")])
    # 640 x 360 x (2 modes x 1 sample x 11 bytes + 24 bytes of float64 RGB) = 10,598,400 bytes
    assert line == ("shadebench: error: a 640x360 picture at sampling 1 needs about 10.1 MiB of memory and 1 MiB is "
                    "free; give a smaller size or fewer samples (or set SHADEBENCH_MEMORY_BYTES where more can be "
                    "used)")
    assert not (tmp_path / "x.png").exists()


def test_a_scene_that_is_a_fifo_or_a_device_is_refused_not_waited_on(tmp_path, capsys):
    fifo = tmp_path / "scene.toml"
    os.mkfifo(fifo)
    (tmp_path / "zero.toml").symlink_to("/dev/zero")
    for scene, kind in ((fifo, "a FIFO"), (tmp_path / "zero.toml", "a character device")):
        line = _one_line(capsys, ["render", "--mode", "vertex", "--scene", str(scene), "--out",
                                  str(tmp_path / "x.png")])
        assert line.startswith(f"shadebench: error: cannot read the scene file: {scene}: is {kind}"), line


def test_default_regions_on_a_model_without_car_parts_are_one_short_warning():
    from shading import Scene
    from shading.scene import region_parts, regions_warning

    def warning(scene, names):
        return regions_warning(scene, "m", *region_parts(scene, names))
    assert warning(Scene(), ["sphere"]) == ("m has none of the default regions (a car's part names); only `all` "
                                            "is measured (a scene file's [regions] names its parts)")
    assert warning(Scene(), ["body", "glass", "headlight_l", "taillight_l", "tyre"]) is None
    assert warning(Scene(), ["body", "glass"]) == "m has no part of the default region(s) headlights, taillights, " \
                                                  "wheels"
    own = Scene(regions={"lamps": ("*lamp*",), "all": ("*",)})
    assert warning(own, ["sphere"]) == "region pattern(s) matching no part of m: lamps: *lamp*"


# SIGTERM and the helper ------------------------------------------------------------------------------------------
def test_sigterm_of_run_keeps_the_finished_rows_and_says_interrupted(tmp_path, monkeypatch, capfd):
    from bench import store
    from bench.sweep import plan as sweep  # where the sweep calls free_core
    monkeypatch.setattr(sweep, "free_core", lambda *args: (True, "beside, for this test"))
    add = store.ResultsStore.add
    sent = []

    def add_then_terminate(self, rows):
        add(self, rows)
        if not sent:  # once: the clean-up saves what is done through add() too, and a second SIGTERM would
            sent.append(True)  # end the process (the handler gives SIGTERM back to the system after the first)
            os.kill(os.getpid(), signal.SIGTERM)  # as `kill PID` after the first case
    monkeypatch.setattr(store.ResultsStore, "add", add_then_terminate)
    before = signal.getsignal(signal.SIGTERM)
    assert main(["run", *TINY, "--no-report", "--quiet", "--out", str(tmp_path / "o")]) == 128 + signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) == before  # main gives the handler back
    err = capfd.readouterr().err
    assert err.strip().splitlines()[-1] == "shadebench: interrupted (SIGTERM); finished work is kept", err
    assert "Traceback" not in err and "BrokenPipe" not in err
    rows = read_raw(tmp_path / "o")["rows"]
    assert rows and len(rows) % 2 == 0 and len(rows) < 2 * 3 * 2  # whole cases kept (the first, and any done then)


def _helper_child():
    from bench.helper import child_environment
    return subprocess.Popen([sys.executable, "-P", "-m", "bench.helper"], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=child_environment())


def _call(child, function, *args) -> None:
    data = pickle.dumps((function, args))
    child.stdin.write(len(data).to_bytes(8, "little") + data)
    child.stdin.flush()


def _reply(child):
    size = int.from_bytes(child.stdout.read(8), "little")
    return pickle.loads(child.stdout.read(size))


def test_the_helper_exits_quietly_when_its_parent_is_gone():
    # A parent killed (SIGKILL) closes both pipes: the child's result has nowhere to go. It used to print two
    # BrokenPipe tracebacks; a Ctrl-C that reaches it used to print a KeyboardInterrupt's.
    child = _helper_child()
    _call(child, os.getpid)
    assert _reply(child) == (True, child.pid)  # serving
    _call(child, time.sleep, 0.5)
    child.stdout.close()
    child.send_signal(signal.SIGINT)
    child.stdin.close()
    assert child.wait(timeout=60) == 0
    assert child.stderr.read() == b""


def test_the_helper_ends_quietly_on_a_message_cut_short():
    child = _helper_child()
    child.stdin.write((1000).to_bytes(8, "little") + b"only part of it")
    child.stdin.close()
    assert child.wait(timeout=60) == 0 and child.stderr.read() == b""
    child.stdout.close()
