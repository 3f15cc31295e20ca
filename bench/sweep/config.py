"""What a sweep is asked to run (RunConfig) and its defaults: the quick and the full timing plans, the run's
timing budget, the reference's supersampling."""
from __future__ import annotations

import json
import math
import re
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Callable

from meshes import FRAMINGS, limits
from meshes.lod import DECIMATORS, DEFAULT_METHOD, DEFAULT_LEVELS
from bench.analysis import findings
from bench.results.schema import is_target
from shading.sampling import DEFAULT_SAMPLINGS

from ..errors import BenchError
from ..timing import MIN_ROUNDS, TimingPlan
from ..values import MAX_LEVEL, MIN_LEVEL



@dataclass(frozen=True)
class QuickPlan:
    """The quick sweep, one definition for `run --quick` and a suite's `quick = true`: three levels, one size,
    samplings 1 and 2x2 SSAA; its first pass at the full sweep's precision on a smaller budget a case; and the
    whole quick run's seconds of timed frames, first pass and racing (about a minute of wall time:
    docs/MEASUREMENTS.md, QuickPlan), which a suite shares out among a model's slices in proportion to their cases."""

    levels: tuple[float, ...] = (0.05, 0.25, 1.0)
    size: tuple[int, int] = (640, 360)
    samplings: tuple[str, ...] = ("1", "ssaa4")
    plan: TimingPlan = TimingPlan(budget=0.7)
    total_budget: float = 22.0
    #: The quick sweep is the gates' (.ci/run): every case timed in rounds, so that each is compared case by case,
    #: on the grid's levels alone (no crossover search: its minute holds the grid).
    time_all: bool = True
    search: bool = False


QUICK = QuickPlan()
#: How much of a run a RunConfig asks for: everything, or the accuracy pass alone (bench.suite plans a model's
#: timing over all its slices' accuracy).
PHASES = ("all", "accuracy")
#: The full sweep's first pass: each case until its cost ratio is known to +-2% (95%), at most 3 s of timed
#: frames a case once min_rounds rounds are in (the slowest frames of a software rasterizer have just those:
#: docs/MEASUREMENTS.md, DEFAULT_PLAN); then racing, the run's timed frames up to TOTAL_PER_BUDGET times the
#: first pass's budget a case.
DEFAULT_PLAN = TimingPlan(budget=3.0)
TOTAL_PER_BUDGET = 2.0
#: The reference: per-fragment, finest level, REFERENCE_FACTOR^2 shaded samples a pixel; and the denser
#: picture it is checked against.
REFERENCE_FACTOR = 4
CHECK_FACTOR = 8
#: Renderers whose timer queries time no GPU (software rasterizers): gpu_ms is NaN there.
SOFTWARE_RENDERERS = re.compile(r"llvmpipe|softpipe|swrast|software", re.IGNORECASE)


#: The clock a RunConfig names in to_dict(): the only one that travels as text.
_CLOCKS = {"time.perf_counter": time.perf_counter}


@dataclass(frozen=True)
class RunConfig:
    """What a sweep is asked to run, checked when built (one BenchError naming the field, what was found and the
    fix) and JSON-able (to_dict / from_dict). Sequences are kept as tuples: sizes as ((w, h), ...), row_tags as
    ((name, value), ...) pairs (a dict is taken and kept as its pairs)."""

    model: str = "builtin:car"
    scene: Path | None = None
    out: Path = Path("out")
    sizes: tuple[tuple[int, int], ...] | None = None   # default: the scene's resolution
    levels: tuple[float, ...] = DEFAULT_LEVELS
    method: str = DEFAULT_METHOD
    samplings: tuple[str, ...] = DEFAULT_SAMPLINGS
    targets: tuple[float, ...] = findings.TARGETS
    plan: TimingPlan = DEFAULT_PLAN
    total_budget: float | None = None   # seconds of timed frames for the run (None: TOTAL_PER_BUDGET x budget a case)
    reference_factor: int = REFERENCE_FACTOR   # the reference has reference_factor^2 shaded samples a pixel
    check_factor: int = CHECK_FACTOR           # the denser picture the reference is checked against; 0: none
    resume: bool = False
    force: bool = False                 # replace a run already in `out` (its files move aside)
    framing: str = "body"               # what the camera frames: "body" (meshes.framing) or "all" parts
    ablate: bool = False
    time_all: bool = False              # time every configuration in rounds (the gates' runs), not only those
                                        # the answer depends on (bench.analysis.dependence)
    search: bool = True                 # search the seed question's crossover between the grid's levels
    phase: str = "all"                  # "accuracy": stop after the accuracy pass and the search (a suite's
                                        # first task of a slice); "all": the whole run
    timed: tuple | None = None          # the configurations to time, (mode, lod, sampling, width, height) each:
                                        # a suite's plan over all of a model's slices (None: the run's own)
    refine: bool = False                # search each target's cheapest level between the grid's (bench.sweep.search)
    row_tags: tuple[tuple[str, object], ...] = ()  # extra columns on every row (a suite's worker and host)
    clock: Callable[[], float] = time.perf_counter

    def __post_init__(self):
        def keep(name, value):
            object.__setattr__(self, name, value)
        keep("scene", None if self.scene is None else Path(self.scene))
        keep("out", Path(self.out))
        if self.sizes is not None:
            keep("sizes", tuple(_size(s) for s in _sequence("sizes", self.sizes, "--sizes 640x360")))
            _nonempty("sizes", self.sizes, "give at least one WIDTHxHEIGHT (--sizes), or none for the scene's")
        keep("levels", tuple(_number("levels", v, f"give levels from {MIN_LEVEL:g} to {MAX_LEVEL:g} (--levels "
                                     "0.05,1)", low=MIN_LEVEL * (1 - 1e-12), high=MAX_LEVEL) for v in
                             _sequence("levels", self.levels, "--levels 0.05,1")))
        _nonempty("levels", self.levels, "give at least one level (--levels 0.05,0.25,1)")
        keep("samplings", tuple(_sequence("samplings", self.samplings, "--samples 1,ssaa4")))
        _nonempty("samplings", self.samplings, "give at least one sampling (--samples 1,msaa4,ssaa4)")
        if not all(isinstance(v, str) and v for v in self.samplings):
            _refuse("samplings", self.samplings, "give sampling names (--samples 1,msaa4,ssaa4)")
        keep("targets", tuple(_sequence("targets", self.targets, "--targets 0.9,0.95")))
        for v in self.targets:  # the one rule, the command line's and the document's
            if not is_target(v):
                _refuse("targets", v, "give highlight-SSIM targets in (0, 1] (--targets 0.9,0.95)")
        keep("row_tags", tuple(self.row_tags.items()) if isinstance(self.row_tags, dict) else
             tuple(tuple(pair) for pair in self.row_tags))
        if not all(len(pair) == 2 and isinstance(pair[0], str) for pair in self.row_tags):
            _refuse("row_tags", self.row_tags, "give (name, value) pairs")
        if not isinstance(self.model, str) or not self.model:
            _refuse("model", self.model, "give a model source (--model builtin:car)")
        if self.method not in DECIMATORS:
            _refuse("method", self.method, f"choose one of {', '.join(DECIMATORS)} (--method)")
        self._check_plan_and_flags()

    def _check_plan_and_flags(self) -> None:
        """The timing plan, the budgets, the factors, the flags and the clock: each refused with its fix."""
        if not isinstance(self.plan, TimingPlan):
            _refuse("plan", self.plan, "give a bench.timing.TimingPlan")
        if self.plan.min_rounds < MIN_ROUNDS:
            _refuse("plan", self.plan, f"min_rounds {self.plan.min_rounds} is under {MIN_ROUNDS}, the fewest rounds "
                                       f"whose median has a 95% interval; give min_rounds={MIN_ROUNDS} or more "
                                       f"(--rounds {MIN_ROUNDS})")
        frames = self.plan.min_rounds * self.plan.batch
        if frames > limits.MAX_ROW_SAMPLES:
            _refuse("plan", self.plan, f"--rounds {self.plan.min_rounds} x --batch {self.plan.batch} would time "
                                       f"{frames:,} frames of a mode a case, over the {limits.MAX_ROW_SAMPLES:,} a "
                                       "results row may hold (meshes.limits.MAX_ROW_SAMPLES); lower --rounds or "
                                       "--batch")
        if self.total_budget is not None:
            _number("total_budget", self.total_budget, "give a positive number of seconds (--total-budget)", low=0.0)
        if not _integer(self.reference_factor) or self.reference_factor < 1:
            _refuse("reference_factor", self.reference_factor, "give an integer of at least 4 (4x4 samples a pixel)")
        if not _integer(self.check_factor) or self.check_factor < 0:
            _refuse("check_factor", self.check_factor, "give an integer of at least 0 (0: no check)")
        for name in ("resume", "force", "ablate", "time_all", "search", "refine"):
            if not isinstance(getattr(self, name), bool):
                _refuse(name, getattr(self, name), "give true or false")
        if self.phase not in PHASES:
            _refuse("phase", self.phase, f"choose {' or '.join(PHASES)}")
        if self.timed is not None:
            keys = _sequence("timed", self.timed, "((mode, lod, sampling, w, h), ...)")
            object.__setattr__(self, "timed", tuple(tuple(k) for k in keys))
            if not all(len(k) == 5 for k in self.timed):
                _refuse("timed", self.timed, "give (mode, lod, sampling, width, height) keys")
        if self.framing not in FRAMINGS:
            _refuse("framing", self.framing, f"choose {' or '.join(FRAMINGS)} (--framing)")
        if not callable(self.clock):
            _refuse("clock", self.clock, "give a callable returning seconds (time.perf_counter)")

    @classmethod
    def quick(cls, **kwargs) -> "RunConfig":
        base = dict(levels=QUICK.levels, sizes=[QUICK.size], plan=QUICK.plan, samplings=QUICK.samplings,
                    total_budget=QUICK.total_budget, time_all=QUICK.time_all, search=QUICK.search)
        base.update({k: v for k, v in kwargs.items() if v is not None})
        return cls(**base)

    def to_dict(self) -> dict:
        """Every field as JSON holds it (paths as text, tuples as lists, the timing plan as its fields, the clock
        by name); from_dict reads it back. A clock other than time.perf_counter (a test's) does not travel."""
        clock = next((name for name, c in _CLOCKS.items() if c is self.clock), None)
        if clock is None:
            raise BenchError(f"RunConfig.clock {self.clock!r} cannot be written: only {', '.join(_CLOCKS)} travels")
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out.update(scene=None if self.scene is None else str(self.scene), out=str(self.out), plan=asdict(self.plan),
                   clock=clock, row_tags=[list(pair) for pair in self.row_tags],
                   timed=None if self.timed is None else [list(k) for k in self.timed])
        return json.loads(json.dumps(out))

    @classmethod
    def from_dict(cls, data: dict) -> "RunConfig":
        """The RunConfig of to_dict()'s output (checked as any RunConfig is)."""
        if not isinstance(data, dict):
            raise BenchError(f"a RunConfig is read from an object of its fields, got {type(data).__name__}")
        unknown = sorted(set(data) - {f.name for f in fields(cls)})
        if unknown:
            raise BenchError(f"RunConfig has no field {', '.join(unknown)}: remove it")
        values = dict(data)
        if "plan" in values:
            values["plan"] = values["plan"] if isinstance(values["plan"], TimingPlan) else _plan(values["plan"])
        if "clock" in values:
            if values["clock"] not in _CLOCKS:
                _refuse("clock", values["clock"], f"give {', '.join(_CLOCKS)}")
            values["clock"] = _CLOCKS[values["clock"]]
        return cls(**values)


def _refuse(name: str, value, fix: str):
    raise BenchError(f"RunConfig.{name} {value!r}: {fix}")


def _integer(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _sequence(name: str, value, example: str):
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__iter__"):
        _refuse(name, value, f"give a list ({example})")
    return list(value)


def _nonempty(name: str, value, fix: str) -> None:
    if not value:
        raise BenchError(f"RunConfig.{name} is empty: {fix}")


def _number(name: str, value, fix: str, *, low: float, high: float = math.inf) -> float:
    """A finite number above `low` and at most `high`, or one BenchError naming the field."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or not low < value <= high:
        _refuse(name, value, fix)
    return value


def _size(value) -> tuple[int, int]:
    try:
        w, h = value
    except (TypeError, ValueError):
        _refuse("sizes", value, "give (width, height) pairs (--sizes 640x360)")
    if not (_integer(w) and _integer(h) and w > 0 and h > 0):
        _refuse("sizes", value, "give positive integer (width, height) pairs (--sizes 640x360)")
    return int(w), int(h)


def _plan(value) -> TimingPlan:
    if not isinstance(value, dict):
        _refuse("plan", value, "give the timing plan's fields")
    try:
        return TimingPlan(**value)
    except (TypeError, ValueError) as e:
        raise BenchError(f"RunConfig.plan {value!r}: {e}") from None
