"""What a sweep is asked to run (RunConfig) and its defaults: the quick and the full timing plans, the run's
timing budget, the reference's supersampling."""
from __future__ import annotations

import re
import time
from dataclasses import dataclass, field
from pathlib import Path

from meshes.lod import DEFAULT_METHOD, DEFAULT_TARGETS
from reports import analysis
from shading.sampling import DEFAULT_SAMPLINGS

from ..timing import TimingPlan

QUICK_LODS = (0.05, 0.25, 1.0)
QUICK_SIZE = (640, 360)
QUICK_SAMPLINGS = ("1", "ssaa4")
#: The first pass of the quick sweep: the same precision as the full sweep's, on a smaller budget a case; and
#: the whole quick run's seconds of timed frames, first pass and racing (60 s of wall time on this kind of
#: machine: README "Timing").
QUICK_PLAN = TimingPlan(budget=0.7)
QUICK_TOTAL_BUDGET = 22.0
#: The full sweep's first pass: each case until its cost ratio is known to +-2% (95%), at most 3 s of timed
#: frames a case once min_rounds rounds are in (a 6 s frame of x16 with MSAA on a software rasterizer has just
#: those); then racing, the run's timed frames up to TOTAL_PER_BUDGET times the first pass's budget a case.
DEFAULT_PLAN = TimingPlan(budget=3.0)
TOTAL_PER_BUDGET = 2.0
#: The reference: per-fragment, finest level, REFERENCE_FACTOR^2 shaded samples a pixel; and the denser
#: picture it is checked against.
REFERENCE_FACTOR = 4
CHECK_FACTOR = 8
#: Renderers whose timer queries time no GPU (software rasterizers): gpu_ms is NaN there.
SOFTWARE_RENDERERS = re.compile(r"llvmpipe|softpipe|swrast|software", re.IGNORECASE)


@dataclass
class RunConfig:
    model: str = "builtin:car"
    scene: Path | None = None
    out: Path = Path("out")
    sizes: list | None = None           # [(w, h)], default: the scene's resolution
    lods: tuple = DEFAULT_TARGETS
    method: str = DEFAULT_METHOD
    samplings: tuple = DEFAULT_SAMPLINGS
    targets: tuple = analysis.TARGETS
    plan: TimingPlan = field(default_factory=lambda: DEFAULT_PLAN)
    total_budget: float | None = None   # seconds of timed frames for the run (None: TOTAL_PER_BUDGET x budget a case)
    reference_factor: int = REFERENCE_FACTOR   # the reference has reference_factor^2 shaded samples a pixel
    check_factor: int = CHECK_FACTOR           # the denser picture the reference is checked against; 0: none
    resume: bool = False
    force: bool = False                 # replace a run already in `out` (its files move aside)
    frame: str = "body"                 # what the camera frames: "body" (meshes.framing) or "all" parts
    ablate: bool = False
    row_tags: dict = field(default_factory=dict)  # extra columns on every row (a suite's worker and host)
    clock: object = time.perf_counter

    @classmethod
    def quick(cls, **kwargs) -> "RunConfig":
        base = dict(lods=QUICK_LODS, sizes=[QUICK_SIZE], plan=QUICK_PLAN, samplings=QUICK_SAMPLINGS,
                    total_budget=QUICK_TOTAL_BUDGET)
        base.update({k: v for k, v in kwargs.items() if v is not None})
        return cls(**base)
