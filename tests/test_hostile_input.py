"""Issue 29 (hostile input, round four) at the command line: fewer rounds than a 95% interval needs refused where
they enter, a scene's views named once each, an option's old and new spelling refused together unless they
agree, every list a user writes without empty items, a first pass that would overrun the total budget warned
about, an interrupt before the arguments are read one line, and no help text with a doubled percent sign.
Interrupts of a suite: tests/test_suite.py."""
from __future__ import annotations

import contextlib
import io
import re
from dataclasses import replace

import pytest

from bench.cli import main
from bench.errors import BenchError

#: The smallest sweep: 528 triangles, two levels, one sampling, 48x32, the fewest rounds, a tiny budget (sphere:12,
#: whose 25% decimates).
TINY = ["--model", "builtin:sphere:12", "--levels", "0.25,1", "--sizes", "48x32", "--samples", "1", "--rounds", "6",
        "--budget", "0.001", "--quiet", "--no-report"]

#: The smallest suite (what a refusal's test runs should the refusal be lost): one model, one case a view.
SUITE = '[suite]\nsizes = [[48, 32]]\nsamples = ["1"]\nlevels = [1.0]\n[[model]]\nsource = "builtin:sphere:8"\n'


def cli(argv) -> tuple[int, str]:
    """(exit code, stderr) of one command; argparse's refusals (SystemExit) give their code too."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main([str(a) for a in argv])
        except SystemExit as e:
            code = e.code
    return code, err.getvalue()


def argparse_error(argv) -> str:
    """The one error line of an argument argparse refused (after its usage lines; exit 2)."""
    code, err = cli(argv)
    lines = err.rstrip("\n").splitlines()
    assert code == 2 and lines[0].startswith("usage: shadebench "), err
    assert all(line.startswith(" ") for line in lines[1:-1]), err
    return lines[-1]


def one_error_line(argv) -> str:
    """The one `shadebench: error: ...` line of a refused command (exit 2), warnings left out."""
    code, err = cli(argv)
    lines = [line for line in err.splitlines() if not line.startswith("shadebench: warning: ")]
    assert code == 2 and len(lines) == 1 and lines[0].startswith("shadebench: error: "), err
    return lines[0]


# 1. Fewest rounds ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [["--rounds", "1"], ["--rounds", "5"], ["--frames", "2"]],
                         ids=lambda a: " ".join(a))
def test_fewer_rounds_than_a_95_percent_interval_needs_are_refused_on_the_command_line(argv, tmp_path):
    # `run --rounds 1` used to run, every row with rounds 1 and a "precision" of no width.
    line = argparse_error(["run", *TINY, *argv, "--out", tmp_path / "o"])
    assert re.fullmatch(rf"shadebench run: error: argument {argv[0]}: --rounds takes at least 6, the fewest rounds "
                        rf"whose median has a 95% interval \(.*\), got '{argv[1]}'; give --rounds 6 or more", line), line
    assert not (tmp_path / "o").exists()


def test_a_suite_file_with_fewer_rounds_is_refused_in_one_line(tmp_path):
    suite = tmp_path / "suite.toml"
    suite.write_text(SUITE + "[suite.timing]\nbudget = 0.001\nmin_rounds = 2\n")
    line = one_error_line(["suite", suite, "--out", tmp_path / "o"])
    assert line == (f"shadebench: error: {suite}: [suite] timing.min_rounds is 2; at least 6, the fewest rounds "
                    "whose median has a 95% interval (as --rounds): give min_rounds = 6 or more"), line
    assert not (tmp_path / "o").exists()


def test_a_run_config_with_fewer_rounds_is_refused_naming_its_plan():
    from bench.sweep import DEFAULT_PLAN, RunConfig
    with pytest.raises(BenchError, match=r"^RunConfig\.plan .*: min_rounds 1 is under 6, the fewest rounds whose "
                                         r"median has a 95% interval; give min_rounds=6 or more \(--rounds 6\)$"):
        RunConfig.from_dict({"plan": {**RunConfig().to_dict()["plan"], "min_rounds": 1}})
    with pytest.raises(BenchError, match=r"^RunConfig\.plan .*: min_rounds 5 is under 6"):
        RunConfig(plan=replace(DEFAULT_PLAN, min_rounds=5))
    assert RunConfig(plan=replace(DEFAULT_PLAN, min_rounds=6)).plan.min_rounds == 6


# 2. Unique view names ------------------------------------------------------------------------------------------
VIEWS = '[[views]]\nazimuth = 0.0\nname = "{}"\n[[views]]\nazimuth = 90.0\n[[views]]\nazimuth = 180.0\nname = "{}"\n'


@pytest.mark.parametrize("command", [["run", *TINY], ["render", "--mode", "vertex", "--size", "48x32"]],
                         ids=lambda c: c[0])
def test_a_scene_whose_views_share_a_name_is_refused_naming_the_file_and_the_views(command, tmp_path):
    # Two [[views]] named "front" used to run, their rows and pictures told apart by index only.
    scene = tmp_path / "scene.toml"
    scene.write_text(VIEWS.format("front", "Front "))
    line = one_error_line([*command, "--scene", scene, "--out", tmp_path / "o.png"])
    assert line == (f"shadebench: error: {scene}: views[0] ('front') and views[2] ('Front ') share one name; give "
                    "each view its own name, or leave `name` out (an unnamed view is known by its index)"), line
    assert not (tmp_path / "o.png").is_file() and not (tmp_path / "o.png" / "results.json").exists()


def test_unnamed_views_and_distinct_names_are_fine(tmp_path):
    from shading import Scene, View, load_scene
    scene = tmp_path / "scene.toml"
    scene.write_text(VIEWS.format("front", "rear") + '[[views]]\nazimuth = 270.0\nname = " "\n')
    assert [v.name for v in load_scene(scene).views] == ["front", "", "rear", " "]
    assert len(Scene(views=(View(0.0), View(90.0))).views) == 2  # unnamed: known by their index


# 3. Renamed options --------------------------------------------------------------------------------------------
DISAGREE = [
    (["run", "--levels", "0.5,1", "--lods", "0.25,1"], "--lods", "--lods 0.25,1 and --levels 0.5,1"),
    (["run", "--lods", "0.25,1", "--levels", "0.5,1"], "--levels", "--lods 0.25,1 and --levels 0.5,1"),
    (["run", "--rounds", "6", "--frames", "7"], "--frames", "--frames 7 and --rounds 6"),
    (["run", "--frames", "7", "--rounds", "6"], "--rounds", "--frames 7 and --rounds 6"),
    (["render", "--mode", "vertex", "--framing", "body", "--frame", "all"], "--frame", "--frame all and --framing body"),
    (["run", "--frame", "all", "--framing", "body"], "--framing", "--frame all and --framing body"),
    (["lod", "--levels", "0.5,1", "--targets", "0.25,1"], "--targets", "--targets 0.25,1 and --levels 0.5,1"),
]


@pytest.mark.parametrize("argv, where, both", DISAGREE, ids=[" ".join(a[1:]) for a, _, _ in DISAGREE])
def test_an_old_and_a_new_spelling_that_disagree_are_refused_in_one_line(argv, where, both, tmp_path):
    # The last one used to win, with only the rename warning (and `--framing body`, the default, lost to it).
    small = {"run": ["--model", "builtin:sphere:8", "--sizes", "48x32", "--samples", "1", "--budget", "0.001",
                     "--total-budget", "0.001", "--quiet", "--no-report", "--out", tmp_path / "o"],
             "render": ["--model", "builtin:sphere:8", "--size", "48x32", "--out", tmp_path / "o"],
             "lod": ["--model", "builtin:sphere:8"]}[argv[0]]  # should the refusal be lost, a tiny command
    code, err = cli([*argv, *small])
    lines = [line for line in err.splitlines() if not line.startswith("shadebench: warning: ")]
    assert code == 2 and lines[0].startswith("usage: shadebench "), err
    old, new = re.findall(r"--\w+", both)
    assert lines[-1] == (f"shadebench {argv[0]}: error: argument {where}: {both} disagree: {old} is the old "
                         f"spelling of {new}; give {new} alone"), err
    assert not (tmp_path / "o").exists()


def test_an_old_and_a_new_spelling_that_agree_are_one_value(tmp_path):
    from bench.cli import build_parser
    with pytest.warns(FutureWarning) as warned:
        args = build_parser().parse_args(["run", "--levels", "50%,original", "--lods", "0.5,1", "--rounds", "8",
                                          "--frames", "8", "--frame", "all", "--framing", "all"])
    assert (args.levels, args.rounds, args.framing) == ((0.5, 1.0), 8, "all")
    assert [str(w.message).split(";")[0] for w in warned] == ["--lods is now --levels", "--frames is now --rounds",
                                                              "--frame is now --framing"]


# 4. Interrupts (a suite's: tests/test_suite.py) ---------------------------------------------------------------
@pytest.mark.parametrize("interrupt, line, code", [
    (KeyboardInterrupt, "shadebench: interrupted; finished work is kept", 130),
    ("Terminated", "shadebench: interrupted (SIGTERM); finished work is kept", 143)])
def test_an_interrupt_while_the_parser_is_built_is_one_line(interrupt, line, code, monkeypatch):
    # Ctrl-C in the first second of a command (the parser's imports: pandas, distributed) used to print the
    # traceback of the import it hit: the one-line handler began only after the arguments were read.
    import bench.cli
    interrupt = getattr(bench.cli, interrupt) if isinstance(interrupt, str) else interrupt

    def interrupted():
        raise interrupt()
    monkeypatch.setattr(bench.cli, "build_parser", interrupted)
    try:
        assert cli(["suite", "suite.toml", "--out", "o"]) == (code, line + "\n")
    except KeyboardInterrupt:  # what it used to do: not pytest's own Ctrl-C, which would end the session
        pytest.fail("the interrupt escaped main(), to be printed as a traceback")


# 5. No empty item in a list ------------------------------------------------------------------------------------
EMPTY_ITEMS = [
    (["run", "--targets", "0.9,,0.95"], "--targets '0.9,,0.95': item 2 of 3 is empty"),
    (["run", "--targets", "0.9,"], "--targets '0.9,': item 2 of 2 is empty"),
    (["run", "--levels", "0.25,,1"], "--levels '0.25,,1': item 2 of 3 is empty"),
    (["run", "--lods", ",1"], "--levels ',1': item 1 of 2 is empty"),
    (["lod", "--levels", "0.25, ,1"], "--levels '0.25, ,1': item 2 of 3 is empty"),
    (["run", "--sizes", "48x32,"], "--sizes '48x32,': item 2 of 2 is empty"),
    (["run", "--samples", "1,,ssaa4"], "--samples '1,,ssaa4': item 2 of 3 is empty"),
    (["batches", "--batches", "1,,2"], "--batches '1,,2': item 2 of 3 is empty"),
]


@pytest.mark.parametrize("argv, message", EMPTY_ITEMS, ids=[" ".join(a) for a, _ in EMPTY_ITEMS])
def test_an_empty_item_in_a_list_is_refused_naming_the_option_and_the_item(argv, message, tmp_path):
    # `--targets 0.9,,0.95` used to drop the empty item without a word (and --batches said only "got ''").
    small = {"run": ["--model", "builtin:sphere:8", "--sizes", "48x32", "--levels", "1", "--samples", "1",
                     "--budget", "0.001", "--total-budget", "0.001", "--quiet", "--no-report", "--out", tmp_path / "o"],
             "lod": ["--model", "builtin:sphere:8"],
             "batches": ["--model", "builtin:sphere:8", "--size", "48x32"]}[argv[0]]  # should the refusal be lost
    line = argparse_error([*argv[:1], *small, *argv[1:]])
    assert line == (f"shadebench {argv[0]}: error: argument {argv[1]}: {message}; remove the extra comma"), line
    assert not (tmp_path / "o").exists()


def test_lists_without_empty_items_and_nothing_at_all_read_as_before():
    from bench.cli.args import accuracy_targets, batch_sizes, level_list, samplings, sizes
    assert accuracy_targets("0.95, 0.9") == (0.9, 0.95) and level_list("--levels")("2%, 1") == (0.02, 1.0)
    assert sizes("48x32,64x48") == [(48, 32), (64, 48)] and samplings("1,4") == ("1", "msaa4")
    assert batch_sizes("1,2") == (1, 2)
    line = argparse_error(["run", "--levels", ","])  # no item at all: what the option takes, as before
    assert line.endswith("--levels takes comma-separated levels such as 0.02,0.1,1,4 or 2%,original,x4; got ','")


@pytest.mark.parametrize("key, value", [("sizes", '["48x32", ""]'), ("samples", '["1", ""]'), ("levels", '[1, ""]')])
def test_a_suite_list_with_an_empty_string_is_refused_in_one_line(key, value, tmp_path):
    # Already refused (each item is parsed as a size, sampling or level); kept so.
    suite = tmp_path / "suite.toml"
    tiny = {"sizes": "[[48, 32]]", "samples": '["1"]', "levels": "[1.0]", key: value}
    suite.write_text("[suite]\n" + "".join(f"{k} = {v}\n" for k, v in tiny.items()) + "[suite.timing]\nbudget = 0.001"
                     '\n[[model]]\nsource = "builtin:sphere:8"\n')
    line = one_error_line(["suite", suite, "--out", tmp_path / "o"])
    assert line.startswith(f"shadebench: error: {suite}: [suite] {key}: ") and "''" in line, line


# 6. A first pass over the total budget -------------------------------------------------------------------------
def test_a_first_pass_that_may_spend_more_than_the_total_budget_is_a_warning_naming_both(tmp_path):
    # `--budget 5 --total-budget 0.1` used to spend 10-40x the run's total budget in its first pass without a word.
    argv = ["run", *TINY, "--out", tmp_path / "o"]  # 6 cases: 2 levels x 3 views
    code, err = cli([*argv, "--budget", "0.002", "--total-budget", "0.01"])
    assert code == 0, err
    (line,) = [x for x in err.splitlines() if "--total-budget" in x]
    assert line == ("shadebench: warning: --budget 0.002 s a case x 6 case(s): the first pass gives every case at "
                    "least 6 rounds and up to --budget seconds, so it alone may spend up to 0.012 s of timed frames, "
                    "more than --total-budget 0.01 s, and leaves nothing for racing; lower --budget or raise "
                    "--total-budget"), line
    code, err = cli([*argv, "--budget", "0.002", "--total-budget", "0.02", "--force"])  # within it: no word
    assert code == 0 and "--total-budget" not in err, err


# 7. Help text --------------------------------------------------------------------------------------------------
def test_no_help_text_has_a_doubled_percent_sign():
    # `shadebench batches --help` printed "95%%": a description is not %-formatted as option help is.
    import argparse

    from bench.cli import build_parser
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    helps = {"shadebench": parser.format_help(), **{name: p.format_help() for name, p in sub.choices.items()}}
    assert len(helps) > 9 and "%" in helps["batches"]  # every command, and one whose help has a percent sign
    assert [name for name, text in helps.items() if "%%" in text] == []
