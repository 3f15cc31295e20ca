"""Timing studies: raw A B frames against the sweep's rounds, case work beside the timing or not (one case each),
and which quantity compares configurations of different cases (over a finished run's results)."""
from __future__ import annotations

import argparse
import math
import os
import tempfile
import threading
import time
from contextlib import ExitStack, contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

import meshes
from shading import MODES, GLContext, Renderer, Scene
from shading import calibration as calibration_draw

from . import metrics, yardstick
from .casework import CaseWork, Reference, free_core
from .environment import steady_software_rasterizer
from .errors import BenchError
from .sweep import SOFTWARE_RENDERERS, CaseSpec, case_frames, open_case
from .timing import Frame, Interleaved, TimingPlan, measure_interleaved, relative_halfwidth
from .timing.interleaved import gc_off
from .timing.stats import median_ci

#: Blocks each way in abab_against_sweep, in the order a b b a a b b a ... (a: raw frames, b: the sweep's rounds).
BLOCKS = 4
#: Rounds a block and blocks a condition in beside_against_between (alternating: beside between between beside).
ROUNDS = 24
REPEATS = 4
#: Case-work jobs kept in flight in the helper during a "beside" block: when one ends the next is already queued.
IN_FLIGHT = 2
CONDITIONS = ("beside", "between")
PAIRS = yardstick.PAIRS
#: The most A B pairs a view the yardstick draws: as many as a run's --rounds may ask.
MAX_PAIRS = 10_000


# Pure parts: frames in, numbers out (tests/test_studies.py runs them on a fake clock) ---------------------------
def summary(ratios: Sequence[float], seconds: float) -> dict:
    """Per-pair or per-round ratios spent `seconds` of timed frames: n, seconds, ratio (median), ci_low, ci_high
    (95%, stats.median_ci), halfwidth (relative, timing.relative_halfwidth) and halfwidth_a_second = halfwidth x
    sqrt(seconds): the half-width one second of frames would give, if it shrinks as 1/sqrt(time). Lower is more
    efficient: it is what a method's interval costs in frame time."""
    low, high = median_ci(ratios)
    halfwidth = relative_halfwidth(ratios)
    return {"n": len(ratios), "seconds": float(seconds), "ratio": float(np.median(ratios)) if len(ratios) else
            math.nan, "ci_low": low, "ci_high": high, "halfwidth": halfwidth,
            "halfwidth_a_second": halfwidth * math.sqrt(seconds)}


def _timed(frame: Frame, clock) -> float:
    start = clock()
    frame()
    return clock() - start


def raw_pairs(vertex: Frame, fragment: Frame, seconds: float, *, warmup: int = 1,
              clock: Callable[[], float] = time.perf_counter) -> list[tuple[float, float]]:
    """`warmup` untimed pairs, then vertex, fragment, vertex, fragment ..., each frame timed alone (GC off),
    until the timed frames add up to `seconds`; per pair (vertex seconds, fragment seconds)."""
    for _ in range(warmup):
        vertex()
        fragment()
    out, spent = [], 0.0
    with gc_off():
        while spent < seconds:
            pair = (_timed(vertex, clock), _timed(fragment, clock))
            out.append(pair)
            spent += sum(pair)
    return out


def abab_core(raw: Sequence[Frame], sweep: Sequence[Frame], seconds: float, plan: TimingPlan = TimingPlan(), *,
              blocks: int = BLOCKS, clock: Callable[[], float] = time.perf_counter) -> dict:
    """raw: (vertex, fragment) frames timed in pairs (raw_pairs); sweep: (vertex, fragment, calibration) frames
    timed by measure_interleaved under `plan`'s warm-up, batch and lead-in rules. Each way gets `blocks` blocks
    of seconds / blocks of timed frames, in the order raw sweep sweep raw raw sweep ... (a sweep block has
    min_rounds 1 and ends once its frames, the calibration's included, reach its share). Per way: summary() of
    the ratio fragment / vertex per pair or round over all its blocks, and the median vertex and fragment ms."""
    share = seconds / blocks
    block_plan = replace(plan, budget=share, min_rounds=1, max_rounds=max(plan.max_rounds, 10 ** 6))
    pairs: list[tuple[float, float]] = []
    timings: list[Interleaved] = []
    for i in range(blocks):
        for way in ("raw", "sweep") if i % 2 == 0 else ("sweep", "raw"):
            if way == "raw":
                pairs += raw_pairs(raw[0], raw[1], share, clock=clock)
            else:
                timings.append(measure_interleaved(sweep, block_plan, clock=clock, target=None))
    raw_out = summary([f / max(v, 1e-12) for v, f in pairs], sum(v + f for v, f in pairs))
    raw_out.update(vertex_ms=float(np.median([v for v, _ in pairs]) * 1e3),
                   fragment_ms=float(np.median([f for _, f in pairs]) * 1e3))
    sweep_out = summary([r for t in timings for r in t.ratios(1, 0)], sum(t.timed_s for t in timings))
    sweep_out.update(vertex_ms=float(np.median([x for t in timings for x in t.samples[0]]) * 1e3),
                     fragment_ms=float(np.median([x for t in timings for x in t.samples[1]]) * 1e3),
                     batch=timings[0].batch, lead_in=list(timings[0].lead_in))
    return {"blocks": blocks, "raw": raw_out, "sweep": sweep_out}


def condition_order(repeats: int) -> list[str]:
    """beside between, between beside, beside between, ...: 2 x repeats blocks, each condition first as often."""
    return [c for i in range(repeats) for c in (CONDITIONS if i % 2 == 0 else CONDITIONS[::-1])]


def beside_core(frames: Sequence[Frame], start_busy: Callable[[], None], stop_busy: Callable[[], dict | None],
                plan: TimingPlan, *, repeats: int = REPEATS,
                clock: Callable[[], float] = time.perf_counter) -> dict:
    """frames (vertex, fragment, calibration) timed by measure_interleaved under `plan` (target None: it ends at
    max_rounds), once a block, in condition_order(repeats). A "beside" block calls start_busy() before its timing
    and stop_busy() after it (whatever that returns, a dict, is kept with the block); a "between" block leaves
    the helper idle. Returns the blocks (condition, summary() of their ratios fragment / vertex, the ratios,
    wall_s: seconds on `clock` from the start of the warm-up to the end), per condition what conditions() makes
    of them, and widening_pct."""
    blocks = []
    for condition in condition_order(repeats):
        if condition == "beside":
            start_busy()
        start = clock()
        try:
            timing = measure_interleaved(frames, plan, clock=clock, target=None)
        finally:
            wall = clock() - start
            busy = stop_busy() if condition == "beside" else None
        blocks.append({"condition": condition, **summary(timing.ratios(1, 0), timing.timed_s), "wall_s": wall,
                       "ratios": timing.ratios(1, 0), **(busy or {})})
    by = conditions(blocks)
    return {"blocks": blocks, **by, "widening_pct": widening_pct(by["beside"], by["between"])}


def conditions(blocks: list[dict]) -> dict:
    """Per condition: each block's relative half-width, their median, and the ratio and 95% interval of all its
    rounds pooled (summary())."""
    out = {}
    for condition in CONDITIONS:
        mine = [b for b in blocks if b["condition"] == condition]
        pooled = summary([r for b in mine for r in b["ratios"]], sum(b["seconds"] for b in mine))
        out[condition] = {"halfwidths": [b["halfwidth"] for b in mine],
                          "median_halfwidth": float(np.median([b["halfwidth"] for b in mine])), "pooled": pooled}
    return out


def widening_pct(beside: dict, between: dict) -> float:
    """How much wider the beside blocks' intervals are, in percent: median beside half-width / median between
    half-width - 1, x 100 (nan where the between half-width is 0)."""
    base = between["median_halfwidth"]
    return 100.0 * (beside["median_halfwidth"] / base - 1.0) if base > 0 else math.nan


class BusyWork:
    """Keeps a CaseWork helper busy with one real job (CaseWork.submit arguments) while on: start() puts
    `in_flight` copies in, each finished one is replaced until stop(), which waits for those in flight and
    returns {jobs: submitted since start, jobs_after: those of them still running at stop(), work_s: the
    helper's seconds of metrics and pictures in all of them}."""

    def __init__(self, work, job: tuple, in_flight: int = IN_FLIGHT):
        self.work, self.job, self.in_flight = work, job, in_flight
        self._lock = threading.RLock()  # RLock: a future already done runs its callback in the submitting thread
        self._on = False
        self._futures: list = []
        self._done: list = []

    def start(self) -> None:
        with self._lock:
            self._on, self._futures, self._done = True, [], []
            for _ in range(self.in_flight):
                self._submit()

    def _submit(self) -> None:
        future = self.work.submit(*self.job)
        self._futures.append(future)
        future.add_done_callback(self._finished)

    def _finished(self, future) -> None:
        with self._lock:
            self._done.append(future)
            if self._on and future.exception() is None:
                self._submit()

    def stop(self) -> dict:
        with self._lock:
            self._on = False
            futures, after = list(self._futures), len(self._futures) - len(self._done)
        results = [f.result() for f in futures]  # raises a failed job's exception
        return {"jobs": len(results), "jobs_after": after,
                "work_s": float(sum(s["metrics"] + s["pictures"] for _, s in results))}


# The GL side ----------------------------------------------------------------------------------------------------
@contextmanager
def _case(case: CaseSpec, gl: GLContext | None = None):
    """One case of the sweep set up as the sweep sets it up (sweep.open_case): yields (renderer, mesh, frames,
    info), info with LP_NUM_THREADS and whether case work would have a core of its own."""
    with open_case(case, gl) as opened:
        renderer = opened.renderer
        beside, why = free_core(renderer.gl.renderer, bool(SOFTWARE_RENDERERS.search(renderer.gl.renderer)))
        info = {**opened.info, "lp_num_threads": os.environ.get("LP_NUM_THREADS"), "free_core": beside,
                "free_core_note": why}
        yield renderer, opened.mesh, opened.frames, info


class RawLoop:
    """Per mode, a frame written with moderngl alone, as test_frame_raw (tests/benchmarks/test_bench_shading.py)
    draws one: its own single-sampled framebuffer, vertex arrays and back-to-front index buffers over the
    uploaded mesh's vertex buffer, the renderer's compiled program for the mode and the view's uniforms (written
    every frame); clear, opaque groups, translucent groups blended without depth writes, glFinish. `frames` in
    MODES order; read(mode) is that mode's last picture, (h, w, 3) uint8, top row first. Single sampling only:
    the raw loop has no resolve."""

    def __init__(self, renderer: Renderer, mesh, view: int = 0):
        if renderer.sampling.kind != "single":
            raise BenchError(f"the raw loop draws one sample a pixel; {renderer.sampling.name} needs a resolve it "
                             "does not have: use sampling 1")
        ctx, fx, setup = renderer.ctx, renderer.effects(mesh), renderer.setup(mesh, view)
        self.ctx, self.size, self._objects = ctx, renderer.size, []
        mv = setup.modelview
        translucent = sorted((g for g in mesh.groups if fx.blend and g.material.opacity < 1.0),
                             key=lambda g: float(np.mean(g.centroids @ mv[2, :3] + mv[2, 3])))
        opaque = [g for g in mesh.groups if all(g is not t for t in translucent)]
        bg = renderer.scene.background
        self.frames, self.fbos = [], {}
        for mode in MODES:
            program = renderer.program(mode, fx)
            fbo = self.fbos[mode] = self._keep(ctx.framebuffer([self._keep(ctx.renderbuffer(self.size, 4))],
                                                               self._keep(ctx.depth_renderbuffer(self.size))))
            uniforms = [(program[n], data) for n, data in setup.uniforms.items() if n in program]
            draws = (self._draws(program, mesh, opaque), self._draws(program, mesh, translucent, mv))
            self.frames.append(_raw_frame(ctx, fbo, (bg[0], bg[1], bg[2], 1.0), uniforms, draws))

    def _keep(self, obj):
        self._objects.append(obj)
        return obj

    def _draws(self, program, mesh, groups, modelview=None) -> list:
        """(vertex array, index count, [(uniform, value)]) per group; with a model-view, over a new index buffer
        of the group's triangles back to front (as GPUMesh.sorted_ibo orders them)."""
        layout = ("3f 3f", "in_position", "in_normal") if "in_normal" in program else ("3f 12x", "in_position")
        out = []
        for g in groups:
            ibo = g.ibo if modelview is None else self._keep(self.ctx.buffer(
                g.triangles[np.argsort(g.centroids @ modelview[2, :3], kind="stable")].astype("u4").tobytes()))
            m = g.material
            values = [(program[n], v) for n, v in (("u_ka", m.ka), ("u_kd", m.kd), ("u_ks", m.ks), ("u_ns", m.ns),
                      ("u_opacity", m.opacity), ("u_material_index", float(g.index))) if n in program]
            vao = self._keep(self.ctx.vertex_array(program, [(mesh.vbo, *layout)], index_buffer=ibo,
                                                   index_element_size=4))
            out.append((vao, g.count, values))
        return out

    def read(self, mode: str) -> np.ndarray:
        w, h = self.size
        return np.frombuffer(self.fbos[mode].read(components=3), dtype=np.uint8).reshape(h, w, 3)[::-1]

    def release(self) -> None:
        for obj in reversed(self._objects):
            obj.release()
        self._objects.clear()

    def __enter__(self) -> "RawLoop":
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def _raw_frame(ctx, fbo, clear: tuple, uniforms: list, draws: tuple) -> Frame:
    """Bind, clear, write the uniforms, draw the opaque then the blended groups, finish."""
    import moderngl
    opaque, translucent = draws

    def render(groups):
        for vao, count, values in groups:
            for uniform, value in values:
                uniform.value = value
            vao.render(moderngl.TRIANGLES, vertices=count)

    def frame():
        fbo.use()
        fbo.depth_mask = True
        fbo.clear(*clear, depth=1.0)
        ctx.enable_only(moderngl.DEPTH_TEST)
        for uniform, data in uniforms:
            uniform.write(data)
        render(opaque)
        if translucent:
            ctx.enable(moderngl.BLEND)
            ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
            fbo.depth_mask = False
            render(translucent)
            fbo.depth_mask = True
            ctx.disable(moderngl.BLEND)
        ctx.finish()
    return frame


def _case_job(renderer: Renderer, mesh, view: int, folder: Path, sampling: str) -> tuple:
    """CaseWork.submit's arguments for one case as the sweep submits them: each mode's picture (drawn once),
    PNGs into `folder`, against a reference made as bench.sweep.references' draw_references makes one but without
    supersampling: the plain per-fragment picture, its highlights (metrics.highlights) from a specular-only
    pass of it on black."""
    fx, (w, h) = renderer.effects(mesh), renderer.size
    if fx.specular:
        renderer.draw(mesh, "fragment", view, effects=replace(fx, ambient=False, diffuse=False), background=(0, 0, 0))
        found = metrics.highlights(renderer.read_u8("fragment") / 255.0)
    else:
        found = metrics.no_highlights((h, w), "no specular term: there are no highlights to judge")
    for mode in MODES:
        renderer.draw(mesh, mode, view)
    images = {mode: renderer.read_u8(mode).copy() for mode in MODES}
    reference = Reference(images["fragment"].astype(np.float64) / 255.0, found)
    pictures = {kind: folder / f"{kind}.png" for kind in (*MODES, "diff")}
    return images, (w, h, view), (w, h, sampling, view), pictures, reference, images["fragment"]


def abab_against_sweep(case: CaseSpec = CaseSpec(), *, seconds: float = 10.0,
                       clock: Callable[[], float] = time.perf_counter, gl: GLContext | None = None) -> dict:
    """One case of the sweep timed two ways in one run, for about `seconds` of frames each, in alternating blocks
    (abab_core): a plain A B A B loop of raw moderngl frames (RawLoop: the same picture as the sweep's, drawn
    without the harness; one vertex then one fragment frame a pair, each timed alone), and the sweep's own
    timing (sweep.timed_frame of Renderer.prepare for both modes plus the calibration draw, measure_interleaved
    with TimingPlan's default warm-up, batch and lead-in rules). Per way: pairs or rounds (n), seconds of timed
    frames, the cost ratio fragment / vertex (median), its 95% interval, the relative half-width and
    halfwidth_a_second (relative half-width x sqrt(seconds): lower is more efficient). raw_matches_sweep: per
    mode, whether the raw loop's last picture equals the sweep's to the last bit."""
    with _case(case, gl) as (renderer, mesh, frames, info), RawLoop(renderer, mesh, case.view) as raw:
        out = abab_core(raw.frames, frames, seconds, clock=clock)
        same = {mode: bool(np.array_equal(raw.read(mode), renderer.read_u8(mode))) for mode in MODES}
    return {**info, "seconds_asked": float(seconds), **out, "raw_matches_sweep": same}


def beside_against_between(case: CaseSpec = CaseSpec(), *, rounds: int = ROUNDS, repeats: int = REPEATS,
                           clock: Callable[[], float] = time.perf_counter, gl: GLContext | None = None) -> dict:
    """Does the case work (metrics and PNGs in the helper process, CaseWork(beside=True)) running beside the
    timing widen the timing's interval, against the same work done between cases? The case's vertex, fragment
    and calibration frames are timed in blocks of exactly `rounds` rounds (TimingPlan defaults otherwise),
    2 x `repeats` blocks in the order beside between between beside ... (beside_core). During a beside block the
    helper is kept busy the whole block with real jobs: this case's pictures against its reference (_case_job),
    IN_FLIGHT in flight, each finished one replaced (BusyWork); during a between block it is idle. The helper
    gets one job first, untimed (its imports, the reference sent). Per condition: each block's relative
    half-width, their median, the pooled ratio and interval; widening_pct: median beside half-width / median
    between half-width - 1, in percent. Beside work only has a core of its own where LP_NUM_THREADS < cores
    (lp_num_threads, free_core and free_core_note record the case)."""
    plan = TimingPlan(min_rounds=rounds, max_rounds=rounds, budget=1e9)
    with _case(case, gl) as (renderer, mesh, frames, info), \
            tempfile.TemporaryDirectory(prefix="shadebench-study-") as folder, CaseWork(beside=True) as work:
        job = _case_job(renderer, mesh, case.view, Path(folder), case.sampling)
        work.submit(*job).result()
        busy = BusyWork(work, job)
        out = beside_core(frames, busy.start, busy.stop, plan, repeats=repeats, clock=clock)
    return {**info, "rounds": rounds, "repeats": repeats, **out}


# Text and command line -----------------------------------------------------------------------------------------
def _head(result: dict) -> str:
    return (f"{result['model']} {result['lod']} ({result['triangles']:,} triangles) view {result['view']}, "
            f"sampling {result['sampling']}, {result['width']}x{result['height']} on {result['renderer']} "
            f"(LP_NUM_THREADS={result['lp_num_threads'] or 'unset'})")


def _interval(s: dict) -> str:
    return f"{s['ratio']:.3f} [{s['ci_low']:.3f}, {s['ci_high']:.3f}]"


def text(result: dict) -> str:
    """A study's table (abab_against_sweep's or beside_against_between's), for the terminal."""
    return _beside_text(result) if "widening_pct" in result else _abab_text(result)


def _abab_text(result: dict) -> str:
    lines = [_head(result), "timing                      pairs/rounds  seconds  vertex ms  fragment ms  "
                            "cost ratio [95% interval]  half-width  half-width a second"]
    for key, name in (("raw", "raw A B loop"), ("sweep", "sweep (V V F F C C rounds)")):
        s = result[key]
        lines.append(f"{name:<26}  {s['n']:>12}  {s['seconds']:>7.2f}  {s['vertex_ms']:>9.2f}  "
                     f"{s['fragment_ms']:>11.2f}  {_interval(s):<25}  {100 * s['halfwidth']:>9.2f}%  "
                     f"{100 * s['halfwidth_a_second']:>18.2f}%")
    same = ", ".join(f"{mode} {'yes' if ok else 'NO'}" for mode, ok in result["raw_matches_sweep"].items())
    lines += ["half-width a second: relative half-width x sqrt(seconds of frames); lower is more efficient",
              f"raw pictures equal the sweep's: {same}"]
    return "\n".join(lines)


def _beside_text(result: dict) -> str:
    lines = [_head(result), f"case work beside: {result['free_core_note']}",
             "condition  blocks  rounds  block half-widths            median  pooled cost ratio [95% interval]  "
             "pooled half-width"]
    for condition in CONDITIONS:
        c = result[condition]
        widths = " ".join(f"{100 * w:.2f}%" for w in c["halfwidths"])
        lines.append(f"{condition:<9}  {len(c['halfwidths']):>6}  {result['rounds']:>6}  {widths:<27}  "
                     f"{100 * c['median_halfwidth']:>5.2f}%  {_interval(c['pooled']):<32}  "
                     f"{100 * c['pooled']['halfwidth']:.2f}%")
    beside = [b for b in result["blocks"] if b["condition"] == "beside"]
    jobs, after = sum(b["jobs"] for b in beside), sum(b["jobs_after"] for b in beside)
    lines += [f"helper beside the timing: {jobs - after} jobs done in the beside blocks ({after} more finishing "
              f"after them), {sum(b['work_s'] for b in beside):.1f} s of work in all; the blocks took "
              f"{sum(b['wall_s'] for b in beside):.1f} s ({sum(b['seconds'] for b in beside):.1f} s of timed frames)",
              f"widening: {result['widening_pct']:+.1f}% (median beside half-width / median between half-width - 1)",
              "order: " + " ".join(b["condition"] for b in result["blocks"])]
    return "\n".join(lines)


def quantity_study(results) -> dict:
    """Which quantity compares two configurations timed in different cases: for every pair of one size whose
    cases differ at every view, the relative half-width of the 95% interval of their time ratio from frames per
    calibration draw (what the answer uses) and from milliseconds (bench.analysis.decisions.compare on either);
    and, for each raced case, how far its racing rounds' estimate lies from its first pass's (the same case, so
    the truth is 1): |log(race / first)| of the median frame per calibration and of the median milliseconds.
    Medians over the pairs and cases; a drift-free quantity has the smaller phase gap."""
    from bench.analysis import findings
    from bench.analysis import decisions
    timed, rows = findings.configurations(results), results.rows
    ms = {c.timed.name: decisions.Timed(c.timed.name, {r.view: (r.case, list(r.timing.samples_ms)) for r in rows
                                                       if findings.configuration_name(r) == c.timed.name})
          for c in timed}
    widths = {"frame_per_calibration": [], "frame_ms": []}
    for i, a in enumerate(timed):
        for b in timed[i + 1:]:
            if (a.width, a.height) != (b.width, b.height) or a.lod == b.lod and a.sampling == b.sampling:
                continue
            for key, (x, y) in (("frame_per_calibration", (a.timed, b.timed)),
                                ("frame_ms", (ms[a.timed.name], ms[b.timed.name]))):
                v = decisions.decide([decisions.compare(x, y)])[0]
                widths[key].append(max(v["ci"][1] - v["ratio"], v["ratio"] - v["ci"][0]) / v["ratio"])
    gaps = _phase_gaps(rows)
    return {"pairs": len(widths["frame_ms"]), "raced_cases": len(gaps["frame_ms"]),
            **{f"halfwidth_{k}": float(np.median(w)) if w else math.nan for k, w in widths.items()},
            **{f"phase_gap_{k}": float(np.median(g)) if g else math.nan for k, g in gaps.items()}}


def aa_study(model: str = "builtin:car", levels: tuple = (0.25, 1.0), *, reps: int = 14,
             size: tuple[int, int] = (640, 360)) -> dict:
    """A/A on the real renderer: each level's per-fragment configuration (views 0-2, one sample) timed as `reps`
    separate cases, one after another as the sweep's first pass times them (sweep.QUICK.plan), and every pair of
    repetitions compared as the answer compares configurations of different cases, at the first look's level
    (decisions.look_alpha(0)). The truth is a tie: the share of pairs decided is the false-decision rate, to
    hold against that level (pairs share repetitions, so they are not independent)."""
    import itertools

    from bench.analysis import decisions

    from .sweep import QUICK
    steady_software_rasterizer()
    source = meshes.load(model)
    ladder = meshes.lod_ladder(source, levels)
    runs: dict = {lv.label: [] for lv in ladder}
    with GLContext() as gl, calibration_draw.Calibration(gl, size) as cal, \
            Renderer(gl, Scene().with_resolution(*size), size) as renderer, ExitStack() as stack:
        uploaded = {lv.label: stack.enter_context(renderer.upload(lv.model, meshes.framing(source)[:2]))
                    for lv in ladder}
        for rep in range(reps):
            for label, mesh in uploaded.items():
                views = {}
                for v in (0, 1, 2):
                    t = measure_interleaved(case_frames(renderer, mesh, v, cal), QUICK.plan)
                    views[v] = ((label, rep, v), t.ratios(1, 2))
                runs[label].append(decisions.Timed(f"{label} {rep}", views))
        renderer_name = gl.renderer
    alpha = decisions.look_alpha(0)
    out = {"model": source.name, "renderer": renderer_name, "alpha": alpha, "levels": []}
    for label, timed in runs.items():
        verdicts = [decisions.decide([decisions.compare(a, b)], alpha)[0] for a, b in itertools.combinations(timed, 2)]
        out["levels"].append({"lod": label, "pairs": len(verdicts),
                              "decided": sum(v["decision"] != "tied" for v in verdicts),
                              "ratio_min": min(v["ratio"] for v in verdicts),
                              "ratio_max": max(v["ratio"] for v in verdicts)})
    return out


def _aa_text(result: dict) -> str:
    lines = [f"{result['model']} on {result['renderer']}: A/A pairs decided at {result['alpha']:.3f} (should be "
             "about that share)"]
    lines += [f"{r['lod']}: {r['decided']} of {r['pairs']} pairs decided ({100 * r['decided'] / r['pairs']:.1f}%); "
              f"ratios {r['ratio_min']:.3f}-{r['ratio_max']:.3f}" for r in result["levels"]]
    return "\n".join(lines)


def first_draw_study(model: str = "builtin:car", levels: tuple = (0.4, 1.0, 4.0), *,
                     samplings: tuple = ("1", "msaa4"), views: tuple = (0, 1), frames: int = 5,
                     size: tuple[int, int] = (640, 360)) -> dict:
    """How far a picture's draw is from the frames after it, as the accuracy pass draws them (one upload per level,
    views in order, each mode's draw then `frames` more): per level, sampling, view and mode, the draw over the
    median of the frames after it. Measures the rule of bench.sweep.cases.probe: a mesh's first draw in a mode
    costs more, a later view's draw is its own probe."""
    out = {"model": None, "renderer": None, "cases": []}
    for sampling in samplings:
        for lod in levels:
            with open_case(CaseSpec(model, size, lod, 0, sampling)) as case:
                out["model"], out["renderer"] = case.info["model"], case.info["renderer"]
                renderer = case.renderer
                for view in views:
                    for mode in MODES:
                        frame = _timed_draw(renderer, case.mesh, mode, view)
                        draw, after = frame(), [frame() for _ in range(frames)]
                        out["cases"].append({"lod": case.info["lod"], "sampling": sampling, "view": view,
                                             "mode": mode, "draw_ms": 1e3 * draw,
                                             "after_ms": 1e3 * float(np.median(after)),
                                             "first": view == views[0]})
    return out


def _timed_draw(renderer, mesh, mode: str, view: int) -> Callable[[], float]:
    from .sweep.cases import timed_frame
    frame = timed_frame(renderer, renderer.prepare(mesh, mode, view))

    def seconds() -> float:
        start = time.perf_counter()
        frame()
        return time.perf_counter() - start
    return seconds


def _first_draw_text(result: dict) -> str:
    lines = [f"{result['model']} on {result['renderer']}: a picture's draw over the median of the frames after it",
             "level     sampling  view  mode      draw ms   after ms  draw/after"]
    lines += [f"{c['lod']:<9} {c['sampling']:<9} {c['view']:>4}  {c['mode']:<8} {c['draw_ms']:>8.1f}  "
              f"{c['after_ms']:>9.1f}  {c['draw_ms'] / c['after_ms']:>10.3f}" for c in result["cases"]]
    for first, name in ((True, "a mesh's first draw in a mode"), (False, "a later view's draw")):
        r = [c["draw_ms"] / c["after_ms"] for c in result["cases"] if c["first"] == first]
        if r:
            lines.append(f"{name}: draw/after {min(r):.3f} to {max(r):.3f}")
    return "\n".join(lines)


def _phase_gaps(rows: list) -> dict:
    """Per raced row (bench.results.rows.CaseRow): |log| of the racing rounds' median over the first pass's, in ms and
    frames/calibration."""
    out = {"frame_per_calibration": [], "frame_ms": []}
    for r in rows:
        t = r.timing
        raced = t.rounds_raced or 0
        first = len(t.ratios) - raced
        if not raced or first < 1:
            continue
        cal, frames = np.asarray(t.calibration_ratios), np.asarray(t.samples_ms)
        split = first * t.batch
        out["frame_per_calibration"].append(abs(math.log(np.median(cal[first:]) / np.median(cal[:first]))))
        out["frame_ms"].append(abs(math.log(np.median(frames[split:]) / np.median(frames[:split]))))
    return out


def _quantity_text(result: dict) -> str:
    return "\n".join([
        f"{result['pairs']} pair(s) of configurations from different cases, {result['raced_cases']} raced row(s)",
        "quantity                median 95% half-width of a ratio   median |log| racing / first pass (same case)",
        f"frame per calibration   {100 * result['halfwidth_frame_per_calibration']:>6.2f}%"
        f"                            {100 * result['phase_gap_frame_per_calibration']:>6.2f}%",
        f"milliseconds            {100 * result['halfwidth_frame_ms']:>6.2f}%"
        f"                            {100 * result['phase_gap_frame_ms']:>6.2f}%"])


def build_parser() -> argparse.ArgumentParser:
    from .values import parse_lod, parse_size
    p = argparse.ArgumentParser(prog="python -m bench.studies", description=__doc__)
    p.add_argument("study", choices=("abab", "beside", "quantity", "aa", "first-draw", "predict", "yardstick"),
                   help="abab: raw A B frames against the sweep's rounds; beside: case work beside the timing "
                        "against between cases; quantity: frames per calibration against milliseconds for "
                        "comparisons across cases, over --results DIR; aa: one configuration timed as many "
                        "cases, compared pairwise (false decisions); first-draw: a picture's draw against the "
                        "frames after it, the first view of a level and a later one (the accuracy pass's probes); predict: "
                        "bench.predict against finished runs (--runs), leaving one model out (docs/PREDICTION.md); "
                        "yardstick: the comparisons RUN's answer decided, timed again by a plain A B A B loop in "
                        "one process and by each configuration alone in its own process (bench.yardstick)")
    p.add_argument("run", nargs="?", type=Path, help="yardstick: a finished run's folder (answer.json and "
                   "results.json)")
    p.add_argument("--pairs", type=int, default=PAIRS, help=f"yardstick: A B pairs a view in the loop, and "
                   f"frames a view of each alone process (default {PAIRS})")
    p.add_argument("--out", type=Path, help="yardstick: also write the result as JSON to this file")
    p.add_argument("--no-alone", action="store_true", help="yardstick: the loop only (no alone processes)")
    p.add_argument("--regions", action="store_true", help="yardstick: the regions' decided comparisons too")
    p.add_argument("--runs", type=Path, nargs="+", help="predict: finished run folders (shadebench run ... --out DIR)")
    p.add_argument("--json", type=Path, help="predict: also write the outcomes and the table to this JSON file")
    p.add_argument("--results", type=Path, help="quantity: a finished run's folder (or results.json)")
    p.add_argument("--model", default="builtin:car", help="model source (default builtin:car)")
    p.add_argument("--lod", type=parse_lod, default=1.0, help="LOD level: 5%%, 0.05, original (default)")
    p.add_argument("--view", type=int, default=0, help="index of the scene's view (default 0)")
    p.add_argument("--size", type=parse_size, default=(640, 360), help="WIDTHxHEIGHT (default 640x360)")
    p.add_argument("--samples", default="1", help="one sampling: 1 (default), msaa4, ssaa4 ... (abab: 1 only)")
    p.add_argument("--seconds", type=float, default=10.0,
                   help="abab: seconds of timed frames each way (default 10)")
    p.add_argument("--rounds", type=int, default=ROUNDS, help=f"beside: rounds a block (default {ROUNDS})")
    p.add_argument("--repeats", type=int, default=REPEATS,
                   help=f"beside: blocks of each condition (default {REPEATS}); aa: repetitions of each "
                        "configuration")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.study == "yardstick":
        return _yardstick_main(args)
    if args.study == "quantity":
        from bench.results.document import read_results
        if args.results is None:
            build_parser().error("quantity needs --results DIR")
        print(_quantity_text(quantity_study(read_results(args.results))))
        return 0
    if args.study == "predict":
        return _predict_study(args)
    if args.study == "first-draw":
        print(_first_draw_text(first_draw_study(args.model, size=args.size)))
        return 0
    if args.study == "aa":
        print(_aa_text(aa_study(args.model, reps=args.repeats, size=args.size)))
        return 0
    case = CaseSpec(args.model, args.size, args.lod, args.view, args.samples)
    if args.study == "abab":
        result = abab_against_sweep(case, seconds=args.seconds)
    else:
        result = beside_against_between(case, rounds=args.rounds, repeats=args.repeats)
    print(text(result))
    return 0


def _yardstick_main(args) -> int:
    """The yardstick's table on stdout (and --out JSON); a bad RUN is one line on stderr, exit 2."""
    import json
    import sys

    from bench.results.files import ShadebenchError, write_atomic
    if args.run is None:
        build_parser().error("yardstick needs RUN, a finished run's folder")
    if not 6 <= args.pairs <= MAX_PAIRS:
        build_parser().error(f"--pairs is {args.pairs}, needs 6 or more (a median with a 95% interval) and at most "
                             f"{MAX_PAIRS} (as --rounds)")
    if args.out is not None and args.out.resolve().is_relative_to(args.run.resolve()):
        print(f"error: --out {args.out} is inside the run's folder {args.run}, whose files are the run's own: "
              "write it elsewhere", file=sys.stderr)
        return 2
    try:
        result = yardstick.yardstick(args.run, pairs=args.pairs, alone=not args.no_alone, regions=args.regions)
    except ShadebenchError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(yardstick.text(result))
    if args.out is not None:
        write_atomic(args.out, json.dumps(result, indent=1, default=str).encode())
    return 0


def _predict_study(args) -> int:
    import json

    from . import predict_study
    if not args.runs:
        build_parser().error("predict needs --runs DIR ...")
    result = predict_study.study(args.runs)
    print(predict_study.text(result))
    if args.json is not None:
        args.json.write_text(json.dumps(predict_study.as_json(result), indent=1, default=str) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
