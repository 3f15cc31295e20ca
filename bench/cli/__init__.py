"""The shadebench command line. Bad input prints one line `shadebench: error: ...` and exits 2; a bug prints its
traceback, says it is a bug, and exits 1."""
from __future__ import annotations

import argparse
import signal
import sys
import threading
import warnings

from bench.results.files import ShadebenchError

from .. import progress
from ..errors import is_user_error, one_line

EXIT_BAD_INPUT = 2
EXIT_BUG = 1
#: Ctrl-C (SIGINT) and SIGTERM end a command with the shell's codes for them: 128 + the signal's number.
EXIT_INTERRUPTED = 128 + signal.SIGINT
EXIT_TERMINATED = 128 + signal.SIGTERM
#: Where a bug is reported (docs/METHOD.md, Commands: the repository's issue tracker).
REPORT_BUGS = "the shadebench repository's issue tracker"


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread as Ctrl-C is, so that the same clean-up runs (finished work is kept)."""


def _terminate(signum, frame) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # a second SIGTERM during the clean-up ends the process
    raise Terminated()


def cmd_fetch(args) -> int:
    from meshes.fetch import fetch
    folder = fetch(args.name, args.dest, base_url=args.base_url, progress=progress.callback("fetch", lines=10))
    print(f"{args.name}: {folder} (use --model {args.name})")
    return 0


def cmd_lod(args) -> int:
    import pandas as pd

    import meshes
    model = meshes.load(args.model)
    recipe = meshes.Recipe(args.method, fallback=not args.no_fallback, subdivision=args.subdivision)
    levels = meshes.lod_ladder(model, args.levels, recipe=recipe, use_cache=not args.no_cache,
                               progress=progress.callback("level"))
    table = pd.DataFrame([{
        "level": lv.label, "method": lv.method, "requested": lv.requested_triangles,
        "triangles": lv.achieved_triangles, "vertices": lv.vertices,
        "off": f"{100 * (lv.achieved_triangles / max(lv.requested_triangles, 1) - 1):+.1f}%",
        "hausdorff_max": f"{lv.hausdorff_max:.2e}", "hausdorff_mean": f"{lv.hausdorff_mean:.2e}",
        "seconds": f"{lv.seconds:.2f}",
        "fallback": f"{lv.fallback_parts}>{lv.fallback_method}" if lv.fallback_parts else "-"} for lv in levels])
    print(f"{model.name}: {model.triangle_count} triangles, {model.vertex_count} vertices, {len(model.parts)} parts"
          " (hausdorff as a fraction of the bounding-box diagonal)")
    print(table.to_string(index=False))
    for lv in levels:
        if lv.note:
            print(f"note {lv.label}: {lv.note}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from meshes.lod import DECIMATORS, DEFAULT_METHOD, DEFAULT_LEVELS, FALLBACK, SUBDIVIDERS

    from ..values import MAX_LEVEL
    from .args import absolute, level_list, model_source, renamed
    parser = argparse.ArgumentParser(
        prog="shadebench", description="What does shading accuracy cost? Per-vertex against per-fragment lighting "
                                       "across a ladder of mesh resolutions.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("fetch", help="download a named model (nissan-gtr) and verify every file",
                       description="Download a named model's files from their public source at a pinned commit, "
                                   "verify the SHA-256 of each, and make --model NAME resolve to them.")
    p.add_argument("name", help="model name: nissan-gtr")
    p.add_argument("--dest", type=absolute,
                   help="folder to put the files in (default: ~/.local/share/shadebench/NAME)")
    p.add_argument("--base-url", help="fetch from this mirror instead of the public source")
    progress.add_quiet_option(p)
    p.set_defaults(func=cmd_fetch)

    p = sub.add_parser("lod", help="build and print the LOD ladder of a model",
                       description="Weld and decimate below and subdivide above the original; print each "
                                   "level's requested and achieved triangles, vertices, geometric error, time "
                                   "and the parts that fell back to another method.")
    p.add_argument("--model", type=model_source, default="builtin:car",
                   help="model: a .zip/folder/.json of parts, OBJ/PLY/STL/glTF, nissan-gtr, builtin:car (default)")
    p.add_argument("--levels", type=level_list("--levels"), default=tuple(DEFAULT_LEVELS),
                   help="comma-separated fractions of the original triangle count (or labels: 2%%, original, "
                        f"x4); above 1 powers of 4, at most x{MAX_LEVEL:g} "
                        f"(default {','.join(f'{t:g}' for t in DEFAULT_LEVELS)})")
    renamed(p, "--targets", "--levels")  # --targets are accuracy targets (run); levels are --levels everywhere
    p.add_argument("--method", choices=DECIMATORS, default=DEFAULT_METHOD,
                   help=f"decimation backend (default {DEFAULT_METHOD})")
    p.add_argument("--no-fallback", action="store_true",
                   help="keep the method's own result on parts where it stalls, instead of decimating them again "
                        f"with its fallback ({', '.join(f'{a} to {b}' for a, b in FALLBACK.items())})")
    p.add_argument("--subdivision", choices=SUBDIVIDERS, default=SUBDIVIDERS[0],
                   help="subdivision above the original: midpoint keeps the geometry (default), loop smooths it")
    p.add_argument("--no-cache", action="store_true", help="recompute levels instead of reading the cache")
    progress.add_quiet_option(p)
    p.set_defaults(func=cmd_lod)

    _add_later_commands(sub)
    return parser


def _add_later_commands(sub) -> None:
    """Commands whose code lives in the other modules of bench/cli/ register themselves here."""
    from . import commands, history, predict, suite
    commands.register(sub)
    predict.register_predict(sub)
    history.register_history(sub)
    suite.register(sub)


def _one_line_warnings() -> None:
    def show(message, category, filename, lineno, file=None, line=None):
        sys.stderr.write(f"shadebench: warning: {message}\n")
    warnings.showwarning = show


def main(argv: list[str] | None = None) -> int:
    from ..environment import steady_software_rasterizer
    steady_software_rasterizer()  # before any command makes a GL context
    _one_line_warnings()
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminate) if main_thread else None
    try:
        return _run(argv)
    finally:
        if main_thread and previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _run(argv: list[str] | None) -> int:
    """The command, with every way it can end made one line and an exit code (see the module docstring); an
    interrupt while the parser is built (its imports take a second) or the arguments read is one line too."""
    args = None
    try:
        args = build_parser().parse_args(argv)
        progress.set_quiet(getattr(args, "quiet", False))
        _check_outputs(args)
        return args.func(args)
    except Terminated:
        sys.stderr.write(f"shadebench: interrupted (SIGTERM); finished work is kept{_then(args)}\n")
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        sys.stderr.write(f"shadebench: interrupted; finished work is kept{_then(args)}\n")
        return EXIT_INTERRUPTED
    except ShadebenchError as e:  # bad input, raised where it entered
        sys.stderr.write(f"shadebench: error: {one_line(e)}\n")
        return EXIT_BAD_INPUT
    except Exception as e:  # the user's files or disk (bench.errors.is_user_error), or a bug
        if not is_user_error(e):
            import traceback
            traceback.print_exc()
            sys.stderr.write(f"shadebench: this is a bug in shadebench, not in your input; please report it to "
                             f"{REPORT_BUGS} with the traceback above and the command you ran\n")
            return EXIT_BUG
        sys.stderr.write(f"shadebench: error: {one_line(e)}\n")
        return EXIT_BAD_INPUT


def _check_outputs(args) -> None:
    """Before any work: no file the command writes (its `outputs`, a function of its arguments set with its
    parser's defaults) is one of its `inputs` or a file of a run's results (bench.folder.check_output)."""
    from pathlib import Path

    from ..errors import BenchError
    from ..folder import check_output
    outputs = getattr(args, "outputs", None)
    if outputs is None:
        return
    own = getattr(args, "own", lambda a: None)(args)
    inputs = getattr(args, "inputs", lambda a: ())(args)
    seen = {}
    for path in outputs(args):
        if path is None:
            continue
        check_output(path, inputs, own=own)
        same = seen.setdefault(Path(path).expanduser().absolute().resolve(), path)
        if same is not path:  # history --out H --json H: the second would replace the first
            raise BenchError(f"{path} is given for two of this command's outputs; give each its own file")


def _then(args) -> str:
    """What a command says to do after it was interrupted (its `interrupted` default, e.g. suite's), if anything."""
    then = getattr(args, "interrupted", None)
    return f", {then}" if then else ""
