"""One case: its pictures and a probe of its frame time (the accuracy pass), its timed draws as the one set-up the
sweep, the race, the studies and `batches` share, and its rows timed in rounds (the first pass)."""
from __future__ import annotations

import time
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field

from bench.results.rows import CaseRow
from bench.results.schema import render_name
from shading import MODES, Renderer
from shading import calibration as calibration_draw
from ..timing import TimingPlan, rounds
from bench.analysis.dependence import PROBE_ALONE, PROBE_FRAMES

from .config import SOFTWARE_RENDERERS


@dataclass
class SizeContext:
    """What every case of one size shares: the references per view, and the finest level's per-fragment picture
    per view (uint8) at the sampling being run."""

    size: tuple[int, int]
    references: dict
    finest: dict = field(default_factory=dict)


@dataclass
class PendingCase:
    """A case drawn, its work (casework.work: the accuracy of each mode's picture) not yet done: each mode's
    columns so far and the Future of the work."""

    columns: dict                       # mode -> the mode's row without its accuracy
    future: object

    def rows(self, accuracy: dict) -> list[CaseRow]:
        """The case's typed rows (vertex, fragment), with the accuracy the work gave each mode."""
        return [CaseRow.from_columns({**self.columns[mode], **accuracy[mode]}, where=f"the {mode} row")
                for mode in MODES]


def timed_frame(renderer, prepared, gpu_time: bool = False):
    """The callable a timing round calls: a prepared frame (Renderer.prepare, made before the clock) drawn and
    waited for, so that the clock holds the frame only; with gpu_time, inside the renderer's one reused timer
    query, returning its GPU nanoseconds."""
    finish = renderer.finish
    query = renderer.timer_query() if gpu_time else None
    if query is None:
        def run():
            prepared.draw()
            finish()
        return run

    def run_with_query():
        with query:
            prepared.draw()
            finish()
        return int(query.elapsed)
    return run_with_query


def case_frames(renderer, mesh, view: int, calibration, gpu_time: bool = False, *, modes: tuple = MODES) -> list:
    """The one set-up of a case's timed draws, for the sweep, its race, the timing studies and `batches`: each
    mode's frame (of `modes`, vertex first) prepared before the clock (Renderer.prepare) and timed_frame, then
    the calibration draw."""
    return [timed_frame(renderer, renderer.prepare(mesh, mode, view), gpu_time) for mode in modes] + \
        [calibration.frame]


@dataclass(frozen=True)
class CaseSpec:
    """One case as a study or a benchmark names it: a model (as --model names it) at level `lod` (a fraction),
    one picture size, view and sampling, in a scene (None: the default one)."""

    model: str = "builtin:car"
    size: tuple[int, int] = (640, 360)
    lod: float = 1.0
    view: int = 0
    sampling: str = "1"
    scene: object = None


@dataclass(frozen=True)
class OpenCase:
    """A case set up as the sweep sets it up (open_case): its renderer and uploaded mesh, its timed frames
    (case_frames), and what it is (info: model, level, triangles, view, sampling, size, renderer)."""

    renderer: object
    mesh: object
    frames: list
    info: dict


@contextmanager
def open_case(spec: CaseSpec, gl=None):
    """The case of `spec` set up as the sweep sets one up: the model loaded, its level built (meshes.lod_ladder),
    a Renderer of the sampling at the size, the level uploaded in the original's framing, the calibration draw;
    yields an OpenCase. Without `gl` it makes the context, after steady_software_rasterizer (LP_NUM_THREADS=1
    unless set)."""
    import meshes
    from shading import GLContext, Scene, load_scene
    from shading.sampling import parse_sampling

    from ..environment import steady_software_rasterizer
    with ExitStack() as stack:
        if gl is None:
            steady_software_rasterizer()
            gl = stack.enter_context(GLContext())
        scene = load_scene(spec.scene) if spec.scene else Scene()
        source = meshes.load(spec.model)
        level = meshes.lod_ladder(source, [spec.lod])[0]
        renderer = stack.enter_context(Renderer(gl, scene.with_resolution(*spec.size), spec.size,
                                                parse_sampling(spec.sampling)))
        mesh = stack.enter_context(renderer.upload(level.model, source.frame[:2]))
        calibration = stack.enter_context(calibration_draw.Calibration(gl, spec.size))
        info = {"model": source.name, "lod": level.label, "triangles": level.achieved_triangles, "view": spec.view,
                "sampling": spec.sampling, "width": spec.size[0], "height": spec.size[1], "renderer": gl.renderer}
        yield OpenCase(renderer, mesh, case_frames(renderer, mesh, spec.view, calibration), info)


#: A mesh's first draw in a mode costs more than its later frames (buffers bound, the shader's first run), a later
#: view's draw does not: so a mesh's first draw in a mode is probed by up to PROBE_FRAMES more frames in
#: PROBE_SECONDS, unless it takes PROBE_ALONE or more; a later view's picture draw is its own probe
#: (docs/MEASUREMENTS.md, PROBE_SECONDS).
PROBE_SECONDS = 0.3


def probe(frame, clock, more: bool = True) -> tuple[list[float], float]:
    """Draw a prepared frame (its picture), timed: with `more` (a mesh's first draw in this mode) and under
    PROBE_ALONE, then up to PROBE_FRAMES more frames, each timed. Returns the probe of its frame time (seconds:
    the picture's draw alone, or the frames after it) and the seconds all of them took."""
    start = clock()
    frame()
    warm = clock() - start
    if warm >= PROBE_ALONE or not more:
        return [warm], warm
    out = []
    for _ in range(max(1, min(PROBE_FRAMES, int(PROBE_SECONDS / max(warm, 1e-9))))):
        start = clock()
        frame()
        out.append(clock() - start)
    return out, warm + sum(out)


def accuracy_case(run, context: SizeContext, renderer, uploaded: tuple, view: int, first: bool = True) -> PendingCase:
    """One case's pictures of `uploaded` (the level, and its mesh as the renderer holds it), each mode's draw its
    probe, probed further where it is the mesh's `first` draw in that mode (`probe`), submitted to the case work
    for its metrics and PNGs; its rows, until the first pass times it, are placed: their frame time the probe."""
    config, store, sampling = run.config, run.store, renderer.sampling
    level, mesh = uploaded
    note = gpu_note(renderer.gl.renderer)
    images, probes = {}, {}
    for mode in MODES:  # each mode drawn warm, probed, read back
        probes[mode], seconds = probe(timed_frame(renderer, renderer.prepare(mesh, mode, view)), config.clock,
                                      first)
        store.spend("accuracy_frames", seconds)
        images[mode] = renderer.read_u8(mode).copy()
    if level is run.sweep.finest:
        context.finest[view] = images["fragment"]
    (w, h), lod = context.size, level.label
    pictures = {kind: store.folder / "renders" / render_name(kind, lod=lod, sampling=sampling.name, view=view,
                                                             size=(w, h)) for kind in (*MODES, "diff")}
    future = run.work.submit(images, (w, h, view), (w, h, sampling.name, view), pictures,
                             context.references[view], context.finest[view])
    common = {"model": store.results.model, **_level_columns(level), "sampling": sampling.name,
              "samples": sampling.samples, "shaded_samples": sampling.shaded_samples, "view": view,
              "view_name": renderer.scene.views[view].name, "width": w, "height": h,
              "effects": renderer.effects(mesh).label(), **dict(config.row_tags)}
    return PendingCase({mode: {**common, "mode": mode, "submit_ms": renderer.submit_s[mode] * 1e3,
                               **rounds.placed([s * 1e3 for s in probes[mode]], note)} for mode in MODES},
                       future)


def timed_rows(rows: list[CaseRow], timing, plan: TimingPlan, gpu_note: str, members=None) -> list[CaseRow]:
    """The rows of the configurations the timing timed, in its frame order (members: (case key, mode) per frame;
    None: one case's rows, vertex first), with the timing's rounds as their timing columns (bench.timing.rounds):
    the first pass of the configurations the answer depends on."""
    members = members or [(None, r.mode) for r in rows]
    raws = rounds.drawn_raws(timing, members)
    out = []
    for index, row in enumerate(rows):
        other = rounds.partner(members, index)
        columns = {**rounds.columns(raws[index], timing.batch, gpu_note,
                                    raws[other].samples_ms if other is not None else ()),
                   **raws[index].as_dict(), "batch": timing.batch, "lead_in": timing.lead_in[index],
                   "calibration_lead_in": timing.lead_in[len(members)], "timing_stop": timing.stop,
                   "precision_target": plan.precision, "rounds_raced": 0}
        out.append(row.with_timing(columns))
    return out


def _level_columns(level) -> dict:
    return {"lod": level.label, "fraction": level.fraction, "method": level.method,
            "triangles": level.achieved_triangles, "vertices": level.vertices,
            "geometric_error": level.hausdorff_max, "geometric_error_mean": level.hausdorff_mean}


def gpu_note(gl_renderer: str) -> str:
    if SOFTWARE_RENDERERS.search(gl_renderer or ""):
        return f"no GPU time: {gl_renderer} is a software rasterizer, its timer query times no GPU work"
    return ""


def save_done(run, queue: list[PendingCase], *, block: bool, after_error: bool = False, progress=None) -> None:
    """Save, in order, the cases at the head of the queue whose work is done (block: wait for all of them), a
    step of `progress` each (default the run's). After an error only what is already done is kept; a failed job
    is not raised again."""
    store = run.store
    while queue and (block or queue[0].future.done()):
        future = queue[0].future
        if after_error and (future.cancelled() or future.exception() is not None):
            return
        start = time.perf_counter()
        accuracy, seconds = future.result()
        store.spend("metrics_waited", time.perf_counter() - start)
        for key in ("metrics", "regions", "pictures"):
            store.spend(key, seconds[key])
        vertex, fragment = rows = queue.pop(0).rows(accuracy)
        run.store.add(rows)
        (progress or run.progress).step(
            f"{vertex.lod} {vertex.sampling} view {vertex.view} {vertex.width}x{vertex.height}: highlight SSIM vertex "
            f"{vertex.accuracy.ssim_highlight_ref:.3f} fragment {fragment.accuracy.ssim_highlight_ref:.3f}, probe "
            f"{vertex.timing.frame_ms:.1f} and {fragment.timing.frame_ms:.1f} ms")
