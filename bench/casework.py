"""A case's work after its timing: the metrics of its two pictures against the reference (split by cause and by
region) and its PNGs. Done beside the next case's timing, in a helper process, where the frames draw on a GPU;
here, between cases, on a software rasterizer (free_core says why).

On a GPU the timing keeps a CPU core busy only issuing frames and waiting; on a software rasterizer the frame
itself runs on the CPU, and work beside it widens the timing's intervals even where the rasterizer's threads
leave a core free (measured: free_core). The helper
process (bench.helper, sharing no GL state) keeps, per size and view, the reference and, per sampling, the finest
level's per-fragment picture, so that each is sent once.
"""
from __future__ import annotations

import os
import time
from concurrent.futures import Future
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import metrics
from .helper import Helper
from .images import save_png


@dataclass(frozen=True, eq=False)
class Reference:
    """The ground truth of one view at one size: the picture (h, w, 3) float64 in [0, 1], its highlights, and
    per region the (h, w) bool mask of the pixels its parts cover in it."""

    image: np.ndarray
    highlights: metrics.Highlights
    regions: dict = field(default_factory=dict)


@dataclass
class Job:
    """One case's pictures (mode -> (h, w, 3) uint8, each mode's last timed frame) and where its PNGs go.
    `view_key` (width, height, view) names the reference, `finest_key` (width, height, sampling, view) the finest
    level's per-fragment picture at this sampling; each array travels with the first job that needs it only."""

    images: dict
    view_key: tuple
    finest_key: tuple
    pictures: dict                          # vertex, fragment, diff -> PNG path
    reference: Reference | None = None
    finest: np.ndarray | None = None        # uint8
    parallel_flip: bool = True
    flip: bool = True                       # False: FLIP is measured later, where it is used (sweep.flip)


# What the helper process (or this one) keeps between jobs.
_REFERENCES: dict = {}
_FINEST: dict = {}
_SAMPLING_TERMS: dict = {}


def work(job: Job) -> tuple[dict, dict]:
    """The job's metrics per mode (accuracy) and the seconds spent: metrics, regions (within metrics),
    pictures."""
    start = time.perf_counter()
    if job.reference is not None:
        for key in [k for k in _REFERENCES if k[:2] != job.view_key[:2]]:  # a new size: drop the old one's
            _REFERENCES.pop(key)
        _REFERENCES[job.view_key] = job.reference
    if job.finest is not None:
        _FINEST[job.finest_key] = job.finest.astype(np.float64) / 255.0
        _SAMPLING_TERMS.pop(job.finest_key, None)
    reference = _REFERENCES[job.view_key]
    images = {mode: image.astype(np.float64) / 255.0 for mode, image in job.images.items()}
    spent = {"regions": 0.0}
    flip = None if not job.flip else "parallel" if job.parallel_flip else "serial"
    out = accuracy(images, reference, _FINEST[job.finest_key], _sampling_term(job.finest_key, reference), spent,
                   flip=flip)
    spent["metrics"] = time.perf_counter() - start
    start = time.perf_counter()
    for mode in ("vertex", "fragment"):
        save_png(job.pictures[mode], images[mode])
    save_png(job.pictures["diff"], metrics.difference_heatmap(images["vertex"], images["fragment"]))
    spent["pictures"] = time.perf_counter() - start
    return out, spent


def _sampling_term(key: tuple, reference: Reference) -> float:
    """Per-fragment at the finest level with this sampling against the reference: one value per view."""
    if key not in _SAMPLING_TERMS:
        found = reference.highlights
        ssim = metrics.ssim_map(_FINEST[key], reference.image)
        _SAMPLING_TERMS[key] = metrics.masked_mean(ssim, found.mask, empty_reason=found.reason).value
    return _SAMPLING_TERMS[key]


def accuracy(images: dict, reference: Reference, finest_fragment: np.ndarray, sampling: float,
             spent: dict | None = None, *, flip: str | None = "parallel") -> dict:
    """Per mode: the error against the reference (whole, highlights, PSNR, FLIP) and the highlight SSIM split by
    cause, each on the reference's highlight mask:
    shading  : this picture against per-fragment at the same level and samples (1 for per-fragment);
    geometry : per-fragment at this level against per-fragment at the finest level, same samples;
    sampling : per-fragment at the finest level with these samples against the reference (given: it is the
      same for every level).
    bounded_by names the cause with the lowest of the three. The region metrics' time is added to
    spent["regions"]. FLIP runs on two cores ("parallel": metrics.flip_each), one ("serial"), or not at all
    (None: flip_ref NaN, measured later where it is used: bench.sweep.flip)."""
    found = reference.highlights
    fragment = images["fragment"]
    pair = metrics.ssim_map(images["vertex"], fragment)
    shading = {"vertex": metrics.masked_mean(pair, found.mask, empty_reason=found.reason).value, "fragment": 1.0}
    geometry = metrics.masked_mean(metrics.ssim_map(fragment, finest_fragment), found.mask,
                                   empty_reason=found.reason).value
    pictures = list(images.values())
    flips = [float("nan")] * len(pictures) if flip is None else metrics.flip_each(reference.image, pictures) \
        if flip == "parallel" else [metrics.flip(reference.image, p) for p in pictures]
    out = {}
    for (mode, image), flip in zip(images.items(), flips):
        ref_map = metrics.ssim_map(image, reference.image)
        total = metrics.masked_mean(ref_map, found.mask, empty_reason=found.reason)
        causes = {"shading": shading[mode] if found.pixels else float("nan"), "geometry": geometry,
                  "sampling": sampling}
        finite = {c: v for c, v in causes.items() if np.isfinite(v)}
        start = time.perf_counter()
        regions = {name: _region(name, mask, found, ref_map, pair if mode == "vertex" else None)
                   for name, mask in reference.regions.items()}
        if spent is not None:
            spent["regions"] = spent.get("regions", 0.0) + time.perf_counter() - start
        out[mode] = {"regions": regions, "ssim_pair": float(pair.mean()), "ssim_ref": float(ref_map.mean()),
                     "ssim_highlight_ref": total.value,
                     **{f"ssim_highlight_{c}": v for c, v in causes.items()},
                     "bounded_by": min(finite, key=finite.get) if finite else "",
                     "psnr_ref": metrics.psnr(reference.image, image), "flip_ref": flip,
                     "highlight_pixels": total.pixels, "highlight_threshold": found.threshold,
                     "highlight_note": total.reason}
    return out


def _region(name: str, mask: np.ndarray, found: metrics.Highlights, ref_map, pair_map) -> dict:
    """A region's highlight SSIMs against the reference and against per-fragment (pair_map None: this is the
    per-fragment picture, 1), on the region's pixels that are highlights; NaN with the reason where the region
    is not visible or holds no highlight."""
    pixels = int(mask.sum())
    inside = mask & found.mask
    reason = (f"region {name} is not visible in this view" if not pixels else
              f"region {name} holds no highlight in this view" if not inside.any() else "")
    reason = reason or found.reason
    total = metrics.masked_mean(ref_map, inside, empty_reason=reason)
    if pair_map is None:
        shading = 1.0 if total.pixels else float("nan")
    else:
        shading = metrics.masked_mean(pair_map, inside, empty_reason=reason).value
    return {"ssim_highlight_ref": total.value, "ssim_highlight_shading": shading, "pixels": pixels,
            "highlight_pixels": total.pixels, "note": total.reason}


def free_core(gl_renderer: str, software: bool) -> tuple[bool, str]:
    """Whether a case's work can go beside the timing on this machine, and why (recorded in results.json).
    Never on a software rasterizer: work beside the timing widens the cost ratio's interval several times over,
    though the frames draw on another core, since the two share the memory bandwidth and caches the rasterizer
    needs (`python -m bench.studies beside`; docs/MEASUREMENTS.md, free_core)."""
    cores = os.cpu_count() or 1
    if cores < 2:
        return False, "one CPU core: the work waits for the timing"
    if software:
        return False, (f"{gl_renderer} draws on the CPU: work beside the timing widens its intervals (README "
                       "\"Timing\"), so it runs between cases")
    return True, f"{gl_renderer} draws on its own device; {cores} CPU cores"


class CaseWork:
    """Where the jobs run: a helper process beside the timing (`beside`), or here. submit() returns a Future of
    work(job); arrays already sent are not sent again."""

    def __init__(self, beside: bool, *, flip: bool = True):
        self.beside, self.flip = beside, flip
        self._helper = Helper() if beside else None
        self._sent: set = set()

    def submit(self, images: dict, view_key: tuple, finest_key: tuple, pictures: dict, reference: Reference,
               finest: np.ndarray) -> Future:
        job = Job(images, view_key, finest_key, {k: Path(v) for k, v in pictures.items()},
                  parallel_flip=not self.beside, flip=self.flip)
        # work() keeps one size's references: a job of another size sends its own again
        self._sent = {s for s in self._sent if s[0] != "view" or s[1][:2] == view_key[:2]}
        if ("view", view_key) not in self._sent:
            job.reference = reference
            self._sent.add(("view", view_key))
        if ("finest", finest_key) not in self._sent:
            job.finest = finest
            self._sent.add(("finest", finest_key))
        if self._helper is not None:
            return self._helper.submit(work, job)
        done: Future = Future()
        done.set_result(work(job))
        return done

    def close(self) -> None:
        if self._helper is not None:
            self._helper.close()
            self._helper = None

    def __enter__(self) -> "CaseWork":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
