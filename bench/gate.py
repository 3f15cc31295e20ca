"""Regression gates: accuracy gated tight and absolute, time gated on same-run ratios with a noise-aware rule.

On one renderer the pictures are deterministic, so an accuracy metric that moves by more than the tolerance
is a real change. Times are noisy, so the gate never compares absolute times: it compares ratios measured
within each run (fragment/vertex per case, and each frame over the fixed calibration draw of shading/calibration.py),
and a case regresses only when the bootstrap interval of current/baseline lies wholly above 1 + tolerance.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path

from bench.results.files import write_atomic

from shading import MODES

from .errors import BenchError
from .timing.stats import ratio_of_medians
from .timing import MIN_ROUNDS
from bench.results.document import BASELINE_KIND, BASELINE_SCHEMA, Environment, Results, SceneRecord, plain, read_results
from bench.results.document import read_baseline
from bench.results.rows import CaseRow
from bench.results.schema import GATE_FIELDS, KEY, clean

DEFAULT_TIME_TOLERANCE = 0.10
DEFAULT_SSIM_TOLERANCE = 0.002
#: What a tolerance may be: (lowest, highest, in words). The time tolerance is a fraction of the baseline's time
#: (1 would let a frame take twice as long); the SSIM one an absolute difference (1 would let anything through).
TOLERANCES = {"time": (0.0, 1.0, "a fraction above 0 and below 1 such as 0.10"),
              "ssim": (0.0, 1.0, "a number from 0 to below 1 such as 0.002")}


def tolerance(kind: str, value) -> float:
    """A gate tolerance checked (the one check, for the gate's and compare's options and for run_gate): a finite
    number in TOLERANCES[kind]'s range, else a BenchError saying what it may be."""
    low, high, words = TOLERANCES[kind]
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and \
        (low < value if kind == "time" else low <= value) and value < high
    if not ok:
        raise BenchError(f"--{kind}-tolerance must be {words}, got {value!r}")
    return float(value)
#: Verdicts that fail the gate. "improved" and "ok" pass; improvements are listed so they are not hidden;
#: "not timed" (a placed row on either side: its frame time a probe) passes, and says it was not compared, as
#: "not compared" does (a metric of SOME_ROWS not measured on a side).
FAILING = ("regressed", "changed", "missing")
NOT_TIMED = "not timed"
NOT_COMPARED = "not compared"
#: Accuracy metrics measured for some rows only: FLIP, for the configurations the answer depends on
#: (bench.sweep.flip; a placed row has none by design). n/a on one side is not measured there, not a change; the
#: SSIMs are measured for every row, and one n/a (no highlight pixels) where the other side has a value is one.
SOME_ROWS = ("flip_ref",)

#: Gated accuracy metrics: (name, per "case" or per "mode", +1 when higher is better, -1 when lower is). The
#: baseline keeps each (BASELINE_FIELDS follows from this list), and the gate's help names them from it.
GATED_METRICS = (("ssim_pair", "case", +1), ("ssim_highlight_shading", "mode", +1),
                 ("ssim_highlight_geometry", "case", +1), ("ssim_highlight_sampling", "case", +1),
                 ("ssim_ref", "mode", +1), ("ssim_highlight_ref", "mode", +1), ("flip_ref", "mode", -1))
#: What a baseline keeps of each row: the case, the values the compare page shows (triangles, frame times, the
#: cost ratio, PSNR), the raw per-round ratios the time gate resamples with their summaries, and every gated
#: metric (the rest of a results row is for reports).
BASELINE_FIELDS = (*KEY, "view_name", "triangles", "vertices", "frames", "frame_ms", "cost_ratio",
                   "cost_ratio_ci_low", "cost_ratio_ci_high", "ratios", "frame_per_calibration",
                   "frame_per_calibration_ci_low", "frame_per_calibration_ci_high", "calibration_ratios",
                   "calibration_ms", "timing_stop", "psnr_ref", *(metric for metric, _, _ in GATED_METRICS))


# Baselines ---------------------------------------------------------------------------------------------------
def switches_on(results: Results) -> dict | None:
    """The run's test-only switches (shader patches, defines, the wrong normal matrix) where any is on, else None."""
    switches = results.test_switches
    return switches.as_json() if switches is not None and switches.on else None


def check_rounds(rows, where) -> None:
    """Refuse (BenchError) rows timed in fewer rounds than a 95% interval needs (timing.MIN_ROUNDS); a placed row
    (its frame time a probe, not timed in rounds: bench.analysis.dependence) is not timed, and not gated on time."""
    short = [r for r in rows if not r.timing.placed and len(r.timing.calibration_ratios) < MIN_ROUNDS]
    if short:
        fewest = min(len(r.timing.calibration_ratios) for r in short)
        raise BenchError(f"{where}: {len(short)} row(s) have fewer than {MIN_ROUNDS} timing rounds (fewest "
                         f"{fewest}), too few for a 95% interval, so noise alone could fail the gate; rerun "
                         f"with --rounds {MIN_ROUNDS} or more (the default)")


#: What a baseline keeps of the results document's header.
BASELINE_HEADER = ("model", "source", "scene", "environment", "calibration", "timing_plan", "reference", "frame",
                   "started", "finished")


def make_baseline(folder, out) -> dict:
    """Write a baseline of the finished run in `folder` to `out`; returns it. A baseline must be a whole, clean
    run: not interrupted, no test-only switch on."""
    folder = Path(folder)
    results = read_results(folder, GATE_FIELDS)
    where = folder / "results.json"
    switches = switches_on(results)
    if switches:
        raise BenchError(f"{where}: this run had test-only switches on ({switches}); a baseline must come from "
                         "an unmodified run")
    missing = results.missing()
    if not results.rows or missing or not results.finished:
        raise BenchError(f"{where}: the run is not finished ({len(missing)} planned case(s) missing); finish it "
                         f"with `shadebench run --resume --out {folder}` before making a baseline")
    if not results.renderer:
        raise BenchError(f"{where}: environment.gl_renderer is missing; a baseline is keyed by renderer")
    check_rounds(results.rows, where)
    header = dict.fromkeys(BASELINE_HEADER) | {k: v for k, v in results.as_json().items() if k in BASELINE_HEADER}
    baseline = {
        "kind": BASELINE_KIND, "schema_version": BASELINE_SCHEMA,
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"), "from": str(folder),
        "results_schema_version": results.schema_version, **header,
        "ladder": [{"lod": lv.lod, "triangles": lv.triangles} for lv in results.ladder],
        "rows": [_kept(r) for r in results.rows],
    }
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(out, (json.dumps(baseline, indent=1) + "\n").encode())
    return baseline


def _kept(row: CaseRow) -> dict:
    """What a baseline keeps of a row (BASELINE_FIELDS), as JSON writes it."""
    record = row.as_record()
    return {k: clean(record[k]) for k in BASELINE_FIELDS if k in record}


#: What makes two runs' times comparable: the machine and the renderer (environment fields), each with its words.
MACHINE_FIELDS = (("gl_renderer", "renderer"), ("lp_num_threads", "LP_NUM_THREADS"), ("cpu_model", "CPU"),
                  ("cpu_count", "CPU count"))
#: What the gate lets differ from its baseline (a baseline is keyed by renderer and llvmpipe's threads; another
#: CPU of the same kind is named in a note); compare lets nothing differ unless --across-machines (ANY_MACHINE).
GATE_ALLOWS = ("cpu_model", "cpu_count")
ANY_MACHINE = tuple(key for key, _ in MACHINE_FIELDS)


def machine_differences(old: Results, new: Results) -> list[tuple[str, str, object, object]]:
    """The environment fields (MACHINE_FIELDS) in which the two runs differ: (field, its words, old, new)."""
    a, b = old.environment or Environment(), new.environment or Environment()
    return [(key, words, getattr(a, key), getattr(b, key)) for key, words in MACHINE_FIELDS
            if getattr(a, key) != getattr(b, key)]


def check_comparable(old: Results, new: Results, *, allow: tuple = ()) -> str | None:
    """The one rule of which runs compare, the gate's and the compare page's: refuse (BenchError, exit 2) a run of
    another model, scene, reference, framing or calibration draw, and one whose machine differs in a field of
    MACHINE_FIELDS that `allow` does not name (the gate: GATE_ALLOWS; compare: none, or ANY_MACHINE with
    --across-machines). Returns the machine differences allowed, in one phrase (None: the same machine)."""
    differs = machine_differences(old, new)
    refused = [d for d in differs if d[0] not in allow]
    if refused:
        key, words, a, b = refused[0]
        if key == "gl_renderer":
            raise BenchError(f"{old.name} and {new.name} were measured on different machines or renderers: renderer "
                             f"{a!r} against {b!r}; a run is gated only against a baseline of its own renderer (make "
                             "one with `shadebench baseline --from DIR --out bench/baselines/NAME.json`), and "
                             "compare shows two renderers side by side only with --across-machines")
        if key == "lp_num_threads":
            raise BenchError(f"{old.name} was timed with LP_NUM_THREADS={a} and {new.name} with LP_NUM_THREADS={b}; "
                             f"llvmpipe's thread count changes frame times and ratios: run with LP_NUM_THREADS={a}, "
                             "or make a baseline of this setting")
        raise BenchError(f"{old.name} and {new.name} were measured on different machines or renderers: their "
                         f"{words} differ ({a!r} against {b!r}); times from two machines do not compare (pass "
                         "--across-machines to see them anyway)")
    _check_same_run_kind(old, new)
    return "; ".join(f"their {words} differ ({a!r} against {b!r})" for _, words, a, b in differs) or None


def _check_same_run_kind(old: Results, new: Results) -> None:
    """The model, scene, reference, framing and calibration draw must agree, on any machine."""
    if old.model != new.model:
        kind = "a baseline" if old.baseline is not None else "a run"
        raise BenchError(f"{old.name} is {kind} of model {old.model!r}, {new.name} a run of {new.model!r}; pass "
                         f"{kind} of that model")
    differs = SceneRecord.difference(old.scene, new.scene)
    if differs:
        key, a, b = differs
        raise BenchError(f"{old.name} and {new.name} differ in scene field {key!r} ({a!r} against {b!r}); run with "
                         "the baseline's scene or make a new baseline")
    for name, what in (("reference", "reference picture (level, samples)"), ("frame", "framing")):
        x, y = (plain(getattr(r, name)) for r in (old, new))
        if json.dumps(x, sort_keys=True) != json.dumps(y, sort_keys=True):
            raise BenchError(f"{old.name} and {new.name} differ in their {what} ({name}: {x!r} against {y!r}); "
                             "accuracy against different references does not compare: run with the baseline's "
                             "settings or make a new baseline")
    versions = [r.calibration.version if r.calibration is not None else None for r in (old, new)]
    if versions[0] != versions[1]:
        raise BenchError(f"{old.name} used calibration draw version {versions[0]!r}, {new.name} version "
                         f"{versions[1]!r}; frame times over the calibration cannot be compared: make a new baseline")


# Checks ------------------------------------------------------------------------------------------------------
@dataclass
class Check:
    """One check of the gate: the case's name (for people) and key (bench.results.schema.CASE, for joins: pages find
    a case's checks by it, never by the name), the mode it is about (None: the case as a whole), the metric, its
    value on each side, the change in words and the verdict."""

    case: str
    metric: str
    kind: str                 # "accuracy", "time" or "case" (a case missing from the run)
    baseline: float | int | None
    current: float | int | None
    change: str
    verdict: str              # ok, improved, regressed, changed, missing
    ci_low: float | None = None   # time checks: interval of current/baseline
    ci_high: float | None = None
    key: list | None = None
    mode: str | None = None


def _number(value):
    return None if value is None or (isinstance(value, float) and not math.isfinite(value)) else value


def accuracy_check(case, metric, baseline, current, tolerance, sign) -> Check:
    """Absolute: regressed when it moved the wrong way by more than `tolerance`, improved the other way; n/a on
    one side changed, or not compared where the metric is one of SOME_ROWS (`metric` may name the mode after it:
    'flip_ref [vertex]')."""
    b, c = _number(baseline), _number(current)
    if b is None or c is None:
        if b is None and c is None:
            return Check(case, metric, "accuracy", b, c, "both n/a", "ok")
        if metric.split(" ")[0] in SOME_ROWS:
            return Check(case, metric, "accuracy", b, c, "n/a on one side: not measured there", NOT_COMPARED)
        return Check(case, metric, "accuracy", b, c, "n/a on one side", "changed")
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
                         [] if baseline_samples is None else baseline_samples, name=f"{case} {metric}")
    if not math.isfinite(r["ratio"]):
        return Check(case, metric, "time", _number(baseline_value), _number(current_value), "no samples",
                     "missing")
    verdict = ("regressed" if r["ci_low"] > 1 + tolerance else
               "improved" if r["ci_high"] < 1 - tolerance else "ok")
    change = (f"{100 * (r['ratio'] - 1):+.1f}% [{100 * (r['ci_low'] - 1):+.1f}, "
              f"{100 * (r['ci_high'] - 1):+.1f}]")
    return Check(case, metric, "time", _number(baseline_value), _number(current_value), change, verdict,
                 r["ci_low"], r["ci_high"])


def _cases(results: Results) -> dict:
    """The case key (bench.results.schema.CASE) -> {mode: typed row}, in the rows' order."""
    out: dict = {}
    for row in results.rows:
        out.setdefault(row.case, {})[row.mode] = row
    return out


def _case_checks(label: str, b_rows: dict, c_rows: dict, tolerances: tuple) -> list[tuple[Check, str | None]]:
    """One baseline case's checks against the run's rows of it (mode -> row each), each with the mode it is
    about (None: the case)."""
    time_tolerance, ssim_tolerance = tolerances
    absent = [m for m in MODES if m in b_rows and m not in c_rows]
    if absent:
        return [(Check(label, f"case ({', '.join(absent)})", "case", None, None, "not in this run", "missing"),
                 absent[0] if len(absent) == 1 else None)]
    # Per-case values (triangles, the pair SSIMs, the cost ratio) are the same in both modes' rows.
    b_any = b_rows.get("fragment") or next(iter(b_rows.values()))
    c_any = c_rows.get("fragment") or next(iter(c_rows.values()))
    b_tri, c_tri = b_any.level.triangles, c_any.level.triangles
    out = [(Check(label, "triangles", "accuracy", b_tri, c_tri, f"{c_tri - b_tri:+d}",
                  "ok" if b_tri == c_tri else "changed"), None)]
    for metric, scope, sign in GATED_METRICS:
        pairs = [(metric, b_any, c_any, None)] if scope == "case" else \
                [(f"{metric} [{m}]", b_rows[m], c_rows[m], m) for m in MODES if m in b_rows]
        out += [(accuracy_check(label, name, getattr(b.accuracy, metric), getattr(c.accuracy, metric),
                                ssim_tolerance, sign), mode) for name, b, c, mode in pairs]
    if "fragment" in b_rows and "vertex" in b_rows:
        b_t, c_t = b_any.timing, c_any.timing
        check = _untimed(label, "cost_ratio", [b_rows[m] for m in MODES] + [c_rows[m] for m in MODES]) or \
            time_check(label, "cost_ratio", (b_t.cost_ratio, b_t.ratios), (c_t.cost_ratio, c_t.ratios),
                       time_tolerance)
        out.append((check, None))
    for m in MODES:
        if m in b_rows:
            b_t, c_t = b_rows[m].timing, c_rows[m].timing
            metric = f"frame_per_calibration [{m}]"
            check = _untimed(label, metric, [b_rows[m], c_rows[m]]) or time_check(
                label, metric, (b_t.frame_per_calibration, b_t.calibration_ratios),
                (c_t.frame_per_calibration, c_t.calibration_ratios), time_tolerance)
            out.append((check, m))
    return out


def _untimed(label: str, metric: str, rows: list) -> Check | None:
    """A time check of rows of which one is placed (not timed in rounds, on either side): 'not timed', not
    compared; None where every row was timed."""
    if any(r.timing.placed for r in rows):
        return Check(label, metric, "time", None, None, "placed on a side: not timed in rounds", NOT_TIMED)
    return None


def _label(key, rows: dict) -> str:
    """The case's name in the checks (reports.compare.case_label: the comparison page finds its cases by it)."""
    from reports.compare import case_label
    return case_label(next(iter(rows.values())))


def compare(baseline: Results, current: Results, *, time_tolerance=DEFAULT_TIME_TOLERANCE,
            ssim_tolerance=DEFAULT_SSIM_TOLERANCE) -> tuple[list[Check], list[str]]:
    """Every check of every baseline case, and notes (cases not in the baseline, test switches, plans)."""
    base_cases, cur_cases = _cases(baseline), _cases(current)
    checks: list[Check] = []
    for key, b_rows in base_cases.items():
        found = _case_checks(_label(key, b_rows), b_rows, cur_cases.get(key, {}), (time_tolerance, ssim_tolerance))
        checks += [replace(c, key=list(key), mode=mode) for c, mode in found]
    notes = []
    new = [_label(k, r) for k, r in cur_cases.items() if k not in base_cases]
    if new:
        notes.append(f"{len(new)} case(s) of this run are not in the baseline and are not gated: "
                     + ", ".join(new[:10]) + (" ..." if len(new) > 10 else ""))
    switches = switches_on(current)
    if switches:
        notes.append(f"this run had test-only switches on: {switches}")
    plans = [plain(r.timing_plan) for r in (baseline, current)]
    if plans[0] != plans[1]:
        notes.append(f"timing plans differ (baseline {plans[0]}, this run {plans[1]}); ratios still compare, "
                     "intervals may be wider")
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
    time_tolerance, ssim_tolerance = tolerance("time", time_tolerance), tolerance("ssim", ssim_tolerance)
    baseline = read_baseline(baseline_path)
    check_rounds(baseline.rows, baseline_path)
    current_dir = Path(current_dir)
    current = read_results(current_dir, GATE_FIELDS)
    check_rounds(current.rows, current_dir / "results.json")
    machines = check_comparable(baseline, current, allow=GATE_ALLOWS)
    checks, notes = compare(baseline, current, time_tolerance=time_tolerance, ssim_tolerance=ssim_tolerance)
    if machines:
        notes.append(f"the baseline and this run were timed on different machines of one renderer: {machines}")
    verdict = "fail" if any(c.verdict in FAILING for c in checks) else "pass"
    header = {"baseline": str(baseline_path), "current": str(current_dir), "renderer": baseline.renderer,
              "model": baseline.model, "baseline_commit": baseline.environment.git_commit,
              "current_commit": current.environment.git_commit if current.environment is not None else None,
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
    order = ("regressed", "changed", "missing", "improved", "ok", NOT_TIMED, NOT_COMPARED)
    parts = [f"{counts[v]} {v}" for v in order if v in counts]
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
