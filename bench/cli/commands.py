"""Subcommands beyond fetch and lod: render, run, report, gate, baseline."""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

from .. import progress
from ..values import MAX_BATCH, MAX_LEVEL, MAX_ROUNDS, parse_lod, parse_size
from .args import (absolute, accuracy_targets, batch_sizes, level_list, model_source, output_file, positive, renamed,
                   rounds, samplings, sizes, tolerance_arguments)


def load_scene_arg(path):
    from shading import Scene, load_scene
    return load_scene(path) if path else Scene()


def cmd_render(args) -> int:
    import meshes

    from ..images import save_png
    from shading import GLContext, Renderer
    from shading.renderer import check_picture_memory
    from shading.sampling import SINGLE
    scene = load_scene_arg(args.scene)
    check_picture_memory(args.size or scene.resolution, SINGLE)  # before the model is read
    model = meshes.load(args.model)
    framed = meshes.framing(model, frame=args.framing)  # the original's, as the sweep frames every level
    if args.lod != 1.0:
        model = meshes.lod_ladder(model, (args.lod,), recipe=meshes.Recipe(args.method))[0].model
    size = args.size or scene.resolution
    with GLContext() as gl:
        renderer = Renderer(gl, scene, size)
        try:
            mesh = renderer.upload(model, framed[:2])
            image = renderer.render(mesh, args.mode, args.view)
            mesh.release()
        finally:
            renderer.release()
        gl_renderer = gl.renderer
    save_png(args.out, image)
    print(f"{args.out}: {model.name}, {model.triangle_count} triangles, {args.mode} lighting, view {args.view}, "
          f"{size[0]}x{size[1]}, {gl_renderer}")
    return 0


def framing_argument(p) -> None:
    from meshes import FRAMINGS
    p.add_argument("--framing", choices=FRAMINGS, default=FRAMINGS[0],
                   help="what the views frame: body (default; the parts around the bulk of the surface, a stray "
                        "part far away is left out and named) or all (every part's bounding box)")
    renamed(p, "--frame", "--framing")


def register(sub) -> None:
    """Add this module's subcommands to the CLI's subparsers."""
    from meshes.lod import DECIMATORS, DEFAULT_METHOD
    p = sub.add_parser("render", help="render one picture of a model to PNG",
                       description="Render a model headless with per-vertex or per-fragment lighting.")
    p.add_argument("--model", type=model_source, default="builtin:car", help="model source (default builtin:car)")
    p.add_argument("--mode", choices=("vertex", "fragment"), required=True,
                   help="vertex: lighting per vertex (Gouraud); fragment: per fragment (Phong)")
    p.add_argument("--lod", type=parse_lod, default=1.0,
                   help="LOD level: 2%%, 0.02, original (default), x4 (a power of 4 above 1)")
    p.add_argument("--method", choices=DECIMATORS, default=DEFAULT_METHOD,
                   help=f"decimation backend for --lod (default {DEFAULT_METHOD})")
    p.add_argument("--view", type=int, default=0, help="index of the scene's view (default 0)")
    p.add_argument("--size", type=parse_size, help="WIDTHxHEIGHT (default: the scene's resolution)")
    p.add_argument("--scene", type=absolute, help="scene TOML file (default: built-in scene, see shading/scene.py)")
    framing_argument(p)
    p.add_argument("--out", type=output_file("--out"), required=True, help="PNG file to write")
    p.set_defaults(outputs=lambda a: [a.out], inputs=lambda a: [a.model, a.scene])
    p.set_defaults(func=cmd_render)
    register_run(sub)
    register_batches(sub)
    register_report(sub)
    register_gate(sub)
    from .compare import register_compare
    register_compare(sub)


def cmd_run(args) -> int:
    from ..sweep import DEFAULT_PLAN, QUICK, RunConfig, run_sweep
    plan = timing_plan(QUICK.plan if args.quick else DEFAULT_PLAN, precision=args.precision, budget=args.budget,
                       batch=args.batch, rounds=args.rounds)
    options = dict(model=args.model, scene=args.scene, out=args.out, sizes=args.sizes, levels=args.levels,
                   method=args.method, resume=args.resume, force=args.force, framing=args.framing,
                   ablate=args.ablate, samplings=args.samples, targets=args.targets, total_budget=args.total_budget,
                   plan=plan, time_all=args.time_all, search=args.search, refine=args.refine or None)
    config = RunConfig.quick(**options) if args.quick else RunConfig(**{k: v for k, v in options.items()
                                                                        if v is not None})
    start = time.perf_counter()

    def then(folder: Path) -> None:  # while the run holds --out's lock
        if args.batch is not None:
            _warn_cut_batches(folder, config.plan)
        print(f"{folder}: results.json, results.csv, regions.csv, answer.json, renders/ in "
              f"{time.perf_counter() - start:.0f} s")
        if not args.no_report:
            from reports.html import build_report
            try:
                print(build_report(folder))
            except BaseException:
                sys.stderr.write(f"shadebench: the results are saved in {folder}; the report failed, "
                                 f"`shadebench report {folder}` retries it\n")
                raise
    run_sweep(config, log=(lambda message: None) if args.quiet else print, then=then)
    return 0


def _warn_cut_batches(folder: Path, plan) -> None:
    """One warning where cases were timed with fewer frames a round than --batch asked for, and why (a round may
    take at most --budget / --rounds seconds: bench.timing)."""
    import warnings

    from bench.results.document import read_results
    batches = [r.timing.batch for r in read_results(folder).rows if r.mode == "vertex"]
    cut = [b for b in batches if isinstance(b, int) and b < plan.batch]
    if cut:
        span = f"{min(cut)}" if min(cut) == max(cut) else f"{min(cut)} to {max(cut)}"
        warnings.warn(f"--batch {plan.batch}: {len(cut)} of {len(batches)} case(s) ran with a batch of {span}: a "
                      f"round may take at most --budget / --rounds = {plan.budget / plan.min_rounds:.3g} s, so "
                      "slower frames get fewer; raise --budget for larger batches", stacklevel=2)


def _timing_arguments(p) -> None:
    """run's options of the timing plan (bench/timing/interleaved.py)."""
    from meshes.limits import MAX_BUDGET_SECONDS

    from ..results.schema import LARGEST
    from ..sweep import DEFAULT_PLAN, QUICK, TOTAL_PER_BUDGET
    # at most what a results file holds (its rows' precision_target): a larger one ran, then its results were refused
    p.add_argument("--precision", type=positive(float, "--precision", maximum=int(LARGEST)), metavar="P",
                   help="first pass: time each case until the 95%% interval of its cost ratio is within +-P of it, "
                        f"or its budget is spent (default {DEFAULT_PLAN.precision:g})")
    p.add_argument("--budget", type=positive(float, "--budget", maximum=MAX_BUDGET_SECONDS), metavar="S",
                   help=f"first pass: seconds of timed frames a case may spend (default {DEFAULT_PLAN.budget:g}; "
                        f"quick {QUICK.plan.budget:g}); its first --rounds rounds are always run")
    p.add_argument("--total-budget", type=positive(float, "--total-budget", maximum=MAX_BUDGET_SECONDS), metavar="S",
                   help="seconds of timed frames for the whole run: after the first pass, the cases of the "
                        "comparisons the answer has not decided get more rounds until every one is decided or "
                        f"this is spent (default {TOTAL_PER_BUDGET:g} x --budget a case; quick "
                        f"{QUICK.total_budget:g} s)")
    p.add_argument("--batch", type=positive(int, "--batch", maximum=MAX_BATCH), metavar="N",
                   help=f"frames of one mode in a row in each round (default {DEFAULT_PLAN.batch}, at most "
                        f"{MAX_BATCH}; a case whose round would not fit its budget gets fewer, with a warning); to "
                        "check that the ratio does not depend on it")
    p.add_argument("--rounds", dest="rounds", type=rounds, metavar="N",
                   help=f"at least N timing rounds a case (default and fewest {DEFAULT_PLAN.min_rounds}: the fewest "
                        f"for a 95%% interval, fewer are refused; at most {MAX_ROUNDS:,})")
    renamed(p, "--frames", "--rounds")


def timing_plan(plan, *, precision=None, budget=None, batch=None, rounds=None):
    """The plan with --precision, --budget, --batch and --rounds applied (None: as the plan has it); max_rounds
    rises with --rounds, in the same step (a plan with min_rounds over max_rounds is refused)."""
    changes = {"precision": precision, "budget": budget, "batch": batch, "min_rounds": rounds}
    changes = {k: v for k, v in changes.items() if v is not None}
    changes["max_rounds"] = max(plan.max_rounds, changes.get("min_rounds", plan.min_rounds))
    return replace(plan, **changes)


class Either(argparse.BooleanOptionalAction):
    """--X and --no-X: refused together (argparse's one line), where the later would silently win."""

    def __call__(self, parser, namespace, values, option_string=None):
        given = vars(namespace).setdefault("_either", {})
        other = given.get(self.dest)
        if other is not None and other != option_string:
            raise argparse.ArgumentError(self, f"{other} and {option_string} say opposite things: give one")
        given[self.dest] = option_string
        super().__call__(parser, namespace, values, option_string)


def _what_to_time_arguments(p) -> None:
    """run's options of what is timed in rounds and what is searched (docs/METHOD.md, Placed configurations)."""
    p.add_argument("--time-all", action=Either, default=None,
                   help="time every configuration in rounds, not only those the answer depends on (the others are "
                        "placed by probe frames); the default for --quick, whose runs the gates compare case by case "
                        "(--no-time-all to place them there too)")
    p.add_argument("--search", action=Either, default=None,
                   help="search the seed question's crossover (the level where per-vertex matches per-fragment at "
                        "the original) between the grid's levels, to 10%% in triangles (default on; off with "
                        "--quick, which keeps the grid)")
    p.add_argument("--refine", action="store_true",
                   help="also search each target's cheapest level between the grid's levels (to 10%% in triangles), "
                        "as the seed question's crossover always is")


RUN_DESCRIPTION = ("The main job, accuracy first: draw both shading modes on every LOD level, sampling, view and "
                   "size, compare every picture with a 4x4-supersampled per-fragment reference of the finest level "
                   "and split each error by cause (shading, geometry, sampling); search the seed question's "
                   "crossover between the grid's levels; then time interleaved, in rounds, the configurations the "
                   "answer depends on (the others are placed by probe frames; --time-all times all), race what is "
                   "still open, and write DIR/results.json, results.csv, answer.json, renders/, report.html and "
                   "summary.md. Results are saved as each case finishes.")


def register_run(sub) -> None:
    from meshes.lod import DECIMATORS, DEFAULT_METHOD
    from bench.analysis.findings import TARGETS
    from shading.sampling import DEFAULT_SAMPLINGS
    p = sub.add_parser("run", help="sweep LOD levels x samplings x modes x views x sizes; write results, the "
                                   "answer and the report", description=RUN_DESCRIPTION)
    p.add_argument("--model", type=model_source, default=None, help="model source (default builtin:car)")
    p.add_argument("--scene", type=absolute, help="scene TOML file (default: built-in scene)")
    framing_argument(p)
    p.add_argument("--out", type=absolute, default="out", help="results folder (default out)")
    from ..sweep import QUICK
    from meshes.lod import level_label
    quick_levels = ", ".join(level_label(v) for v in QUICK.levels)
    p.add_argument("--quick", action="store_true",
                   help=f"a short sweep: {len(QUICK.levels)} levels ({quick_levels}), samples "
                        f"{' and '.join(QUICK.samplings)}, {QUICK.size[0]}x{QUICK.size[1]}; "
                        f"{QUICK.plan.budget:g} s a case in the first pass, {QUICK.total_budget:g} s of timed frames "
                        "in all".replace("%", "%%"))
    p.add_argument("--sizes", type=sizes, help="comma-separated WIDTHxHEIGHT (default: the scene's resolution)")
    p.add_argument("--levels", type=level_list("--levels"),
                   help=f"comma-separated levels, e.g. 0.02,0.1,1,4,16 or 2%%,original,x4 (at most x{MAX_LEVEL:g})")
    renamed(p, "--lods", "--levels")
    p.add_argument("--method", choices=DECIMATORS, default=None,
                   help=f"decimation backend (default {DEFAULT_METHOD}, falling back to pymeshlab per stalled part)")
    p.add_argument("--samples", type=samplings, metavar="LIST",
                   help="comma-separated samplings: 1, msaa4 (4x MSAA: shaded once a pixel; a plain 4 means MSAA), "
                        f"ssaa4 (2x2 supersampling: shaded per sample) (default {','.join(DEFAULT_SAMPLINGS)}; "
                        f"--quick: {','.join(QUICK.samplings)})")
    p.add_argument("--targets", type=accuracy_targets, metavar="LIST",
                   help="highlight SSIMs against the reference to answer for "
                        f"(default {','.join(f'{t:g}' for t in TARGETS)})")
    _timing_arguments(p)
    p.add_argument("--ablate", action="store_true", help="also measure what each lighting term costs")
    _what_to_time_arguments(p)
    p.add_argument("--resume", action="store_true",
                   help="keep the finished cases in --out and run the rest (refused when the model, scene, method, "
                        "timing plan, reference or renderer differ)")
    p.add_argument("--force", action="store_true",
                   help="replace a run already in --out; its files move to --out/replaced-TIME/")
    p.add_argument("--no-report", action="store_true", help="do not write report.html")
    progress.add_quiet_option(p)
    # Its results.json stands for the folder's files: refused inside another run's renders/ or in the model's
    # own folder (bench.folder.check_output); --out itself is the run's own.
    p.set_defaults(func=cmd_run, outputs=lambda a: [a.out / "results.json"], inputs=lambda a: [a.model, a.scene],
                   own=lambda a: a.out)


def cmd_report(args) -> int:
    from reports.html import build_report

    from ..folder import hold
    with hold(args.folder):  # not while another run writes the folder (its own report is built under its lock)
        print(build_report(args.folder))
    return 0


def register_report(sub) -> None:
    p = sub.add_parser("report", help="write DIR/report.html and DIR/summary.md from a results folder",
                       description="Turn DIR/results.json and DIR/renders/ into a self-contained HTML page "
                                   "(pictures embedded, no network) and a markdown summary. An interrupted run's "
                                   "report lists the cases that are missing.")
    p.add_argument("folder", type=absolute, help="results folder written by `shadebench run`")
    p.set_defaults(func=cmd_report)


def cmd_gate(args) -> int:
    from ..folder import hold
    with hold(args.current):  # not while a run writes the folder, nor into one that cannot be written
        return _gate(args)


def _gate(args) -> int:
    from ..gate import run_gate, summary_line, text_table
    result = run_gate(args.baseline, args.current, time_tolerance=args.time_tolerance,
                      ssim_tolerance=args.ssim_tolerance)
    print(f"{args.current} against {args.baseline} ({result.header['renderer']})")
    print(text_table(result.checks))
    for note in result.notes:
        print(f"note: {note}")
    improved = [c for c in result.checks if c.verdict == "improved"]
    if improved:
        print(f"{len(improved)} check(s) improved beyond the tolerance; if that is intended, refresh the baseline "
              f"with `shadebench baseline --from {args.current} --out {args.baseline}`")
    for c in result.failed:
        print(f"{c.verdict}: {c.case}: {c.metric}: {c.change}")
    print(summary_line(result))
    print(f"wrote {args.current / 'gate.md'} and {args.current / 'gate.json'} (`shadebench report {args.current}` "
          "adds the verdict to the report)")
    if args.html:
        from .compare import gate_page
        print(f"wrote {gate_page(args.baseline, args.current, result.header['tolerances'])}")
    return 1 if result.verdict == "fail" else 0


def cmd_baseline(args) -> int:
    from ..gate import make_baseline
    baseline = make_baseline(args.source, args.out)
    print(f"{args.out}: baseline of {baseline['model']}, {len(baseline['rows'])} rows, renderer "
          f"{baseline['environment']['gl_renderer']!r}")
    return 0


def register_batches(sub) -> None:
    from ..batches import BATCHES, REPEATS, ROUNDS
    p = sub.add_parser("batches", help="benchmark: one case's cost ratio at batch sizes 1, 2, 4 and 8 in one run",
                       description="Time one case of the sweep (vertex, fragment and the calibration draw in "
                                   f"rounds, prepared as the sweep prepares them) at each batch size, {REPEATS} "
                                   f"times over in alternating order, {ROUNDS} rounds a time, and print each cost "
                                   "ratio with "
                                   "its 95% interval. Steady-state frames give intervals that overlap; exit 1 "
                                   "when they do not.")
    p.add_argument("--model", type=model_source, default="builtin:car", help="model source (default builtin:car)")
    p.add_argument("--lod", type=parse_lod, default=1.0, help="LOD level (default original)")
    p.add_argument("--view", type=int, default=0, help="index of the scene's view (default 0)")
    p.add_argument("--size", type=parse_size, default=(640, 360), help="WIDTHxHEIGHT (default 640x360)")
    p.add_argument("--samples", default="1", help="one sampling: 1, msaa4, ssaa4 ... (default 1)")
    p.add_argument("--scene", type=absolute, help="scene TOML file (default: built-in scene)")
    p.add_argument("--batches", type=batch_sizes, default=BATCHES, help="comma-separated batch sizes (default 1,2,4,8)")
    p.add_argument("--no-lead-in", action="store_true",
                   help="no untimed lead-in frame before each batch (to see what it fixes)")
    p.add_argument("--json", type=output_file("--json"), help="also write the result to this JSON file")
    p.set_defaults(outputs=lambda a: [a.json], inputs=lambda a: [a.model, a.scene])
    p.set_defaults(func=cmd_batches)


def cmd_batches(args) -> int:
    import json

    from bench.results.files import write_atomic

    from ..batches import batch_benchmark, text
    from ..sweep import CaseSpec
    case = CaseSpec(args.model, args.size, args.lod, view=args.view, sampling=args.samples, scene=args.scene)
    result = batch_benchmark(case, batches=args.batches, lead_in=not args.no_lead_in)
    print(text(result))
    if args.json:
        write_atomic(args.json, (json.dumps(result.to_dict(), indent=1) + "\n").encode())
    return 0 if result.overlap else 1


def register_gate(sub) -> None:
    from ..gate import GATED_METRICS
    metrics = ", ".join(name for name, _, _ in GATED_METRICS)
    p = sub.add_parser("gate", help="fail (exit 1) when a run is slower or less accurate than a baseline",
                       description="Compare a results folder with a baseline of the same renderer and scene. "
                                   f"Accuracy (triangles, {metrics}) is gated absolutely; time on ratios measured "
                                   "within each run (fragment/vertex cost ratio, frame over the calibration draw), "
                                   "and a case regresses only when the 95% interval of current/baseline lies "
                                   "wholly beyond the tolerance. Prints the table and writes DIR/gate.md and "
                                   "DIR/gate.json. Exit 0: nothing regressed; 1: something did; 2: bad input or a "
                                   "baseline of another renderer or scene.")
    p.add_argument("--baseline", type=absolute, required=True, metavar="FILE",
                   help="baseline file, e.g. bench/baselines/NAME.json")
    p.add_argument("--current", type=absolute, required=True, metavar="DIR", help="results folder of the run to gate")
    tolerance_arguments(p)
    p.add_argument("--html", action="store_true",
                   help="also write DIR/compare.html: the baseline and the run side by side (`shadebench compare`)")
    p.set_defaults(func=cmd_gate, outputs=lambda a: [a.current / n for n in ("gate.json", "gate.md", "compare.html")],
                   inputs=lambda a: [a.baseline], own=lambda a: a.current)

    p = sub.add_parser("baseline", help="write a baseline file from a finished run",
                       description="Keep what the gate needs of a finished run (the cases, accuracy metrics, "
                                   "per-round timing ratios, renderer string and scene) in one JSON file, to "
                                   "commit under bench/baselines/.")
    p.add_argument("--from", dest="source", type=absolute, required=True, metavar="DIR",
                   help="results folder of a finished run")
    p.add_argument("--out", type=output_file("--out"), required=True, metavar="FILE",
                   help="baseline file to write, e.g. bench/baselines/NAME.json")
    p.set_defaults(outputs=lambda a: [a.out], inputs=lambda a: [a.source])
    p.set_defaults(func=cmd_baseline)
