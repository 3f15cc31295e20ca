"""The sweep: LOD levels x samplings x modes x views x sizes, timed interleaved, compared with a supersampled
reference, with each picture's error split by cause (shading, geometry, sampling).

config (RunConfig and the defaults), plan (Sweep: what a run will do, checked before any case; Run: what the
sweep's functions share), run (the cases, size by size and sampling by sampling), cases (one case timed and its
rows), references (the supersampled pictures), race (the open comparisons' extra rounds through GL), ablation
(each lighting term's cost)."""
from shading import MODES

from .cases import CaseSpec, case_frames, open_case, timed_frame
from .config import (CHECK_FACTOR, DEFAULT_PLAN, QUICK, REFERENCE_FACTOR, SOFTWARE_RENDERERS, TOTAL_PER_BUDGET,
                     RunConfig)

__all__ = ["CHECK_FACTOR", "DEFAULT_PLAN", "MODES", "QUICK", "REFERENCE_FACTOR", "SOFTWARE_RENDERERS", "TOTAL_PER_BUDGET", "RunConfig",
           "run_sweep", "timed_frame", "wall_line", "CaseSpec", "case_frames", "open_case"]


def __getattr__(name: str):
    """run_sweep and wall_line, imported from .run when first asked for: the runner imports the report's
    modules (pandas, the plots), which the command line's parser, importing this package for QUICK, does not
    need."""
    if name in ("run_sweep", "wall_line"):
        from . import run
        return getattr(run, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
