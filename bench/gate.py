"""Regression gates: accuracy gated tight and absolute, time gated on same-run ratios with a noise-aware rule.

On one renderer the pictures are deterministic, so an accuracy metric that moves by more than the tolerance
is a real change. Times are noisy, so the gate never compares absolute times: it compares ratios measured
within each run (fragment/vertex per case, and each frame over the fixed calibration draw of shading/calibration.py),
and a case regresses only when the bootstrap interval of current/baseline lies wholly above 1 + tolerance.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from reports.files import write_atomic

from shading import MODES

from .errors import BenchError
from .timing.stats import ratio_of_medians
from .timing import MIN_ROUNDS
from reports.rows import CaseRow, case_rows
from reports.schema import DOCUMENT_FIELDS, GATE_FIELDS, KEY, check, check_rows, clean, obj, read_json, read_results

BASELINE_KIND = "shadebench baseline"
BASELINE_SCHEMA = 2
DEFAULT_TIME_TOLERANCE = 0.10
DEFAULT_SSIM_TOLERANCE = 0.002
#: Verdicts that fail the gate. "improved" and "ok" pass; improvements are listed so they are not hidden.
FAILING = ("regressed", "changed", "missing")

#: What a baseline keeps of each row: the case, the gated metrics, and the raw per-round ratios the time gate
#: resamples (the rest of a results row is for reports).
BASELINE_FIELDS = (*KEY, "view_name", "triangles", "vertices", "frames", "frame_ms", "cost_ratio",
                   "cost_ratio_ci_low", "cost_ratio_ci_high", "ratios", "frame_per_calibration",
                   "frame_per_calibration_ci_low", "frame_per_calibration_ci_high", "calibration_ratios",
                   "calibration_ms", "ssim_pair", "ssim_ref", "ssim_highlight_ref", "ssim_highlight_shading",
                   "ssim_highlight_geometry", "ssim_highlight_sampling", "psnr_ref", "flip_ref")
#: Gated accuracy metrics: (name, per "case" or per "mode", +1 when higher is better, -1 when lower is).
GATED_METRICS = (("ssim_pair", "case", +1), ("ssim_highlight_shading", "mode", +1),
                 ("ssim_highlight_geometry", "case", +1), ("ssim_highlight_sampling", "case", +1),
                 ("ssim_ref", "mode", +1), ("ssim_highlight_ref", "mode", +1), ("flip_ref", "mode", -1))


# Baselines ---------------------------------------------------------------------------------------------------
def switches_on(doc: dict) -> dict | None:
    """The run's test-only switches (shader defines, the wrong normal matrix) where any is on, else None."""
    switches = doc.get("test_switches") or {}
    return switches if any(switches.get(k) for k in ("patches", "defines", "normal_matrix_error")) else None


def check_rounds(rows: list[CaseRow], where) -> None:
    """Refuse (BenchError) rows timed in fewer rounds than a 95% interval needs (timing.MIN_ROUNDS)."""
    short = [r for r in rows if len(r.timing.ratios) < MIN_ROUNDS]
    if short:
        fewest = min(len(r.timing.ratios) for r in short)
        raise BenchError(f"{where}: {len(short)} row(s) have fewer than {MIN_ROUNDS} timing rounds (fewest "
                         f"{fewest}), too few for a 95% interval, so noise alone could fail the gate; rerun "
                         f"with --rounds {MIN_ROUNDS} or more (the default)")


def make_baseline(folder, out) -> dict:
    """Write a baseline of the finished run in `folder` to `out`; returns it. A baseline must be a whole, clean
    run: not interrupted, no test-only switch on."""
    folder = Path(folder)
    doc = read_results(folder, GATE_FIELDS)
    where = folder / "results.json"
    switches = switches_on(doc)
    if switches:
        raise BenchError(f"{where}: this run had test-only switches on ({switches}); a baseline must come from "
                         "an unmodified run")
    rows = case_rows(doc, path=where, required=GATE_FIELDS)
    done = {r.key for r in rows}
    missing = [p for p in doc.get("planned", []) if tuple(p) not in done]
    if not rows or missing or not doc.get("finished"):
        raise BenchError(f"{where}: the run is not finished ({len(missing)} planned case(s) missing); finish it "
                         f"with `shadebench run --resume --out {folder}` before making a baseline")
    if not (doc.get("environment") or {}).get("gl_renderer"):
        raise BenchError(f"{where}: environment.gl_renderer is missing; a baseline is keyed by renderer")
    check_rounds(rows, where)
    baseline = {
        "kind": BASELINE_KIND, "schema_version": BASELINE_SCHEMA,
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"), "from": str(folder),
        "results_schema_version": doc["schema_version"],
        **{k: doc.get(k) for k in ("model", "source", "scene", "environment", "calibration", "timing_plan",
                                   "reference", "frame", "started", "finished")},
        "ladder": [{"lod": lv["lod"], "triangles": lv["triangles"]} for lv in doc.get("ladder", [])],
        "rows": [_kept(r) for r in rows],
    }
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(out, (json.dumps(baseline, indent=1) + "\n").encode())
    return baseline


def _kept(row: CaseRow) -> dict:
    """What a baseline keeps of a row (BASELINE_FIELDS), as JSON writes it."""
    record = row.as_record()
    return {k: clean(record[k]) for k in BASELINE_FIELDS if k in record}


#: What a baseline keeps of the results document, and the kind of each (reports.schema.DOCUMENT_FIELDS).
BASELINE_DOCUMENT = obj({k: DOCUMENT_FIELDS[k] for k in ("model", "source", "scene", "environment", "calibration",
                                                        "started", "finished", "ladder")})


def read_baseline(path) -> dict:
    """A baseline file, checked: a clear error naming the file and the field for anything malformed (every
    field the gate reads, rows as reports.schema.check_rows checks a run's: a negative ratio is refused, not read
    as an improvement)."""
    path = Path(path)
    make = "make one with `shadebench baseline --from DIR --out FILE`"
    doc = read_json(path, "baseline", make)
    if not isinstance(doc, dict) or doc.get("kind") != BASELINE_KIND:
        raise BenchError(f"{path}: not a shadebench baseline (field 'kind' is not {BASELINE_KIND!r}); {make}")
    if doc.get("schema_version") != BASELINE_SCHEMA:
        raise BenchError(f"{path}: baseline schema version {doc.get('schema_version')!r}, this shadebench reads "
                         f"{BASELINE_SCHEMA}; {make}")
    environment = doc.get("environment")
    if not isinstance(environment, dict) or not environment.get("gl_renderer"):
        raise BenchError(f"{path}: field environment.gl_renderer is missing; {make}")
    rows = doc.get("rows")
    if not isinstance(rows, list) or not rows:
        raise BenchError(f"{path}: field 'rows' must be a non-empty list; {make}")
    check_rows(rows, path, GATE_FIELDS, fix=f"the file is damaged or was edited by hand: {make}")
    check(BASELINE_DOCUMENT, doc, "", path, f"the file is damaged or was edited by hand: {make}")
    check_rounds(case_rows(doc, path=path, required=GATE_FIELDS), path)
    return doc


def _scene_difference(a: dict, b: dict) -> str | None:
    """The first scene field that differs ('source', the file it came from, does not count)."""
    for key in sorted((set(a) | set(b)) - {"source"}):
        if a.get(key) != b.get(key):
            return key
    return None


def check_comparable(baseline: dict, current: dict, baseline_path, current_path) -> None:
    """Refuse (BenchError, exit 2) a run that cannot be held against this baseline."""
    b_gl, c_gl = baseline["environment"]["gl_renderer"], (current.get("environment") or {}).get("gl_renderer")
    if b_gl != c_gl:
        raise BenchError(f"{baseline_path} was measured on renderer {b_gl!r} but {current_path} on {c_gl!r}; "
                         "a run is gated only against a baseline of its own renderer: make one with "
                         f"`shadebench baseline --from {current_path} --out bench/baselines/NAME.json`")
    b_lp = baseline["environment"].get("lp_num_threads")
    c_lp = (current.get("environment") or {}).get("lp_num_threads")
    if b_lp != c_lp:
        raise BenchError(f"{baseline_path} was timed with LP_NUM_THREADS={b_lp} and {current_path} with "
                         f"LP_NUM_THREADS={c_lp}; llvmpipe's thread count changes frame times and ratios: run with "
                         f"LP_NUM_THREADS={b_lp}, or make a baseline of this setting")
    if baseline.get("model") != current.get("model"):
        raise BenchError(f"{baseline_path} is a baseline of model {baseline.get('model')!r}, {current_path} a run "
                         f"of {current.get('model')!r}; pass the baseline of that model")
    differs = _scene_difference(baseline.get("scene") or {}, current.get("scene") or {})
    if differs:
        raise BenchError(f"{baseline_path} and {current_path} differ in scene field {differs!r} "
                         f"({(baseline.get('scene') or {}).get(differs)!r} against "
                         f"{(current.get('scene') or {}).get(differs)!r}); run with the baseline's scene or make "
                         "a new baseline")
    for field_name, what in (("reference", "reference picture (level, samples)"), ("frame", "framing")):
        b, c = baseline.get(field_name), current.get(field_name)
        if json.dumps(b, sort_keys=True) != json.dumps(c, sort_keys=True):
            raise BenchError(f"{baseline_path} and {current_path} differ in their {what} ({field_name}: {b!r} "
                             f"against {c!r}); accuracy against different references does not compare: run with "
                             "the baseline's settings or make a new baseline")
    b_cal = (baseline.get("calibration") or {}).get("version")
    c_cal = (current.get("calibration") or {}).get("version")
    if b_cal != c_cal:
        raise BenchError(f"{baseline_path} used calibration draw version {b_cal!r}, {current_path} version "
                         f"{c_cal!r}; frame times over the calibration cannot be compared: make a new baseline")


# Checks ------------------------------------------------------------------------------------------------------
@dataclass
class Check:
    case: str
    metric: str
    kind: str                 # "accuracy", "time" or "case" (a case missing from the run)
    baseline: float | int | None
    current: float | int | None
    change: str
    verdict: str              # ok, improved, regressed, changed, missing
    ci_low: float | None = None   # time checks: interval of current/baseline
    ci_high: float | None = None


def _number(value):
    return None if value is None or (isinstance(value, float) and not math.isfinite(value)) else value


def accuracy_check(case, metric, baseline, current, tolerance, sign) -> Check:
    """Absolute: regressed when it moved the wrong way by more than `tolerance`, improved the other way."""
    b, c = _number(baseline), _number(current)
    if b is None or c is None:
        same = b is None and c is None
        return Check(case, metric, "accuracy", b, c, "both n/a" if same else "n/a on one side",
                     "ok" if same else "changed")
    delta = c - b
    worse = -sign * delta
    verdict = "regressed" if worse > tolerance else "improved" if -worse > tolerance else "ok"
    return Check(case, metric, "accuracy", b, c, f"{delta:+.4f}", verdict)


def time_check(case, metric, baseline: tuple, current: tuple, tolerance) -> Check:
    """Noise-aware: current/baseline of the per-round ratios, with a bootstrap interval; regressed only when
    the whole interval lies above 1 + tolerance, improved only when it lies wholly below 1 - tolerance.
    `baseline` and `current` are each (the row's value, its per-round samples)."""
    (baseline_value, baseline_samples), (current_value, current_samples) = baseline, current
    r = ratio_of_medians([] if current_samples is None else current_samples,
                         [] if baseline_samples is None else baseline_samples)
    if not math.isfinite(r["ratio"]):
        return Check(case, metric, "time", _number(baseline_value), _number(current_value), "no samples",
                     "missing")
    verdict = ("regressed" if r["ci_low"] > 1 + tolerance else
               "improved" if r["ci_high"] < 1 - tolerance else "ok")
    change = (f"{100 * (r['ratio'] - 1):+.1f}% [{100 * (r['ci_low'] - 1):+.1f}, "
              f"{100 * (r['ci_high'] - 1):+.1f}]")
    return Check(case, metric, "time", _number(baseline_value), _number(current_value), change, verdict,
                 r["ci_low"], r["ci_high"])


def _cases(doc: dict) -> dict:
    """The case key (reports.schema.CASE) -> {mode: typed row}, in the rows' order."""
    out: dict = {}
    for row in case_rows(doc, required=GATE_FIELDS):
        out.setdefault(row.case, {})[row.mode] = row
    return out


def _label(key, rows: dict) -> str:
    """The case's name in the checks (reports.compare.case_label: the comparison page finds its cases by it)."""
    from reports.compare import case_label
    return case_label(next(iter(rows.values())))


def compare(baseline: dict, current: dict, *, time_tolerance=DEFAULT_TIME_TOLERANCE,
            ssim_tolerance=DEFAULT_SSIM_TOLERANCE) -> tuple[list[Check], list[str]]:
    """Every check of every baseline case, and notes (cases not in the baseline, test switches, plans)."""
    base_cases, cur_cases = _cases(baseline), _cases(current)
    checks: list[Check] = []
    for key, b_rows in base_cases.items():
        label = _label(key, b_rows)
        c_rows = cur_cases.get(key, {})
        absent = [m for m in MODES if m in b_rows and m not in c_rows]
        if absent:
            checks.append(Check(label, f"case ({', '.join(absent)})", "case", None, None, "not in this run",
                                "missing"))
            continue
        # Per-case values (triangles, the pair SSIMs, the cost ratio) are the same in both modes' rows.
        b_any = b_rows.get("fragment") or next(iter(b_rows.values()))
        c_any = c_rows.get("fragment") or next(iter(c_rows.values()))
        b_tri, c_tri = b_any.level.triangles, c_any.level.triangles
        checks.append(Check(label, "triangles", "accuracy", b_tri, c_tri, f"{c_tri - b_tri:+d}",
                            "ok" if b_tri == c_tri else "changed"))
        for metric, scope, sign in GATED_METRICS:
            pairs = [(metric, b_any, c_any)] if scope == "case" else \
                    [(f"{metric} [{m}]", b_rows[m], c_rows[m]) for m in MODES if m in b_rows]
            for name, b, c in pairs:
                checks.append(accuracy_check(label, name, getattr(b.accuracy, metric), getattr(c.accuracy, metric),
                                             ssim_tolerance, sign))
        if "fragment" in b_rows and "vertex" in b_rows:
            b_t, c_t = b_any.timing, c_any.timing
            checks.append(time_check(label, "cost_ratio", (b_t.cost_ratio, b_t.ratios), (c_t.cost_ratio, c_t.ratios),
                                     time_tolerance))
        for m in MODES:
            if m in b_rows:
                b_t, c_t = b_rows[m].timing, c_rows[m].timing
                checks.append(time_check(label, f"frame_per_calibration [{m}]",
                                         (b_t.frame_per_calibration, b_t.calibration_ratios),
                                         (c_t.frame_per_calibration, c_t.calibration_ratios), time_tolerance))
    notes = []
    new = [_label(k, r) for k, r in cur_cases.items() if k not in base_cases]
    if new:
        notes.append(f"{len(new)} case(s) of this run are not in the baseline and are not gated: "
                     + ", ".join(new[:10]) + (" ..." if len(new) > 10 else ""))
    switches = switches_on(current)
    if switches:
        notes.append(f"this run had test-only switches on: {switches}")
    if baseline.get("timing_plan") != current.get("timing_plan"):
        notes.append(f"timing plans differ (baseline {baseline.get('timing_plan')}, this run "
                     f"{current.get('timing_plan')}); ratios still compare, intervals may be wider")
    return checks, notes


# The command -------------------------------------------------------------------------------------------------
@dataclass
class GateResult:
    verdict: str
    checks: list[Check]
    notes: list[str] = field(default_factory=list)
    header: dict = field(default_factory=dict)

    @property
    def failed(self) -> list[Check]:
        return [c for c in self.checks if c.verdict in FAILING]

    @property
    def counts(self) -> dict:
        out: dict = {}
        for c in self.checks:
            out[c.verdict] = out.get(c.verdict, 0) + 1
        return out


def run_gate(baseline_path, current_dir, *, time_tolerance=DEFAULT_TIME_TOLERANCE,
             ssim_tolerance=DEFAULT_SSIM_TOLERANCE) -> GateResult:
    """Gate the run in `current_dir` against the baseline file; writes DIR/gate.json and DIR/gate.md."""
    if not 0 < time_tolerance < 1:
        raise BenchError(f"--time-tolerance must be a fraction between 0 and 1 such as 0.10, got {time_tolerance}")
    if not 0 <= ssim_tolerance < 1:
        raise BenchError(f"--ssim-tolerance must be between 0 and 1 such as 0.002, got {ssim_tolerance}")
    baseline = read_baseline(baseline_path)
    current_dir = Path(current_dir)
    current = read_results(current_dir, GATE_FIELDS)
    check_rounds(case_rows(current, required=GATE_FIELDS), current_dir / "results.json")
    check_comparable(baseline, current, baseline_path, current_dir)
    checks, notes = compare(baseline, current, time_tolerance=time_tolerance, ssim_tolerance=ssim_tolerance)
    verdict = "fail" if any(c.verdict in FAILING for c in checks) else "pass"
    header = {"baseline": str(baseline_path), "current": str(current_dir),
              "renderer": baseline["environment"]["gl_renderer"], "model": baseline.get("model"),
              "baseline_commit": (baseline["environment"] or {}).get("git_commit"),
              "current_commit": (current.get("environment") or {}).get("git_commit"),
              "tolerances": {"time": time_tolerance, "ssim": ssim_tolerance}}
    result = GateResult(verdict, checks, notes, header)
    doc = {"verdict": verdict, **header, "counts": result.counts, "notes": notes,
           "checks": [c.__dict__ for c in checks]}
    write_atomic(current_dir / "gate.json", (json.dumps(doc, indent=1) + "\n").encode())
    write_atomic(current_dir / "gate.md", markdown(result).encode(errors="backslashreplace"))
    return result


def _value(check: Check, which: str) -> str:
    v = getattr(check, which)
    if v is None:
        return "n/a"
    if isinstance(v, int):
        return str(v)
    return f"{v:.3f}" if check.kind == "time" else f"{v:.4f}"


def table_rows(checks) -> list[list[str]]:
    return [[c.case, c.metric, _value(c, "baseline"), _value(c, "current"), c.change, c.verdict] for c in checks]


CHECK_COLUMNS = ("case", "metric", "baseline", "current", "change", "verdict")


def text_table(checks) -> str:
    rows = [list(CHECK_COLUMNS)] + table_rows(checks)
    widths = [max(len(r[i]) for r in rows) for i in range(len(CHECK_COLUMNS))]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(r, widths)).rstrip() for r in rows)


def summary_line(result: GateResult) -> str:
    counts = result.counts
    parts = [f"{counts[v]} {v}" for v in ("regressed", "changed", "missing", "improved", "ok") if v in counts]
    return f"gate {result.verdict.upper()}: {', '.join(parts)} ({len(result.checks)} checks)"


def markdown(result: GateResult) -> str:
    """gate.md: every piece of text from the files (paths, names, labels) through reports.html.markdown_text."""
    from reports.html import markdown_text as md
    h = result.header
    tol = h["tolerances"]
    lines = [f"## shadebench gate: {result.verdict.upper()}", "",
             f"Baseline {md(h['baseline'])} against run {md(h['current'])} of {md(h['model'])} on "
             f"{md(h['renderer'])}. Time: same-run ratios, regressed only when the 95% interval of current/baseline "
             f"lies wholly above +{100 * tol['time']:.0f}%. Accuracy: absolute, tolerance {tol['ssim']}.", "",
             summary_line(result), ""]
    lines += [f"- {md(n)}" for n in result.notes]

    def table(checks):
        out = ["| " + " | ".join(CHECK_COLUMNS) + " |", "|" + "---|" * len(CHECK_COLUMNS)]
        out += ["| " + " | ".join(md(cell) for cell in r) + " |" for r in table_rows(checks)]
        return out
    notable = [c for c in result.checks if c.verdict != "ok"]
    if notable:
        lines += ["", "### Not ok", ""] + table(notable)
    lines += ["", f"<details><summary>All {len(result.checks)} checks</summary>", ""] + table(result.checks) + \
             ["", "</details>"]
    return "\n".join(lines) + "\n"
