"""The layering of docs/DESIGN.md, checked on the source: every import (module level and inside functions) of the
four packages, parsed with ast, forms no cycle and goes only the allowed way; shared definitions exist once; no
function is longer than MAX_FUNCTION_LINES."""
from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("meshes", "shading", "bench", "reports")
#: A function longer than this does too much to read at once: split it.
MAX_FUNCTION_LINES = 50
#: The layers the import rule is about: the four packages, with bench's two subpackages that are rooms of their
#: own (the results document's types, and the analysis) counted apart from the rest of bench, the harness.
LAYERS = ("bench.results", "bench.analysis", "meshes", "shading", "reports", "bench")
#: What each layer may import of the others (docs/DESIGN.md, Packages): the harness -> shading -> meshes; the harness
#: -> reports (pages) -> the analysis -> the results document.
ALLOWED = {
    "bench.results": set(),
    "bench.analysis": {"bench.results"},
    "meshes": set(),
    "shading": {"meshes"},
    "reports": {"bench.analysis", "bench.results"},
    "bench": {"meshes", "shading", "reports", "bench.analysis", "bench.results"},
}
#: Open to every layer: bench.results.files (the error base and the atomic writer) and bench.results.vocabulary
#: (the names every package shares: the sampling grammar); both standard library only.
OPEN_TO_ALL = {"bench.results.files", "bench.results.vocabulary"}


def layer(module: str) -> str:
    """The layer (LAYERS) a dotted module name belongs to."""
    return next(name for name in LAYERS if module == name or module.startswith(name + "."))


@cache
def modules() -> dict[str, Path]:
    """Dotted module name -> file, for every .py file of the four packages ('bench' is bench/__init__.py)."""
    out = {}
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            parts = path.relative_to(REPO).with_suffix("").parts
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


@cache
def trees() -> dict[str, ast.Module]:
    return {name: ast.parse(path.read_text(), filename=str(path)) for name, path in modules().items()}


def _absolute(module: str, node: ast.ImportFrom) -> str:
    """The absolute name `from ...x import` refers to, inside `module`."""
    if not node.level:
        return node.module or ""
    package = module.split(".") if modules()[module].name == "__init__.py" else module.split(".")[:-1]
    base = package[:len(package) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports_of(module: str) -> set[str]:
    """The project modules `module` imports anywhere in its file. `from pkg import name` is an edge to pkg.name
    where that is a module (a submodule import does not run more of pkg than its parent import already did),
    else to pkg; imports of other libraries are left out."""
    known = modules()
    found = set()
    for node in ast.walk(trees()[module]):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(module, node)
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
        else:
            continue
        found.update(n for n in names if n in known and n != module)
    return found


@cache
def graph() -> dict[str, frozenset[str]]:
    return {m: frozenset(imports_of(m)) for m in modules()}


def cycles(edges: dict[str, frozenset[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each as a closed path through it."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(_path(sorted(component), edges))
    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def _path(component: list[str], edges) -> list[str]:
    """A shortest closed path from the component's first module back to itself, within the component."""
    start, inside = component[0], set(component)
    previous, frontier = {}, [start]
    while frontier:
        following = []
        for v in frontier:
            for w in sorted(edges[v] & inside):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(previous[path[-1]])
                    return [*reversed(path), start]
                if w not in previous:
                    previous[w] = v
                    following.append(w)
        frontier = following
    return component


def defs(tree: ast.Module, module: str) -> list[tuple[str, ast.FunctionDef]]:
    """(module:qualified name, node) of every function and method in tree, nested ones too ('m:Box.size.inner')."""
    out = []

    def walk(node, prefix):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                out.append((f"{module}:{prefix}{child.name}", child))
                walk(child, f"{prefix}{child.name}.")
            elif isinstance(child, ast.ClassDef):
                walk(child, f"{prefix}{child.name}.")
            else:
                walk(child, prefix)
    walk(tree, "")
    return out


def function_lengths(tree: ast.Module, module: str) -> list[tuple[str, int]]:
    """(module:qualified name, lines from `def` to its last line) of every function and method in tree; a
    nested function counts on its own and inside its outer one."""
    return [(name, node.end_lineno - node.lineno + 1) for name, node in defs(tree, module)]


def functions() -> list[tuple[str, int]]:
    return [entry for module, tree in trees().items() for entry in function_lengths(tree, module)]


# The checker checks itself first: a test of a graph checker that cannot see a cycle passes on anything.
def test_the_cycle_finder_finds_a_cycle_and_passes_a_tree():
    tree = {"a": frozenset({"b", "c"}), "b": frozenset({"c"}), "c": frozenset()}
    assert cycles(tree) == []
    ring = {"a": frozenset({"b"}), "b": frozenset({"c"}), "c": frozenset({"a"}), "d": frozenset({"a"})}
    assert cycles(ring) == [["a", "b", "c", "a"]]
    assert cycles({"a": frozenset({"b"}), "b": frozenset({"a"})}) == [["a", "b", "a"]]


def test_the_length_measure_counts_every_line_of_a_def():
    source = """
def short():
    return 1


class Box:
    @property
    def size(self):
        def inner():
            if True:
                return 2
        return inner()
"""
    assert function_lengths(ast.parse(source), "m") == [("m:short", 2), ("m:Box.size", 5), ("m:Box.size.inner", 3)]


def test_the_import_reader_sees_function_level_and_relative_imports():
    # bench/cli/__init__.py imports bench.cli.commands inside a function, and bench.progress relatively at module
    # level.
    edges = graph()
    assert "bench.cli.commands" in edges["bench.cli"] and "bench.progress" in edges["bench.cli"]
    assert "bench.results.files" in edges["meshes.cache"] and "meshes.model" in edges["meshes.cache"]
    assert "bench.sweep" in edges["bench.cli.commands"]  # `from ..sweep import ...` inside cmd_run
    assert len(modules()) > 30 and all(p.is_file() for p in modules().values())


def test_no_import_cycle():
    found = cycles(graph())
    assert not found, "import cycles (module level or inside functions): " + "; ".join(" -> ".join(c) for c in found)


def test_packages_import_only_downwards():
    wrong = sorted(f"{m} imports {target}" for m, targets in graph().items() for target in targets
                   if layer(target) != layer(m) and target not in OPEN_TO_ALL and target != "bench"
                   and layer(target) not in ALLOWED[layer(m)])
    assert not wrong, "imports against the layering (docs/DESIGN.md, Packages): " + \
        "; ".join(wrong)


@pytest.mark.parametrize("module", sorted(OPEN_TO_ALL))
def test_what_every_package_may_import_is_standard_library_only(module):
    tree = trees()[module]
    imported = {alias.name.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.Import)
                for alias in node.names}
    imported |= {(node.module or "").split(".")[0] for node in ast.walk(tree)
                 if isinstance(node, ast.ImportFrom) and not node.level}
    import sys
    assert imported <= set(sys.stdlib_module_names) | {"__future__"}, imported


@pytest.mark.parametrize("name", ["write_atomic", "read_results", "render_name"])
def test_one_definition(name):
    where = sorted(module for module, tree in trees().items() for node in ast.walk(tree)
                   if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name == name)
    assert len(where) == 1, f"def {name} in {where or 'no module'}: there must be exactly one"


def test_the_user_errors_share_one_base():
    from bench.errors import BenchError
    from meshes import MeshError
    from bench.results.files import ShadebenchError
    from bench.results.schema import ResultsError
    from shading import ShaderCompileError, ShadingError
    for error in (MeshError, ShadingError, ShaderCompileError, BenchError, ResultsError):
        assert issubclass(error, ShadebenchError) and issubclass(error, ValueError), error


def test_no_function_is_longer_than_the_limit():
    long = sorted(((n, name) for name, n in functions() if n > MAX_FUNCTION_LINES), reverse=True)
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines: " + ", ".join(f"{name} ({n})" for n, name in long)


# Parameters --------------------------------------------------------------------------------------------------
#: A function that takes more than this many parameters passes around what one object should carry.
MAX_PARAMETERS = 6


def parameter_counts(tree: ast.Module, module: str) -> list[tuple[str, int]]:
    """(module:qualified name, parameters) of every function and method: positional, keyword-only and the
    * and ** catch-alls each count one; self and cls do not."""
    out = []
    for name, node in defs(tree, module):
        a = node.args
        names = [p.arg for p in (*a.posonlyargs, *a.args, *a.kwonlyargs)]
        out.append((name, len(names) + bool(a.vararg) + bool(a.kwarg) - (names[:1] in (["self"], ["cls"]))))
    return out


def test_the_parameter_count_counts_every_kind_of_parameter():
    source = """
def f(a, b=1, *rest, c, d=2, **more):
    pass


class K:
    def m(self, x, /, y):
        pass
"""
    assert parameter_counts(ast.parse(source), "m") == [("m:f", 6), ("m:K.m", 2)]


def test_no_function_has_more_than_six_parameters():
    many = sorted(f"{name} ({n})" for module, tree in trees().items() for name, n in parameter_counts(tree, module)
                  if n > MAX_PARAMETERS)
    assert not many, f"functions with more than {MAX_PARAMETERS} parameters: " + ", ".join(many)


# Typed rows --------------------------------------------------------------------------------------------------
#: Where a results row may be a dict: the format's definition and its upgrades (bench.results.schema) and the typed rows
#: made from it (bench.results.rows). Everywhere else, the store and the suite's merge included, a row is a
#: bench.results.rows.CaseRow and a document a bench.results.document.Results.
ROW_DICT_MODULES = {"bench.results.schema", "bench.results.rows"}


def row_only_names() -> set[str]:
    """The field names only a case row has: results.csv's columns and results.json's raw lists, less the names
    that other documents share as a word of their own (the case key, which planned cases and labels are made
    of; the fields of the results document; the configurations of bench.analysis.findings and answer.json, which are
    typed and documented apart)."""
    from dataclasses import fields

    from bench.analysis import findings
    from bench.results import rows
    from bench.results import schema
    answer = {"accuracy", "frame_ms_ci", "cases", *schema.KEY, "triangles", "frame_ms", "bounded_by",
              findings.ACCURACY}
    names = set(schema.COLUMNS) | {f.name for f in fields(rows.Timing)}
    return names - set(schema.KEY) - set(schema.DOCUMENT_FIELDS) - {f.name for f in fields(findings.Configuration)} \
        - answer


#: Where another document has a field of the same name as a row-only column: (module, name) and whose field it is.
SAME_WORD_ELSEWHERE = {
    ("meshes.loaders", "vertices"): "a part's vertex array in a lab JSON file",
    ("bench.suite.file", "method"): "a suite file's decimation method, a key of its [suite] table",
    ("bench.studies", "ratios"): "a timing study's block: the per-round ratios it timed",
    ("bench.studies", "rounds"): "a timing study's result: the rounds of each of its blocks",
    ("bench.studies", "frame_per_calibration"): "a timing study's result: a quantity it compares, by name",
}


def literal_lookups(tree: ast.Module, names: set[str]) -> list[tuple[int, str]]:
    """(line, name) of every `x["name"]` and `x.get("name", ...)` whose name is in `names`."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Subscript) and isinstance(node.slice, ast.Constant):
            key = node.slice.value
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "get" \
                and node.args and isinstance(node.args[0], ast.Constant):
            key = node.args[0].value
        else:
            continue
        if isinstance(key, str) and key in names:
            out.append((node.lineno, key))
    return out


def raw_row_loops(tree: ast.Module) -> list[int]:
    """Lines that go through a document's raw rows one by one: a `for` or comprehension over `x["rows"]` or
    `x.get("rows")`, or over a name bound to one in the same function (counting them, len(), is not reading)."""
    def is_rows(node) -> bool:
        return bool(literal_lookups(ast.Module(body=[ast.Expr(node)], type_ignores=[]), {"rows"})) and (
            isinstance(node, ast.Subscript) or isinstance(node, ast.Call))
    def own(scope):
        """The nodes of a scope, not those of the functions inside it (each is a scope of its own)."""
        stack = list(ast.iter_child_nodes(scope))
        while stack:
            node = stack.pop()
            yield node
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                stack.extend(ast.iter_child_nodes(node))
    out = []
    scopes = [n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Module))]
    for scope in scopes:
        bound = {t.id for n in own(scope) if isinstance(n, ast.Assign) and is_rows(n.value)
                 for t in n.targets if isinstance(t, ast.Name)}
        for n in own(scope):
            it = n.iter if isinstance(n, (ast.For, ast.comprehension)) else None
            if it is not None and (is_rows(it) or isinstance(it, ast.Name) and it.id in bound):
                out.append(getattr(n, "lineno", getattr(it, "lineno", 0)))
    return sorted(set(out))


def test_the_loop_finder_finds_loops_over_raw_rows():
    source = ('def f(doc):\n    rows = doc["rows"]\n    n = len(doc["rows"])\n    a = [r for r in rows]\n'
              '    for r in doc.get("rows", []):\n        pass\n    return [r for r in case_rows(doc)]\n')
    assert raw_row_loops(ast.parse(source)) == [4, 5]


def test_the_lookup_finder_finds_subscripts_and_gets():
    source = 'a = r["ratios"]\nb = r.get("ratios", [])\nc = r.timing.ratios\nd = r["other"]\n'
    assert literal_lookups(ast.parse(source), {"ratios"}) == [(1, "ratios"), (2, "ratios")]


def test_rows_are_read_typed_not_by_literal_column_names():
    """No module outside bench.results.schema and bench.results.rows looks a row's column up by a string literal, and only
    the writers (ROW_DICT_MODULES) go through a document's raw "rows": everywhere else a row is a
    bench.results.rows.CaseRow, read by attribute. Checked on the source: every `x["col"]` and `x.get("col")` whose name only a case row has."""
    names = row_only_names()
    assert {"ratios", "frame_ms_p10", "calibration_ratios", "ssim_pair"} <= names  # the check checks something
    found = sorted(f"{module}:{line} [{key!r}]" for module, tree in trees().items()
                   if module not in {"bench.results.schema", "bench.results.rows"}
                   for line, key in literal_lookups(tree, names) if (module, key) not in SAME_WORD_ELSEWHERE)
    raw = sorted(f"{module}:{line}" for module, tree in trees().items() if module not in ROW_DICT_MODULES
                 for line in raw_row_loops(tree))
    assert not found, "rows looked up by a literal column name (read the typed row's attribute): " + ", ".join(found)
    assert not raw, "a document's raw rows read one by one outside the writers (use bench.results.rows.case_rows): " + \
        ", ".join(raw)


# The design document -----------------------------------------------------------------------------------------
DESIGN = REPO / "docs" / "DESIGN.md"


def design_table(header: str) -> list[list[str]]:
    """The rows of the markdown table in docs/DESIGN.md whose header row starts with `header`, as cells."""
    lines = DESIGN.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {header} |"))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append([cell.strip() for cell in line.strip().strip("|").split("|")])
    return rows


def test_the_design_names_the_packages_and_their_arrows_as_the_code_has_them():
    named = {}
    for package, _, imports in design_table("package"):
        name = package.strip("`/").replace("/", ".")
        named[name] = set() if imports == "none" else {p.strip() for p in imports.split(",")}
    assert named == ALLOWED


def test_the_subpackages_exist_as_the_design_names_them():
    """Every subpackage of bench/ that docs/DESIGN.md names exists with the modules it lists, and every
    subpackage the code has is named there."""
    import re
    named = {}
    for subpackage, modules_cell in design_table("subpackage"):
        path = subpackage.strip("`").rstrip("/")
        named[path] = re.findall(r"^`(\w+)`|[;,] `(\w+)`|\), `(\w+)`", modules_cell)
        named[path] = [next(g for g in groups if g) for groups in named[path]]
    assert named, "docs/DESIGN.md has no subpackage table"
    for path, listed in named.items():
        assert (REPO / path / "__init__.py").is_file(), f"docs/DESIGN.md names {path}/, which is not a package"
        missing = [m for m in listed if not (REPO / path / f"{m}.py").is_file()]
        assert not missing, f"docs/DESIGN.md lists {missing} in {path}/, which has no such module"
        unlisted = sorted(p.stem for p in (REPO / path).glob("*.py") if p.stem != "__init__" and p.stem not in listed)
        assert not unlisted, f"{path}/ has modules docs/DESIGN.md does not list: {unlisted}"
    actual = {str(p.parent.relative_to(REPO)) for p in (REPO / "bench").glob("*/__init__.py")}
    assert actual == set(named), f"subpackages of bench/ {sorted(actual)}, named in docs/DESIGN.md {sorted(named)}"


def test_what_reports_must_write_again_equals_its_owner():
    """reports imports no other package, so the one value it shares with them is written there again: the largest
    picture it decodes is GL's largest framebuffer. (The SSIM recipe and its luminance are reports.pictures'
    own, and bench.metrics uses them: one definition.)"""
    from bench import metrics
    from meshes import limits
    from reports import pictures
    assert pictures.MAX_PICTURE_PIXELS == limits.MAX_FRAMEBUFFER_SIDE ** 2
    assert metrics.LUMA is pictures.LUMA


# One writer of the document ----------------------------------------------------------------------------------
#: The one module that writes a run's results document (docs/DESIGN.md "The results format").
DOCUMENT_WRITER = "bench.store"


def document_writes(tree: ast.Module) -> list[tuple[int, str]]:
    """(line, what) of every write into a document: a subscript assigned on a name or attribute called `doc`
    (doc[...] = ..., x.doc[...] += ...), and every call of bench.store.write_results."""
    out = []
    for node in ast.walk(tree):
        targets = node.targets if isinstance(node, ast.Assign) else [node.target] \
            if isinstance(node, (ast.AugAssign, ast.AnnAssign)) else []
        for t in targets:
            base = t.value if isinstance(t, ast.Subscript) else None
            while isinstance(base, ast.Subscript):
                base = base.value
            if isinstance(base, ast.Name) and base.id == "doc" or isinstance(base, ast.Attribute) and base.attr == "doc":
                out.append((node.lineno, "doc[...] ="))
        if isinstance(node, ast.Call):
            name = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
            if name == "write_results":
                out.append((node.lineno, "write_results()"))
    return out


def test_the_write_finder_finds_writes_into_a_document():
    source = 'doc["a"] = 1\nx.doc["b"]["c"] += 2\nd = {}\nd["e"] = 3\nwrite_results(f, r)\nstore.write_results(f, r)\n'
    assert document_writes(ast.parse(source)) == [(1, "doc[...] ="), (2, "doc[...] ="), (5, "write_results()"),
                                                  (6, "write_results()")]


def test_only_the_store_writes_the_document():
    found = sorted(f"{module}:{line} {what}" for module, tree in trees().items() if module != DOCUMENT_WRITER
                   for line, what in document_writes(tree) if not module.startswith("tests"))
    assert not found, "the results document written outside bench.store (use its named methods): " + ", ".join(found)


def test_the_design_lists_the_modules_beside_the_subpackages_of_bench():
    """docs/DESIGN.md names every module of bench/ outside its subpackages (`Beside them in bench/: ...`), and
    only those."""
    import re
    text = " ".join(DESIGN.read_text().split())
    start = text.index("Beside them in `bench/`:")
    listed = set(re.findall(r"`(\w+)`", text[start:text.index(".", text.index("(timing studies)", start))]))
    actual = {p.stem for p in (REPO / "bench").glob("*.py") if p.stem != "__init__"}
    assert listed - {"bench"} == actual, f"listed but absent: {sorted(listed - {'bench'} - actual)}; " \
                                         f"present but not listed: {sorted(actual - listed)}"


def test_the_quick_run_draws_the_same_examples_everywhere():
    """The quick command's property tests are derandomised (tests/quick.py): the same examples on every machine;
    the full run (CI's) explores."""
    from hypothesis import settings

    from tests import quick
    assert settings().derandomize is (not quick.FULL)
    # The quick run carries nothing from one run to the next. (The full run's database is Hypothesis's default: a
    # folder here, none where Hypothesis sees a CI environment, whose own profile sets database=None.)
    assert settings().database is None or quick.FULL


def test_one_class_name_one_meaning():
    """No class name is defined in two layers (LAYERS): a Scene of the results document and the Scene that draws
    would read alike in a traceback and mean two things."""
    where: dict[str, set[str]] = {}
    for module, tree in trees().items():
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef):
                where.setdefault(node.name, set()).add(module)
    twice = {name: sorted(mods) for name, mods in where.items() if len(mods) > 1}
    assert not twice, f"class names defined in two modules: {twice}"


def test_no_private_name_is_imported_across_modules():
    """A `_name` is its module's own: another module that needs it needs it public."""
    found = sorted(f"{module} imports {alias.name}" for module, tree in trees().items() for node in ast.walk(tree)
                   if isinstance(node, ast.ImportFrom) for alias in node.names
                   if alias.name.startswith("_") and alias.name != "__future__" or (alias.asname or "").startswith("_"))
    assert not found, "; ".join(found)


def test_the_samples_a_row_may_hold_are_one_bound():
    """bench.results imports no other package, so it writes meshes.limits' bound on a row's raw lists again."""
    from bench.results import schema
    from meshes import limits
    assert schema.MAX_ROW_SAMPLES == limits.MAX_ROW_SAMPLES
