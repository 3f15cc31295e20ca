"""Suite files: the models, scenes, sizes, samplings, levels and timing plan of a benchmark suite, from TOML.

A suite file (every key optional but one [[model]]; the defaults are the values below, else `shadebench run`'s;
relative paths are resolved against the suite file's folder):

    [suite]
    name = "example"                # default: the file's stem
    sizes = [[640, 360]]            # [width, height] pairs or "WxH" strings; default: each scene's resolution
                                    # (quick: 640x360)
    samples = ["1", "ssaa4"]        # samplings as `run --samples` names them (a plain 4 means MSAA);
                                    # default 1, msaa4, ssaa4 (quick: 1, ssaa4)
    levels = [0.05, 0.25, 1.0]      # LOD levels: fractions, or labels "5%", "original", "x4";
                                    # default run's (meshes.lod.DEFAULT_LEVELS; quick: bench.sweep.QUICK)
    quick = false                   # the quick timing plan and defaults (as `run --quick`)
    search = true                   # search the crossovers between the levels (false: as `run --no-search`);
                                    # default: true, false where quick (a quick suite times every case)
    total_budget = 22.0             # seconds of timed frames a model may take, shared among its slices by their
                                    # cases (as `run --total-budget`); default: quick's 22 s, else run's
    method = "meshoptimizer"        # decimation backend (as `run --method`)
    targets = [0.9, 0.95, 0.98, 0.99]   # highlight SSIMs to answer for (as `run --targets`)
    frame = "body"                  # what the views frame: "body" or "all" (as `run --frame`)
    scene = "scenes/x.toml"         # the scene of every model without its own; default: the built-in scene

    [suite.timing]                  # overrides of the timing plan's fields (bench.timing.TimingPlan), e.g.
    budget = 2.0                    # seconds of timed frames a case may take

    [[model]]                       # one table per model, at least one
    source = "builtin:car"          # a builtin, a fetched name (nissan-gtr) or a path to a model file or folder
    name = "car"                    # its folder under --out; default from the source: car, torus, nissan-gtr
    scene = "scenes/night.toml"     # this model's scene (default: the suite's)
    optional = false                # true: a source that is absent is skipped with a warning naming it

Every unknown key, wrong type and non-finite number is a BenchError naming the file, the table, the key and
what is valid (the scene file's rules). A model listed twice (two scenes, say) needs a `name` for each.
"""
from __future__ import annotations

import argparse
import math
import re
import warnings
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

from ..errors import BenchError

SUITE_KEYS = ("name", "sizes", "samples", "levels", "quick", "search", "total_budget", "method", "targets", "frame",
              "scene", "timing")
MODEL_KEYS = ("source", "name", "scene", "optional")
#: A model's folder name; '@' is kept for DIR/<model>@<machine>/, and the suite's own files are not names.
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")
RESERVED = ("suite.json", "report.html", "summary.md", "tasks", "cache")


@dataclass(frozen=True)
class SuiteModel:
    """One model of a suite: its folder name, source (builtin:NAME or an absolute path) and scene."""

    name: str
    source: str
    scene_path: Path | None
    scene: object = field(compare=False, repr=False)  # shading.Scene, loaded and checked


@dataclass(frozen=True)
class Suite:
    """A parsed, checked suite file. sizes None: each model's scene resolution."""

    path: Path
    name: str
    models: tuple[SuiteModel, ...]
    skipped: tuple[str, ...]
    sizes: tuple | None
    samplings: tuple[str, ...]
    levels: tuple[float, ...]
    plan: object  # bench.timing.TimingPlan
    method: str
    targets: tuple[float, ...]
    frame: str
    quick: bool
    search: bool
    total_budget: float | None  # seconds of timed frames a model may take (None: quick's or run's default)

    def sizes_of(self, model: SuiteModel) -> list[tuple[int, int]]:
        return list(self.sizes) if self.sizes else [tuple(model.scene.resolution)]

    def identity(self) -> dict:
        """What a --resume must find unchanged (JSON-able): everything that defines the suite's cases."""
        return {"models": [{"name": m.name, "source": m.source, "scene": _scene_identity(m.scene)}
                           for m in self.models],
                "sizes": [list(s) for s in self.sizes] if self.sizes else None, "samplings": list(self.samplings),
                "levels": list(self.levels), "plan": asdict(self.plan), "method": self.method,
                "targets": list(self.targets), "frame": self.frame}


def _scene_identity(scene) -> dict:
    return {k: v for k, v in scene.to_dict().items() if k != "source"}


def load_suite(path) -> Suite:
    """A Suite from a TOML file (see the module docstring); every bad key is one BenchError naming it. The path
    is made absolute where it enters, and so is every path in the file (from the file's folder): the workers
    that read them run elsewhere."""
    path = Path(path).expanduser().resolve()
    data = _read_toml(path)
    _check_keys(data, ("suite", "model"), f"{path}", "the file's top level")
    table = data.get("suite", {})
    if not isinstance(table, dict):
        raise BenchError(f"{path}: suite must be a [suite] table, got {table!r}")
    _check_keys(table, SUITE_KEYS, f"{path}: [suite]", "[suite]")
    _non_finite(data, path)
    return _build(path, table, data.get("model"))


def _build(path: Path, table: dict, model_tables) -> Suite:
    from ..sweep import QUICK
    from meshes import FRAMINGS
    from meshes.lod import DEFAULT_METHOD, DEFAULT_LEVELS
    from bench.analysis.findings import TARGETS
    from shading.sampling import DEFAULT_SAMPLINGS
    where = f"{path}: [suite]"
    quick = _bool(table.get("quick", False), f"{where} quick")
    search = _bool(table.get("search", not quick), f"{where} search")
    total_budget = _seconds(table["total_budget"], f"{where} total_budget") if "total_budget" in table else None
    sizes = _sizes(table["sizes"], where) if "sizes" in table else ((QUICK.size,) if quick else None)
    samplings = _samplings(table.get("samples", list(QUICK.samplings if quick else DEFAULT_SAMPLINGS)), where)
    levels = _levels(table.get("levels", list(QUICK.levels if quick else DEFAULT_LEVELS)), where)
    method = _choice(table.get("method", DEFAULT_METHOD), _decimators(), f"{where} method")
    frame = _choice(table.get("frame", FRAMINGS[0]), FRAMINGS, f"{where} frame")
    targets = _targets(table.get("targets", list(TARGETS)), where)
    scene = _path(table["scene"], path, f"{where} scene") if "scene" in table else None
    name = _string(table.get("name", path.stem), f"{where} name")
    models, skipped = _models(model_tables, path, scene)
    return Suite(path=path, name=name, models=models, skipped=skipped, sizes=sizes, samplings=samplings,
                 levels=levels, plan=_plan(table.get("timing", {}), quick, where), method=method,
                 targets=targets, frame=frame, quick=quick, search=search, total_budget=total_budget)


def _read_toml(path: Path) -> dict:
    from shading.scene import read_toml
    return read_toml(path, "suite", BenchError)


def _check_keys(table: dict, known, where: str, what: str) -> None:
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise BenchError(f"{where}: unknown key(s) {', '.join(unknown)} in {what}; valid keys are "
                         f"{', '.join(sorted(known))}")


def _non_finite(data, path: Path, at: str = "") -> None:
    """Refuse nan and inf anywhere in the file, naming the key (TOML allows them; a suite does not)."""
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else ()
    for key, value in items:
        here = f"{at}[{key}]" if isinstance(data, list) else f"{at}.{key}" if at else str(key)
        if isinstance(value, float) and not math.isfinite(value):
            raise BenchError(f"{path}: {here} is {value}; every number in a suite must be finite")
        _non_finite(value, path, here)


def _bool(value, where: str) -> bool:
    if not isinstance(value, bool):
        raise BenchError(f"{where} must be true or false, got {value!r}")
    return value


def _seconds(value, where: str) -> float:
    """A number of seconds above 0 (non-finite numbers are refused for the whole file first: _non_finite)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise BenchError(f"{where} must be a number of seconds above 0, got {value!r}")
    return float(value)


def _string(value, where: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise BenchError(f"{where} must be a non-empty string, got {value!r}")
    return value


def _choice(value, choices, where: str) -> str:
    if value not in choices:
        raise BenchError(f"{where} must be one of {', '.join(choices)}, got {value!r}")
    return value


def _decimators() -> tuple[str, ...]:
    from meshes.lod import DECIMATORS
    return DECIMATORS


def _list(value, where: str, form: str) -> list:
    if not isinstance(value, list) or not value:
        raise BenchError(f"{where} must be a non-empty list of {form}, got {value!r}")
    return value


def _once(values: list, where: str) -> tuple:
    repeats = sorted({str(v) for v in values if values.count(v) > 1})
    if repeats:
        raise BenchError(f"{where}: {', '.join(repeats)} given more than once; list each once")
    return tuple(values)


def _sizes(value, where: str) -> tuple:
    from ..values import parse_size
    form = "[width, height] pairs or \"WxH\" strings, e.g. [[640, 360]]"
    out = []
    for item in _list(value, f"{where} sizes", form):
        pair = isinstance(item, list) and len(item) == 2 and all(
            isinstance(v, int) and not isinstance(v, bool) for v in item)
        if not (pair or isinstance(item, str)):
            raise BenchError(f"{where} sizes must be a list of {form}, got {item!r}")
        try:
            out.append(parse_size(item if isinstance(item, str) else f"{item[0]}x{item[1]}"))
        except argparse.ArgumentTypeError as e:
            raise BenchError(f"{where} sizes: {e}") from None
    return _once(out, f"{where} sizes")


def _samplings(value, where: str) -> tuple[str, ...]:
    from shading import ShadingError
    from shading.sampling import parse_sampling
    from ..sweep import REFERENCE_FACTOR
    out = []
    for item in _list(value, f"{where} samples", "samplings such as \"1\", \"msaa4\", \"ssaa4\""):
        if isinstance(item, bool) or not isinstance(item, (str, int)):
            raise BenchError(f"{where} samples: {item!r} is not a sampling; give \"1\", \"msaa4\" or \"ssaa4\"")
        try:
            sampling = parse_sampling(str(item))
        except ShadingError as e:
            raise BenchError(f"{where} samples: {e}") from None
        if sampling.samples >= REFERENCE_FACTOR ** 2:
            raise BenchError(f"{where} samples: {sampling.name} has {sampling.samples} samples a pixel, as many "
                             f"as the reference ({REFERENCE_FACTOR ** 2}); ask for fewer")
        out.append(sampling.name)
    return _once(out, f"{where} samples")


def _levels(value, where: str) -> tuple[float, ...]:
    from ..values import MAX_LEVEL, MIN_LEVEL, parse_lod
    out = []
    for item in _list(value, f"{where} levels", "fractions or labels such as 0.05, \"5%\", \"x4\""):
        if isinstance(item, bool) or not isinstance(item, (str, int, float)):
            raise BenchError(f"{where} levels: {item!r} is not a level; give 0.05, \"5%\", \"original\" or \"x4\"")
        try:
            level = parse_lod(str(item))
        except argparse.ArgumentTypeError:
            raise BenchError(f"{where} levels: {item!r} is not a level; give a fraction such as 0.05, or "
                             f"\"5%\", \"original\", \"x4\" (at least {MIN_LEVEL:g}, at most x{MAX_LEVEL:g})") from None
        out.append(level)
    return tuple(sorted(_once(out, f"{where} levels")))


def _targets(value, where: str) -> tuple[float, ...]:
    items = _list(value, f"{where} targets", "highlight SSIMs in (0, 1] such as 0.95")
    from bench.results.schema import is_target  # the one rule of a target, the command line's and the document's
    if not all(is_target(v) for v in items):
        raise BenchError(f"{where} targets must be highlight SSIMs in (0, 1] such as [0.9, 0.95], got {value!r}")
    return tuple(sorted(set(float(v) for v in items)))


def _timing_maxima() -> dict:
    """Each [suite.timing] field's largest value: the command line's bound, else what a results file holds (a
    larger one ran the tasks, whose results the suite then refused)."""
    from meshes.limits import MAX_BUDGET_SECONDS

    from ..results.schema import LARGEST, MOST
    from ..values import MAX_BATCH, MAX_ROUNDS
    endless = "as on the command line: past it a case's first pass would not end"
    held = "the most a results file holds"
    return {"batch": (MAX_BATCH, endless), "min_rounds": (MAX_ROUNDS, endless), "warmup": (MAX_BATCH, endless),
            "budget": (MAX_BUDGET_SECONDS, "as --budget"), "precision": (int(LARGEST), held),
            "lead_in_below": (int(LARGEST), held), "max_rounds": (MOST, held)}


def _plan(timing, quick: bool, where: str):
    """The timing plan: quick's or the full one, with [suite.timing]'s fields replaced."""
    from ..sweep import DEFAULT_PLAN, QUICK
    from ..timing import MIN_ROUNDS
    if not isinstance(timing, dict):
        raise BenchError(f"{where} timing must be a [suite.timing] table of timing plan fields, got {timing!r}")
    base = QUICK.plan if quick else DEFAULT_PLAN
    kinds = {f.name: type(getattr(base, f.name)) for f in fields(base)}
    _check_keys(timing, kinds, f"{where.replace('[suite]', '[suite.timing]')}", "[suite.timing]")
    maxima = _timing_maxima()
    for key, value in timing.items():
        number = not isinstance(value, bool) and isinstance(value, (int, float))
        if not number or (kinds[key] is int and not isinstance(value, int)):
            raise BenchError(f"{where} timing.{key} must be {'an integer' if kinds[key] is int else 'a number'}, "
                             f"got {value!r}")
        if key in maxima and value > maxima[key][0]:
            raise BenchError(f"{where} timing.{key} is {value:,}; at most {maxima[key][0]:,} ({maxima[key][1]})")
        if key == "min_rounds" and value < MIN_ROUNDS:
            raise BenchError(f"{where} timing.min_rounds is {value}; at least {MIN_ROUNDS}, the fewest rounds whose "
                             f"median has a 95% interval (as --rounds): give min_rounds = {MIN_ROUNDS} or more")
    try:
        return replace(base, **timing)
    except ValueError as e:
        raise BenchError(f"{where} timing: {e}") from None


def _path(value, suite_path: Path, where: str) -> Path:
    """A path of the file, relative to the suite file's folder, made absolute."""
    text = _string(value, where)
    path = Path(text).expanduser()
    return (path if path.is_absolute() else suite_path.parent / path).resolve()


def _models(tables, path: Path, suite_scene: Path | None) -> tuple[tuple[SuiteModel, ...], tuple[str, ...]]:
    if not isinstance(tables, list) or not tables or not all(isinstance(t, dict) for t in tables):
        raise BenchError(f"{path}: a suite needs at least one [[model]] table with a source, e.g. "
                         "[[model]] source = \"builtin:car\"")
    models, skipped, names = [], [], {}
    for i, table in enumerate(tables, 1):
        where = f"{path}: [[model]] {i}"
        _check_keys(table, MODEL_KEYS, where, "[[model]]")
        model = _model(table, path, where, suite_scene)
        if model is None:
            skipped.append(table["source"])
            continue
        if model.name in names:
            raise BenchError(f"{where} ({model.source}) and [[model]] {names[model.name]} both go to the folder "
                             f"{model.name}/; give one of them a `name`")
        names[model.name] = i
        models.append(model)
    if not models:
        raise BenchError(f"{path}: every [[model]] is optional and absent; nothing to run")
    return tuple(models), tuple(skipped)


def _model(table: dict, path: Path, where: str, suite_scene: Path | None) -> SuiteModel | None:
    """One [[model]] table checked; None for an optional model whose source is absent (with a warning)."""
    if "source" not in table:
        raise BenchError(f"{where}: source is missing; give a builtin (builtin:car), a fetched name or a path")
    optional = _bool(table.get("optional", False), f"{where} optional")
    text = _string(table["source"], f"{where} source")
    source, absent = _source(text, path, where)
    if absent:
        if not optional:
            raise BenchError(f"{where} source {text!r}: {absent}; give a builtin (builtin:car), a fetched name (see "
                             "`shadebench fetch`) or a path relative to the suite file")
        warnings.warn(f"{where} source {text!r}: {absent}; skipped (optional)", stacklevel=4)
        return None
    name = _string(table["name"], f"{where} name") if "name" in table else _default_name(table["source"])
    if not NAME.match(name) or name in RESERVED:
        raise BenchError(f"{where} name {name!r} cannot be a folder name here: use letters, digits, '.', '_' "
                         f"and '-' (not one of {', '.join(RESERVED)})")
    scene_path = _path(table["scene"], path, f"{where} scene") if "scene" in table else suite_scene
    return SuiteModel(name=name, source=source, scene_path=scene_path, scene=_scene(scene_path, where))


def _source(text: str, path: Path, where: str) -> tuple[str, str]:
    """(the source workers load: builtin:NAME or an absolute path, why it is absent or '')."""
    from meshes import MeshError
    from meshes.fetch import resolve_registered
    from meshes.procedural import BUILTINS
    if text.startswith("builtin:"):
        base, _, detail = text[len("builtin:"):].partition(":")
        if base not in BUILTINS or (detail and not detail.isdigit()):
            raise BenchError(f"{where} source {text!r}: no such builtin; give "
                             + ", ".join(f"builtin:{n}" for n in BUILTINS) + " (optionally :DETAIL, an integer)")
        return text, ""
    try:
        registered = resolve_registered(text)
    except MeshError as e:
        return text, str(e)
    found = registered.expanduser().resolve() if registered else _path(text, path, f"{where} source")
    return str(found), "" if found.exists() else f"{found} does not exist"


def _default_name(source: str) -> str:
    """car for builtin:car, sphere-16 for builtin:sphere:16, nissan-gtr for ../x/nissan-gtr.zip."""
    if source.startswith("builtin:"):
        return source[len("builtin:"):].replace(":", "-")
    stem = Path(source).name
    return Path(stem).stem if Path(stem).suffix else stem


def _scene(scene_path: Path | None, where: str):
    from shading import Scene, ShadingError, load_scene
    if scene_path is None:
        return Scene()
    try:
        return load_scene(scene_path)
    except ShadingError as e:
        raise BenchError(f"{where} scene: {e}") from None
