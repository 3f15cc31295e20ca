"""One case: both modes and the calibration draw timed in interleaved rounds, and the case's rows."""
from __future__ import annotations

from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field

from reports.rows import CaseRow
from reports.schema import render_name
from shading import MODES, Renderer
from shading import calibration as calibration_draw
from ..timing import TimingPlan, measure_interleaved, rounds
from .config import SOFTWARE_RENDERERS


@dataclass
class SizeContext:
    """What every case of one size shares: the references per view, the calibration draw, and the finest level's
    per-fragment picture per view (uint8) at the sampling being run."""

    size: tuple[int, int]
    references: dict
    calibration: object
    finest: dict = field(default_factory=dict)


@dataclass
class PendingCase:
    """A case timed, its work (casework.work: the accuracy of each mode's picture) not yet done: each mode's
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


def case_frames(renderer, mesh, view: int, calibration, gpu_time: bool = False) -> list:
    """The one set-up of a case's timed draws, for the sweep, its race, the timing studies and `batches`: each
    mode's frame prepared before the clock (Renderer.prepare) and timed_frame, then the calibration draw."""
    return [timed_frame(renderer, renderer.prepare(mesh, mode, view), gpu_time) for mode in MODES] + \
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


def _case(run, context: SizeContext, renderer, mesh, level, view: int) -> PendingCase:
    """Both modes and the calibration draw timed in interleaved rounds (run: the sweep's plan.Run; the renderer
    draws the run's sampling at the context's size, the mesh is the level's); the pictures are each mode's last
    timed frame. Returns the two modes' columns without their metrics and the Future of the case's work."""
    config, store, sampling = run.config, run.store, renderer.sampling
    gpu_note = _gpu_note(renderer.gl.renderer)
    frames = case_frames(renderer, mesh, view, context.calibration, not gpu_note)
    timing = measure_interleaved(frames, config.plan, clock=config.clock)
    images = {mode: renderer.read_u8(mode).copy() for mode in MODES}
    if level is run.sweep.finest:
        context.finest[view] = images["fragment"]
    store.spend("timed_frames", timing.timed_s)
    store.spend("untimed_frames", timing.untimed_s)
    (w, h), lod = context.size, level.label
    pictures = {kind: store.folder / "renders" / render_name(kind, lod=lod, sampling=sampling.name, view=view,
                                                             size=(w, h)) for kind in (*MODES, "diff")}
    future = run.work.submit(images, (w, h, view), (w, h, sampling.name, view), pictures,
                             context.references[view], context.finest[view])
    common = {"model": store.results.model, **_level_columns(level), "sampling": sampling.name,
              "samples": sampling.samples, "shaded_samples": sampling.shaded_samples, "view": view,
              "view_name": renderer.scene.views[view].name, "width": w, "height": h,
              "effects": renderer.effects(mesh).label(), **_timing_columns(timing, config.plan),
              **dict(config.row_tags)}
    return PendingCase({mode: _mode_row(common, mode, index, timing, renderer, gpu_note)
                        for index, mode in enumerate(MODES)}, future)


def _mode_row(common: dict, mode: str, index: int, timing, renderer, gpu_note: str) -> dict:
    """One mode's row of a case: its raw samples and the columns computed from them (bench.timing.rounds)."""
    raw = rounds.raw_lists(timing, index)
    other = [s * 1e3 for s in timing.samples[1 - index]]
    return {**common, "mode": mode, "lead_in": timing.lead_in[index], "submit_ms": renderer.submit_s[mode] * 1e3,
            **rounds.columns(raw, timing.batch, gpu_note, other), **raw.as_dict(), "rounds_raced": 0}


def _timing_columns(timing, plan: TimingPlan) -> dict:
    """How the case was timed in the first pass: its batch, whether the calibration draw had lead-in frames,
    why it stopped, and the precision asked for (the precision reached is computed with the other columns)."""
    return {"batch": timing.batch, "calibration_lead_in": timing.lead_in[2], "timing_stop": timing.stop,
            "precision_target": plan.precision}


def _level_columns(level) -> dict:
    return {"lod": level.label, "fraction": level.fraction, "method": level.method,
            "triangles": level.achieved_triangles, "vertices": level.vertices,
            "geometric_error": level.hausdorff_max, "geometric_error_mean": level.hausdorff_mean}


def _gpu_note(gl_renderer: str) -> str:
    if SOFTWARE_RENDERERS.search(gl_renderer or ""):
        return f"no GPU time: {gl_renderer} is a software rasterizer, its timer query times no GPU work"
    return ""
