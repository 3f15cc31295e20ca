"""The shadebench command line. Bad input prints one line `shadebench: error: ...` and exits 2; a bug prints its
traceback, says it is a bug, and exits 1."""
from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from reports.files import ShadebenchError

from . import progress
from .errors import is_user_error, one_line

EXIT_BAD_INPUT = 2
EXIT_BUG = 1
#: Where a bug is reported (README: the repository's issue tracker).
REPORT_BUGS = "the shadebench repository's issue tracker"


def _targets(text: str) -> list[float]:
    try:
        return [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--targets takes comma-separated fractions such as 0.02,0.1,1,4; "
                                         f"got {text!r}") from None


def cmd_fetch(args) -> int:
    from meshes.fetch import fetch
    folder = fetch(args.name, args.dest, base_url=args.base_url, progress=progress.callback("fetch", lines=10))
    print(f"{args.name}: {folder} (use --model {args.name})")
    return 0


def cmd_lod(args) -> int:
    import pandas as pd

    import meshes
    model = meshes.load(args.model)
    levels = meshes.lod_ladder(model, args.targets, method=args.method, fallback=not args.no_fallback,
                               subdivision=args.subdivision, use_cache=not args.no_cache,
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
    from meshes.lod import DECIMATORS, DEFAULT_METHOD, DEFAULT_TARGETS, FALLBACK, SUBDIVIDERS
    parser = argparse.ArgumentParser(
        prog="shadebench", description="What does shading accuracy cost? Per-vertex against per-fragment lighting "
                                       "across a ladder of mesh resolutions.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("fetch", help="download a named model (nissan-gtr) and verify every file",
                       description="Download a named model's files from their public source at a pinned commit, "
                                   "verify the SHA-256 of each, and make --model NAME resolve to them.")
    p.add_argument("name", help="model name: nissan-gtr")
    p.add_argument("--dest", type=Path, help="folder to put the files in (default: ~/.local/share/shadebench/NAME)")
    p.add_argument("--base-url", help="fetch from this mirror instead of the public source")
    progress.add_quiet_option(p)
    p.set_defaults(func=cmd_fetch)

    p = sub.add_parser("lod", help="build and print the LOD ladder of a model",
                       description="Weld and decimate below and subdivide above the original; print each "
                                   "level's requested and achieved triangles, vertices, geometric error, time "
                                   "and the parts that fell back to another method.")
    p.add_argument("--model", default="builtin:car",
                   help="model: a .zip/folder/.json of parts, OBJ/PLY/STL/glTF, nissan-gtr, builtin:car (default)")
    p.add_argument("--targets", type=_targets, default=list(DEFAULT_TARGETS),
                   help="comma-separated fractions of the original triangle count; above 1 powers of 4 "
                        f"(default {','.join(f'{t:g}' for t in DEFAULT_TARGETS)})")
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
    """Commands whose code lives in other modules of bench/ register themselves here."""
    from . import commands, suite
    commands.register(sub)
    suite.register(sub)


def _one_line_warnings() -> None:
    def show(message, category, filename, lineno, file=None, line=None):
        sys.stderr.write(f"shadebench: warning: {message}\n")
    warnings.showwarning = show


def main(argv: list[str] | None = None) -> int:
    from .environment import steady_software_rasterizer
    steady_software_rasterizer()  # before any command makes a GL context
    _one_line_warnings()
    parser = build_parser()
    args = parser.parse_args(argv)
    progress.set_quiet(getattr(args, "quiet", False))
    try:
        return args.func(args)
    except KeyboardInterrupt:
        sys.stderr.write("shadebench: interrupted; finished work is kept\n")
        return 130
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


if __name__ == "__main__":
    sys.exit(main())
