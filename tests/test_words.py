"""The answer's words (reports.words) and its one time scale: every two frame times shown together have the ratio
shown beside them, every "N ms" difference is the two shown times' with its sign, every first sentence reads in
seconds (at most FIRST_SENTENCE characters), and no page formats a number outside the words module and the
figure code."""
from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings

from bench.analysis.answer import NOT_TIMED, Answer
from reports import words
from tests.quick import examples
from tests.test_intervals import case, frame_samples, rows_of
from tests.typed import typed

REPO = Path(__file__).resolve().parents[1]


def shown_pairs(answer: Answer):
    """(what, shown time of a, shown time of b, the ratio shown for b over a, the difference shown) for every two
    configurations an answer shows together: each target's pick and every comparison, tie and the other mode;
    each seed question's per-fragment and per-vertex configurations."""
    for size in answer.sizes:
        parts = [(size.targets, size.per_sampling)] + [(r.targets, r.per_sampling) for r in size.regions]
        for targets, seeds in parts:
            for t in targets:
                if not t.reached or t.configuration is None:
                    continue
                others = (*t.comparisons, *t.ties, *t.slower_by_probe, *([t.other_mode] if t.other_mode else []))
                for v in others:
                    yield f"{t.target} {v.label}", t.configuration.frame_ms, v.frame_ms, v.ratio, v.difference_ms
            for q in seeds:
                if q.matched:
                    v = q.vertex
                    yield f"seed {q.sampling}", q.fragment.frame_ms, v.frame_ms, v.ratio, v.difference_ms


def check_one_scale(answer: Answer, rel: float = 0.01) -> int:
    """Asserts the one time scale over `answer`; returns how many pairs it checked."""
    n = 0
    for what, a, b, ratio, diff in shown_pairs(answer):
        if not all(math.isfinite(x) for x in (a, b, ratio)):
            continue
        assert b / a == pytest.approx(ratio, rel=rel), what
        assert diff == pytest.approx(b - a, rel=rel, abs=1e-9), what
        n += 1
    return n


def made_up(a, b, c, d) -> Answer:
    """A said answer of two levels, two views each, whose cases' frames are the drawn samples."""
    doc = {"rows": rows_of("original", 0, case(a, b, c), (0.95, 0.96)) + rows_of("original", 1, case(b, a, d), (0.95, 0.96))
           + rows_of("25%", 0, case(c, d, a), (0.91, 0.97)) + rows_of("25%", 1, case(d, c, b), (0.91, 0.97)),
           "targets": [0.9, 0.95], "reference": {}, "references": [], "regions": {}}
    return words.answer_of(typed(doc))


@settings(max_examples=examples(150), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(frame_samples(min_size=12), frame_samples(min_size=12), frame_samples(min_size=12),
       frame_samples(min_size=12))
def test_two_shown_times_have_the_shown_ratio(a, b, c, d):
    found = made_up(a, b, c, d)
    check_one_scale(found, rel=1e-9)  # by construction: the pick's shown time times the ratio
    for text, details in words.answer_parts(found):
        assert len(text) <= words.FIRST_SENTENCE, text
        assert all(isinstance(d, str) and d for d in details)


def test_a_made_up_answer_checks_pairs_and_says_the_difference_with_its_sign():
    # Fragment frames 2x the vertex frames at the original, 25% cheaper: a decided ratio with a sign to say.
    base = [10.0 + 0.01 * i for i in range(30)]
    found = made_up(base, [2 * x for x in base], [0.5 * x for x in base], [x for x in base])
    assert check_one_scale(found) >= 2
    for q in found.sizes[0].per_sampling:
        if q.matched and q.decision not in ("tied", NOT_TIMED):
            sign = "+" if q.vertex.ratio > 1 else "-"
            assert f"{sign}" in q.sentence.split("[")[-1], q.sentence  # the difference carries the ratio's sign
            assert (q.vertex.difference_ms > 0) == (q.percent > 0)


def test_the_difference_in_ms_is_the_two_shown_times_and_keeps_its_sign():
    # Issue 36 item 7: "saves 40.2% of the frame time ..., about 9.05 ms" where per-vertex was 9.05 ms slower.
    assert words.difference(-9.05) == "-9.05 ms" and words.difference(123.4) == "+123.40 ms"
    assert words.difference(0.97) == "+0.97 ms" and words.difference(-0.1234) == "-0.123 ms" and words.difference(math.nan) == "n/a"


def test_numbers_in_words():
    # Each expected string is the formatting rule of its function, written out.
    assert words.fmt(0.91234) == "0.912" and words.fmt(None) == "n/a" and words.fmt(math.nan, 2) == "n/a"
    assert words.count(1234567) == "1,234,567"
    assert words.times(1.7123, (1.57, 1.888)) == "1.712x [1.570, 1.888]"
    assert words.times(2.0, (math.nan, math.nan)) == "2.000x [n/a, n/a]"
    assert words.short_of(0.9798, 0.98) == "0.9798" and words.short_of(0.912, 0.95) == "0.912"
    assert words.percent_g(0.05) == "5%" and words.percent(0.1234) == "12.3%"
    assert words.ms(113.544) == "113.54 ms" and words.ms(0.3421) == "0.342 ms" and words.ms(7.468) == "7.47 ms"


#: Where a number may be formatted for a reader: the words module and the figure code. The plan record's reasons
#: (bench.analysis.dependence: why a case is timed, where a chain breaks the level rule) are written into
#: results.json when the plan is made, as text of the record.
FORMATTERS = {"reports/words.py", "reports/plots.py", "bench/analysis/dependence.py"}
NUMBER_FORMAT = re.compile(r"\{[^{}]*:[+ ]?[,]?\.?[0-9]*[fge%]\}|\"%[+.0-9]*[fge]\"|\"\{:,\}\"|\|\s*round\b")


def test_no_page_formats_a_number_outside_the_words_module():
    found = []
    for path in [*REPO.glob("reports/**/*.py"), *REPO.glob("reports/templates/*.j2"), *REPO.glob("bench/analysis/*.py")]:
        rel = str(path.relative_to(REPO))
        if rel in FORMATTERS:
            continue
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if NUMBER_FORMAT.search(line):
                found.append(f"{rel}:{i}: {line.strip()[:90]}")
    assert not found, "numbers formatted outside reports/words.py: " + "; ".join(found)


def test_the_format_finder_finds_formats():
    assert NUMBER_FORMAT.search('f"{x:.2f} ms"') and NUMBER_FORMAT.search('{{ "%.4f"|format(a) }}')
    assert NUMBER_FORMAT.search('{{ "{:,}".format(n) }}') and NUMBER_FORMAT.search("{{ x|round|int }}")
    assert NUMBER_FORMAT.search('f"{v:+.1f}%"') and not NUMBER_FORMAT.search('f"{name} {lod}"')


def test_a_long_region_name_moves_the_other_mode_to_the_details():
    from dataclasses import replace
    base = [10.0 + 0.01 * i for i in range(30)]
    found = made_up(base, [2 * x for x in base], [0.5 * x for x in base], base)
    t = next(t for t in found.sizes[0].targets if t.reached)
    region = "front-left headlight glass and its chrome surround, both sides"
    long = replace(t, region=region)
    sentence = words.target_sentence(long)
    assert len(sentence) <= words.FIRST_SENTENCE and sentence.startswith(f"On the {region}")
    full = words.capital(f"on the {region}, ") + words.target_sentence(t)[0].lower() + words.target_sentence(t)[1:]
    assert len(full) > words.FIRST_SENTENCE  # the whole sentence would not have fitted
    assert any("cheapest per-" in d.lower() or "does not reach" in d for d in words.target_details(long))


def test_the_prediction_is_said_beside_the_measured_crossover():
    # Issue 35 item 4: "predicted 1.6x [1.2, 2.2]; measured ...", from results.json's prediction record.
    base = [10.0 + 0.01 * i for i in range(30)]
    a, b, c, d = base, [2 * x for x in base], [0.5 * x for x in base], base
    doc = {"rows": rows_of("original", 0, case(a, b, c), (0.95, 0.96)) + rows_of("original", 1, case(b, a, d), (0.95, 0.96))
           + rows_of("25%", 0, case(c, d, a), (0.91, 0.97)) + rows_of("25%", 1, case(d, c, b), (0.91, 0.97)),
           "targets": [0.9], "reference": {}, "references": [], "regions": {},
           "prediction": {"candidate": "integral", "seconds": 0.5, "crossovers": [
               {"width": 32, "height": 32, "sampling": "1", "level": "original", "crossover": [1.6, 1.2, 2.2]}]}}
    (q,) = words.answer_of(typed(doc)).sizes[0].per_sampling
    assert any(d.startswith("Predicted from the mesh before the sweep: 1.6x [1.2, 2.2]; measured ") for d in q.details)
    doc["prediction"]["crossovers"][0].update(crossover=None, words="beyond the ladder: no level up to x16")
    (q,) = words.answer_of(typed(doc)).sizes[0].per_sampling
    assert any(d.startswith("Predicted from the mesh before the sweep: beyond the ladder; measured") for d in q.details)


def test_the_seed_crossover_is_the_searchs_bracket_and_its_matching_level_the_one_said():
    # Issue 36 item 9: with --time-all the answer took the matching level cheapest by frame time (x5 here) as
    # the crossover's upper end, where the search found the bracket x3 to x4 and x4 matched. Per-fragment at the
    # original reaches 0.96; per-vertex 0.90 at the original, 0.94 at x3, 0.958 at x4, 0.97 at x5 (x5 drawn
    # faster than x4, as a busy machine may time it).
    base = [10.0 + 0.01 * i for i in range(30)]
    rows = []
    for lod, fraction, vertex_ssim, vertex_ms in (("original", 1.0, 0.90, 10.0), ("x3", 3.0, 0.94, 30.0),
                                                   ("x4", 4.0, 0.958, 40.0), ("x5", 5.0, 0.97, 20.0)):
        for view in (0, 1):
            t = case([vertex_ms + 0.01 * i for i in range(30)], [x * 1.5 for x in base], base)
            for r in rows_of(lod, view, t, (vertex_ssim, 0.96)):
                rows.append({**r, "fraction": fraction, "triangles": int(100 * fraction)})
    rows = [r for r in rows if r["mode"] == "vertex" or r["lod"] == "original"]
    search = {"width": 32, "height": 32, "sampling": "1", "mode": "vertex", "goal": 0.955, "what": "the seed question",
              "grid": ["original", "x16"], "tried": [["x3", 300, 0.94], ["x4", 400, 0.958]], "bracket": ["x3", "x4"],
              "triangles": [300, 400], "seconds": 1.0}
    doc = {"rows": rows, "targets": [0.9], "reference": {}, "references": [], "regions": {}, "searches": [search]}
    (q,) = words.answer_of(typed(doc)).sizes[0].per_sampling
    assert q.matched and q.vertex.lod == "x4"
    estimate, low, high = q.crossover
    assert (low, high) == (3.0, 4.0) and 3.0 < estimate < 4.0
    assert "needs " in q.sentence and "[3, 4] the triangles" in q.sentence
