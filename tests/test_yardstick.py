"""The yardstick (bench.yardstick): which pairs an answer decided, the loop's order and ratios on a fake clock,
the alone design's arithmetic, the verdicts; and the study end to end on a made-up run of the car at 64x36."""
import json
import math

import pytest

from bench import studies, yardstick
from bench.errors import BenchError
from bench.results.schema import SCHEMA_VERSION


def _entry(mode, lod, sampling="1", views=(0, 1), **more):
    return {"mode": mode, "lod": lod, "sampling": sampling, "width": 64, "height": 36,
            "cases": [["builtin:car", lod, sampling, 1, v, 64, 36] for v in views], **more}


def _answer():
    pick = _entry("fragment", "5%")
    return {"sizes": [{"width": 64, "height": 36, "targets": [
        {"target": 0.9, "configuration": pick, "comparisons": [
            _entry("vertex", "original", ratio=2.0, ratio_ci=[1.8, 2.2], decision="slower"),
            _entry("fragment", "original", ratio=1.02, ratio_ci=[0.9, 1.1], decision="tied")]},
        {"target": 0.95, "configuration": pick, "comparisons": [  # the same pair again: kept once
            _entry("vertex", "original", ratio=2.0, ratio_ci=[1.8, 2.2], decision="slower")]}],
        "per_sampling": [{"sampling": "1", "fragment": _entry("fragment", "original"),
                          "vertex": _entry("vertex", "original", views=(1,), ratio=0.9, ratio_ci=[0.85, 0.95],
                                           decision="faster")}],
        "regions": [{"region": "glass", "targets": [{"target": 0.9, "configuration": pick, "comparisons": [
            _entry("fragment", "5%", "ssaa4", ratio=3.0, ratio_ci=[2.5, 3.5], decision="slower")]}]}]}]}


FRACTIONS = {"5%": 0.05, "original": 1.0}


def test_the_decided_pairs_are_each_targets_pick_against_its_decided_comparisons_and_the_seed_question():
    pairs = yardstick.decided_pairs(_answer(), FRACTIONS)
    # the tied comparison is left out, the pair drawn twice kept once, the seed question B = per-vertex
    assert [(p.b.label, p.a.label, p.ratio, p.where) for p in pairs] == [
        ("vertex original 1", "fragment 5% 1", 2.0, "target 0.9"),
        ("vertex original 1", "fragment original 1", 0.9, "seed question 1")]
    assert pairs[0].a.fraction == 0.05 and (pairs[0].ci_low, pairs[0].ci_high) == (1.8, 2.2)
    assert pairs[0].views == (0, 1) and pairs[1].views == (1,)  # the views both sides were timed at
    with_regions = yardstick.decided_pairs(_answer(), FRACTIONS, regions=True)
    assert [p.where for p in with_regions][-1] == "glass target 0.9"


def test_a_level_the_rows_do_not_have_is_one_error_naming_the_fix():
    with pytest.raises(BenchError, match="level '5%'.*one run"):
        yardstick.decided_pairs(_answer(), {"original": 1.0})


def test_read_pairs_refuses_a_folder_without_a_run(tmp_path):
    with pytest.raises(BenchError, match="cannot read answer.json"):
        yardstick.read_pairs(tmp_path)


class Clock:
    """A fake clock: each frame adds its milliseconds; `calls` records the order of the frames."""

    def __init__(self):
        self.now, self.calls = 0.0, []

    def __call__(self):
        return self.now

    def frame(self, name, ms):
        def run():
            self.calls.append(name)
            self.now += ms / 1e3
        return run


def test_the_loop_alternates_the_order_every_pair_and_gives_b_over_a_per_pair():
    clock = Clock()
    ratios = yardstick.loop_ratios(clock.frame("a", 2.0), clock.frame("b", 3.0), 4, warmup=1, clock=clock)
    assert ratios == pytest.approx([1.5] * 4)  # 3 ms over 2 ms
    assert clock.calls == ["a", "b", "a", "b", "b", "a", "a", "b", "b", "a"]  # warm-up, then A B, B A, A B, B A


def test_the_alone_ratio_is_per_view_the_median_over_repetitions_then_the_geometric_mean():
    a = [{0: 1.0, 1: 2.0}, {0: 1.0, 1: 2.0}]
    b = [{0: 2.0, 1: 8.0}, {0: 2.0, 1: 8.0}]
    ratio, views = yardstick.alone_ratio(a, b, (0, 1))
    assert views == {0: 2.0, 1: 4.0} and ratio == pytest.approx(math.sqrt(8.0))  # geometric mean of 2 and 4


def test_verdicts_and_tally_count_agreement_and_the_intervals_that_hold_the_loop():
    pair = yardstick.decided_pairs(_answer(), FRACTIONS)[0]  # 2.0 [1.8, 2.2]
    near = yardstick.verdict(pair, 2.05, 2.5)   # 2.0 / 2.05 - 1 = -2.4%: within 5%; 2.5 is outside [1.8, 2.2]
    far = yardstick.verdict(pair, 2.3, math.nan)  # -13%; outside; no alone ratio
    assert near == {"run_over_loop": pytest.approx(2.0 / 2.05 - 1), "within": True, "holds_loop": True,
                    "holds_alone": False}
    assert far["within"] is False and far["holds_loop"] is False and far["holds_alone"] is None
    assert yardstick.tally([near, far]) == {"pairs": 2, "within": 1, "holds_loop": 1, "holds_alone": 0,
                                            "alone_pairs": 1}


def _made_up_run(folder):
    """A run's folder holding what the yardstick reads: the sphere's original per-vertex against its 4x SSAA
    per-fragment at 64x36, view 0, decided (no level to build: the original alone)."""
    answer = {"sizes": [{"width": 64, "height": 36, "per_sampling": [], "targets": [
        {"target": 0.9, "configuration": _entry("vertex", "original", views=(0,)), "comparisons": [
            _entry("fragment", "original", "ssaa4", views=(0,), ratio=3.0, ratio_ci=[2.0, 4.0],
                   decision="slower")]}]}]}
    results = {"schema_version": SCHEMA_VERSION, "model": "builtin:sphere", "source": "builtin:sphere",
               "scene": {"source": "defaults"}, "rows": [{"lod": "original", "fraction": 1.0}]}
    (folder / "answer.json").write_text(json.dumps(answer))
    (folder / "results.json").write_text(json.dumps(results))


def test_the_study_times_a_made_up_runs_pair_by_the_loop_and_writes_its_table(tmp_path, capsys):
    (tmp_path / "run").mkdir()
    _made_up_run(tmp_path / "run")
    out = tmp_path / "yardstick.json"  # beside the run: its folder is the run's own
    assert studies.main(["yardstick", str(tmp_path / "run"), "--pairs", "6", "--no-alone", "--out", str(out)]) == 0
    table = capsys.readouterr()
    assert "| fragment original ssaa4 / vertex original 1 (64x36) | target 0.9 | 3.000 [2.000, 4.000] |" in table.out
    assert "yardstick 1/1" in table.err  # progress on stderr
    written = json.loads(out.read_text())
    row = written["pairs"][0]
    assert row["loop"] > 1  # 4 shaded samples a pixel against 1: more work a frame
    assert list(row["loop_views"]) == ["0"] and written["tally"]["pairs"] == 1


def test_the_study_refuses_too_few_pairs_and_a_missing_run(tmp_path, capsys):
    with pytest.raises(SystemExit):
        studies.main(["yardstick", str(tmp_path), "--pairs", "3"])
    assert studies.main(["yardstick", str(tmp_path)]) == 2
    assert "cannot read answer.json" in capsys.readouterr().err


@pytest.mark.slow
def test_the_alone_design_runs_each_configuration_in_a_process_of_its_own(tmp_path):
    _made_up_run(tmp_path)
    result = yardstick.yardstick(tmp_path, pairs=6)
    row = result["pairs"][0]
    # A ratio of medians from separate processes, at 64x36 where a frame's fixed cost can outweigh 4x the shading:
    # CI read 0.60 on a loaded machine. What this checks is that each configuration ran in a process of its own.
    assert math.isfinite(row["alone"]) and row["alone"] > 0 and list(row["alone_views"]) == [0]
