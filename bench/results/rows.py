"""Typed case rows: what one row of results.json holds, as frozen dataclasses.

A CaseRow is one mode of one case: the case's own fields (mode, sampling, view, size, effects) and four parts,
LevelColumns (the mesh level it drew), Timing (how long its frames took, with the raw per-frame lists), Accuracy (its
picture against the reference) and Regions (the accuracy on each named region). Every field is named as its
column of results.csv (bench.results.schema.COLUMNS), so `as_columns()` is that flat row, `as_record()` the row of
results.json (the columns, the raw lists and the regions) and `from_columns()` reads either back, checking every
field's type and range against its kind (bench.results.schema.ROW_FIELDS) and refusing a row in one ResultsError that
names the file, the row, the field and the fix.

A row need not have every field: a baseline keeps some (bench.gate BASELINE_FIELDS), a schema-4 file lacks a few.
A number it lacks is NaN, a count or a text None, a list empty; `from_columns(required=...)` says which fields a
reader needs. Numbers the file holds as null (no GPU time, no highlight) are NaN here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Iterator, Mapping

from . import schema
from .schema import COLUMNS, KEY, REGION_METRICS, ROW_FIELDS, ResultsError

__all__ = ["Accuracy", "CaseRow", "LevelColumns", "RegionMetrics", "Regions", "Timing", "case_rows", "replace"]

NAN = math.nan
#: A row's timing_stop where its frame time is a probe (bench.sweep.cases.probe: a few untimed frames), not
#: rounds: the row is placed, not timed.
PLACED = "placed"


@dataclass(frozen=True)
class LevelColumns:
    """The mesh level a row drew: its label ('25%', 'original'), the fraction of the original's triangles it
    asked for, how it was made, what it holds, and its distance from the original surface (NaN: not measured)."""

    model: str | None = None
    lod: str | None = None
    fraction: float = NAN
    method: str | None = None
    triangles: int | None = None
    vertices: int | None = None
    geometric_error: float = NAN
    geometric_error_mean: float = NAN


@dataclass(frozen=True)
class Timing:
    """How a row's frames were timed (bench.timing) and what they took: the summary columns of results.csv and
    the raw lists of results.json (per-frame milliseconds, per-round ratios to the other mode and to the
    calibration draw, the calibration's frames, GPU nanoseconds)."""

    frames: int | None = None
    rounds: int | None = None
    batch: int | None = None
    lead_in: bool | None = None
    timing_stop: str | None = None
    precision: float = NAN
    precision_target: float = NAN
    rounds_raced: int | None = None
    timing_note: str | None = None
    frame_ms: float = NAN
    frame_ms_p10: float = NAN
    frame_ms_p90: float = NAN
    frame_ms_iqr: float = NAN
    frame_ms_ci_low: float = NAN
    frame_ms_ci_high: float = NAN
    gpu_ms: float = NAN
    gpu_note: str | None = None
    submit_ms: float = NAN
    cost_ratio: float = NAN
    cost_ratio_ci_low: float = NAN
    cost_ratio_ci_high: float = NAN
    frame_per_calibration: float = NAN
    frame_per_calibration_ci_low: float = NAN
    frame_per_calibration_ci_high: float = NAN
    calibration_ms: float = NAN
    samples_ms: tuple = ()
    ratios: tuple = ()
    calibration_ratios: tuple = ()
    calibration_samples_ms: tuple = ()
    gpu_ns: tuple = ()
    calibration_lead_in: bool | None = None

    @property
    def placed(self) -> bool:
        """Whether the frame time is a probe's (no rounds, no ratios), not timed."""
        return self.timing_stop == PLACED

    @property
    def round_keys(self) -> tuple:
        """Each round's key: its calibration frames (the batch of them, ms). Rows drawn in the same round hold
        the same calibration frames, measured to the nanosecond: the key says which rows' frames were drawn moments
        apart (bench.analysis.decisions.aligned). Two rounds of one row that drew the same frames to the nanosecond
        (a coarse clock) are told apart by their order, as the rows of those rounds all see them. () where the row
        keeps no calibration frames (schema 4) or they do not split into its rounds."""
        n, batch, frames = len(self.calibration_ratios), self.batch or 0, self.calibration_samples_ms
        if not n or batch < 1 or len(frames) != n * batch:
            return ()
        seen: dict = {}
        keys = []
        for k in range(n):
            drawn = tuple(frames[k * batch:(k + 1) * batch])
            seen[drawn] = seen.get(drawn, -1) + 1
            keys.append((drawn, seen[drawn]))
        return tuple(keys)


@dataclass(frozen=True)
class Accuracy:
    """A row's picture against the per-fragment picture (ssim_pair) and the reference: whole-picture SSIM,
    PSNR and FLIP, and the highlight SSIM with its split by cause; `bounded_by` the cause of the lowest term."""

    ssim_pair: float = NAN
    ssim_ref: float = NAN
    ssim_highlight_ref: float = NAN
    ssim_highlight_shading: float = NAN
    ssim_highlight_geometry: float = NAN
    ssim_highlight_sampling: float = NAN
    bounded_by: str | None = None
    psnr_ref: float = NAN
    flip_ref: float = NAN
    highlight_pixels: int | None = None
    highlight_threshold: float = NAN
    highlight_note: str | None = None

    def term(self, cause: str) -> float:
        """The highlight SSIM of one cause's term ('shading', 'geometry', 'sampling')."""
        if cause not in schema.CAUSES:
            raise ValueError(f"no cause {cause!r}: one of {', '.join(schema.CAUSES)}")
        return getattr(self, f"ssim_highlight_{cause}")


@dataclass(frozen=True)
class RegionMetrics:
    """One region's accuracy in one row (NaN where the region is not visible or has no highlight)."""

    ssim_highlight_ref: float = NAN
    ssim_highlight_shading: float = NAN
    pixels: int = 0
    highlight_pixels: int = 0
    note: str | None = None


@dataclass(frozen=True)
class Regions:
    """The regions of a row, in their order: (name, RegionMetrics) pairs."""

    items: tuple = ()

    def __iter__(self) -> Iterator[tuple[str, RegionMetrics]]:
        return iter(self.items)

    def __len__(self) -> int:
        return len(self.items)

    @property
    def names(self) -> list[str]:
        return [name for name, _ in self.items]

    def get(self, name: str) -> RegionMetrics | None:
        return next((m for n, m in self.items if n == name), None)


_CASE_FIELDS = ("mode", "sampling", "samples", "shaded_samples", "view", "view_name", "width", "height", "effects")


@dataclass(frozen=True)
class CaseRow:
    """One mode of one case, as results.json holds it. `tags` keeps fields this version does not know (a
    suite's worker, host and machine among them), in their order, so a row read and written again keeps them."""

    mode: str | None = None
    sampling: str | None = None
    samples: int | None = None
    shaded_samples: int | None = None
    view: int | None = None
    view_name: str | None = None
    width: int | None = None
    height: int | None = None
    effects: str | None = None
    level: LevelColumns = field(default_factory=LevelColumns)
    timing: Timing = field(default_factory=Timing)
    accuracy: Accuracy = field(default_factory=Accuracy)
    regions: Regions = field(default_factory=Regions)
    tags: tuple = ()
    #: The fields the row was read without (a baseline's row keeps some): as_record leaves them out.
    absent: frozenset = field(default=frozenset(), compare=False)

    # The key --------------------------------------------------------------------------------------------------
    @property
    def model(self) -> str | None:
        return self.level.model

    @property
    def lod(self) -> str | None:
        return self.level.lod

    @property
    def key(self) -> tuple:
        """The case row's key (bench.results.schema.KEY): what makes it unique in a results file."""
        return tuple(self._value(k) for k in KEY)

    @property
    def case(self) -> tuple:
        """The case's key (bench.results.schema.CASE): the key without the mode, shared by a case's two rows."""
        return tuple(self._value(k) for k in schema.CASE)

    @property
    def size(self) -> tuple[int, int]:
        return self.width, self.height

    def tag(self, name: str, default=None):
        return dict(self.tags).get(name, default)

    def with_timing(self, columns: Mapping) -> "CaseRow":
        """The row with these timing columns (bench.results.rows.Timing fields, as a sweep computes them: lists for the
        raw lists, NaN or None where a number is not measured) in place of its own."""
        values = {k: _typed(k, schema.clean(v)) if not isinstance(v, float) else v for k, v in columns.items()}
        return replace(self, timing=replace(self.timing, **values))

    # Flat columns ---------------------------------------------------------------------------------------------
    def _value(self, name: str):
        part = _PART_OF.get(name)
        return getattr(self if part is None else getattr(self, part), name)

    def as_columns(self) -> dict:
        """The row of results.csv: every column of bench.results.schema.COLUMNS, in order (NaN where it has none)."""
        return {name: self._value(name) for name in COLUMNS}

    def as_record(self) -> dict:
        """The row of results.json: its columns, the raw lists, the calibration's lead-in, the regions and the
        tags; without the fields it was read without (`absent`)."""
        out = {}
        for name in (*COLUMNS, *_RAW_FIELDS):
            value = self._value(name)
            if isinstance(value, tuple):
                value = list(value)
            if name in self.absent:
                continue
            out[name] = value
        if self.regions.items:
            out["regions"] = {name: {m: getattr(metrics, m) for m in REGION_METRICS} for name, metrics in self.regions}
        out.update(self.tags)
        return out

    @classmethod
    def from_columns(cls, row: Mapping, *, where: str = "row", path="results", required=KEY,
                     fix: str = schema.RERUN) -> "CaseRow":
        """A typed row from a row of results.json or of results.csv read as records (NaN or null where a number is
        absent), checking every field it has against its kind (bench.results.schema.ROW_FIELDS) and that it has the
        `required` ones: else one ResultsError naming `path`, `where`, the field, what was found and `fix`."""
        if not isinstance(row, Mapping):
            raise ResultsError(f"{path}: {where} is not an object: found {type(row).__name__}; {fix}")
        absent = [k for k in required if k not in row]
        if absent:
            raise ResultsError(f"{path}: {where} lacks {', '.join(absent)}; {fix}")
        values = {name: _as_checked(name, value) for name, value in row.items()}
        schema.check(schema.obj(ROW_FIELDS), values, where, path, fix)
        # A float keeps its value (inf: the PSNR of identical pictures, written "inf" in results.csv as before).
        parts = {part: kind(**{f.name: row[f.name] if type(row[f.name]) is float else _typed(f.name, values[f.name])
                               for f in fields(kind) if f.name in values}) for part, kind in _PARTS.items()}
        regions = Regions(tuple((name, RegionMetrics(**{m: _typed(m, v.get(m)) for m in REGION_METRICS if m in v}))
                                for name, v in (values.get("regions") or {}).items()))
        known = {*_CASE_FIELDS, *_PART_OF, "regions"}
        return cls(**{k: values[k] for k in _CASE_FIELDS if k in values}, **parts, regions=regions,
                   tags=tuple((k, v) for k, v in values.items() if k not in known),
                   absent=frozenset(k for k in (*COLUMNS, *_RAW_FIELDS) if k not in values))


_PARTS = {"level": LevelColumns, "timing": Timing, "accuracy": Accuracy}
#: The part each field of a row belongs to (fields of the case itself are not here).
_PART_OF = {f.name: part for part, kind in _PARTS.items() for f in fields(kind)}
#: The fields that hold a number (NaN where null or absent).
_NUMBERS = {f.name for kind in (*_PARTS.values(), RegionMetrics) for f in fields(kind) if isinstance(f.default, float)}
_RAW_FIELDS = tuple(f.name for f in fields(Timing) if f.name not in COLUMNS)
assert set(COLUMNS) == set(_CASE_FIELDS) | {k for k in _PART_OF if k in COLUMNS}, "every column has one place"


def _as_checked(name: str, value):
    """A field's value as the file has it for the check: NaN and inf are null (JSON has neither)."""
    return schema.clean(value)


def _typed(name: str, value):
    """A checked field's value as the dataclass holds it: null numbers NaN, lists tuples."""
    if value is None:
        return NAN if name in _NUMBERS else None
    if isinstance(value, list):
        return tuple(value)
    return value


def case_rows(doc: Mapping, *, path="results", required=KEY, fix: str = schema.RERUN) -> list[CaseRow]:
    """The typed rows of a results document (or a baseline's), checked (CaseRow.from_columns)."""
    return [CaseRow.from_columns(r, where=f"rows[{i}]", path=path, required=required, fix=fix)
            for i, r in enumerate(doc.get("rows") or [])]
