"""Every sentence and every number a reader sees, made here once: the answer said (each target's and each seed
question's first sentence, at most FIRST_SENTENCE characters, and the details that follow it), and the numbers
of the pages' tables (the templates' filters). The analysis (bench.analysis) works the answer out unsaid; say()
gives it its words, and the pages read a said answer only (answer_of, or answer.json)."""
from __future__ import annotations

import math
from dataclasses import replace

from bench.analysis import findings
from bench.analysis.answer import BY_PROBE, NOT_TIMED, PROBE_SLOWER, Answer, Picked, SeedAnswer, TargetAnswer
from bench.results.vocabulary import parse_sampling_name, sampling_words

#: The longest first sentence of a target or a seed question, in characters (issue 33: an answer that reads in
#: seconds); what it leaves out follows in its details.
FIRST_SENTENCE = 220
MODE_WORDS = {"vertex": "per-vertex", "fragment": "per-fragment"}
CAUSE_WORDS = {"shading": "shading (per-vertex interpolates colours)",
               "geometry": "geometry (the level moves the surface)",
               "sampling": "sampling (too few samples a pixel for the highlights)"}
DECISION_WORDS = {"slower": "slower", "faster": "faster", "tied": "tied with it", NOT_TIMED: "not timed"}


# Numbers -----------------------------------------------------------------------------------------------------
def finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def fmt(value, digits: int = 3) -> str:
    """A table's number: `digits` decimals for a float, 'n/a' for None or NaN, anything else as text."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def g3(value) -> str:
    """Three significant digits, never an exponent: 0.342, 12.3, 476, 1,130, 12,900 ('n/a' where not finite)."""
    if not finite(value):
        return "n/a"
    if abs(value) < 1000:
        return f"{value:.3g}"
    return f"{round(value, 2 - int(math.floor(math.log10(abs(value))))):,.0f}"


def crossover_words(value) -> str:
    """A crossover (estimate, low, high) in times the triangles: '1.78x [1.68, 1.83]'."""
    estimate, low, high = value
    return f"{g3(estimate)}x [{g3(low)}, {g3(high)}]"


def count(value) -> str:
    """A count with thousands separators: 1,234,567."""
    return f"{int(value):,}" if finite(value) else "n/a"


def signed(value, digits: int = 1) -> str:
    """A signed number: +12.3, -0.4 ('n/a' where not finite)."""
    return f"{value:+.{digits}f}" if finite(value) else "n/a"


def percent(share, digits: int = 1) -> str:
    """A share (0.123) as a percentage: '12.3%'."""
    return f"{100 * share:.{digits}f}%" if finite(share) else "n/a"


def percent_g(share) -> str:
    """A share as a percentage with as many digits as it has: 0.05 -> '5%', 0.025 -> '2.5%'."""
    return f"{100 * share:g}%" if finite(share) else "n/a"


def short_of(value: float, target: float) -> str:
    """An accuracy that does not reach `target`, with the digits that show it: 3 decimals, more where 3 would
    round it up to the target (0.9798 against 0.98 is '0.9798', not '0.980')."""
    if not finite(value):
        return "n/a"
    digits = 3
    while digits < 6 and round(value, digits) >= target > value:
        digits += 1
    return f"{value:.{digits}f}"


def ms(value) -> str:
    """A frame time: '12.31 ms' (3 significant digits below 1 ms: '0.342 ms')."""
    if not finite(value):
        return "n/a"
    return f"{value:.3g} ms" if abs(value) < 1 else f"{value:.2f} ms"


def probe_ms(value, *, a_frame: bool = False) -> str:
    """A placed configuration's frame time, the one way it is said: 'about 476 ms by probe frames' (never with an
    interval: a probe of a few untimed frames)."""
    return f"about {g3(value)} ms{' a frame' if a_frame else ''} by probe frames"


def ms_interval(p: Picked) -> str:
    """A configuration's frame time as shown: '12.31 ms [12.20, 12.45]', or 'about 476 ms by probe frames'."""
    if p.placed:
        return probe_ms(p.frame_ms)
    lo, hi = p.frame_ms_ci
    digits = 2 if finite(p.frame_ms) and p.frame_ms >= 1 else 3
    return f"{ms(p.frame_ms)} [{fmt(lo, digits)}, {fmt(hi, digits)}]"


def ms_cell(p: Picked) -> str:
    """A configuration's frame time in a table cell: '12.31', or 'about 476 (probe)' where placed."""
    return f"about {g3(p.frame_ms)} (probe)" if p.placed else fmt(p.frame_ms, 2)


def ms_range(p: Picked) -> str:
    """A configuration's frame-time interval in a table cell: '12.20 - 12.45', or 'placed: by probe frames'."""
    if p.placed:
        return "placed: by probe frames"
    return f"{fmt(p.frame_ms_ci[0], 2)} - {fmt(p.frame_ms_ci[1], 2)}"


def times(ratio, ci=None) -> str:
    """A time ratio: '1.712x', with its interval where given: '1.712x [1.570, 1.888]'."""
    if not finite(ratio):
        return "n/a"
    if ci is None or not all(finite(x) for x in ci):
        return f"{ratio:.3f}x" + ("" if ci is None else " [n/a, n/a]")
    return f"{ratio:.3f}x [{ci[0]:.3f}, {ci[1]:.3f}]"


def difference(ms_value) -> str:
    """A difference of two shown frame times, with its sign: '+123.42 ms', '-9.05 ms'."""
    if not finite(ms_value):
        return "n/a"
    return f"{ms_value:+.3g} ms" if abs(ms_value) < 1 else f"{ms_value:+.2f} ms"


def seconds(value, digits: int = 0) -> str:
    return f"{value:.{digits}f} s" if finite(value) else "n/a"


# Names -------------------------------------------------------------------------------------------------------
def capital(text: str) -> str:
    return text[0].upper() + text[1:] if text else text


def sampling_short(name: str) -> str:
    """'1' -> '1 sample', 'msaa4' -> '4x MSAA', 'ssaa4' -> '2x2 SSAA' (the first sentence's short form)."""
    parsed = parse_sampling_name(name)
    return "1 sample" if parsed is not None and parsed[0] == "single" else sampling_words(name)


def where_words(region: str | None) -> str:
    """How a claim on a region starts ('on the headlights, '); '' for the whole picture."""
    if region is None:
        return ""
    return "on all parts, " if region == "all" else f"on the {region}, "


def config_words(p: Picked, long: bool = False) -> str:
    """'per-fragment at original, 1 sample'; long: 'per-fragment at level original with 1 sample a pixel'."""
    if long:
        return f"{MODE_WORDS[p.mode]} at level {p.lod} with {sampling_words(p.sampling)}"
    return f"{MODE_WORDS[p.mode]} at {p.lod}, {sampling_short(p.sampling)}"


def status_words(t: TargetAnswer) -> str:
    """A target's status: 'decided', 'tied within +-x%' (the widest bound of its ties), or why not decided."""
    if t.status == BY_PROBE or not t.ties:
        return t.status or "decided"
    return f"tied within ±{100 * t.bound:.1f}%" if finite(t.bound) else "tied (not measured)"


def other_mode_words(t: TargetAnswer) -> str:
    """The other mode's cheapest in a table cell: 'per-vertex at 25%, 1: 14.06 ms, 2.041x [...] the time
    (slower)', or why there is none."""
    o = t.other_mode
    if o is None:
        return t.other_mode_note or ""
    if o.decision == NOT_TIMED:
        return (f"{MODE_WORDS[o.mode]} at {o.lod}, {o.sampling}: {probe_ms(o.frame_ms)}, "
                f"{g3(o.ratio)}x the time (slower by probe frames, not timed)")
    return f"{MODE_WORDS[o.mode]} at {o.lod}, {o.sampling}: {ms(o.frame_ms)}, {times(o.ratio, o.ratio_ci)} the time " \
           f"({o.decision})"


# A target ----------------------------------------------------------------------------------------------------
def _head(t: TargetAnswer) -> str:
    return capital(f"{where_words(t.region)}highlight SSIM {t.target:g}: ")


def _other_short(t: TargetAnswer) -> str:
    o = t.other_mode
    if o is None:
        other = "vertex" if t.configuration.mode == "fragment" else "fragment"
        return f"{MODE_WORDS[other]} does not reach it"
    if o.decision == NOT_TIMED:
        return f"cheapest {config_words(o)}: about {g3(o.ratio)}x the time by probe frames"
    return f"cheapest {config_words(o)}: {times(o.ratio)} the time, {DECISION_WORDS[o.decision]}"


def target_sentence(t: TargetAnswer) -> str:
    """A target's first sentence: the pick, its accuracy and frame time, the other mode's cheapest with its
    ratio, and the decision."""
    if not t.reached:
        if t.best is None:
            return _head(t) + "there are no highlights to judge."
        cause = f", bounded by {t.bounded_by}" if t.bounded_by else ""
        return _head(t) + (f"reached by no configuration; the best, {config_words(t.best)}, reaches "
                           f"{short_of(t.best.accuracy, t.target)}{cause}.")
    c = t.configuration
    if t.status == BY_PROBE:
        return _head(t) + (f"cheapest by frame time {config_words(c)} ({c.accuracy:.3f}, "
                           f"{probe_ms(c.frame_ms)}); nothing decided.")
    decided = "decided" if not t.ties else f"{status_words(t)} with {len(t.ties)} other(s)"
    pick = _head(t) + f"{config_words(c)} ({c.accuracy:.3f}, {ms(c.frame_ms)}) is cheapest, {decided}"
    return _fit(f"{pick}; {_other_short(t)}.", f"{pick}; the other mode: see the details.")


def _fit(sentence: str, shorter: str) -> str:
    """`sentence`, or where it is longer than FIRST_SENTENCE (long region or level names), `shorter`: what it
    leaves out is in the details."""
    return sentence if len(sentence) <= FIRST_SENTENCE else shorter


def _far_words(t: TargetAnswer) -> str:
    far = sorted(t.slower_by_probe, key=lambda v: v.ratio)
    named = "; ".join(f"{config_words(v.config, long=True)}: {g3(v.ratio)}x" for v in far[:3]) + (
        f"; and {len(far) - 3} more" if len(far) > 3 else "")
    return (f"{len(far)} more that reach it were placed, not timed: slower by their probe frames, at least "
            f"{PROBE_SLOWER:g}x the pick's frame time ({named}).")


def target_details(t: TargetAnswer, term: float = math.nan) -> tuple:
    """What a target's first sentence leaves out: the pick's interval, the decisions and the rule of each
    placed configuration, the other mode at length (placed frame times worded here, once)."""
    if not t.reached:
        if t.best is None:
            return ()
        why = [f"The best is {config_words(t.best, long=True)}, {ms_interval(t.best)}."]
        if t.bounded_by:
            why.append(f"Bounded by {CAUSE_WORDS.get(t.bounded_by, 'an unknown cause')}"
                       + (f": that term alone is {term:.3f}." if finite(term) else "."))
        return tuple(why)
    c, versus, ties = t.configuration, t.comparisons, t.ties
    if t.status == BY_PROBE:
        return (f"The cheapest by frame time is {config_words(c, long=True)}, {ms_interval(c)}.",
                "Nothing decided: some configurations that reach it were placed by probe frames, not timed.")
    out = [f"The pick: {config_words(c, long=True)}, {ms_interval(c)} a frame, highlight SSIM {c.accuracy:.3f}."]
    timed = " timed" if t.by_level_rule or t.slower_by_probe else ""
    if ties:
        listed = "; ".join(f"{config_words(v.config, long=True)} {times(v.ratio, v.ratio_ci)}" for v in ties)
        out.append(f"{capital(status_words(t))} with {len(ties)} other(s), time ratio to the pick: {listed}.")
    slower = len(versus) - len(ties)
    if slower:
        out.append(f"The {slower} other configuration(s){timed} that reach it are slower at 95% (Holm).")
    elif not versus:
        out.append(f"No other{timed} configuration reaches it.")
    if t.by_level_rule:
        out.append(f"{len(t.by_level_rule)} more that reach it were placed, not timed: slower by the level rule (a "
                   "coarser level of their mode and sampling reaches it).")
    if t.slower_by_probe:
        out.append(_far_words(t))
    return (*out, _other_long(t))


def _other_long(t: TargetAnswer) -> str:
    o = t.other_mode
    if o is None:
        return capital(t.other_mode_note or "") + "."
    name = f"The cheapest {MODE_WORDS[o.mode]} is level {o.lod} with {sampling_words(o.sampling)}"
    if o.decision == NOT_TIMED:
        return (f"{name}, {probe_ms(o.frame_ms, a_frame=True)}, {g3(o.ratio)}x the time: slower by "
                "probe frames (placed, not timed).")
    return f"{name}, {ms_interval(o.config)}, {times(o.ratio, o.ratio_ci)} the time: {DECISION_WORDS[o.decision]}."


# The seed question -------------------------------------------------------------------------------------------
def _seed_head(q: SeedAnswer) -> str:
    return capital(f"{where_words(q.region)}with {sampling_short(q.sampling)}: ")


def _effect(q: SeedAnswer) -> str:
    v = q.vertex
    if v.decision == NOT_TIMED:
        return f"its cost not decided: about {signed(100 * (v.ratio - 1), 0)}% by probe frames (placed)"
    if v.decision == "tied":
        return (f"no difference in time measurable (±{100 * v.bound:.1f}%)" if finite(v.bound) else
                f"no difference in time measured ({v.note or 'no timing to compare'})")
    lo, hi = (100 * (x - 1) for x in v.ratio_ci)
    word = "costs {}% more a frame" if v.decision == "slower" else "saves {}% of the frame time"
    return (f"it {word.format(f'{abs(q.percent):.1f}')} [{signed(lo)}%, {signed(hi)}%], "
            f"{difference(v.difference_ms)} (decided)")


def seed_sentence(q: SeedAnswer) -> str:
    """The lab's question, answered in one sentence: what per-vertex needs to match per-fragment at the level,
    and what that costs a frame, said only as far as decided at 95%."""
    head = _seed_head(q)
    if q.fragment is None:
        return head + f"no per-fragment highlight accuracy to match at {q.level}."
    goal = f"per-fragment at {q.level} ({q.fragment.accuracy:.3f})"
    if not q.matched:
        b = q.best_vertex
        return head + f"per-vertex matches {goal} on no level of this sweep" + (
            f" (best {b.accuracy:.3f} at {b.lod})." if b is not None else ".")
    v = q.vertex
    if q.crossover is not None:
        needs = f"per-vertex needs {crossover_words(q.crossover)} the triangles to match {goal}"
    elif q.triangles_ratio > 1:
        needs = (f"per-vertex needs {g3(q.triangles_ratio)}x the triangles (level {v.lod}, {v.accuracy:.3f}) to "
                 f"match {goal}")
    elif v.lod == q.level:
        needs = f"per-vertex already matches {goal} at the same level ({v.accuracy:.3f})"
    else:
        needs = (f"per-vertex already matches {goal} with {g3(q.triangles_ratio)}x the triangles (level {v.lod}, "
                 f"{v.accuracy:.3f})")
    decided = {"slower": "costs more (decided)", "faster": "saves time (decided)"}.get(v.decision, "not decided")
    return _fit(head + f"{needs}; {_effect(q)}.", head + f"{needs}; it {decided}: see the details.")


def seed_details(q: SeedAnswer, prediction: str | None = None) -> tuple:
    """What the seed question's first sentence leaves out: both configurations at length, how the crossover
    was found, the recipes of its bracket's ends, and the prediction beside it."""
    if q.fragment is None:
        return ()
    out = [f"Per-fragment at level {q.level} with {sampling_words(q.sampling)}: highlight SSIM "
           f"{q.fragment.accuracy:.3f}, {ms_interval(q.fragment)}."]
    if not q.matched:
        return (*out, prediction) if prediction else tuple(out)
    v = q.vertex
    out.append(f"Per-vertex at level {v.lod}: highlight SSIM {v.accuracy:.3f}, {ms_interval(v.config)}, "
               f"{times(v.ratio, v.ratio_ci)} the time of per-fragment's: {_effect(q)}.")
    if q.crossover is not None:
        out.append(f"Searched between the grid's levels: level {v.lod} matches ({v.accuracy:.3f}) and is the one "
                   "timed.")
    if q.crossover_recipes:
        out.append(f"{capital(q.crossover_recipes)}: the bracket's ends are made two ways, and the accuracy moves "
                   "with the recipe as well as the triangles.")
    if prediction:
        out.append(prediction)
    return tuple(out)


def reference_sentence(check, dense, samples, notes) -> str:
    """How far the reference is from a denser one, against the smallest difference the answer draws on."""
    if check.worst is None:
        return "The reference was not checked against a denser one" + (f" ({notes[0]})." if notes else ".")
    ok = check.worst < check.smallest_difference
    return (f"With {dense} samples a pixel instead of {samples}, the reference's highlight SSIM moves by at most "
            f"{check.worst:.4f} (worst view): " + ("smaller than" if ok else "NOT smaller than")
            + f" the smallest difference the answer draws conclusions from ({check.smallest_difference:g})"
            + ("." if ok else "; read answers closer than that to a target as undecided."))


# The answer, said ---------------------------------------------------------------------------------------------
def _said_target(t: TargetAnswer, terms: dict) -> TargetAnswer:
    if t.reached and t.other_mode is None and t.status != BY_PROBE:
        other = "vertex" if t.configuration.mode == "fragment" else "fragment"
        t = replace(t, other_mode_note=f"{MODE_WORDS[other]} shading does not reach it in this sweep")
    if t.reached and t.status != BY_PROBE:
        t = replace(t, status=status_words(t))
    key = None if t.best is None else (t.best.mode, t.best.lod, t.best.sampling, t.best.width, t.best.height)
    term = terms.get(key, math.nan) if t.bounded_by else math.nan
    return replace(t, sentence=target_sentence(t), details=target_details(t, term))


def _said_seed(q: SeedAnswer, predictions: dict, size: tuple) -> SeedAnswer:
    said = predictions.get((*size, q.sampling)) if q.region is None else None
    return replace(q, sentence=seed_sentence(q), details=seed_details(q, said and prediction_words(said, q)))


def prediction_words(p, q: SeedAnswer) -> str:
    """The crossover bench.predict predicted from the mesh before the sweep (a results.json PredictedCrossover),
    beside the one measured: 'Predicted from the mesh before the sweep: 1.6x [1.2, 2.2]; measured 1.78x [1.68,
    1.83].'"""
    if p.crossover is not None:
        predicted = crossover_words(p.crossover)
    else:
        predicted = (p.words or "beyond the ladder").split(":")[0]
    if q.crossover is not None:
        measured = crossover_words(q.crossover)
    elif q.matched:
        measured = f"{g3(q.triangles_ratio)}x (a level of the grid)"
    else:
        measured = "none on this sweep's levels"
    return f"Predicted from the mesh before the sweep: {predicted}; measured {measured}."


def say(found: Answer, *, terms: dict | None = None, reference_notes=(), predictions: dict | None = None) -> Answer:
    """The answer with its words: every target's and seed question's first sentence and details, the statuses,
    the reference's sentence and the answer's list of first sentences. `terms`: (mode, lod, sampling, width,
    height) -> the bounding cause's term of an unreached target's best; `predictions`: (width, height, sampling)
    -> the crossover bench.predict predicted there (results.json's PredictedCrossover), said beside the seed
    question's measured one."""
    terms, predictions = terms or {}, predictions or {}
    sizes = []
    for s in found.sizes:
        regions = tuple(replace(r, targets=tuple(_said_target(t, terms) for t in r.targets),
                                per_sampling=tuple(_said_seed(q, predictions, s.size) for q in r.per_sampling))
                        for r in s.regions)
        sizes.append(replace(s, targets=tuple(_said_target(t, terms) for t in s.targets),
                             per_sampling=tuple(_said_seed(q, predictions, s.size) for q in s.per_sampling),
                             regions=regions))
    sentences, region_sentences = [], []
    for s in sizes:
        prefix = f"{s.width}x{s.height}: " if len(sizes) > 1 else ""
        sentences += [prefix + p.sentence for p in (*s.targets, *s.per_sampling)]
        region_sentences += [prefix + q.sentence for r in s.regions for q in r.per_sampling]
    if found.note is not None:
        sentences, region_sentences = [capital(found.note) + "."], None
    reference = found.reference or {}
    check = replace(found.reference_check, sentence=reference_sentence(
        found.reference_check, reference.get("checked_against"), reference.get("samples_per_pixel"),
        list(reference_notes)))
    return replace(found, sizes=tuple(sizes), sentences=tuple(sentences), reference_check=check,
                   region_sentences=None if region_sentences is None else tuple(region_sentences))


def answer_of(results, targets=None, *, looks: int | None = None) -> Answer:
    """The answer of `results` worked out (bench.analysis.findings.answer) and said."""
    configs = findings.configurations(results)
    found = findings.answer(results, targets, looks=looks, configs=configs)
    terms = {(c.mode, c.lod, c.sampling, c.width, c.height): c.term(c.bounded_by) for c in configs if c.bounded_by}
    notes = [r.check_note for r in results.references if r.check_note]
    predicted = results.prediction.crossovers if results.prediction is not None else ()
    predictions = {(p.width, p.height, p.sampling): p for p in predicted}
    return say(found, terms=terms, reference_notes=notes, predictions=predictions)


def decimation_words(configs) -> str:
    """How the shading term (per-vertex against per-fragment) moves across levels, at the first sampling
    (configurations of bench.analysis.findings)."""
    if not configs:
        return ""
    first = configs[0].sampling
    v = sorted((c for c in configs if c.mode == "vertex" and c.sampling == first), key=lambda c: c.triangles)
    parts = [f"{c.lod} {fmt(c.ssim_highlight_shading)}" for c in v]
    return (f"Highlight SSIM of per-vertex against per-fragment (the shading term) with {sampling_words(first)}, "
            "coarse to fine: " + ", ".join(parts) + ". Above the original (midpoint subdivision) the geometry stays the "
            "same and only the sampling of the lighting grows, so per-vertex converges to per-fragment.")


def answer_parts(found: Answer) -> list[tuple[str, tuple]]:
    """(first sentence, details) of every target and seed question, in the answer's order, each sentence
    prefixed with its size where the answer has several: summary.md's nested list, the report's lines."""
    if found.note is not None:
        return [(s, ()) for s in found.sentences]
    out = []
    for s in found.sizes:
        prefix = f"{s.width}x{s.height}: " if len(found.sizes) > 1 else ""
        out += [(prefix + p.sentence, tuple(p.details)) for p in (*s.targets, *s.per_sampling)]
    return out


# The history of runs -----------------------------------------------------------------------------------------
def history_method(d, series: int, ssim_tolerance: float) -> str:
    """How the history's steps are decided (bench.analysis.steps.Decision `d` over `series` time series)."""
    if not d.places:
        return "One run: nothing to compare yet (a step rests on two runs on each side)."
    return (f"A step in time is decided at a family-wise {100 * (1 - d.alpha):.0f}% over every place a step could be "
            f"({d.places}: {series} series, each of its runs less one): each place is tested at "
            f"{100 * d.alpha:g}%/{d.places} (Bonferroni, |z| > {d.z:.2f}), with each run's median over its rounds "
            f"(bootstrap standard error) and a run's own shift of {100 * d.tau:.1f}% (standard deviation, from the "
            f"history's runs); a step rests on two runs or more on each side and no run contradicts it. A step in "
            f"accuracy is a change of the highlight SSIM by more than {ssim_tolerance:g} (the gate's tolerance).")


def history_value(value: float, low: float, high: float, time: bool) -> str:
    """A run's value in the history's table: a time with its interval, or an accuracy alone."""
    if not time:
        return fmt(value, 4) if finite(value) else "n/a"
    if not finite(value):
        return "n/a"
    return f"{value:.3f} [{low:.3f}, {high:.3f}]" if finite(low) and finite(high) else f"{value:.3f}"
