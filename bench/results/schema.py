"""The results format: schema version, the case key, the columns of a case row, the kind of every field that
report and gate read, and the names of render files.

bench/ writes results files, bench.analysis and reports/ read them; all import these definitions from here, so the
format has one definition.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from . import vocabulary
from .files import ShadebenchError

#: Schema history (results.json "schema_version"; docs/DESIGN.md "The results format" tells it at more length):
#: 1: the first sweep: interleaved timing, SSIM, highlight SSIM, PSNR, FLIP, the cost model and the ablation.
#: 2: the calibration draw timed in each round: frame_per_calibration from per-round ratios, with its interval.
#: 3: sampling as an axis, the error split by cause, answer.json.
#: 4: the timing columns (rounds, batch, lead_in, timing_stop, precision, precision_target).
#: 5: racing and decisions: rows keep calibration_samples_ms and gpu_ns beside their other raw lists, and have
#:    rounds_raced (rounds added after the first pass), calibration_lead_in and timing_note (a step in the
#:    machine's speed inside the case); the document has "decisions" (what the answer decided and where the
#:    timed seconds went).
#: 6: accuracy first: a row the answer does not depend on is placed (timing_stop "placed": its frame time a
#:    probe of untimed frames, no rounds, its ratios null), a case may be timed in one mode; the document has
#:    "plan" (what was timed and why, the level rule's check), "searches" (the crossover searches), and
#:    wall_seconds accuracy_frames, flip and search. Schemas 4 and 5 are read by upgrading them (UPGRADES); older
#:    ones (1-3: rows without the timing columns, so nothing can be decided from them) are refused in one line.
SCHEMA_VERSION = 6
#: What makes a case row unique. `sampling` names the samples ('1', 'msaa4', 'ssaa4'); `samples` is its count.
KEY = ("model", "lod", "mode", "sampling", "samples", "view", "width", "height")
#: A case is the key without the mode: its two rows (vertex, fragment) are timed together.
CASE = tuple(k for k in KEY if k != "mode")
#: The three causes an error against the reference is split into; each has a column ssim_highlight_<cause>.
CAUSES = ("shading", "geometry", "sampling")
#: Columns of results.csv, in order; results.json rows carry these and the raw samples.
COLUMNS = ("model", "lod", "fraction", "method", "triangles", "vertices", "mode", "sampling", "samples",
           "shaded_samples", "view", "view_name", "width", "height", "effects", "frames", "rounds", "batch",
           "lead_in", "timing_stop", "precision", "precision_target", "rounds_raced", "timing_note", "frame_ms",
           "frame_ms_p10", "frame_ms_p90", "frame_ms_iqr", "frame_ms_ci_low", "frame_ms_ci_high", "gpu_ms",
           "gpu_note", "submit_ms", "cost_ratio", "cost_ratio_ci_low", "cost_ratio_ci_high", "frame_per_calibration",
           "frame_per_calibration_ci_low", "frame_per_calibration_ci_high", "calibration_ms", "ssim_pair", "ssim_ref",
           "ssim_highlight_ref", "ssim_highlight_shading", "ssim_highlight_geometry", "ssim_highlight_sampling",
           "bounded_by", "psnr_ref", "flip_ref", "highlight_pixels", "highlight_threshold", "highlight_note",
           "geometric_error", "geometric_error_mean")

#: Columns of regions.csv: one row per case row and region (results.json keeps them in each row's "regions").
REGION_METRICS = ("ssim_highlight_ref", "ssim_highlight_shading", "pixels", "highlight_pixels", "note")
REGION_COLUMNS = (*KEY, "region", *REGION_METRICS)


def region_rows(rows) -> list[dict]:
    """The tidy table of region metrics: one dict per (case row, region), REGION_COLUMNS."""
    return [{**{k: r[k] for k in KEY}, "region": name, **{m: v.get(m) for m in REGION_METRICS}}
            for r in rows for name, v in (r.get("regions") or {}).items()]


def region_column(metric: str, region: str) -> str:
    """The column a region's metric takes in a flat table: 'ssim_highlight_ref[headlights]'."""
    return f"{metric}[{region}]"


def clean(value):
    """JSON has no NaN or inf: write them as null (the CSV keeps them as empty cells)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean(v) for v in value]
    if hasattr(value, "tolist"):  # numpy scalars and arrays
        return clean(value.tolist())
    return value


def row_key(row: dict) -> tuple:
    return tuple(row[k] for k in KEY)


def case_key(row: dict) -> tuple:
    return tuple(row[k] for k in CASE)


# File names --------------------------------------------------------------------------------------------------
#: A region name that is its own file name: lowercase letters, digits, '_' and '-', at most this long.
PLAIN_REGION = re.compile(r"[a-z0-9_-]{1,40}")


def region_file_name(region: str) -> str:
    """A region's name as it goes into file names, one to one: the name itself where it is plain (PLAIN_REGION),
    else its slug (each other character '_', cut to 40) with '.' and the first 8 hex digits of the blake2b hash
    of the exact name ('a b' -> 'a_b.2c1ea0f4', while 'a_b' stays 'a_b'). A plain name has no '.', so no other
    name can take its file, on a case-insensitive file system too."""
    if PLAIN_REGION.fullmatch(region):
        return region
    digest = hashlib.blake2b(region.encode("utf-8", "surrogatepass"), digest_size=4).hexdigest()
    return f"{re.sub(r'[^A-Za-z0-9_-]', '_', region)[:40]}.{digest}"


def render_name(kind: str, *, view: int, size: tuple[int, int], lod: str | None = None, sampling: str | None = None,
                region: str | None = None) -> str:
    """The file name under DIR/renders/ of one picture of `view` at `size` (width, height).

    kind : 'vertex', 'fragment', 'diff' (|vertex - fragment|, needs lod and sampling), 'reference',
    'highlights' (one per view and size) or 'region' (the pixels a region covers in the reference, needs region;
    its name goes in as region_file_name, so two regions never share a file).
    """
    width, height = size
    stem = f"v{view}_{width}x{height}.png"
    if kind in ("reference", "highlights"):
        return f"{kind}_{stem}"
    if kind == "region":
        if not region:
            raise ValueError("render 'region' needs the region's name")
        return f"region-{region_file_name(region)}_{stem}"
    if lod is None or sampling is None:
        raise ValueError(f"render {kind!r} needs its level and sampling")
    if not LEVEL.test(lod):
        raise ValueError(f"render {kind!r}: level {lod!r} cannot be part of a file name")
    return f"{lod}_{sampling}_{kind}_{stem}"


class ResultsError(ShadebenchError):
    """A results (or baseline) file that is missing or malformed; the message names the file and the fix."""


# Field kinds -------------------------------------------------------------------------------------------------
#: A number in a results file is a measurement: finite and at most this large (larger is damage, and would
#: overflow the statistics and plots made from it).
LARGEST = 1e15
#: The smallest time or ratio taken as a measurement (1e-12 ms is a femtosecond); 0 and less are refused.
SMALLEST = 1e-12
#: Counts are integers up to 2^53, which float64 (pandas, numpy) holds exactly.
MOST = 2 ** 53
#: The widest picture side a row may name (the renderer's own limit is far below).
WIDEST = 65536


def _anything(value) -> bool:
    return True


@dataclass(frozen=True)
class Kind:
    """What one field of a results file holds. expected: its words in an error ('a number > 0'); test: whether
    a value other than null holds it; null: whether null (NaN or inf, as results JSON writes them) is allowed.
    A list: `items`, the kind of every item, or `positions`, the kind of each (exactly that many). An object:
    `fields`, the kinds of the fields it has (`required`: those it must have; others are let through), or
    `each`, the kind of every value, `keys` the kind of every name."""

    expected: str
    test: Callable = _anything
    null: bool = False
    items: "Kind | None" = None
    positions: tuple = ()
    fields: "dict | None" = None
    required: tuple = ()
    each: "Kind | None" = None
    keys: "Kind | None" = None


_NUMBER_TYPES = (int, float)  # as json.loads makes them; bool is not a number here


def _is_number(value) -> bool:
    return type(value) in _NUMBER_TYPES and -LARGEST <= value <= LARGEST  # NaN and inf fail the comparison


def number(low: float = -LARGEST, high: float = LARGEST, words: str = "a finite number", *,
           null: bool = False) -> Kind:
    """A number from low to high (within +-LARGEST, so finite: NaN fails every comparison)."""
    low, high = max(low, -LARGEST), min(high, LARGEST)
    return Kind(words + (" or null" if null else ""), lambda v: type(v) in _NUMBER_TYPES and low <= v <= high,
                null)


def count(low: int = 0, high: int = MOST, *, null: bool = False) -> Kind:
    words = f"an integer from {low} to {high}" if high != MOST else f"an integer >= {low}"
    return Kind(words + (" or null" if null else ""),
                lambda v: isinstance(v, int) and not isinstance(v, bool) and low <= v <= high, null)


def text(*, null: bool = False) -> Kind:
    return Kind("a string" + (" or null" if null else ""), lambda v: isinstance(v, str), null)


def one_of(values, *, null: bool = False) -> Kind:
    values = tuple(values)
    return Kind("one of " + ", ".join(json.dumps(v) for v in values) + (" or null" if null else ""),
                lambda v: isinstance(v, str) and v in values, null)


def list_of(item: Kind, *, null: bool = False, test: Callable = _anything, words: str | None = None) -> Kind:
    return Kind((words or f"a list, each item {item.expected}") + (" or null" if null else ""),
                lambda v: isinstance(v, list) and test(v), null, items=item)


def obj(fields: dict | None = None, required=(), *, null: bool = False, test: Callable = _anything,
        words: str = "an object") -> Kind:
    return Kind(words + (" or null" if null else ""), lambda v: isinstance(v, dict) and test(v), null,
                fields=fields or {}, required=tuple(required))


def mapping(each: Kind, keys: Kind | None = None, *, null: bool = False) -> Kind:
    return Kind("an object" + (" or null" if null else ""), lambda v: isinstance(v, dict), null, each=each,
                keys=keys)


def _sampling(name) -> bool:
    """A sampling's name as shading.sampling gives it (bench.results.vocabulary's grammar)."""
    return vocabulary.parse_sampling_name(name) is not None


def _file_part(name) -> bool:
    """A string that can be one part of a path, and no more: not empty, '.' or '..', no '/', '\\' or NUL."""
    return isinstance(name, str) and name not in ("", ".", "..") and not re.search(r"[/\\\x00]", name)


def is_target(value) -> bool:
    """The one rule of an accuracy target (--targets, a suite's targets, a document's): a highlight SSIM above 0
    and at most 1."""
    return type(value) in _NUMBER_TYPES and 0 < value <= 1  # bool is not a number here (its type is bool)


TARGET = Kind("a highlight SSIM in (0, 1]", is_target)
ANY = Kind("anything", null=True)
TEXT = text()
FLAG = Kind("true or false", lambda v: isinstance(v, bool))
POSITIVE = number(SMALLEST, LARGEST, "a number > 0 (1e-12 to 1e15)")
NON_NEGATIVE = number(0, LARGEST, "a number >= 0 (at most 1e15)")
SSIM = number(-1, 1, "a number from -1 to 1")
SSIM_OR_NAN = number(-1, 1, "a number from -1 to 1", null=True)
MODE = one_of(("vertex", "fragment"))
#: A level's label ('original', '25%', '400%') goes into file names (render_name), so it holds no path.
LEVEL = Kind("a level's label (a string without / or \\)", _file_part)
#: A folder inside another (a suite's model folder): one part of a path.
FOLDER = Kind("a folder name (a string without / or \\, not . or ..)", _file_part)
SAMPLING = Kind("a sampling name: 1, msaaN (N >= 2) or ssaaK (K a square >= 4)", _sampling)
REGION_NAME = Kind("a region's name (a non-empty string)", lambda v: isinstance(v, str) and v != "")
#: One region's metrics in a row (regions.NAME); NaN (null) where the region is not visible or has no highlight.
REGION = obj({"ssim_highlight_ref": SSIM_OR_NAN, "ssim_highlight_shading": SSIM_OR_NAN, "pixels": count(),
              "highlight_pixels": count(), "note": text(null=True)})
#: The most values one raw list of a row may hold: meshes.limits.MAX_ROW_SAMPLES, written again (bench.results
#: imports no other package; tests/test_architecture.py checks the two agree). The sweep writes no more.
MAX_ROW_SAMPLES = 100_000


def _bounded(values) -> bool:
    return len(values) <= MAX_ROW_SAMPLES


_SAMPLES_WORDS = f"a list of at most {MAX_ROW_SAMPLES:,} values (as many as a run writes)"
_RATIOS = list_of(POSITIVE, test=_bounded, words=f"{_SAMPLES_WORDS}, each a number > 0 (1e-12 to 1e15)")
#: Every field of a case row that report or gate reads, and its kind. Columns documented to hold NaN (no GPU
#: time, no highlight, identical pictures' PSNR, a fit or statistic without data) allow null. Fields not named
#: here (a suite's worker and host tags, fields of a later version) are let through.
ROW_FIELDS = {
    "model": TEXT, "lod": LEVEL, "fraction": POSITIVE, "method": TEXT, "triangles": count(1), "vertices": count(),
    "geometric_error": number(0, LARGEST, "a number >= 0", null=True),
    "geometric_error_mean": number(0, LARGEST, "a number >= 0", null=True),
    "mode": MODE, "sampling": SAMPLING, "samples": count(1), "shaded_samples": count(1), "view": count(),
    "view_name": TEXT, "width": count(1, WIDEST), "height": count(1, WIDEST), "effects": TEXT,
    "frames": count(), "rounds": count(), "batch": count(1), "lead_in": FLAG, "calibration_lead_in": FLAG,
    "timing_stop": one_of(("precision", "budget", "max_rounds", "placed", "")),
    "precision": number(0, LARGEST, "a number >= 0", null=True),
    "precision_target": number(SMALLEST, LARGEST, "a number > 0", null=True), "rounds_raced": count(),
    "timing_note": TEXT, "frame_ms": POSITIVE, "frame_ms_p10": POSITIVE, "frame_ms_p90": POSITIVE,
    "frame_ms_iqr": NON_NEGATIVE, "frame_ms_ci_low": POSITIVE, "frame_ms_ci_high": POSITIVE,
    "gpu_ms": number(SMALLEST, LARGEST, "a number > 0", null=True), "gpu_note": TEXT, "submit_ms": NON_NEGATIVE,
    # null where not timed in rounds: a placed row (no rounds), or a case timed in its other mode only
    **{f"{ratio}{end}": number(SMALLEST, LARGEST, "a number > 0 (1e-12 to 1e15)", null=True)
       for ratio in ("cost_ratio", "frame_per_calibration") for end in ("", "_ci_low", "_ci_high")},
    "calibration_ms": number(SMALLEST, LARGEST, "a number > 0", null=True),
    "ssim_pair": SSIM, "ssim_ref": SSIM, "ssim_highlight_ref": SSIM_OR_NAN,
    **{f"ssim_highlight_{c}": SSIM_OR_NAN for c in CAUSES}, "bounded_by": one_of(("", *CAUSES)),
    "psnr_ref": number(null=True), "flip_ref": number(0, 1, "a number from 0 to 1", null=True),
    "highlight_pixels": count(), "highlight_threshold": number(0, LARGEST, "a number >= 0", null=True),
    "highlight_note": TEXT,
    "samples_ms": _RATIOS, "ratios": _RATIOS, "calibration_ratios": _RATIOS, "calibration_samples_ms": _RATIOS,
    "gpu_ns": list_of(NON_NEGATIVE, test=_bounded, words=f"{_SAMPLES_WORDS}, each a number >= 0"),
    "regions": mapping(REGION, REGION_NAME, null=True),
    "worker": TEXT, "host": text(null=True), "machine": TEXT,
}
#: The fields every results row has (KEY first, so a refusal names the case key's first): what a run writes,
#: less a suite's tags, `calibration_lead_in` and `regions` (a schema-4 file's rows have neither). report reads
#: them; read_results refuses a row without one, as damaged.
REPORT_FIELDS = (*KEY, *(k for k in ROW_FIELDS if k not in (*KEY, "worker", "host", "machine", "calibration_lead_in",
                                                          "regions")))
#: What the gate needs of each row (of a run, or of a baseline; bench.gate).
GATE_FIELDS = (*KEY, "triangles", "ratios", "calibration_ratios")


def _has_the_race(decisions: dict) -> bool:
    return "final" not in decisions or all(k in decisions for k in ("first_pass", "race", "stopped"))


def _fit_is_whole(fit: dict) -> bool:
    return fit.get("ms_per_mtri") is None or _is_number(fit.get("a_ms"))


def _one_per_term(items: list) -> bool:
    pairs = [(a.get("term"), a.get("mode")) for a in items if isinstance(a, dict)]
    return len(pairs) == len(set(pairs))


_COUNTS = {"decided": count(), "tied": count()}


def pair_of(kind: Kind, words: str) -> Kind:
    """A list of exactly two values, each of `kind` (a bracket's lower and upper level)."""
    return Kind(f"a list of two {words}", lambda v: isinstance(v, list), positions=(kind, kind))


#: One crossover search (bench.sweep.search, results.json `searches`): every field its writer writes, the grid's
#: bracket and the bracket found as two levels each, the levels tried as (level, triangles, highlight SSIM).
SEARCH = obj({"width": count(1, WIDEST), "height": count(1, WIDEST), "sampling": SAMPLING, "mode": MODE,
              "goal": number(null=True), "what": TEXT, "grid": pair_of(LEVEL, "levels"),
              "tried": list_of(Kind("a level tried: [its label, its triangles, its highlight SSIM]",
                                    lambda v: isinstance(v, list), positions=(LEVEL, count(1), SSIM_OR_NAN))),
              "bracket": pair_of(LEVEL, "levels"), "triangles": pair_of(count(1), "triangle counts"),
              "seconds": number(0, LARGEST, "a number >= 0", null=True)},
             ("width", "height", "sampling", "mode", "goal", "what", "grid", "tried", "bracket", "triangles"))
#: Every field of a results document (beside "rows") that report or gate read, and its kind.
DOCUMENT_FIELDS = {
    "model": TEXT, "source": text(null=True), "started": text(null=True), "finished": text(null=True),
    "environment": obj({"gl_renderer": text(null=True), "packages": mapping(ANY, null=True)}, null=True),
    "planned": list_of(Kind(f"a case key: a list of its {len(KEY)} values ({', '.join(KEY)})",
                            lambda v: isinstance(v, list), positions=tuple(ROW_FIELDS[k] for k in KEY))),
    "targets": list_of(TARGET),
    "ladder": list_of(obj({"lod": LEVEL, "triangles": count()}, ("lod", "triangles"))),
    "regions": mapping(obj({"part_names": list_of(TEXT)}), REGION_NAME, null=True),
    "reference": obj(), "references": list_of(obj({"check_ssim_highlight": SSIM_OR_NAN})),
    "diagnostics": obj({"skipped_parts": list_of(ANY)}), "parts": list_of(obj(), null=True),
    "decisions": obj({"looks": count(), "first_pass": obj({**_COUNTS, "timed_s": NON_NEGATIVE}, (*_COUNTS, "timed_s")),
                      "race": obj({"steps": count(), "timed_s": NON_NEGATIVE, "cases": list_of(obj())},
                                  ("steps", "timed_s")), "slices": list_of(obj()),
                      "final": obj(_COUNTS, tuple(_COUNTS)), "stopped": TEXT}, null=True, test=_has_the_race,
                     words="an object (with first_pass, race and stopped where it has final)"),
    "cost_model": mapping(mapping(obj({k: number(null=True) for k in ("a_ms", "ms_per_mtri", "ms_per_mpix")},
                                      null=True, test=_fit_is_whole,
                                      words="an object (a_ms a number where ms_per_mtri is)"), null=True),
                          null=True),
    "ablation": list_of(obj({"term": TEXT, "mode": MODE, "cost_ms": number()}, ("term", "mode", "cost_ms")),
                        null=True, test=_one_per_term, words="a list of {term, mode, cost_ms}, one per term and mode"),
    "wall_seconds": Kind("an object of seconds >= 0 (total, timed_frames, metrics and pictures among them)",
                         lambda v: isinstance(v, dict) and {"total", "timed_frames", "metrics", "pictures"} <= set(v),
                         null=True, each=NON_NEGATIVE),
    "case_work": obj({"beside_timing": FLAG, "why": TEXT}, null=True),
    "scene": obj({"views": list_of(obj()), "lights": list_of(ANY)}, null=True),
    "calibration": obj(null=True), "test_switches": obj(null=True),
    "timing_plan": obj({k: number(null=True) for k in ("warmup", "batch", "precision", "budget", "min_rounds",
                                                      "max_rounds", "lead_in_below", "total_budget")}, null=True),
    "frame": obj(null=True), "samplings": list_of(obj()), "suite": obj(null=True),
    "searches": list_of(SEARCH),
    "plan": obj({"time_all": FLAG, "timed": list_of(obj({"why": list_of(TEXT)})),
                 "chains": list_of(obj({"levels": list_of(list_of(ANY)), "broken": TEXT}))}, null=True),
    "prediction": obj({"candidate": TEXT, "seconds": number(0), "nothing_to_match": text(null=True),
                       "crossovers": list_of(obj({"width": count(1), "height": count(1), "sampling": TEXT,
                                                  "level": TEXT, "words": TEXT,
                                                  "crossover": list_of(number(0), null=True, test=lambda v: len(v) == 3,
                                                                       words="[estimate, low, high]")},
                                                 ("width", "height", "sampling")))},
                      ("candidate", "crossovers"), null=True),
}


#: DIR/gate.json as bench.gate writes it and the report reads it.
GATE_DOCUMENT = obj({"verdict": one_of(("pass", "fail")), "baseline": TEXT, "renderer": text(null=True),
                     "counts": mapping(count()), "notes": list_of(TEXT),
                     "tolerances": obj({"time": number(), "ssim": number()}),
                     "checks": list_of(obj({k: TEXT for k in ("case", "metric", "change", "verdict")}
                                           | {k: number(null=True) for k in ("baseline", "current")}))},
                    ("verdict",))


def _found(value) -> str:
    """A value as the file has it (JSON), cut to 60 characters; a long list by its length."""
    if isinstance(value, list) and len(value) > 60:
        return f"a list of {len(value):,} values"
    shown = json.dumps(value)
    return shown if len(shown) <= 60 else shown[:57] + "..."


def _listed(names) -> str:
    names = list(names)
    return ", ".join(names[:6]) + (f" and {len(names) - 6} more" if len(names) > 6 else "")


def _parts(kind: Kind, value, where: str):
    """(kind, value, where) of each part of a list or object that holds its own kind."""
    if kind.positions:
        yield from ((k, v, f"{where}[{i}]") for i, (k, v) in enumerate(zip(kind.positions, value)))
    item = kind.items
    if item is not None:
        leaf = item.items is None and item.fields is None and item.each is None and not item.positions
        if not (leaf and all(v is not None and item.test(v) or v is None and item.null for v in value)):
            yield from ((item, v, f"{where}[{i}]") for i, v in enumerate(value))
    if kind.fields is not None:
        yield from ((k, value[name], f"{where}.{name}" if where else name) for name, k in kind.fields.items()
                    if name in value)
    if kind.each is not None:
        if kind.keys is not None:
            yield from ((kind.keys, name, f"{where} name {_found(name)}") for name in value)
        yield from ((kind.each, v, f"{where}[{_found(name)}]") for name, v in value.items())


def problem(kind: Kind, value, where: str) -> str | None:
    """Where `value` first fails to hold `kind`, in words ('rows[3].frame_ms is not a number > 0: found "abc"'),
    or None where it holds it."""
    if value is None:
        return None if kind.null else f"{where} is not {kind.expected}: found null"
    if not kind.test(value):
        return f"{where} is not {kind.expected}: found {_found(value)}"
    if kind.positions and len(value) != len(kind.positions):
        return f"{where} is not {kind.expected}: found {len(value)} values"
    absent = [k for k in kind.required if k not in value]
    if absent:
        return f"{where} lacks {_listed(absent)}"
    return next((p for k, v, at in _parts(kind, value, where) if (p := problem(k, v, at))), None)


# Reading -----------------------------------------------------------------------------------------------------
#: What to do about a results file that fails a check.
RERUN = "the file is damaged or was edited by hand: rerun `shadebench run` to write it again"


#: Bytes read from one results, baseline, gate or suite-index file (JSON): a quick run's results.json is about
#: 4.5 KB a row, so this holds some 50,000 rows; the environment variable raises it.
MAX_RESULTS_BYTES = 256 << 20
RESULTS_BYTES_VARIABLE = "SHADEBENCH_MAX_RESULTS_BYTES"


def byte_limit(variable: str, default: int) -> int:
    """A limit in bytes: the environment variable's value where set (an integer, or one with K, M or G: 512M),
    else `default`; a value that is not a positive number of bytes is one ResultsError naming the variable."""
    text = os.environ.get(variable, "").strip()
    if not text:
        return default
    m = re.fullmatch(r"([0-9]{1,15})\s*([KMG]?)(?:i?B)?", text, flags=re.IGNORECASE)
    value = int(m.group(1)) << {"": 0, "K": 10, "M": 20, "G": 30}[m.group(2).upper()] if m else 0
    if value <= 0:
        raise ResultsError(f"environment variable {variable}={text!r}: must be a positive number of bytes such as "
                           f"268435456 or 256M (default {default})")
    return value


def read_bytes(path, what: str, limit: int, variable: str) -> bytes:
    """The bytes of a regular file, at most `limit` (a FIFO, a device or a folder is refused before it is opened,
    a larger file once `limit` bytes are read); one ResultsError naming the file, the limit and its variable."""
    path = Path(path)
    info = path.stat()  # FileNotFoundError: the caller's message
    if not stat.S_ISREG(info.st_mode):
        raise ResultsError(f"{path}: not a regular file (a folder, device or pipe), so not a {what} file")
    with path.open("rb") as f:
        data = f.read(limit + 1)
    if len(data) > limit:
        raise ResultsError(f"{path}: more than {limit} bytes, the limit of a {what} file; set {variable} to read "
                           "a larger one")
    return data


def read_json(path, what: str, fix: str):
    """A JSON file's content (a regular file of at most MAX_RESULTS_BYTES), or one ResultsError naming the
    file: missing (with `fix`), too large, or unreadable."""
    try:
        data = read_bytes(path, what, byte_limit(RESULTS_BYTES_VARIABLE, MAX_RESULTS_BYTES), RESULTS_BYTES_VARIABLE)
        return json.loads(data)
    except FileNotFoundError:
        raise ResultsError(f"{path}: no {what} file; {fix}") from None
    except (OSError, ValueError, RecursionError) as e:
        if isinstance(e, ResultsError):
            raise
        raise ResultsError(f"{path}: not a readable {what} file ({e}); {fix}") from None


def check(kind: Kind, value, where: str, path, fix: str = RERUN) -> None:
    """One ResultsError naming the file, the place, what is there and the fix, where `value` does not hold
    `kind`."""
    found = problem(kind, value, where)
    if found:
        raise ResultsError(f"{path}: {found}; {fix}")


def check_rows(rows, path, required=KEY, *, fix: str = RERUN) -> None:
    """Every row is an object with the `required` fields, every field of ROW_FIELDS it has holds its kind, no
    field looks like a region's flat column, and no two rows are one case row; or one ResultsError naming the
    file, rows[i], the field, what was found and the fix."""
    if not isinstance(rows, list):
        raise ResultsError(f"{path}: 'rows' must be a list of case rows, got {type(rows).__name__}")
    row_kind = obj(ROW_FIELDS, required)
    seen: dict = {}
    for i, row in enumerate(rows):
        if not isinstance(row, dict):
            raise ResultsError(f"{path}: rows[{i}] is not an object: found {_found(row)}; {fix}")
        absent = [k for k in required if k not in row]
        if absent:
            raise ResultsError(f"{path}: rows[{i}] lacks {_listed(absent)}; {fix}")
        check(row_kind, row, f"rows[{i}]", path, fix)
        flat = next((name for name in row if "[" in name), None)
        if flat is not None:
            raise ResultsError(f"{path}: rows[{i}] has a field {_found(flat)}, a region's column of a table: region "
                               f"metrics belong under 'regions'; {fix}")
        if all(k in row for k in KEY):
            first = seen.setdefault(row_key(row), i)
            if first != i:
                raise ResultsError(f"{path}: rows[{i}] is the same case row as rows[{first}] ({_found(row_key(row))}); "
                                   f"{fix}")


# Upgrades ----------------------------------------------------------------------------------------------------
def upgrade_5(doc: dict) -> dict:
    """A schema-5 document as schema 6: every case of it was timed in rounds, both modes (no placed row, no plan
    or search recorded); nothing to add to its rows."""
    return {**doc, "schema_version": 6, "upgraded_from": doc.get("upgraded_from", 5)}


def upgrade_4(doc: dict) -> dict:
    """A schema-4 document as schema 5: no racing (rounds_raced 0), no timing note, the raw lists it did not
    keep empty (the calibration time and GPU time keep their columns), no decisions recorded."""
    rows = [{"rounds_raced": 0, "timing_note": "", "calibration_samples_ms": [], "gpu_ns": [], **r}
            if isinstance(r, dict) else r for r in doc["rows"]] if isinstance(doc.get("rows"), list) else doc["rows"]
    return {**doc, "schema_version": 5, "rows": rows, "upgraded_from": doc.get("upgraded_from", 4)}


#: Each version this shadebench reads by upgrading, and the step that takes it one version on (the chain ends at
#: SCHEMA_VERSION; docs/DESIGN.md "The results format" has the history). Each step is tested on a stored file of
#: its version (tests/data/).
UPGRADES = {4: upgrade_4, 5: upgrade_5}


def upgraded(doc: dict) -> dict:
    """The document upgraded step by step to SCHEMA_VERSION, where its version has a chain to it."""
    def version():
        v = doc.get("schema_version")
        return v if type(v) is int else None  # a list or a float is no version (refused by the caller)
    while version() in UPGRADES and version() != SCHEMA_VERSION:
        doc = UPGRADES[version()](doc)
    return doc
