"""The CLI's lod and fetch commands; its one-line errors with exit code 2, and a bug's traceback with exit 1."""
import json

import numpy as np
import pytest

from bench.cli import main


def test_lod_prints_the_ladder(capsys):
    assert main(["lod", "--model", "builtin:sphere", "--levels", "0.25,1,4"]) == 0
    out = capsys.readouterr().out
    assert "builtin:sphere: 16128 triangles" in out
    assert out.splitlines()[1].split() == ["level", "method", "requested", "triangles", "vertices", "off",
                                           "hausdorff_max", "hausdorff_mean", "seconds", "fallback"]
    lines = [line.split() for line in out.splitlines()[2:5]]
    assert [row[0] for row in lines] == ["25%", "original", "x4"]
    assert lines[0][1] == "meshoptimizer" and lines[0][-1] == "-"
    assert lines[2][2:4] == ["64512", "64512"]


def test_lod_shows_parts_that_fell_back_and_the_note(capsys, monkeypatch):
    from meshes import lod
    monkeypatch.setitem(lod._DECIMATE, "fast-simplification", lambda p, t, target: (p, t))  # stalls
    assert main(["lod", "--model", "builtin:sphere", "--levels", "0.25", "--method", "fast-simplification",
                 "--no-cache"]) == 0
    out = capsys.readouterr().out
    row = out.splitlines()[2].split()
    assert row[:2] == ["25%", "fast-simplification"] and row[-1] == "1>pymeshlab"
    assert "note 25%: 1 part(s) stalled with fast-simplification and fell back to pymeshlab" in out


def test_lod_without_fallback_labels_a_stalled_level_by_what_it_reached(capsys, monkeypatch):
    from meshes import lod
    monkeypatch.setitem(lod._DECIMATE, "meshoptimizer", lambda p, t, target: (p, t))
    assert main(["lod", "--model", "builtin:sphere", "--levels", "0.25", "--no-fallback", "--no-cache"]) == 0
    out = capsys.readouterr().out
    row = out.splitlines()[2].split()
    assert row[0] == "100%" and row[2:4] == ["4032", "16128"] and row[-1] == "-"
    assert "note 100%: asked for 25% (4032 triangles)" in out


@pytest.mark.parametrize("argv, message", [
    (["lod", "--model", "missing.zip"], "missing.zip: no such file or folder"),
    (["fetch", "no-such-model"], "unknown model 'no-such-model' to fetch"),
])
def test_bad_input_is_one_line_and_exit_2(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("shadebench: error: ") and message in err
    assert err.count("\n") == 1


def test_lod_builds_a_level_between_powers_of_4_and_says_how(capsys):
    # Issue 27 item 4: x2.7 is the x4 midpoint subdivision decimated to 2.7 times the original's triangles.
    assert main(["lod", "--model", "builtin:sphere:24", "--levels", "1,2.7,x4", "--no-cache"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "builtin:sphere: 2208 triangles, 1106 vertices, 1 parts (hausdorff as a fraction of the " \
                       "bounding-box diagonal)"
    row = lines[3].split()
    assert row[:7] == ["x2.7", "midpoint", "x4,", "then", "decimated", "to", "x2.7"]
    assert row[7:9] == ["5962", "5962"] and row[10] == "+0.0%"  # requested: round(2.7 x 2208); achieved
    assert lines[4].split()[:4] == ["x4", "midpoint", "8832", "8832"] and len(lines) == 5  # no note


def test_bad_part_file_through_the_cli(tmp_path, capsys):
    (tmp_path / "part1.json").write_text(json.dumps({"vertices": [0, 0, 0], "indices": [0, 0, 5]}))
    assert main(["lod", "--model", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "part1.json: field 'indices' holds index 5 but there are only 1 vertices" in err


@pytest.mark.slow
def test_nissan_ladder_from_2_to_400_percent(nissan_zip, capsys):
    # The default method (pymeshlab's ladder of nissan-gtr is the decimation benchmark's, which took 45 s of
    # CI's full run; this one took 58 s with it).
    assert main(["lod", "--model", str(nissan_zip), "--levels", "0.02,0.05,0.15,0.4,1,4"]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines()[2:8]]
    assert [r[0] for r in rows] == ["2%", "5%", "15%", "40%", "original", "x4"]
    for r in rows:
        requested, achieved = int(r[2]), int(r[3])
        assert abs(achieved - requested) <= 0.10 * requested, r


def _failing(error):
    def load(*args, **kwargs):
        raise error
    return load


@pytest.mark.parametrize("error, line", [
    (PermissionError(13, "Permission denied", "/data/car.zip"), "/data/car.zip: Permission denied"),
    (IsADirectoryError(21, "Is a directory", "/data/car.obj"), "/data/car.obj: Is a directory"),
    (NotADirectoryError(20, "Not a directory", "/data/file/x"), "/data/file/x: Not a directory"),
    (FileExistsError(17, "File exists", "/out/x"), "/out/x: File exists"),
    (FileNotFoundError(2, "No such file or directory", "/x"), "/x: No such file or directory"),
    (OSError(28, "No space left on device", "/cache/entry.npz"), "/cache/entry.npz: No space left on device"),
])
def test_os_errors_about_the_users_files_are_one_line_and_exit_2(monkeypatch, capsys, error, line):
    import meshes
    monkeypatch.setattr(meshes, "load", _failing(error))
    assert main(["lod", "--model", "any"]) == 2
    assert capsys.readouterr().err == f"shadebench: error: {line}\n"


def test_every_packages_error_is_a_user_error(monkeypatch, capsys):
    import meshes
    from bench.errors import BenchError
    from bench.results.schema import ResultsError
    from shading import ShadingError
    for kind in (meshes.MeshError, ShadingError, BenchError, ResultsError):
        monkeypatch.setattr(meshes, "load", _failing(kind("m.zip: field 'Kd' must be 3 numbers;\n  give Kd r g b")))
        assert main(["lod", "--model", "any"]) == 2, kind
        assert capsys.readouterr().err == "shadebench: error: m.zip: field 'Kd' must be 3 numbers; give Kd r g b\n"


@pytest.mark.parametrize("error", [ValueError("setting an array element with a sequence"), KeyError("faces"),
                                   OSError(9, "Bad file descriptor"), TypeError("unhashable type: 'list'")])
def test_anything_else_is_a_bug_with_its_traceback_and_exit_1(monkeypatch, capsys, error):
    import meshes
    monkeypatch.setattr(meshes, "load", _failing(error))
    assert main(["lod", "--model", "any"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("Traceback (most recent call last):") and type(error).__name__ in err
    assert err.rstrip().splitlines()[-1].startswith("shadebench: this is a bug in shadebench, not in your input; "
                                                   "please report it to the shadebench repository's issue tracker")
    assert "shadebench: error:" not in err


@pytest.mark.parametrize("argv, dest, value", [
    (["lod", "--targets", "0.25,1"], "levels", (0.25, 1.0)),
    (["run", "--lods", "5%,x4"], "levels", (0.05, 4.0)),
    (["run", "--frame", "all"], "framing", "all"),
    (["run", "--frames", "7"], "rounds", 7),
])
def test_old_spellings_still_work_for_a_release_and_name_the_new_one(argv, dest, value):
    """The options renamed for one word per concept (levels are --levels, accuracy targets --targets, the views'
    framing --framing, rounds --rounds): the old spelling sets the new option, with a warning naming it."""
    from bench.cli import build_parser
    old = argv[1]
    new = {"levels": "--levels", "framing": "--framing", "rounds": "--rounds"}[dest]
    with pytest.warns(FutureWarning, match=f"^{old} is now {new}; the old spelling goes in the next release$"):
        args = build_parser().parse_args(argv)
    assert getattr(args, dest) == value
    assert old not in build_parser().format_help() + str(build_parser()._subparsers)  # hidden from the help


def test_an_old_spelling_prints_one_warning_line(capsys):
    assert main(["lod", "--model", "builtin:sphere", "--targets", "0.25,1"]) == 0
    assert "shadebench: warning: --targets is now --levels; the old spelling goes in the next release\n" in \
        capsys.readouterr().err


# Issue 29 item 9: levels that come out the same are kept once, and no two share a label ---------------------------
def _fan(tmp_path, n: int = 13):
    """A one-part model of n triangles (a cone's fan): under 8 triangles at 2%, so every level below 1 keeps it whole
    (tolerances.MIN_PART_TRIANGLES, WHOLE_PART_FRACTION) and each is the original mesh."""
    angles = 2 * np.pi * np.arange(n) / n
    rim = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(n)])
    vertices = np.concatenate([[[0, 0, 0.5]], rim]).ravel().tolist()
    indices = [j for i in range(n) for j in (0, 1 + i, 1 + (i + 1) % n)]
    path = tmp_path / "fan.json"
    path.write_text(json.dumps({"alias": "fan", "vertices": vertices, "indices": indices, "Ks": [0.5] * 3, "Ns": 20}))
    return path


def test_a_run_whose_levels_come_out_the_same_keeps_them_once(tmp_path, capsys):
    # Before: 5% and 25% both held all 13 triangles and were both labelled "100%"; their rows shared one key and
    # the run died (IndexError in bench/timing/rounds.py with --quick; here a report refusing duplicate rows).
    from tests.typed import read_raw
    out = tmp_path / "out"
    assert main(["run", "--model", str(_fan(tmp_path)), "--levels", "0.05,0.25,1", "--sizes", "48x32", "--samples",
                 "1", "--rounds", "6", "--budget", "0.001", "--total-budget", "0.001", "--out", str(out),
                 "--quiet"]) == 0
    err = capsys.readouterr().err
    assert ("shadebench: warning: levels 5%, 25% and original of model 'fan' all hold all 13 triangles: kept once, "
            "as original\n") in err  # the original's own mesh, kept as the original (issue 36)
    doc = read_raw(out)
    assert [lv["lod"] for lv in doc["ladder"]] == ["original"]
    keys = [(r["lod"], r["mode"], r["sampling"], r["view"]) for r in doc["rows"]]
    assert len(keys) == len(set(keys)) == 1 * 2 * 3  # levels x modes x views


def test_lod_keeps_levels_that_come_out_the_same_once_with_their_own_label(tmp_path, capsys):
    assert main(["lod", "--model", str(_fan(tmp_path)), "--levels", "0.05,0.25", "--no-cache"]) == 0
    captured = capsys.readouterr()
    rows = [line.split() for line in captured.out.splitlines()[2:] if not line.startswith("note")]
    assert [r[:4] for r in rows] == [["100%", "meshoptimizer", "1", "13"]]  # 5% of 13 is 1 triangle asked for
    assert "also asked for as 25%, which came out the same" in captured.out
    assert ("shadebench: warning: levels 5% and 25% of model 'fan' both hold all 13 triangles: kept once, as 100%\n"
            in captured.err)
