"""FLIP where it is used: the accuracy pass leaves FLIP out (flip-evaluator is slow, and no answer rests on it:
docs/MEASUREMENTS.md, FLIP where it is used); here it is measured for the configurations the answer
depends on, whose rows the report's tables and the gate show. A placed row's flip_ref stays NaN: its
timing_stop, 'placed', says why."""
from __future__ import annotations

import math
import time
from dataclasses import replace

from reports import pictures
from bench.analysis.dependence import Dependence
from bench.results.schema import render_name

from .. import metrics
from .plan import Run


def flip_where_used(run: Run, dependence: Dependence) -> None:
    """flip_ref of every row the answer depends on (dependence.timed) that lacks it, case by case (both modes of
    a case on two cores: metrics.flip_each), from the case's PNGs (the exact 8-bit pictures the metrics had)
    against the run's float reference; the seconds count as metrics (wall_seconds flip)."""
    store = run.store
    cases: dict = {}
    for r in store.rows:
        key = (r.mode, r.lod, r.sampling, r.width, r.height)
        if key in dependence.timed and not math.isfinite(r.accuracy.flip_ref):
            cases.setdefault(r.case, []).append(r)
    start = time.perf_counter()
    found: dict = {}
    for rows in cases.values():
        reference = run.references.get(rows[0].size, {}).get(rows[0].view)
        shots = [pictures.picture(store.folder / "renders" / render_name(
            r.mode, lod=r.lod, sampling=r.sampling, view=r.view, size=r.size)) for r in rows]
        if reference is None or any(s is None for s in shots):
            continue  # a resumed run without this size's references, or a picture gone: left NaN
        for r, value in zip(rows, metrics.flip_each(reference.image, shots)):
            found[r.key] = value
    if found:
        store.update_rows([replace(r, accuracy=replace(r.accuracy, flip_ref=found[r.key])) if r.key in found else r
                           for r in store.rows])
    store.spend("flip", time.perf_counter() - start)
