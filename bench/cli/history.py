"""`shadebench history RUN... --out history.html`: runs across commits on one page, with every step decided
(reports.history_page), and history.json beside it. A RUN is a run folder, a baseline file, or a folder holding
many (a run folder or a baseline each, one per commit)."""
from __future__ import annotations

import warnings
from pathlib import Path

from .args import absolute, output_file, tolerance


def _one(path: Path):
    """A run folder (or its results.json) or a baseline file, as a HistoryRun."""
    from reports.history_page import HistoryRun
    from bench.results.document import read_baseline, read_results
    from bench.results.schema import GATE_FIELDS
    if path.is_file() and path.name != "results.json":
        return HistoryRun(str(path), read_baseline(path), None)
    folder = path.parent if path.name == "results.json" else path
    return HistoryRun(str(path), read_results(folder, GATE_FIELDS), folder)


def _inside(folder: Path, *, warn: bool = True) -> list[Path]:
    """The runs a folder holds: each sub-folder with a results.json and each baseline file, by name; its own
    history.json and other JSON files, parseable or not, are passed over (the others with a warning where
    `warn`)."""
    from reports.history_page import HISTORY_KIND
    from bench.results.document import BASELINE_KIND, document_kind
    from bench.results.schema import ResultsError
    found = []
    for child in sorted(folder.iterdir()):
        if child.is_dir() and (child / "results.json").is_file():
            found.append(child)
        elif child.is_dir() and (child / "results.json").exists() and warn:  # a folder, a FIFO: not a run's file
            warnings.warn(f"{child / 'results.json'}: not a regular file; the history leaves {child} out",
                          stacklevel=2)
        elif child.is_file() and child.suffix == ".json":
            try:
                kind = document_kind(child)
            except ResultsError as e:  # an editor's backup, a package-lock.json cut short: not JSON at all
                kind, why = None, f"not a baseline ({' '.join(str(e).split())})"
            else:
                why = f"not a baseline (its kind is {kind!r})"
            if kind == BASELINE_KIND:
                found.append(child)
            elif kind != HISTORY_KIND and warn:
                warnings.warn(f"{child}: {why}; the history leaves it out", stacklevel=2)
    return found


def _many(path: Path) -> bool:
    """Whether RUN `path` is a folder of runs (not a run folder itself)."""
    return path.is_dir() and not (path / "results.json").is_file()


def inputs(args) -> list[Path]:
    """What the command reads: each RUN, and the runs found inside a folder of them (no output may be one)."""
    found = []
    for path in args.runs:
        found.append(path)
        if _many(path):
            found.extend(_inside(path, warn=False))
    return found


def collect(paths) -> list:
    """Every run the paths name (HistoryRun, in the order given), each once; one BenchError where none is."""
    from ..errors import BenchError
    runs, seen = [], set()
    for path in paths:
        if not path.exists():
            raise BenchError(f"{path}: no such run folder, baseline or folder of runs; pass a folder written by "
                             "`shadebench run`, a baseline file, or a folder holding them")
        many = _many(path)
        inside = _inside(path) if many else [path]
        if many and not inside:
            raise BenchError(f"{path}: holds no run (no sub-folder with a results.json, no baseline file); pass run "
                             "folders or baselines, or a folder holding them")
        for item in inside:
            if item.resolve() not in seen:
                seen.add(item.resolve())
                runs.append(_one(item))
    return runs


def with_commit_times(runs) -> list:
    """The runs with the time of each one's commit, from this shadebench's repository where it has the commit."""
    from dataclasses import replace

    from ..environment import commit_time
    times: dict = {}
    for run in runs:
        if run.commit and run.commit not in times:
            times[run.commit] = commit_time(run.commit)
    return [replace(run, commit_time=times.get(run.commit)) for run in runs]


def check_history(runs, *, across_machines: bool) -> str | None:
    """Refuse (BenchError, one line) a run that does not compare with the first in order, as the gate refuses
    (bench.gate.check_comparable: GATE_ALLOWS, or ANY_MACHINE with --across-machines), or one timed in too few
    rounds; returns the machine differences allowed, in one phrase (None: one machine)."""
    from reports.history_page import ordered

    from ..gate import ANY_MACHINE, GATE_ALLOWS, check_comparable, check_rounds
    runs = ordered(runs)
    found = []
    for run in runs:
        check_rounds(run.results.rows, run.name)
        differs = check_comparable(runs[0].results, run.results, allow=ANY_MACHINE if across_machines else GATE_ALLOWS)
        if differs and differs not in found:
            found.append(differs)
    return "; ".join(found) or None


def cmd_history(args) -> int:
    from reports.history_page import work_out, write_json, write_page

    runs = with_commit_times(collect(args.runs))
    across = check_history(runs, across_machines=args.across_machines)
    found = work_out(runs, ssim_tolerance=args.ssim_tolerance, across=across)
    page = write_page(found, args.out)
    data = write_json(found, _json_path(args))
    steps = sum(len(s.decided.steps) for s in found.time) + sum(len(s.steps) for s in found.accuracy)
    print(f"wrote {page} and {data}: {len(found.runs)} run(s), {steps} step(s)")
    return 0


def _json_path(args) -> Path:
    return args.json or args.out.with_suffix(".json")


def register_history(sub) -> None:
    from ..gate import DEFAULT_SSIM_TOLERANCE
    p = sub.add_parser("history", help="runs across commits on one page, with every step in time and accuracy decided",
                       description="Write one self-contained HTML page (and history.json beside it) of many runs "
                                   "in order of their commit's time (or their start time): per case and mode, each "
                                   "run's frames over the calibration draw and cost ratio with its interval, and "
                                   "its highlight SSIM; the steps between runs, a step in time decided at a "
                                   "family-wise 95% over every place and series, a step in accuracy any change "
                                   "beyond the SSIM tolerance; each run's answer in one line. Runs of another "
                                   "renderer, scene or model are refused, as the gate refuses them, unless "
                                   "--across-machines (which allows another machine or renderer, not another "
                                   "scene or model).")
    p.add_argument("runs", type=absolute, nargs="+", metavar="RUN",
                   help="a run folder, a baseline file, or a folder holding many (one per commit)")
    p.add_argument("--out", type=output_file("--out"), required=True, metavar="FILE", help="HTML file to write")
    p.add_argument("--json", type=output_file("--json"), metavar="FILE",
                   help="the JSON of the same content (default: --out with .json, e.g. history.json)")
    p.add_argument("--across-machines", action="store_true",
                   help="take runs of different machines or renderers (a step between two machines may be the "
                        "machines)")
    p.add_argument("--ssim-tolerance", type=tolerance("ssim"), default=DEFAULT_SSIM_TOLERANCE,
                   metavar="DELTA", help="a step in accuracy is a change of the highlight SSIM beyond this "
                                         f"(default {DEFAULT_SSIM_TOLERANCE}, the gate's)")
    p.set_defaults(func=cmd_history, outputs=lambda a: [a.out, _json_path(a)], inputs=inputs)
