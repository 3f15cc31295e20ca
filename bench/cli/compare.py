"""`shadebench compare OLD NEW --out compare.html`, and the page `shadebench gate --html` writes: the gate's
checks (bench.gate.compare) of two runs, or of a baseline and a run, on one page (reports.compare)."""
from __future__ import annotations

from pathlib import Path

from .args import absolute, output_file, tolerance_arguments

COMPARE_PAGE = "compare.html"


def read_side(path: Path, *, run_only: bool = False):
    """One side of a comparison: a run folder (its results, with its pictures) or a baseline file."""
    from reports.compare import Side
    from bench.results.document import read_results
    from bench.results.schema import GATE_FIELDS

    from ..errors import BenchError
    from bench.results.document import read_baseline
    if path.is_file() and path.name != "results.json":
        if run_only:
            raise BenchError(f"{path}: NEW must be a run folder (written by `shadebench run`), not a file")
        return Side(str(path), read_baseline(path), None)
    folder = path.parent if path.name == "results.json" else path
    return Side(str(path), read_results(folder, GATE_FIELDS), folder)


def write_page(old, new, out: Path, *, tolerances: dict, across_machines: bool = False):
    """The comparison page of two sides (read_side) at `out`, with the gate's checks at `tolerances`: refused
    (bench.gate.check_comparable, the gate's one rule) where the runs do not compare, or where their machines
    differ unless `across_machines`. Returns the page's path and the gate's result (its verdict and summary line
    are the page's)."""
    from reports.compare import Verdicts, build_page

    from ..gate import ANY_MACHINE, FAILING, GateResult, check_comparable, check_rounds, compare, summary_line
    for side in (old, new):
        check_rounds(side.rows, side.name)
    across = check_comparable(old.results, new.results, allow=ANY_MACHINE if across_machines else ())
    checks, notes = compare(old.results, new.results, time_tolerance=tolerances["time"],
                            ssim_tolerance=tolerances["ssim"])
    result = GateResult("fail" if any(c.verdict in FAILING for c in checks) else "pass", checks, notes)
    verdicts = Verdicts([c.__dict__ for c in checks], notes, dict(tolerances), summary_line(result))
    return build_page(old, new, verdicts, out, across=across), result


def cmd_compare(args) -> int:
    """Write the page; exit 1 where the gate would fail (something slower, changed or missing), as `gate` does."""
    from ..gate import summary_line
    old, new = read_side(args.old), read_side(args.new, run_only=True)
    tolerances = {"time": args.time_tolerance, "ssim": args.ssim_tolerance}
    page, result = write_page(old, new, args.out, tolerances=tolerances, across_machines=args.across_machines)
    print(f"wrote {page}: {args.new} against {args.old}")
    print(summary_line(result))
    return 1 if result.verdict == "fail" else 0


def gate_page(baseline: Path, current: Path, tolerances: dict) -> Path:
    """`shadebench gate --html`: the comparison page of the baseline and the run, beside DIR/gate.json (the gate
    has already refused another renderer; a baseline from another CPU is shown, with the difference named)."""
    return write_page(read_side(baseline), read_side(current, run_only=True), current / COMPARE_PAGE,
                      tolerances=tolerances, across_machines=True)[0]


def register_compare(sub) -> None:
    p = sub.add_parser("compare", help="a page comparing two runs (or a baseline and a run): answers, times, pictures",
                       description="Write one self-contained HTML page comparing OLD (a run folder or a baseline "
                                   "file) with NEW (a run folder): the answer of each side by side with what "
                                   "changed; per case the cost ratio and frame time of each with the gate's verdict "
                                   "on their ratio (slower or faster only when the 95% interval lies wholly beyond "
                                   "the tolerance, else same within noise); the pictures of the cases whose "
                                   "accuracy changed, with their difference map. Runs of another machine or "
                                   "renderer are refused unless --across-machines.")
    p.add_argument("old", type=absolute, metavar="OLD", help="run folder or baseline file (bench/baselines/NAME.json)")
    p.add_argument("new", type=absolute, metavar="NEW", help="run folder")
    p.add_argument("--out", type=output_file("--out"), required=True, metavar="FILE", help="HTML file to write")
    p.set_defaults(outputs=lambda a: [a.out], inputs=lambda a: [a.old, a.new])
    p.add_argument("--across-machines", action="store_true",
                   help="compare runs of different machines or renderers (their times mix two machines' speeds)")
    tolerance_arguments(p)
    p.set_defaults(func=cmd_compare)
