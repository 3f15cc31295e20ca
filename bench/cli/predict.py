"""`shadebench predict`: the seed question's crossover and each level's highlight SSIM per mode, predicted from the
ladder's meshes and the scene alone (bench.predict; no GL draw)."""
from __future__ import annotations

import json
import time

from .. import progress
from .args import absolute, level_list, model_source, samplings, sizes

PREDICT_FILE = "predict.json"

DESCRIPTION = ("Predict, from the LOD ladder's meshes and the scene alone (no GL draw), each level's highlight SSIM "
               "against the reference per mode, and how many times the triangles per-vertex needs to match "
               "per-fragment at the original (the seed question's crossover), with an interval, per size and "
               "sampling. Candidates: integral (the prediction's own), blythe, and the geometric-error baseline; "
               "their method and accuracy: docs/PREDICTION.md.")


def cmd_predict(args) -> int:
    import meshes
    from ..results.files import write_atomic
    from shading.sampling import DEFAULT_SAMPLINGS

    from ..predict import predict, text
    from .commands import load_scene_arg
    start = time.perf_counter()
    scene = load_scene_arg(args.scene)
    model = meshes.load(args.model)
    levels = meshes.lod_ladder(model, args.levels, recipe=meshes.Recipe(args.method),
                               progress=progress.callback("level"))
    doc = predict(levels, scene, args.sizes or [scene.resolution], args.samples or DEFAULT_SAMPLINGS, model,
                  frame=args.framing)
    print(text(doc))
    if args.out is not None:
        write_atomic(args.out / PREDICT_FILE, (json.dumps(doc, indent=1, allow_nan=False) + "\n").encode())
        print(f"{args.out / PREDICT_FILE}")
    print(f"predicted in {time.perf_counter() - start:.1f} s")
    return 0


def register_predict(sub) -> None:
    from meshes.lod import DECIMATORS, DEFAULT_LEVELS, DEFAULT_METHOD
    from shading.sampling import DEFAULT_SAMPLINGS

    from ..values import MAX_LEVEL
    from .commands import framing_argument
    p = sub.add_parser("predict", help="predict each level's highlight SSIM per mode and the seed question's "
                                       "crossover from the meshes and the scene (no GL draw)",
                       description=DESCRIPTION)
    p.add_argument("--model", type=model_source, default="builtin:car",
                   help="model: a .zip/folder/.json of parts, OBJ/PLY/STL/glTF, nissan-gtr, builtin:car (default)")
    p.add_argument("--scene", type=absolute, help="scene TOML file (default: built-in scene, see shading/scene.py)")
    framing_argument(p)
    p.add_argument("--sizes", type=sizes, help="comma-separated WIDTHxHEIGHT (default: the scene's resolution)")
    p.add_argument("--samples", type=samplings, metavar="LIST",
                   help="comma-separated samplings: 1, msaa4, ssaa4 (as run's --samples; default "
                        f"{','.join(DEFAULT_SAMPLINGS)})")
    p.add_argument("--levels", type=level_list("--levels"), default=tuple(DEFAULT_LEVELS),
                   help="comma-separated fractions of the original triangle count (or labels: 2%%, original, "
                        f"x4), at most x{MAX_LEVEL:g}; the finest stands for the reference "
                        f"(default {','.join(f'{t:g}' for t in DEFAULT_LEVELS)}, run's)")
    p.add_argument("--method", choices=DECIMATORS, default=DEFAULT_METHOD,
                   help=f"decimation backend (default {DEFAULT_METHOD}, as run's)")
    p.add_argument("--out", type=absolute, default=None,
                   help=f"folder to write {PREDICT_FILE} in (default: stdout only)")
    progress.add_quiet_option(p)
    p.set_defaults(func=cmd_predict, inputs=lambda a: [a.model, a.scene],
                   outputs=lambda a: [] if a.out is None else [a.out / PREDICT_FILE])
