"""The values a user writes, read the same on the command line and in a suite file: sizes (WIDTHxHEIGHT), LOD
levels (2%, 0.02, original, x4), and the most a level, a batch and a case's rounds may be. A bad value is an
argparse.ArgumentTypeError (the CLI's usage line; bench.suite.file makes it a BenchError naming the key)."""
from __future__ import annotations

import argparse
import math

from meshes import limits

#: The largest LOD level a parser takes: x4096, six subdivision steps (each makes 4 triangles of one); whether
#: a level fits is meshes.limits' to say (MAX_TRIANGLES, the free memory).
MAX_LEVEL = 4096.0
#: The coarsest level: a millionth of the triangles (a level of 1e-30 passed the parser and was refused only when
#: its rows were saved, as a damaged results file). Below it no model within the triangle limit keeps 17.
MIN_LEVEL = 1e-6
#: The most frames of one mode in a row a round (--batch, --batches), and the most rounds a case must have
#: (--rounds): past these a case's first pass never ends on any renderer this runs on.
MAX_BATCH = 1024
MAX_ROUNDS = 10_000


def parse_size(text: str) -> tuple[int, int]:
    """'1280x720' -> (1280, 720)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must be WIDTHxHEIGHT such as 1280x720, got {shown(text)}") from None
    low, high = limits.MIN_PICTURE_SIDE, limits.MAX_FRAMEBUFFER_SIDE
    if not (low <= w <= high and low <= h <= high):
        raise argparse.ArgumentTypeError(f"size must be {low}..{high} pixels a side, got {shown(text)}")
    return w, h


def parse_lod(text: str) -> float:
    """A level as its label ('2%', 'original', 'x4') or a fraction ('0.02', '1', '4'); finite, at least MIN_LEVEL
    and at most MAX_LEVEL."""
    t = text.strip().lower()
    try:
        value = 1.0 if t == "original" else float(t[:-1]) / 100 if t.endswith("%") else \
            float(t[1:]) if t.startswith("x") else float(t)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and MIN_LEVEL <= value <= MAX_LEVEL):
        raise argparse.ArgumentTypeError(f"--lod takes a level such as 2%, 0.02, original or x4 (at least "
                                         f"{MIN_LEVEL:g}, at most x{MAX_LEVEL:g}); got {text!r}")
    return value


def shown(text: str) -> str:
    """A command-line value as a message quotes it: a long one by its start and its length."""
    return repr(text) if len(text) <= 40 else f"{text[:24]!r}... ({len(text)} characters)"
