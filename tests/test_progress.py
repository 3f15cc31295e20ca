"""bench.progress: plain counted lines off a terminal or in CI, a tqdm bar on a terminal, nothing when quiet."""
import io

import pytest

from bench import progress
from bench.progress import Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture(autouse=True)
def loud(monkeypatch):
    """Every test starts not quiet and outside CI, and leaves the module as it found it."""
    monkeypatch.delenv("CI", raising=False)
    progress.set_quiet(False)
    yield
    progress.set_quiet(False)


def test_a_stream_that_is_not_a_terminal_gets_one_counted_line_a_step():
    stream = io.StringIO()
    p = Progress(3, "sweep", stream)
    for message in ("25% 1 view 0", "original 1 view 0", "x4 1 view 0"):
        p.step(message)
    lines = stream.getvalue().splitlines()
    assert [line.split(" (")[0] for line in lines] == ["sweep 1/3", "sweep 2/3", "sweep 3/3"]
    assert [line.split("s) ", 1)[1] for line in lines] == ["25% 1 view 0", "original 1 view 0", "x4 1 view 0"]
    assert "\r" not in stream.getvalue()


def test_lines_spreads_at_most_that_many_and_keeps_the_last():
    stream = io.StringIO()
    p = Progress(178, "fetch", stream, lines=10)
    for i in range(178):
        p.step(f"part{i + 1}.json")
    counts = [line.split()[1] for line in stream.getvalue().splitlines()]
    assert len(counts) == 10 and counts[-1] == "178/178" and counts[0] == "18/178"


def test_ci_gets_lines_even_on_a_terminal(monkeypatch):
    monkeypatch.setenv("CI", "true")
    stream = Terminal()
    p = Progress(2, "ladder", stream)
    p.step("25%")
    p.step("original")
    assert stream.getvalue().splitlines()[0].startswith("ladder 1/2 (") and "\r" not in stream.getvalue()
    monkeypatch.setenv("CI", "false")
    assert Progress(2, "ladder", Terminal()).tty


def test_quiet_writes_nothing_on_either_kind_of_stream():
    progress.set_quiet(True)
    for stream in (io.StringIO(), Terminal()):
        p = Progress(2, "sweep", stream)
        p.step("a")
        p.step("b")
        assert stream.getvalue() == "" and p.done == 2
    progress.set_quiet(False)
    stream = io.StringIO()
    Progress(1, "sweep", stream).step("c")
    assert stream.getvalue().startswith("sweep 1/1")


def test_a_terminal_gets_a_tqdm_bar(monkeypatch):
    import tqdm
    made = []
    real = tqdm.tqdm

    class Recorder(real):
        def __init__(self, *args, **kwargs):
            made.append(kwargs)
            super().__init__(*args, **kwargs)
    monkeypatch.setattr(tqdm, "tqdm", Recorder)
    stream = Terminal()
    p = Progress(4, "sweep", stream)
    assert stream.getvalue() == ""  # no bar before the first step
    for i in range(4):
        p.step(f"case {i}")
    assert len(made) == 1 and made[0]["total"] == 4 and made[0]["file"] is stream
    out = stream.getvalue()
    assert "\r" in out and out.endswith("\n")  # redrawn in place, closed after the last step
    final = out.rstrip("\n").split("\r")[-1]
    assert final.startswith("sweep: 100%|") and "4/4" in final and "case 3" in final


def test_callback_makes_its_progress_from_the_first_call():
    stream = io.StringIO()
    report = progress.callback("level", stream)
    for i, label in enumerate(("25%", "original", "x4"), 1):
        report(i, 3, label)
    assert [line.split(" (")[0] for line in stream.getvalue().splitlines()] == ["level 1/3", "level 2/3", "level 3/3"]


def test_the_cli_makes_lod_quiet_and_loud_again(capsys):
    from bench.cli import main
    assert main(["lod", "--model", "builtin:sphere", "--levels", "0.25,1", "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    assert progress.is_quiet()
    assert main(["lod", "--model", "builtin:sphere", "--levels", "0.25,1"]) == 0
    assert [line.split(" (")[0] for line in capsys.readouterr().err.splitlines()] == ["level 1/2", "level 2/2"]
