"""The run, accuracy first: every case's pictures, metrics and probe frames, size by size and sampling by sampling,
saved as each finishes; then the crossover search, the first pass of the cases the answer depends on
(bench.sweep.timed), FLIP where it is used, the race, the ablation and the answer."""
from __future__ import annotations

import time
from collections import namedtuple
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

from reports.html import write_answer
from bench.results.document import WallSeconds
from bench.results.schema import KEY
from shading import MODES, GLContext, Renderer

from .. import costmodel
from ..casework import CaseWork
from ..progress import Progress
from ..store import ResultsStore, claim
from .ablation import run_ablation
from .cases import PendingCase, SizeContext, accuracy_case, save_done
from .config import RunConfig
from .flip import flip_where_used
from .plan import Run, prepare
from .race import race_open
from .references import draw_references
from .search import search_crossovers, searched_levels
from .timed import first_pass, plan_record, plan_timing

# The run ------------------------------------------------------------------------------------------------------
def run_sweep(config: RunConfig, *, log=print, gl: GLContext | None = None, then=None) -> Path:
    """Run the sweep into config.out; returns the folder. Rows are saved as each case finishes; answer.json is
    written at the end. `gl`: a context to draw with, which stays open (a suite worker's, made once per
    process); default: one made and closed here. `then(folder)`: work on the finished folder while the run still
    holds its lock (the CLI's report: a --force run started meanwhile would get the old run's pages)."""
    started = time.perf_counter()
    config = replace(config, out=Path(config.out).expanduser().absolute())  # the helper writes there too
    lock = claim(config.out, resume=config.resume, force=config.force)  # refuse a busy folder before any work
    try:
        if gl is not None:
            folder = _sweep(config, started, lock, log, gl)
        else:
            with GLContext() as own:
                folder = _sweep(config, started, lock, log, own)
        if then is not None:
            then(folder)
        return folder
    finally:
        lock.close()


def _sweep(config: RunConfig, started: float, lock, log, gl: GLContext) -> Path:
    sweep = prepare(config, gl)
    # The store writes under run_sweep's lock, which run_sweep releases (after its `then`), not the store.
    store = ResultsStore(config.out, sweep.header, resume=config.resume, force=config.force, lock=lock)
    with CaseWork(sweep.header.case_work.beside_timing, flip=config.time_all) as work:
        todo = [Planned(*k) for k in sweep.header.planned if k not in store.done]
        if config.resume:
            log(f"resume: {len(store.rows)} rows kept, {len(todo) // 2} case(s) to run")
        run = Run(gl, config, sweep, store, work, Progress(len(todo) // 2, "accuracy"), log)
        run.searched.extend(searched_levels(run))  # a resumed run's searched levels (bench.sweep.search)
        for size in sweep.sizes:  # accuracy first: every case's pictures, metrics and probe frames
            _run_size(run, size, todo)
        if config.search:
            _predict(run)
        search_crossovers(run)
        if config.phase == "accuracy":  # a suite's first task of a slice: its timing is planned over the model
            return store.folder
        dependence = plan_timing(run)
        store.set_plan(plan_record(dependence, config.time_all))
        first_pass(run, dependence)
        if not config.time_all:
            flip_where_used(run, dependence)
    race_open(run)
    if config.ablate:
        store.set_ablation(run_ablation(run))
    _finish(run, started)
    return store.folder


def _predict(run: Run) -> None:
    """The seed question's crossover predicted from the ladder and the scene (bench.predict, no GL draw), stored
    before the search so that the run's document has the prediction beside what it measures."""
    from ..predict import PredictError, predict, prediction_record, prediction_words
    sweep, start = run.sweep, time.perf_counter()
    try:
        doc = predict(sweep.levels, sweep.scene, sweep.sizes, [s.name for s in sweep.samplings], sweep.model,
                      frame=sweep.bounds)
    except PredictError as e:
        import warnings
        warnings.warn(f"no prediction of the crossover: {e}", stacklevel=2)
        return
    record = prediction_record(doc, time.perf_counter() - start)
    run.store.set_prediction(record)
    for c in record.crossovers:
        run.log(f"prediction ({c.sampling}, {c.width}x{c.height}): {prediction_words(c.as_json())} "
                f"({record.seconds:.1f} s, no GL draw)")


#: A planned case row: its key fields (bench.results.schema.KEY) by name.
Planned = namedtuple("Planned", KEY)


def _pending(todo: list[Planned], **match) -> list[Planned]:
    """The planned case rows still to run that match every given key field."""
    return [c for c in todo if all(getattr(c, k) == v for k, v in match.items())]


def _run_size(run: Run, size: tuple[int, int], todo: list[Planned]) -> None:
    """The accuracy of every case of one size: its references (kept for the run: the crossover search and FLIP
    measure against them too), then sampling by sampling."""
    with _spending(run.store, "references"):
        references = draw_references(run, size)
    run.references[size] = references
    context = SizeContext(size, references)
    for sampling in run.sweep.samplings:
        # A resumed run whose accuracy pass of this sampling is done still draws the finest level's pictures when
        # it searches: the crossover search measures its levels' geometry term against them.
        if _pending(todo, sampling=sampling.name, width=size[0], height=size[1]) or run.config.search:
            _run_sampling(run, context, sampling, todo)


def _run_sampling(run: Run, context: SizeContext, sampling, todo: list[Planned]) -> None:
    """Every case of one size and sampling, finest level first: its per-fragment pictures are what the other
    levels' geometry term is measured against. Each case's work (metrics, PNGs) may run beside the next case's
    drawing; its rows are saved when it is done, in order."""
    w, h = context.size
    sweep = run.sweep
    context.finest = {}
    queue: list[PendingCase] = []
    with Renderer(run.gl, sweep.scene.with_resolution(w, h), context.size, sampling) as renderer:
        try:
            for level in reversed(sweep.levels):
                pending = sorted({c.view for c in _pending(todo, lod=level.label, sampling=sampling.name,
                                                            width=w, height=h)})
                finest = level is sweep.finest
                if not pending and not finest:
                    continue
                with renderer.upload(level.model, sweep.bounds) as mesh:
                    if finest:
                        for v in (v for v in sweep.views if v not in pending):
                            renderer.draw(mesh, "fragment", v)
                            context.finest[v] = renderer.read_u8("fragment").copy()
                    for v in pending:  # the mesh's first case probes its first draws further (cases.probe)
                        queue.append(accuracy_case(run, context, renderer, (level, mesh), v, first=v == pending[0]))
                        save_done(run, queue, block=False)
            save_done(run, queue, block=True)
            run.finest[(context.size, sampling.name)] = dict(context.finest)
        finally:
            save_done(run, queue, block=False, after_error=True)


def _finish(run: Run, started: float) -> None:
    store, config, log = run.store, run.config, run.log
    store.set_spent("total", time.perf_counter() - started)
    if store.wall.timed_frames > 0:
        log(wall_line(store.wall, store.results.case_work.beside_timing))
        short = [r for r in store.rows if r.mode == "fragment" and not r.timing.placed
                 and not r.timing.precision <= r.timing.precision_target]
        if short:
            log(f"{len(short)} case(s) did not reach the +-{100 * config.plan.precision:g}% precision asked for "
                f"within their {config.plan.budget:g} s budget (the report lists them)")
    store.set_cost_model(costmodel.fit_rows(store.rows, MODES))
    store.finish()
    write_answer(store.folder, store.results)


def wall_line(spent: WallSeconds, beside: bool) -> str:
    """Where a run's wall time went, in one line (results.json wall_seconds)."""
    parts = ", ".join(f"{k.replace('_', ' ')} {getattr(spent, k):.1f} s" for k in
                      ("untimed_frames", "accuracy_frames", "references", "ladder", "search", "flip"))
    work = (f"metrics and pictures {spent.metrics + spent.pictures:.1f} s beside the timing (waited for "
            f"{spent.metrics_waited:.1f} s)" if beside else
            f"metrics {spent.metrics:.1f} s, pictures {spent.pictures:.1f} s")
    return (f"wall time {spent.total:.0f} s, {spent.ratio:.2f}x the {spent.timed_frames:.0f} s of timed frames; "
            f"besides those: {parts}, {work} (regions, within references and metrics, {spent.regions:.1f} s)")


@contextmanager
def _spending(store: ResultsStore, what: str):
    """Add the wall time of the block to the run's wall_seconds[what] (ResultsStore.spend)."""
    start = time.perf_counter()
    try:
        yield
    finally:
        store.spend(what, time.perf_counter() - start)

