"""What the answer depends on, known before any timing: from every configuration's accuracy (one frame per mode
and view needs no clock) and a probe of its frame time (a few untimed frames), which configurations an answer's
claims compare, so that the sweep times those in rounds and only places the others (docs/METHOD.md, What the
answer depends on).

The answer (bench.analysis.findings) picks, per target, the cheapest configuration that reaches it. Along one mode and
sampling, frame time grows with the triangles (the level rule), so only the cheapest level of each mode and
sampling that reaches a target can be the pick or tie with it, and of those only the ones whose probe is within
FAR_MARGIN times the cheapest's are timed (the others are said slower by their probe frames); the seed question
compares per-fragment at the original with the cheapest per-vertex level that matches it. The level rule is an
assumption: checked on every chain of levels with the probes (and again on what was timed, in the report), and
where a chain breaks it, every level of it is timed. A configuration whose probe lies within PROBE_MARGIN of a pick's could tie with it
and is timed too. Everything else is placed: its probe is its frame time, drawn as a probe in the figure, and no
claim is decided on it.

The regions ask the same questions on their highlights, and are answered from what the whole picture's answer
timed: a region's comparison with a configuration it alone needs is said by accuracy and probe frames, not
decided (timing the regions' own claims would time several times the configurations: docs/MEASUREMENTS.md,
Regions answered from the whole picture's timing).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .findings import MATCH_TOLERANCE, WHOLE, Configuration, Measure, match_level, configurations
from bench.results.document import Results

__all__ = ["PROBE_MARGIN", "FAR_MARGIN", "LEVEL_RULE_SLACK", "Chain", "Dependence", "depends_on", "chains"]

#: The most frames a probe draws after a mesh's first draw in a mode, and the frame time from which that draw is
#: its own probe (bench.sweep.cases.probe, where they are measured; reports show them).
PROBE_FRAMES = 3
PROBE_ALONE = 0.5
#: A configuration whose probe frame is within this fraction of the cheapest candidate's could tie with it (a
#: probe's noise on this kind of machine is a few percent; the decisions' precision 2%): it is timed too.
PROBE_MARGIN = 0.25
#: A target's candidate whose probe is at least this many times the cheapest candidate's is not timed: the answer
#: says it is slower by its probe frames (bench.analysis.answer.PROBE_SLOWER, 2x its pick's timed frame, leaves the 1.5x
#: between them for the drift between the accuracy pass and the timing; docs/MEASUREMENTS.md, FAR_MARGIN).
FAR_MARGIN = 3.0
#: A finer level of one mode and sampling whose probe is this much faster than a coarser one's breaks the level
#: rule (a probe of one or two frames is off by its first draw's costs and the machine's noise:
#: docs/MEASUREMENTS.md, LEVEL_RULE_SLACK).
LEVEL_RULE_SLACK = 0.3


def key_of(c: Configuration) -> tuple:
    """A configuration's identity: (mode, level, sampling, width, height)."""
    return (c.mode, c.lod, c.sampling, int(c.width), int(c.height))


@dataclass(frozen=True)
class Chain:
    """One mode and sampling at one size, its levels coarse to fine with their frame times (probes or timed), and
    whether the level rule held on it: `broken` names the first pair of levels where a finer one was faster."""

    mode: str
    sampling: str
    width: int
    height: int
    levels: tuple            # ((lod, triangles, frame_ms), ...) coarse to fine
    broken: str = ""

    @property
    def held(self) -> bool:
        return not self.broken


@dataclass(frozen=True)
class Dependence:
    """The configurations to time in rounds (`timed`, keys as key_of) and why each (`why`: key -> reasons), and
    the chains of levels with the level rule's check."""

    timed: frozenset
    why: tuple
    chains: tuple

    def reasons(self, key: tuple) -> list[str]:
        return [r for k, r in self.why if k == key]

    def modes(self, case_key: tuple) -> tuple:
        """The modes of one case (level, sampling, width, height) to time, vertex first."""
        lod, sampling, width, height = case_key
        return tuple(m for m in ("vertex", "fragment") if (m, lod, sampling, width, height) in self.timed)


def chains(configs: list[Configuration], slack: float = LEVEL_RULE_SLACK) -> list[Chain]:
    """Every chain (size, mode, sampling) of `configs`, coarse to fine, with the level rule checked on their
    frame times (NaN times are skipped)."""
    groups: dict = {}
    for c in configs:
        groups.setdefault((c.width, c.height, c.mode, c.sampling), []).append(c)
    out = []
    for (w, h, mode, sampling), at in groups.items():
        at = sorted(at, key=lambda c: c.triangles)
        levels = tuple((c.lod, c.triangles, c.frame_ms) for c in at)
        timed = [(lod, ms) for lod, _, ms in levels if math.isfinite(ms)]
        broken = next((f"{b} ({b_ms:.3g} ms) is faster than the coarser {a} ({a_ms:.3g} ms)"
                       for (a, a_ms), (b, b_ms) in zip(timed, timed[1:]) if b_ms < a_ms * (1 - slack)), "")
        out.append(Chain(mode, sampling, int(w), int(h), levels, broken))
    return out


def _reaching(configs: list[Configuration], target: float, measure: Measure, broken: set) -> list[Configuration]:
    """Per chain, the cheapest level whose accuracy reaches the target; on a chain that breaks the level rule,
    every level that reaches it."""
    by_chain: dict = {}
    for c in sorted(configs, key=lambda c: c.triangles):
        if not measure(c) >= target:
            continue
        chain = (c.mode, c.sampling)
        if chain in broken or chain not in by_chain:
            by_chain.setdefault(chain, []).append(c)
    return [c for found in by_chain.values() for c in found]


def _targets(at: list[Configuration], targets, measure: Measure, broken: set, add) -> None:
    for target in targets:
        candidates = _reaching(at, target, measure, broken)
        if not candidates:
            continue  # not reached: the best is an accuracy, no timing claim
        where = f" on the {measure.region}" if measure.region else ""
        cheapest = min((c.frame_ms for c in candidates if math.isfinite(c.frame_ms)), default=math.nan)
        for c in candidates:
            if not c.frame_ms >= FAR_MARGIN * cheapest:  # NaN probes are timed
                add(c, f"the cheapest of its mode and sampling that reaches {target:g}{where}")
        for c in at:
            if measure(c) >= target and c.frame_ms <= cheapest * (1 + PROBE_MARGIN) and c not in candidates:
                add(c, f"could tie with the pick of {target:g}{where} (its probe within {100 * PROBE_MARGIN:.0f}%)")


def _seed(at: list[Configuration], measure: Measure, add) -> None:
    """The seed question at each sampling: per-fragment at the level nearest the original, and the cheapest
    per-vertex level that matches it."""
    for sampling in dict.fromkeys(c.sampling for c in at):
        mine = [c for c in at if c.sampling == sampling]
        level = match_level(mine)
        fragment = next((c for c in mine if c.mode == "fragment" and c.lod == level), None)
        if fragment is None or not math.isfinite(measure(fragment)):
            continue
        goal = measure(fragment) - MATCH_TOLERANCE
        match = sorted((c for c in mine if c.mode == "vertex" and measure(c) >= goal), key=lambda c: c.triangles)
        if match:
            where = f" on the {measure.region}" if measure.region else ""
            add(fragment, f"the seed question{where}: per-fragment at {level}")
            add(match[0], f"the seed question{where}: the cheapest per-vertex level that matches it")


def depends_on(results: Results, targets=None) -> Dependence:
    """What the answer of `results` (every configuration's accuracy, probe frame times) depends on: see the module
    docstring."""
    configs = configurations(results)
    targets = tuple(targets or results.targets)
    found: dict = {}

    def add(c: Configuration, why: str) -> None:
        reasons = found.setdefault(key_of(c), [])
        if why not in reasons:
            reasons.append(why)
    all_chains = chains(configs)
    for size in dict.fromkeys((c.width, c.height) for c in configs):
        at = [c for c in configs if (c.width, c.height) == size]
        broken = {(ch.mode, ch.sampling) for ch in all_chains if (ch.width, ch.height) == size and not ch.held}
        _targets(at, targets, WHOLE, broken, add)
        _seed(at, WHOLE, add)
        for c in at:
            if (c.mode, c.sampling) in broken:
                add(c, "its mode and sampling break the level rule: the whole chain is timed")
    return Dependence(frozenset(found), tuple((k, why) for k, reasons in found.items() for why in reasons),
                      tuple(all_chains))
