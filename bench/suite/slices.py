"""A suite's slices (one model at one size and sampling: a task each), which are complete, the planned case keys
of a model, and each model's slices merged into its folder."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from bench.results.document import read_results

from .file import Suite, SuiteModel
from .merge import Merged, machine_folders, merge_model

@dataclass(frozen=True)
class Slice:
    """One task's share of a suite: a model at one size and sampling (every level x view x mode)."""

    model: SuiteModel
    size: tuple[int, int]
    sampling: str
    folder: Path
    cases: int          # planned cases: levels x views (each case is two rows, one per mode)

    @property
    def name(self) -> str:
        return f"{self.model.name} {self.size[0]}x{self.size[1]} {self.sampling}"


def plan_slices(suite: Suite, out: Path) -> list[Slice]:
    """Every slice of the suite, model by model, in the order of its sizes and samplings."""
    return [Slice(m, tuple(size), s, out / m.name / "tasks" / f"{size[0]}x{size[1]}-{s}",
                  len(suite.levels) * len(m.scene.views))
            for m in suite.models for size in suite.sizes_of(m) for s in suite.samplings]


def slice_complete(s: Slice) -> bool:
    """A machine folder of the slice holds a finished run with every case it planned."""
    for folder in machine_folders(s.folder):
        try:
            results = read_results(folder)
        except ValueError:
            continue
        if results.complete:
            return True
    return False


def planned_keys(ladder: dict | None, slices: list[Slice]) -> list | None:
    """A model's planned case keys in the sweep's order (size, sampling, level, view, mode), from its ladder
    task's levels; None where the ladder did not run in this suite run (the slices' own plans are used)."""
    from shading.sampling import parse_sampling
    from ..sweep import MODES
    if ladder is None:
        return None
    return [[ladder["model_name"], lv["lod"], mode, s.sampling, parse_sampling(s.sampling).samples, v, *s.size]
            for s in slices for lv in ladder["levels"] for v in range(len(s.model.scene.views)) for mode in MODES]


def merge_all(suite: Suite, slices: list[Slice], ladders: dict, out: Path) -> list[Merged]:
    """Each model's slices merged into DIR/<model>/ (and DIR/<model>@<machine>/ for other machines)."""
    merged = []
    for m in suite.models:
        mine = [s for s in slices if s.model == m]
        merged += merge_model(out / m.name, [s.folder for s in mine], planned_keys(ladders.get(m.name), mine))
    return merged
