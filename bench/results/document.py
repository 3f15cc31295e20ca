"""The results document, typed: a run's results.json (or a baseline) read and checked once where it enters, as one
frozen Results whose header parts are frozen dataclasses and whose rows are bench.results.rows.CaseRow.

Every part is what the file holds under its key, with the fields its readers use typed; a part a valid file may
lack is None (a partial run's decisions, a run without cost model or ablation), and each reader says what it
shows in its place. What a part holds beyond its typed fields is kept (`rest`, as JSON text), so that a part
read and written again keeps it. Nothing here writes a file: bench.store owns a run's document and writes it.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from types import MappingProxyType
from typing import ClassVar, Mapping

from . import schema
from .rows import case_rows
from .schema import KEY, ResultsError

__all__ = ["Results", "PartRecord", "Environment", "SceneRecord", "LadderLevel", "TimingPlanInfo", "ReferenceSpec",
           "ReferenceEntry", "Region", "Decisions", "CostModel", "Fit", "WallSeconds", "read_document"]


def _frozen(value):
    """A JSON value as an immutable one: lists as tuples, objects as read-only mappings."""
    if isinstance(value, list):
        return tuple(_frozen(v) for v in value)
    if isinstance(value, dict):
        return MappingProxyType({k: _frozen(v) for k, v in value.items()})
    return value


def plain(value):
    """A typed value as JSON holds it: parts as their objects, tuples as lists, mappings as dicts."""
    if isinstance(value, PartRecord):
        return value.as_json()
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, Mapping):
        return {k: plain(v) for k, v in value.items()}
    return value


@dataclass(frozen=True)
class PartRecord:
    """One object of a results document. Subclasses list the fields their readers use (every one optional, None
    where the file lacks it); NESTED names the fields that are parts themselves (a class) or lists of parts (a
    one-item tuple of the class). `rest` keeps the object's other fields as JSON text, `present` which typed
    fields the file had (None: all of them, for a part made in code), so that as_json() writes what it read."""

    NESTED: ClassVar[dict] = {}
    rest: str = field(default="{}", repr=False, compare=False, kw_only=True)
    present: frozenset | None = field(default=None, repr=False, compare=False, kw_only=True)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls) if f.name not in ("rest", "present"))

    @classmethod
    def read(cls, data):
        """The part of a checked JSON object (None stays None); TypeError where it is not an object (a kind the
        file's check let through: read_document makes it one line)."""
        if data is None:
            return None
        if not isinstance(data, Mapping):
            raise TypeError(f"a {cls.__name__} part is not an object: found {schema._found(data)}")
        names = cls.names()
        values = {name: cls._typed(name, data[name]) for name in names if name in data}
        rest = {k: v for k, v in data.items() if k not in names}
        return cls(**values, rest=json.dumps(rest) if rest else "{}", present=frozenset(values))

    @classmethod
    def _typed(cls, name: str, value):
        nested = cls.NESTED.get(name)
        if value is None or nested is None:
            return _frozen(value)
        if isinstance(nested, tuple):
            if not isinstance(value, list):
                raise TypeError(f"{name} is not a list: found {schema._found(value)}")
            return tuple(nested[0].read(v) for v in value)
        return nested.read(value)

    def as_json(self) -> dict:
        """The object as results.json holds it: the typed fields the part has (read from a file: those it had;
        made in code: those not None), then the rest."""
        out = {name: plain(getattr(self, name)) for name in self.names()
               if (name in self.present if self.present is not None else getattr(self, name) is not None)}
        out.update(json.loads(self.rest))
        return out

    def updated(self, **values) -> "PartRecord":
        """The part with `values` set, each then counted as present (dataclasses.replace alone would keep a read
        part's `present`, and as_json() would leave the new fields out)."""
        present = None if self.present is None else self.present | set(values)
        return replace(self, **values, present=present)

    def has(self, name: str) -> bool:
        """Whether the file had the field (a part made in code: whether it is set)."""
        return name in self.present if self.present is not None else getattr(self, name) is not None


@dataclass(frozen=True)
class ViewRecord(PartRecord):
    """One camera of the scene (shading.scene.View as results.json holds it)."""

    azimuth: float | None = None
    elevation: float | None = None
    distance: float | None = None
    fov: float | None = None
    name: str | None = None


@dataclass(frozen=True)
class SceneRecord(PartRecord):
    """The scene a run drew (shading.Scene.to_dict): its views by index, and the rest (lights, materials,
    regions, resolution...) as the file has it; `source` the scene file it came from, if any."""

    NESTED: ClassVar[dict] = {"views": (ViewRecord,)}
    views: tuple = ()
    lights: tuple = ()
    source: str | None = None

    def view_name(self, index: int) -> str | None:
        return self.views[index].name if 0 <= index < len(self.views) else None

    def identity(self) -> dict:
        """The scene as runs compare it: everything but the file it came from."""
        return {k: v for k, v in self.as_json().items() if k != "source"}

    @staticmethod
    def difference(a: "SceneRecord | None", b: "SceneRecord | None") -> tuple | None:
        """The first field (by name) in which two scenes differ, as (field, a's value, b's), the file each came
        from aside; None where they agree (a missing scene is an empty one)."""
        x, y = (s.identity() if s is not None else {} for s in (a, b))
        key = next((k for k in sorted(set(x) | set(y)) if x.get(k) != y.get(k)), None)
        return None if key is None else (key, x.get(key), y.get(key))


@dataclass(frozen=True)
class Environment(PartRecord):
    """Where a run was timed (bench.environment.fingerprint): GL, CPU, OS, Python, packages, commit, and
    llvmpipe's rendering threads."""

    cpu_model: str | None = None
    cpu_count: int | None = None
    os: str | None = None
    python: str | None = None
    packages: Mapping | None = None
    git_commit: str | None = None
    lp_num_threads: str | None = None
    gl_renderer: str | None = None
    gl_vendor: str | None = None
    gl_version: str | None = None

    def items(self) -> list[tuple[str, object]]:
        """Every field the file has but the packages, in order, then each package as ('package NAME', version)."""
        data = self.as_json()
        return [(k, v) for k, v in data.items() if k != "packages"] + \
               [(f"package {k}", v) for k, v in (data.get("packages") or {}).items()]


@dataclass(frozen=True)
class LadderLevel(PartRecord):
    """One level of the LOD ladder (meshes.lod.Level.info): its label, fraction, triangles and how it was made."""

    lod: str | None = None
    fraction: float | None = None
    method: str | None = None
    requested_triangles: int | None = None
    triangles: int | None = None
    vertices: int | None = None
    seconds: float | None = None
    hausdorff_max: float | None = None
    hausdorff_mean: float | None = None
    kept_parts: int | None = None
    fallback_parts: int | None = None
    fallback_method: str | None = None
    note: str | None = None


@dataclass(frozen=True)
class SamplingInfo(PartRecord):
    sampling: str | None = None
    kind: str | None = None
    samples: int | None = None
    shaded_samples: int | None = None
    description: str | None = None


@dataclass(frozen=True)
class TimingPlanInfo(PartRecord):
    """The timing plan a run's first pass followed (bench.timing.TimingPlan) and the run's total budget."""

    warmup: int | None = None
    batch: int | None = None
    precision: float | None = None
    budget: float | None = None
    min_rounds: int | None = None
    max_rounds: int | None = None
    lead_in_below: float | None = None
    total_budget: float | None = None


@dataclass(frozen=True)
class ReferenceSpec(PartRecord):
    """What the reference is: per-fragment at the finest level with samples_per_pixel shaded samples, checked
    against a picture of checked_against samples (None: not checked)."""

    lod: str | None = None
    mode: str | None = None
    sampling: str | None = None
    samples_per_pixel: int | None = None
    checked_against: int | None = None


@dataclass(frozen=True)
class ReferenceEntry(PartRecord):
    """One view's reference at one size: its highlight mask (peak, threshold, pixels, note) and how far it is
    from a denser one (check_*; check_note says why not measured)."""

    width: int | None = None
    height: int | None = None
    view: int | None = None
    peak: float | None = None
    threshold: float | None = None
    pixels: int | None = None
    note: str | None = None
    check_samples: int | None = None
    check_ssim: float | None = None
    check_ssim_highlight: float | None = None
    check_note: str | None = None


@dataclass(frozen=True)
class Region(PartRecord):
    """A region of the scene on the model: its name, the part-name patterns and the parts they matched."""

    name: str = ""
    patterns: tuple = ()
    parts: tuple = ()
    part_names: tuple = ()

    def as_json(self) -> dict:
        return {k: v for k, v in super().as_json().items() if k != "name"}


@dataclass(frozen=True)
class CalibrationRecord(PartRecord):
    version: int | None = None
    draw: str | None = None


@dataclass(frozen=True)
class TestSwitches(PartRecord):
    """The test-only switches a run had (tests/hooks.py): shader patches, defines, a wrong normal matrix."""

    __test__ = False  # not a pytest test class
    patches: tuple = ()
    defines: object = None
    normal_matrix_error: object = None

    @property
    def on(self) -> bool:
        return bool(self.patches or self.defines or self.normal_matrix_error)


@dataclass(frozen=True)
class PartInfo(PartRecord):
    name: str | None = None
    material: str | None = None
    triangles: int | None = None
    opacity: float | None = None


@dataclass(frozen=True)
class DiagnosticsRecord(PartRecord):
    isolated_vertices: int | None = None
    degenerate_triangles: int | None = None
    skipped_parts: tuple = ()


@dataclass(frozen=True)
class WallSeconds(PartRecord):
    """Where a run's wall time went, in seconds (results.json wall_seconds): the timed frames (the first pass and
    the race), the untimed ones (warm-up and lead-in), the accuracy pass's frames (each case drawn warm and
    probed), references, metrics (FLIP where it is used apart: flip), pictures, the ladder and the crossover
    searches (search)."""

    total: float = 0.0
    timed_frames: float = 0.0
    untimed_frames: float = 0.0
    accuracy_frames: float = 0.0
    references: float = 0.0
    metrics: float = 0.0
    metrics_waited: float = 0.0
    regions: float = 0.0
    pictures: float = 0.0
    flip: float = 0.0
    ladder: float = 0.0
    search: float = 0.0

    @property
    def ratio(self) -> float:
        """The wall time over the timed frames (NaN without timed frames)."""
        return self.total / self.timed_frames if self.timed_frames else math.nan


@dataclass(frozen=True)
class FrameInfo(PartRecord):
    """How the views frame the model (meshes.framing): 'body' or 'all', the centre and radius, parts left out."""

    frame: str | None = None
    center: tuple | None = None
    radius: float | None = None
    outside_parts: tuple = ()


@dataclass(frozen=True)
class CaseWorkInfo(PartRecord):
    beside_timing: bool | None = None
    why: str | None = None


@dataclass(frozen=True)
class Tally(PartRecord):
    """Comparisons decided and tied (still open)."""

    decided: int = 0
    tied: int = 0

    @property
    def total(self) -> int:
        return self.decided + self.tied


@dataclass(frozen=True)
class Phase(Tally):
    """The first pass: the comparisons it decided and left open (tied), and its seconds of timed frames."""

    timed_s: float = 0.0


@dataclass(frozen=True)
class RacedCase(PartRecord):
    """A case the race timed again (its key fields, bench.results.schema.CASE) and the rounds it got."""

    model: str | None = None
    lod: str | None = None
    sampling: str | None = None
    samples: int | None = None
    view: int | None = None
    width: int | None = None
    height: int | None = None
    rounds: int = 0


@dataclass(frozen=True)
class RaceRecord(PartRecord):
    """What the race did: steps, seconds of timed and untimed frames, the first step's rounds, the cases raced."""

    NESTED: ClassVar[dict] = {"cases": (RacedCase,)}
    steps: int = 0
    timed_s: float = 0.0
    untimed_s: float = 0.0
    first_step_rounds: int | None = None
    cases: tuple = ()


@dataclass(frozen=True)
class Decisions(PartRecord):
    """What the answer decided and where the timed seconds went (bench.timing.racing): the looks the racing
    took at the answer, the first pass, the race, the final counts, the run's total budget and why it stopped.
    A suite's merged folder has the looks and each slice's own record (`slices`)."""

    NESTED: ClassVar[dict] = {"first_pass": Phase, "race": RaceRecord, "final": Tally}
    looks: int = 0
    alpha: float | None = None
    first_pass: Phase | None = None
    race: RaceRecord | None = None
    final: Tally | None = None
    total_budget: float | None = None
    stopped: str | None = None
    slices: tuple | None = None

    @property
    def raced(self) -> bool:
        """Whether this is a whole racing record (first pass, race and final counts)."""
        return self.final is not None and self.first_pass is not None and self.race is not None


Decisions.NESTED = {**Decisions.NESTED, "slices": (Decisions,)}


@dataclass(frozen=True)
class Fit(PartRecord):
    """The cost model of one mode and sampling (bench.costmodel.fit): t = a + b triangles + c pixels."""

    mode: str = ""
    sampling: str = ""
    a_ms: float | None = None
    ms_per_mtri: float | None = None
    ms_per_mpix: float | None = None
    a_ms_se: float | None = None
    ms_per_mtri_se: float | None = None
    ms_per_mpix_se: float | None = None
    n: int | None = None
    r2: float | None = None
    note: str | None = None

    def as_json(self) -> dict:
        return {k: v for k, v in super().as_json().items() if k not in ("mode", "sampling")}


@dataclass(frozen=True)
class CostModel:
    """The cost model per mode and sampling (results.json cost_model: {mode: {sampling: fit}}). A mode or a
    sampling the file holds as null has no fit: `absent` names it, (mode, sampling or None for the whole mode)."""

    fits: tuple = ()
    absent: tuple = ()

    @classmethod
    def read(cls, data):
        if data is None:
            return None
        fits, absent = [], []
        for mode, by_sampling in data.items():
            if by_sampling is None:
                absent.append((mode, None))
                continue
            for sampling, fit in by_sampling.items():
                if fit is None:
                    absent.append((mode, sampling))
                else:
                    fits.append(replace(Fit.read(fit), mode=mode, sampling=sampling))
        return cls(tuple(fits), tuple(absent))

    def as_json(self) -> dict:
        out: dict = {}
        for mode, sampling in self.absent:
            if sampling is None:
                out[mode] = None
        for fit in self.fits:
            out.setdefault(fit.mode, {})[fit.sampling] = fit.as_json()
        for mode, sampling in self.absent:
            if sampling is not None:
                out.setdefault(mode, {})[sampling] = None
        return out

    def fit(self, mode: str, sampling: str) -> Fit | None:
        return next((f for f in self.fits if f.mode == mode and f.sampling == sampling), None)


@dataclass(frozen=True)
class AblationRow(PartRecord):
    """What one lighting term costs in one mode: the full shader against the variant without it."""

    term: str | None = None
    mode: str | None = None
    lod: str | None = None
    width: int | None = None
    height: int | None = None
    full_ms: float | None = None
    without_ms: float | None = None
    cost_ms: float | None = None
    ratio: float | None = None
    ratio_ci_low: float | None = None
    ratio_ci_high: float | None = None
    rounds: int | None = None
    precision: float | None = None


@dataclass(frozen=True)
class SearchRecord(PartRecord):
    """One crossover search (bench.sweep.search): at one size and sampling, along one mode, the level where the
    accuracy crosses `goal` (`what` says for which claim), from the grid's bracket (lower, upper level) through
    the levels tried ((lod, triangles, accuracy), ...) to the bracket found (its levels and their triangles)."""

    width: int | None = None
    height: int | None = None
    sampling: str | None = None
    mode: str | None = None
    goal: float | None = None
    what: str | None = None
    grid: tuple = ()
    tried: tuple = ()
    bracket: tuple = ()
    triangles: tuple = ()
    seconds: float | None = None


@dataclass(frozen=True)
class ChainRecord(PartRecord):
    """The level rule on one mode and sampling at one size, as the sweep's plan saw it (probe frames): its levels
    ((lod, triangles, ms), coarse to fine) and where a finer one was faster ('' where the rule held)."""

    mode: str | None = None
    sampling: str | None = None
    width: int | None = None
    height: int | None = None
    levels: tuple = ()
    broken: str = ""


@dataclass(frozen=True)
class TimedRecord(PartRecord):
    """A configuration the sweep timed in rounds, and why (the answer depends on it: bench.analysis.dependence)."""

    mode: str | None = None
    lod: str | None = None
    sampling: str | None = None
    width: int | None = None
    height: int | None = None
    why: tuple = ()


@dataclass(frozen=True)
class PlanRecord(PartRecord):
    """What the sweep chose to time (results.json plan): every configuration it timed and why, and the level
    rule's check on each chain; `time_all` where it timed everything (--time-all, the quick sweep)."""

    NESTED: ClassVar[dict] = {"timed": (TimedRecord,), "chains": (ChainRecord,)}
    time_all: bool = False
    timed: tuple = ()
    chains: tuple = ()


@dataclass(frozen=True)
class PredictedCrossover(PartRecord):
    """The seed question's crossover bench.predict predicted at one size and sampling, before the search:
    (estimate, low, high) in times the triangles of `level`, or None with `words` (beyond the ladder)."""

    width: int | None = None
    height: int | None = None
    sampling: str | None = None
    level: str | None = None
    crossover: tuple | None = None
    words: str | None = None


@dataclass(frozen=True)
class PredictionRecord(PartRecord):
    """What bench.predict predicted from the ladder's meshes and the scene before the run's search (results.json
    prediction): its candidate, its constants, the seconds it took and each size and sampling's crossover;
    `nothing_to_match` where the scene has no specular term (then no crossovers)."""

    NESTED: ClassVar[dict] = {"crossovers": (PredictedCrossover,)}
    candidate: str | None = None
    seconds: float | None = None
    nothing_to_match: str | None = None
    crossovers: tuple = ()


@dataclass(frozen=True)
class SuiteInfo(PartRecord):
    """A suite's merged folder: the machine that timed its rows, its host and the slices merged."""

    machine: str | None = None
    host: str | None = None
    slices: tuple = ()


@dataclass(frozen=True)
class BaselineInfo(PartRecord):
    """What a baseline file adds (bench.gate.make_baseline): its own kind and schema, when and from which run it
    was made, and the results schema of that run."""

    kind: str | None = None
    schema_version: int | None = None
    created: str | None = None
    results_schema_version: int | None = None
    source_folder: str | None = None


def _regions(data) -> tuple:
    return tuple(Region.read({"name": name, **value}) for name, value in (data or {}).items())


def _regions_json(regions: tuple) -> dict:
    return {r.name: r.as_json() for r in regions}


@dataclass(frozen=True)
class Results(PartRecord):
    """One results document (see the module docstring), in the order results.json holds it; `path` is the file
    it was read from ('' where it was made in code)."""

    NESTED: ClassVar[dict] = {
        "scene": SceneRecord, "environment": Environment, "ladder": (LadderLevel,), "samplings": (SamplingInfo,),
        "timing_plan": TimingPlanInfo, "reference": ReferenceSpec, "references": (ReferenceEntry,),
        "calibration": CalibrationRecord, "test_switches": TestSwitches, "parts": (PartInfo,),
        "diagnostics": DiagnosticsRecord, "wall_seconds": WallSeconds, "frame": FrameInfo, "case_work": CaseWorkInfo,
        "decisions": Decisions, "ablation": (AblationRow,), "suite": SuiteInfo, "searches": (SearchRecord,),
        "plan": PlanRecord, "prediction": PredictionRecord}

    schema_version: int = schema.SCHEMA_VERSION
    model: str | None = None
    model_hash: str | None = None
    method: str | None = None
    source: str | None = None
    scene: SceneRecord | None = None
    environment: Environment | None = None
    started: str | None = None
    ladder: tuple = ()
    samplings: tuple = ()
    targets: tuple = ()
    planned: tuple = ()
    timing_plan: TimingPlanInfo | None = None
    reference: ReferenceSpec | None = None
    references: tuple = ()
    regions: tuple = ()
    calibration: CalibrationRecord | None = None
    test_switches: TestSwitches | None = None
    parts: tuple | None = None
    diagnostics: DiagnosticsRecord | None = None
    wall_seconds: WallSeconds | None = None
    frame: FrameInfo | None = None
    case_work: CaseWorkInfo | None = None
    finished: str | None = None
    decisions: Decisions | None = None
    cost_model: CostModel | None = None
    ablation: tuple | None = None
    searches: tuple = ()
    plan: PlanRecord | None = None
    prediction: PredictionRecord | None = None
    suite: SuiteInfo | None = None
    upgraded_from: int | None = None
    baseline: BaselineInfo | None = None
    rows: tuple = ()
    path: str = field(default="", compare=False, kw_only=True)

    @classmethod
    def _typed(cls, name: str, value):
        if name == "regions":
            return _regions(value)
        if name == "cost_model":
            return CostModel.read(value)
        if name == "planned":
            return tuple(tuple(k) for k in value or ())
        return super()._typed(name, value)

    @classmethod
    def read(cls, data, *, path="", rows: tuple = ()):
        """The Results of a checked document (schema.check); `rows` its typed rows (default: none)."""
        parts = super().read({k: v for k, v in data.items() if k != "rows"})
        return replace(parts, rows=tuple(rows), path=str(path))

    def as_json(self) -> dict:
        """The document as results.json holds it, its rows (as records) last."""
        out = {}
        for name in self.names():
            if name in ("rows", "baseline", "path") or not self.has(name):
                continue
            value = getattr(self, name)
            out[name] = _regions_json(value) if name == "regions" else \
                value.as_json() if isinstance(value, CostModel) else plain(value)
        out.update(json.loads(self.rest))
        out["rows"] = [r.as_record() for r in self.rows]
        return out

    # What readers ask of a document ------------------------------------------------------------------------
    @property
    def name(self) -> str:
        """The file it was read from, for messages (or 'results' where it was made in code)."""
        return self.path or "results"

    @property
    def done(self) -> set[tuple]:
        """The keys (bench.results.schema.KEY) of its rows."""
        return {r.key for r in self.rows}

    def missing(self) -> list[tuple]:
        """The planned case row keys that have no row, in order."""
        done = self.done
        return [k for k in self.planned if k not in done]

    @property
    def complete(self) -> bool:
        """Finished, with a row for every planned case."""
        return bool(self.finished) and not self.missing()

    @property
    def renderer(self) -> str | None:
        return self.environment.gl_renderer if self.environment is not None else None

    @property
    def region_names(self) -> list[str]:
        return [r.name for r in self.regions]

    def region(self, name: str) -> Region | None:
        return next((r for r in self.regions if r.name == name), None)

    @property
    def looks(self) -> int:
        """The looks the racing took at the answer (0: the first pass only, or no record)."""
        return self.decisions.looks if self.decisions is not None else 0

    def with_rows(self, rows) -> "Results":
        return replace(self, rows=tuple(rows))


# Reading ---------------------------------------------------------------------------------------------------
def read_document(doc, path, required=schema.REPORT_FIELDS) -> Results:
    """A results document (as json.loads made it) checked and typed: one ResultsError for an unknown schema
    (an older one with a chain is upgraded), a row without a `required` field, any field of a row
    (schema.ROW_FIELDS) or of the document (schema.DOCUMENT_FIELDS) that does not hold its kind, or rows whose
    model, size or sampling the document's header does not hold (a document holds one run)."""
    if not isinstance(doc, dict) or "rows" not in doc:
        raise ResultsError(f"{path}: not a shadebench results file (no 'rows')")
    doc = schema.upgraded(doc)
    if doc.get("schema_version") != schema.SCHEMA_VERSION:
        raise ResultsError(f"{path}: schema version {schema._found(doc.get('schema_version'))}, this shadebench reads "
                           f"{schema.SCHEMA_VERSION} (and upgrades {', '.join(map(str, sorted(schema.UPGRADES)))}); rerun "
                           "with this version")
    schema.check_rows(doc["rows"], path, required)
    schema.check(schema.obj(schema.DOCUMENT_FIELDS), doc, "", path)
    rows = tuple(case_rows(doc, path=path, required=required))
    try:
        results = Results.read(doc, path=path, rows=rows)
    except TypeError as e:  # a part of a kind no check names
        raise ResultsError(f"{path}: {e}; {schema.RERUN}") from None
    check_one_run(results)
    return results


def check_one_run(results: Results) -> None:
    """Refuse (ResultsError) rows of another model than the header's, of a view its scene does not have, or of a
    size, sampling or level the header's plan does not hold: the rows of two runs pasted into one file would be
    reported as one."""
    if results.model is not None:
        other = next((i for i, r in enumerate(results.rows) if r.model is not None and r.model != results.model),
                     None)
        if other is not None:
            raise ResultsError(f"{results.name}: rows[{other}] is of model {results.rows[other].model!r}, the "
                               f"document of {results.model!r}; a results file holds one run: {schema.RERUN}")
    views = len(results.scene.views) if results.scene is not None else 0
    wrong_view = next((i for i, r in enumerate(results.rows) if views and not 0 <= r.view < views), None)
    if wrong_view is not None:  # a view the scene does not have would be joined with no picture and no name
        raise ResultsError(f"{results.name}: rows[{wrong_view}].view is {results.rows[wrong_view].view}, and the "
                           f"document's scene has views 0 to {views - 1}: {schema.RERUN}")
    if not results.planned:
        return
    sizes = {(k[KEY.index('width')], k[KEY.index('height')]) for k in results.planned}
    samplings = {k[KEY.index('sampling')] for k in results.planned}
    # a run's search plans its levels as it adds them; a suite's merge keeps its slices' searched levels in the ladder
    levels = {k[KEY.index('lod')] for k in results.planned} | {lv.lod for lv in results.ladder}
    for i, r in enumerate(results.rows):
        if r.size not in sizes or r.sampling not in samplings:
            raise ResultsError(f"{results.name}: rows[{i}] is at {r.width}x{r.height} with sampling {r.sampling!r}, "
                               "which the document's plan does not hold; a results file holds one run: "
                               f"{schema.RERUN}")
        if r.lod not in levels:  # it would be answered for as a configuration of its own
            raise ResultsError(f"{results.name}: rows[{i}] is at level {r.lod!r}, which neither the document's plan "
                               f"nor its ladder holds (they hold {', '.join(sorted(levels))}); a results file holds "
                               f"one run: {schema.RERUN}")


def read_results(folder, required=schema.REPORT_FIELDS) -> Results:
    """DIR/results.json (or the file itself), read and checked (read_document)."""
    path = Path(folder)
    path = path / "results.json" if path.is_dir() else path
    doc = schema.read_json(path, "results", f"run `shadebench run --out {path.parent}` first")
    if isinstance(doc, dict) and doc.get("kind") == BASELINE_KIND:
        made_from = f" (its run: {doc['from']})" if isinstance(doc.get("from"), str) else ""
        raise ResultsError(f"{path} is a baseline, not a run's results: pass the run folder written by `shadebench "
                           f"run`{made_from}; a baseline is read as gate --baseline, compare's OLD or a history's RUN")
    return read_document(doc, path, required)


# Baselines -------------------------------------------------------------------------------------------------
#: A baseline file (bench.gate.make_baseline writes it): its kind, its own schema, and what it keeps of the
#: results document's header beside its rows.
BASELINE_KIND = "shadebench baseline"
BASELINE_SCHEMA = 2
MAKE_BASELINE = "make one with `shadebench baseline --from DIR --out FILE`"
_BASELINE_DOCUMENT = schema.obj({k: schema.DOCUMENT_FIELDS[k] for k in ("model", "source", "scene", "environment",
                                                                        "calibration", "started", "finished",
                                                                        "ladder")})
_BASELINE_OWN = ("kind", "schema_version", "created", "from", "results_schema_version")


def document_kind(path) -> str | None:
    """The `kind` a JSON file says it is (a baseline's BASELINE_KIND, history.json's own), None where it names
    none; one ResultsError where the file is missing, too large or not JSON."""
    doc = schema.read_json(Path(path), "baseline", MAKE_BASELINE)
    return doc.get("kind") if isinstance(doc, dict) else None


def read_baseline(path) -> Results:
    """A baseline file, checked and typed (Results, its `baseline` part saying what the file adds): one
    ResultsError naming the file and the field for anything malformed (every field the gate reads, rows as a
    run's are checked: a negative ratio is refused, not read as an improvement)."""
    path = Path(path)
    doc = schema.read_json(path, "baseline", MAKE_BASELINE)
    if not isinstance(doc, dict) or doc.get("kind") != BASELINE_KIND:
        raise ResultsError(f"{path}: not a shadebench baseline (field 'kind' is not {BASELINE_KIND!r}); "
                           f"{MAKE_BASELINE}")
    if doc.get("schema_version") != BASELINE_SCHEMA:
        raise ResultsError(f"{path}: baseline schema version {doc.get('schema_version')!r}, this shadebench reads "
                           f"{BASELINE_SCHEMA}; {MAKE_BASELINE}")
    environment = doc.get("environment")
    if not isinstance(environment, dict) or not environment.get("gl_renderer"):
        raise ResultsError(f"{path}: field environment.gl_renderer is missing; {MAKE_BASELINE}")
    if not isinstance(doc.get("rows"), list) or not doc["rows"]:
        raise ResultsError(f"{path}: field 'rows' must be a non-empty list; {MAKE_BASELINE}")
    fix = f"the file is damaged or was edited by hand: {MAKE_BASELINE}"
    schema.check_rows(doc["rows"], path, schema.GATE_FIELDS, fix=fix)
    schema.check(_BASELINE_DOCUMENT, doc, "", path, fix)
    info = BaselineInfo(kind=doc["kind"], schema_version=doc["schema_version"], created=doc.get("created"),
                        results_schema_version=doc.get("results_schema_version"), source_folder=doc.get("from"))
    header = {k: v for k, v in doc.items() if k not in (*_BASELINE_OWN, "rows")}
    rows = tuple(case_rows(doc, path=path, required=schema.GATE_FIELDS, fix=fix))
    try:
        results = replace(Results.read(header, path=path, rows=rows), baseline=info)
    except TypeError as e:  # a part of a kind no check names
        raise ResultsError(f"{path}: {e}; {fix}") from None
    check_one_run(results)
    return results
