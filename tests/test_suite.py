"""`shadebench suite`: the suite file's checks; two tiny models on the embedded cluster, and --resume; the same
suite on a scheduler and two `dask worker` processes on 127.0.0.1, and with one of them killed mid-slice."""
from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from bench.cli import main as shadebench
from bench.errors import BenchError
from bench.suite.file import load_suite
from bench.results.schema import case_key, row_key
from tests.typed import read_raw


def main(argv: list[str]) -> int:
    """`shadebench suite ARGV...` in this process."""
    return shadebench(["suite", *argv])


DASK = Path(sys.executable).parent / "dask"
MODELS = ("car", "torus")
#: Two tiny models, one size, one sampling, two levels, a short timing plan: 6 cases a model.
TINY = """\
[suite]
name = "tiny"
sizes = [[160, 90]]
samples = ["1"]
levels = [0.25, 1.0]
quick = true
total_budget = 4.0
[suite.timing]
warmup = 1
batch = 1
min_rounds = 6
max_rounds = 8
budget = 0.3

[[model]]
source = "builtin:car"
[[model]]
source = "builtin:torus"
"""


def write(folder: Path, text: str, name: str = "suite.toml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


# The suite file -----------------------------------------------------------------------------------------------
CAR = '\n[[model]]\nsource = "builtin:car"\n'
BAD = [
    ("modle = 1" + CAR, "unknown key(s) modle in the file's top level; valid keys are model, suite"),
    ("[suite]\nlevls = [1]" + CAR, "[suite]: unknown key(s) levls in [suite]; valid keys are frame, levels"),
    ('[[model]]\nsorce = "builtin:car"', "[[model]] 1: unknown key(s) sorce in [[model]]; valid keys are name, "
                                         "optional, scene, source"),
    ("[suite.timing]\nbugdet = 1" + CAR, "[suite.timing]: unknown key(s) bugdet"),
    ('[suite]\nsizes = "640x360"' + CAR, "[suite] sizes must be a non-empty list"),
    ("[suite]\nsizes = [[640]]" + CAR, "[suite] sizes must be a list of [width, height] pairs"),
    ("[suite]\nsizes = [[8, 8]]" + CAR, "16..16384 pixels a side"),
    ('[suite]\nsizes = [[64, 64], "64x64"]' + CAR, "[suite] sizes: (64, 64) given more than once"),
    ('[suite]\nsamples = ["bogus"]' + CAR, "[suite] samples: samples 'bogus' is not a sampling"),
    ('[suite]\nsamples = ["ssaa16"]' + CAR, "as many as the reference (16)"),
    ("[suite]\nsamples = [true]" + CAR, "[suite] samples: True is not a sampling"),
    ("[suite]\nlevels = [0]" + CAR, "[suite] levels: 0 is not a level"),
    ("[suite]\nlevels = [0.25, 0.25]" + CAR, "0.25 given more than once"),
    ("[suite]\nlevels = [nan]" + CAR, "levels[0] is nan; every number in a suite must be finite"),
    ('[suite]\nquick = "yes"' + CAR, "[suite] quick must be true or false"),
    ('[suite]\nsearch = 1' + CAR, "[suite] search must be true or false"),
    ("[suite]\ntotal_budget = 0" + CAR, "[suite] total_budget must be a number of seconds above 0, got 0"),
    ('[suite]\ntotal_budget = "9"' + CAR, "[suite] total_budget must be a number of seconds above 0"),
    ('[suite]\nmethod = "magic"' + CAR, "[suite] method must be one of meshoptimizer"),
    ('[suite]\nframe = "some"' + CAR, "[suite] frame must be one of body, all"),
    ("[suite]\ntargets = [1.5]" + CAR, "[suite] targets must be highlight SSIMs in (0, 1]"),
    ("[suite]\nname = 3" + CAR, "[suite] name must be a non-empty string"),
    ("[suite]\ntiming = 3" + CAR, "[suite] timing must be a [suite.timing] table"),
    ("[suite.timing]\nbatch = 1.5" + CAR, "[suite] timing.batch must be an integer"),
    ('[suite.timing]\nbudget = "1"' + CAR, "[suite] timing.budget must be a number"),
    ("[suite.timing]\nbatch = 0" + CAR, "[suite] timing: batch is 0, needs 1 or more"),
    ("[suite.timing]\nbatch = 100000" + CAR, "[suite] timing.batch is 100,000; at most 1,024"),  # MAX_BATCH
    ("[suite.timing]\nmin_rounds = 10001" + CAR, "[suite] timing.min_rounds is 10,001; at most 10,000"),
    ("[suite]\nlevels = [1048576]" + CAR, "[suite] levels: 1048576 is not a level; give a fraction such as "
                                          "0.05, or \"5%\", \"original\", \"x4\" (at least 1e-06, at most x4096)"),
    ('[[model]]\nsource = "builtin:boat"', "[[model]] 1 source 'builtin:boat': no such builtin"),
    ('[[model]]\nsource = "missing.zip"', "missing.zip does not exist"),
    ("[[model]]\nsource = 3", "[[model]] 1 source must be a non-empty string"),
    ('[[model]]\nname = "car"', "[[model]] 1: source is missing"),
    ('[[model]]\nsource = "builtin:car"\noptional = "no"', "[[model]] 1 optional must be true or false"),
    (CAR + CAR, "[[model]] 2 (builtin:car) and [[model]] 1 both go to the folder car/; give one of them a `name`"),
    ('[[model]]\nsource = "builtin:car"\nname = "a/b"', "[[model]] 1 name 'a/b' cannot be a folder name"),
    ('[[model]]\nsource = "builtin:car"\nscene = "nope.toml"', "[[model]] 1 scene: "),
    ('[suite]\nname = "x"', "a suite needs at least one [[model]]"),
    ("[suite\n", "invalid TOML"),
]


@pytest.mark.parametrize("text,message", BAD, ids=[m[:40] for _, m in BAD])
def test_a_bad_suite_file_is_one_error_naming_the_file_and_the_key(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(BenchError) as error:
        load_suite(path)
    assert str(error.value).startswith(str(path)) and message in str(error.value), str(error.value)


def test_a_suite_searches_as_run_does_unless_it_says_not_to(tmp_path):
    # run searches by default and not with --quick or --no-search; a suite the same, `search = false` its flag.
    assert load_suite(write(tmp_path, CAR)).search is True
    assert load_suite(write(tmp_path, "[suite]\nquick = true" + CAR)).search is False
    assert load_suite(write(tmp_path, "[suite]\nsearch = false" + CAR)).search is False
    assert load_suite(write(tmp_path, "[suite]\nquick = true\nsearch = true" + CAR)).search is True


def test_a_models_total_budget_is_shared_among_its_slices_by_their_cases(tmp_path):
    # Two sizes x two samplings: four slices of a model, each a quarter of its total budget (quick's 22 s by
    # default, bench.sweep.QUICK); a full suite without one leaves each slice run's own default (None).
    from bench.suite.run import slice_budget
    from bench.suite.slices import plan_slices
    from bench.sweep import QUICK
    base = '[suite]\nsizes = [[64, 36], [96, 54]]\nsamples = ["1", "ssaa4"]\n'
    for extra, each in (("quick = true\n", QUICK.total_budget / 4), ("quick = true\ntotal_budget = 8.0\n", 2.0),
                        ("total_budget = 8.0\n", 2.0), ("", None)):
        suite = load_suite(write(tmp_path, base + extra + CAR))
        slices = plan_slices(suite, tmp_path / "out")
        assert len(slices) == 4
        assert {slice_budget(suite, s.cases, sum(t.cases for t in slices)) for s in slices} == {each}


def test_a_suite_takes_any_level_above_the_original(tmp_path):
    # Issue 27 item 4: above 1 a level between powers of 4 is the next power's subdivision, decimated (meshes.lod).
    suite = load_suite(write(tmp_path, '[suite]\nlevels = [0.25, 1, 2.7, "x3.5", 4]' + CAR))
    assert suite.levels == (0.25, 1.0, 2.7, 3.5, 4.0)


def test_a_bad_suite_file_on_the_command_line_is_one_line_and_exit_2(tmp_path, capsys):
    path = write(tmp_path, "[suite]\nlevls = [1]" + CAR)
    assert main([str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("shadebench: error: ") and "levls" in err[0]
    assert not (tmp_path / "out").exists()


def test_defaults_relative_paths_and_an_absent_optional_model(tmp_path):
    from bench.sweep import QUICK
    (tmp_path / "scenes").mkdir()
    write(tmp_path / "scenes", "resolution = [320, 200]\n", "small.toml")
    path = write(tmp_path, '[suite]\nquick = true\n[[model]]\nsource = "builtin:sphere:8"\nscene = "scenes/small.toml"'
                           '\n[[model]]\nsource = "../nowhere/nissan-gtr.zip"\noptional = true\n'
                           '[[model]]\nsource = "builtin:torus"\nname = "ring"\n[suite.timing]\nbudget = 1.5\n')
    with pytest.warns(UserWarning, match="nissan-gtr.zip does not exist; skipped"):
        suite = load_suite(path)
    assert [m.name for m in suite.models] == ["sphere-8", "ring"] and suite.skipped == ("../nowhere/nissan-gtr.zip",)
    assert suite.models[0].scene_path == (tmp_path / "scenes" / "small.toml").resolve()
    assert suite.models[0].scene.resolution == (320, 200) and suite.models[1].scene_path is None
    assert suite.sizes == (QUICK.size,) and suite.levels == QUICK.levels and suite.samplings == ("1", "ssaa4")
    assert suite.plan.budget == 1.5 and suite.plan.batch == QUICK.plan.batch
    assert suite.name == "suite"


def test_the_example_suite_parses():
    suite = load_suite(Path(__file__).resolve().parents[1] / "examples" / "suite.toml")
    assert [m.name for m in suite.models][:2] == ["car", "torus"]


# The worker's GL context --------------------------------------------------------------------------------------
def test_the_worker_context_is_made_once_and_draws_on_any_thread():
    import numpy as np
    from bench.suite import tasks as suite_tasks
    seen, errors = [], []

    def task():
        try:
            with suite_tasks.worker_gl() as gl:
                fbo = gl.ctx.simple_framebuffer((8, 8))
                fbo.use()
                gl.ctx.clear(0.5, 0.25, 1.0)
                seen.append((id(gl), tuple(np.frombuffer(fbo.read(), np.uint8)[:3])))
                fbo.release()
        except Exception as e:  # noqa: BLE001 (reported below)
            errors.append(e)
    for _ in range(3):  # each on a new thread, as a Dask worker's pool may run consecutive tasks
        thread = threading.Thread(target=task)
        thread.start()
        thread.join()
    assert not errors and len({g for g, _ in seen}) == 1 and {p for _, p in seen} == {(128, 64, 255)}


# The embedded cluster -----------------------------------------------------------------------------------------
def cases(out: Path, model: str) -> list[tuple]:
    return [row_key(r) for r in read_raw(out / model)["rows"]]


#: The tests of the embedded suite's output share one run of the tiny suite on a LocalCluster (about 25 s: the
#: worker processes' start-up and twelve cases): the full run only. test_a_failed_slice_is_named_once_the_others_are_saved
#: keeps a whole suite on the embedded cluster in the quick run.
EMBEDDED = pytest.mark.slow


@pytest.fixture(scope="module")
def embedded(tmp_path_factory):
    folder = tmp_path_factory.mktemp("suite")
    path = write(folder, TINY)
    started = time.perf_counter()
    assert main([str(path), "--out", str(folder / "out")]) == 0
    return path, folder / "out", time.perf_counter() - started


@EMBEDDED
def test_the_embedded_suite_writes_each_model_as_run_does_and_a_suite_report(embedded):
    _, out, seconds = embedded
    for model in MODELS:
        doc = read_raw(out / model)
        keys = cases(out, model)
        assert len(keys) == len(set(keys)) == 2 * 2 * 3 == len(doc["planned"])  # levels x views x modes
        assert set(keys) == {tuple(p) for p in doc["planned"]} and doc["finished"]
        assert {r["worker"] for r in doc["rows"]} and all(r["host"] for r in doc["rows"])
        assert (out / model / "answer.json").exists() and (out / model / "report.html").exists()
        assert (out / model / "renders" / "reference_v0_160x90.png").exists()
    html = (out / "report.html").read_text()
    assert "car/report.html" in html and "torus/report.html" in html and html.count("data:image/png") == 2
    summary = (out / "summary.md").read_text()
    assert "| car" in summary or "  car" in summary
    assert "torus" in summary and "Reruns: 0; failures: 0" in summary
    assert seconds < 120


@EMBEDDED
def test_resume_on_a_complete_suite_runs_nothing(embedded, capsys):
    path, out, _ = embedded
    before = {m: (cases(out, m), (out / m / "tasks" / "160x90-1" / "attempts.jsonl").read_text()) for m in MODELS}
    assert main([str(path), "--out", str(out), "--resume"]) == 0
    printed = capsys.readouterr().out
    assert "0 slice(s) to run, 2 complete" in printed and "no task ran" in printed
    assert before == {m: (cases(out, m), (out / m / "tasks" / "160x90-1" / "attempts.jsonl").read_text())
                      for m in MODELS}
    assert main([str(path), "--out", str(out)]) == 2  # without --resume a folder holding a suite is refused
    assert "already holds a suite" in capsys.readouterr().err


@pytest.mark.slow  # two phases of four slices on the embedded cluster, the full plan: 48 s of the quick command
def test_a_suite_times_what_each_models_answer_depends_on(tmp_path, capsys):
    """Not quick: each slice's accuracy pass first, then the plan over the model's slices (bench.analysis.dependence on
    their merged accuracy), then each slice's timing of its share of that plan; the rest is placed."""
    from bench.results.document import read_results
    text = TINY.replace("quick = true", "quick = false").replace("samples = [\"1\"]", "samples = [\"1\", \"msaa4\"]")
    text = text.replace("levels = [0.25, 1.0]", "levels = [0.05, 0.25, 1.0]\nsearch = false")
    path = write(tmp_path, text.replace('[[model]]\nsource = "builtin:torus"\n', ""))
    out = tmp_path / "out"
    assert main([str(path), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "timing plan:" in printed and "what the models' answers depend on" in printed
    merged = read_results(out / "car")
    timed = {(r.mode, r.lod, r.sampling) for r in merged.rows if r.timing.timing_stop != "placed"}
    placed = {(r.mode, r.lod, r.sampling) for r in merged.rows if r.timing.timing_stop == "placed"}
    planned = {tuple(t.why) for t in merged.plan.timed} if merged.plan else set()
    assert timed and placed and planned == {("the suite's plan over the model's slices",)}
    assert not merged.searches and {lv.lod for lv in merged.ladder} == {"5%", "25%", "original"}  # search = false
    assert {(t.mode, t.lod, t.sampling) for t in merged.plan.timed} == timed  # each slice timed its share
    for folder in (out / "car" / "tasks").iterdir():
        attempts = [json.loads(line) for line in next(folder.glob("attempts.jsonl")).read_text().splitlines()]
        assert [a["phase"] for a in attempts if a["event"] == "start"] == ["accuracy", "all"]


def test_a_failed_slice_is_named_once_the_others_are_saved(tmp_path, capsys):
    write(tmp_path, "[[views]]\ndistance = 9000.0\nfov = 170.0\n", "far.toml")  # the model is under a pixel
    path = write(tmp_path, TINY.replace("levels = [0.25, 1.0]", "levels = [1.0]").replace(
        'source = "builtin:torus"', 'source = "builtin:torus"\nscene = "far.toml"'))
    out = tmp_path / "out"
    assert main([str(path), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert "failures: 1\n  torus 160x90 1: BenchError: view 0 (unnamed) shows nothing" in captured.out
    assert captured.err.strip().splitlines()[-1].startswith("shadebench: error: 1 task(s) of the suite failed")
    assert len(cases(out, "car")) == 2 * 3 and not (out / "torus" / "results.json").exists()
    assert "car/report.html" in (out / "report.html").read_text()
    (log,) = (out / "torus" / "tasks" / "160x90-1").glob("*/log.txt")
    assert "Traceback" in log.read_text()


def _rows(out: Path) -> set:
    """Every case row key in the suite's slice folders."""
    keys = set()
    for results in out.glob("*/tasks/*/*/results.json"):
        with contextlib.suppress(ValueError):
            keys |= {row_key(r) for r in json.loads(results.read_text())["rows"]}
    return keys


@EMBEDDED
def test_slices_of_two_machines_are_never_merged(embedded, tmp_path):
    import shutil
    from bench.suite.merge import merge_model
    _, reference, _ = embedded
    (mine,) = (reference / "car" / "tasks" / "160x90-1").glob("*/results.json")
    slice_folder = tmp_path / "car" / "tasks" / "160x90-1"
    shutil.copytree(mine.parent, slice_folder / mine.parent.name)
    other = slice_folder / "gpu-box-nvidia-h100-0123abcd"
    shutil.copytree(mine.parent, other)
    doc = json.loads((other / "results.json").read_text())
    doc["environment"]["gl_renderer"], doc["finished"] = "NVIDIA H100 PCIe/PCIe/SSE2", None
    doc["rows"] = [{**r, "host": "gpu-box"} for r in doc["rows"][:4]]
    (other / "results.json").write_text(json.dumps(doc))
    (other / "machine.json").write_text(json.dumps({"slug": other.name, "host": "gpu-box"}))
    main_folder, elsewhere = merge_model(tmp_path / "car", [slice_folder])
    assert (main_folder.folder, main_folder.rows, main_folder.main) == (tmp_path / "car", 12, True)
    assert elsewhere.folder == tmp_path / f"car@{other.name}" and (elsewhere.rows, elsewhere.planned) == (4, 12)
    here, there = read_raw(main_folder.folder), read_raw(elsewhere.folder)
    assert "gpu-box" not in {r["host"] for r in here["rows"]} and len(here["rows"]) == 12
    assert there["environment"]["gl_renderer"].startswith("NVIDIA") and there["finished"] is None
    assert here["finished"] and here["environment"]["gl_renderer"] != there["environment"]["gl_renderer"]


# An existing cluster: a scheduler and two worker processes on 127.0.0.1 -----------------------------------------
def _wait(condition, seconds: float, what: str):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"{what} did not happen within {seconds} s")


@contextlib.contextmanager
def dask_cluster(folder: Path, workers: int = 2):
    """`dask scheduler` and `dask worker` subprocesses (no nanny: a worker's pid is its process), each bounded
    in time (idle and death timeouts) and stopped on the way out; yields (address, worker processes)."""
    file = folder / "scheduler.json"
    logs = [open(folder / f"{name}.log", "w") for name in ["scheduler", *(f"w{i}" for i in range(workers))]]
    procs = [subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(file), "--idle-timeout", "300"], stdout=logs[0],
                              stderr=subprocess.STDOUT, env=os.environ.copy())]
    try:
        address = _wait(lambda: file.exists() and json.loads(file.read_text() or "{}").get("address"), 60,
                        "the scheduler starting")
        procs += [subprocess.Popen([str(DASK), "worker", "--scheduler-file", str(file), "--nthreads", "1",
                                    "--resources", "GPU=1", "--no-dashboard", "--no-nanny", "--name", f"w{i}",
                                    "--death-timeout", "30"], stdout=logs[i + 1], stderr=subprocess.STDOUT,
                                   env=os.environ.copy()) for i in range(workers)]
        from distributed import Client
        with Client(address, timeout=30) as client:
            client.wait_for_workers(workers, timeout=90)
        yield address, procs[1:]
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10)
        for log in logs:
            log.close()


# A scheduler and two worker processes started and stopped: the cluster's own start-up is most of the time.
@pytest.mark.slow
def test_an_existing_cluster_of_two_workers_runs_the_same_cases(embedded, tmp_path, capsys):
    path, reference, _ = embedded
    out = tmp_path / "out"
    with dask_cluster(tmp_path) as (address, _):
        assert main([str(path), "--out", str(out), "--scheduler", address]) == 0
    printed = capsys.readouterr().out
    for model in MODELS:
        assert sorted(cases(out, model)) == sorted(cases(reference, model))
    table = json.loads((out / "suite.json").read_text())["runs"][-1]["workers"]
    assert sum(w["cases"] for w in table) == 12 and all(w["interrupted"] == 0 for w in table)
    print(printed[printed.index("worker"):], file=sys.stderr)  # the table, for the record (pytest -s)


@pytest.mark.slow
def test_a_worker_killed_mid_slice_loses_only_that_case_and_the_suite_completes(embedded, tmp_path):
    path, reference, _ = embedded
    out = tmp_path / "out"
    with dask_cluster(tmp_path) as (address, workers):
        suite = subprocess.Popen([sys.executable, "-m", "bench.cli", "suite", str(path), "--out", str(out), "--scheduler",
                                  address], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                 env=os.environ.copy())
        try:
            victim = _wait(lambda: _timing_worker(out), 120, "a first case row")
            next(p for p in workers if p.pid == victim).send_signal(signal.SIGKILL)
            printed, _ = suite.communicate(timeout=240)
        finally:
            if suite.poll() is None:
                suite.kill()
    assert suite.returncode == 0, printed
    for model in MODELS:
        keys = cases(out, model)
        assert len(keys) == len(set(keys)) and sorted(keys) == sorted(cases(reference, model))
    run = json.loads((out / "suite.json").read_text())["runs"][-1]
    assert len(run["reruns"]) == 1 and sum(w["interrupted"] for w in run["workers"]) == 1
    assert "reruns: 1" in printed
    print(printed[printed.index("worker"):], file=sys.stderr)


def _timing_worker(out: Path) -> int | None:
    """The pid of a worker whose slice has its first case row but is not finished, or None."""
    for attempts in out.glob("*/tasks/*/attempts.jsonl"):
        starts = [json.loads(line) for line in attempts.read_text().splitlines() if '"start"' in line]
        for results in attempts.parent.glob("*/results.json"):
            try:
                doc = json.loads(results.read_text())
            except ValueError:
                continue
            if doc["rows"] and not doc.get("finished") and len({case_key(r) for r in doc["rows"]}) < 6 and starts:
                return starts[-1]["pid"]
    return None


# Ctrl-C and SIGTERM: one line ----------------------------------------------------------------------------------
#: One small model, one slice of 6 quick cases: a suite to interrupt once its first case is saved (sphere:12, whose
#: 25% decimates: sphere:8 is never decimated, and a level that comes out as the original is kept once).
SMALL = TINY.replace("sizes = [[160, 90]]", "sizes = [[48, 32]]").replace("quick = true\n", "").replace(
    '[[model]]\nsource = "builtin:car"\n[[model]]\nsource = "builtin:torus"\n', '[[model]]\nsource = "builtin:sphere:12"\n')
INTERRUPTED = {signal.SIGINT: (130, "shadebench: interrupted; finished work is kept, --resume runs the rest"),
               signal.SIGTERM: (143, "shadebench: interrupted (SIGTERM); finished work is kept, --resume runs the rest")}


def _interrupt(path: Path, out: Path, signum: int, *options: str) -> tuple[int, list[str]]:
    """`shadebench suite PATH --out OUT` in a process group of its own (a terminal's foreground job), `signum` sent
    to the whole group (as Ctrl-C is, and a service manager's SIGTERM) once a first case row is saved: (exit
    code, the lines of stderr but its one-line warnings)."""
    # SIGINT as a terminal leaves it: a shell's background job (CI started with `&`) ignores SIGINT, and the child
    # would inherit that and never be interrupted.
    suite = subprocess.Popen([sys.executable, "-m", "bench.cli", "suite", str(path), "--out", str(out), "--quiet",
                              *options], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                             env=os.environ.copy(), start_new_session=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        _wait(lambda: _rows(out) or suite.poll() is not None, 120, "a first case row")
        os.killpg(suite.pid, signum)
        _, err = suite.communicate(timeout=120)
    finally:
        if suite.poll() is None:
            suite.kill()
    return suite.returncode, [line for line in err.splitlines() if not line.startswith("shadebench: warning: ")]


def _resumed(path: Path, out: Path, *options: str) -> None:
    """--resume finishes the interrupted suite (refused without it): every planned case once, the rows kept from
    before among them."""
    kept = _rows(out)  # (on an existing cluster the slice timed at the interrupt runs on there)
    assert kept and main([str(path), "--out", str(out), "--quiet", *options]) == 2  # interrupted: needs --resume
    assert main([str(path), "--out", str(out), "--resume", "--quiet", *options]) == 0
    keys = cases(out, "sphere-12")
    assert len(keys) == len(set(keys)) == len(read_raw(out / "sphere-12")["planned"]) == 12 and kept <= set(keys)
    runs = json.loads((out / "suite.json").read_text())["runs"]
    assert len(runs) == 2 and runs[0]["finished"] is None and runs[1]["finished"]  # interrupted, then resumed


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupt_of_a_suite_on_the_embedded_cluster_is_one_line(signum, tmp_path):
    # Issue 29: Ctrl-C reached the embedded cluster's worker processes too (a terminal signals its whole foreground
    # group), and a worker that could close in time (here the second, idle: one slice for two workers shows it
    # every time) printed its traceback, ending in KeyboardInterrupt, above the command's line. SIGINT now ends a
    # worker at once and quietly, as SIGTERM does (cluster.dask_setup); the command closes the cluster.
    path, out = write(tmp_path, SMALL), tmp_path / "out"
    code, err = _interrupt(path, out, signum, "--workers", "2")
    assert (code, err) == (INTERRUPTED[signum][0], [INTERRUPTED[signum][1]]), "\n".join(err)
    _resumed(path, out)


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupt_of_a_suite_on_an_existing_cluster_is_one_line(signum, tmp_path):
    # The workers are the cluster's, not in the command's group: only the command is interrupted. The slice its
    # worker was timing runs on to its end there (Dask cannot stop a running task); --resume waits for the worker.
    path, out = write(tmp_path, SMALL), tmp_path / "out"
    with dask_cluster(tmp_path, workers=1) as (address, _):
        code, err = _interrupt(path, out, signum, "--scheduler", address)
        assert (code, err) == (INTERRUPTED[signum][0], [INTERRUPTED[signum][1]]), "\n".join(err)
        _resumed(path, out, "--scheduler", address)
