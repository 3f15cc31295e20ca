"""Subcommands beyond fetch and lod: render, run, report, gate, baseline."""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def parse_size(text: str) -> tuple[int, int]:
    """'1280x720' -> (1280, 720)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must be WIDTHxHEIGHT such as 1280x720, got {text!r}") from None
    if not (16 <= w <= 16384 and 16 <= h <= 16384):
        raise argparse.ArgumentTypeError(f"size must be 16..16384 pixels a side, got {text!r}")
    return w, h


def parse_lod(text: str) -> float:
    """A level as its label ('2%', 'original', 'x4') or a fraction ('0.02', '1', '4')."""
    t = text.strip().lower()
    try:
        if t == "original":
            return 1.0
        if t.endswith("%"):
            return float(t[:-1]) / 100
        if t.startswith("x"):
            return float(t[1:])
        return float(t)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--lod takes a level such as 2%, 0.02, original or x4; got {text!r}") \
            from None


def save_png(path: Path, image: np.ndarray) -> None:
    """Write (h, w, 3) float in [0, 1] as an 8-bit PNG, atomically."""
    import io

    from PIL import Image

    from meshes.cache import write_atomic
    buffer = io.BytesIO()
    Image.fromarray((np.clip(image, 0, 1) * 255).round().astype(np.uint8)).save(buffer, format="PNG")
    write_atomic(Path(path), buffer.getvalue())


def load_scene_arg(path) :
    from shading import Scene, load_scene
    return load_scene(path) if path else Scene()


def cmd_render(args) -> int:
    import meshes
    from shading import GLContext, Renderer
    scene = load_scene_arg(args.scene)
    model = meshes.load(args.model)
    if args.lod != 1.0:
        model = meshes.lod_ladder(model, (args.lod,), method=args.method)[0].model
    size = args.size or scene.resolution
    with GLContext() as gl:
        renderer = Renderer(gl, scene, size)
        mesh = renderer.upload(model)
        image = renderer.render(mesh, args.mode, args.view)
        renderer.release()
        gl_renderer = gl.renderer
    save_png(args.out, image)
    print(f"{args.out}: {model.name}, {model.triangle_count} triangles, {args.mode} lighting, view {args.view}, "
          f"{size[0]}x{size[1]}, {gl_renderer}")
    return 0


def register(sub) -> None:
    """Add this module's subcommands to the CLI's subparsers."""
    from meshes.lod import DECIMATORS
    p = sub.add_parser("render", help="render one picture of a model to PNG",
                       description="Render a model headless with per-vertex or per-fragment lighting.")
    p.add_argument("--model", default="builtin:car", help="model source (default builtin:car)")
    p.add_argument("--mode", choices=("vertex", "fragment"), required=True,
                   help="vertex: lighting per vertex (Gouraud); fragment: per fragment (Phong)")
    p.add_argument("--lod", type=parse_lod, default=1.0,
                   help="LOD level: 2%%, 0.02, original (default), x4 (a power of 4 above 1)")
    p.add_argument("--method", choices=DECIMATORS, default=DECIMATORS[0], help="decimation backend for --lod")
    p.add_argument("--view", type=int, default=0, help="index of the scene's view (default 0)")
    p.add_argument("--size", type=parse_size, help="WIDTHxHEIGHT (default: the scene's resolution)")
    p.add_argument("--scene", type=Path, help="scene TOML file (default: built-in scene, see shading/scene.py)")
    p.add_argument("--out", type=Path, required=True, help="PNG file to write")
    p.set_defaults(func=cmd_render)
