"""Samples a pixel: one, multisampling (MSAA) or supersampling (SSAA), named so that a user sees which is which.

MSAA keeps coverage and depth per sample but shades once a pixel: it fixes the staircase on edges, not the
aliasing inside a small highlight. SSAA shades every sample (the picture is drawn k times wider and higher and
box-filtered down): it fixes both, at k*k times the fragment work.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import ShadingError

KINDS = ("single", "msaa", "ssaa")
#: The sweep's default: one sample, 4x MSAA, 2x2 SSAA.
DEFAULT_SAMPLINGS = ("1", "msaa4", "ssaa4")


@dataclass(frozen=True)
class Sampling:
    """kind : 'single', 'msaa' or 'ssaa'; samples : samples a pixel (1; MSAA 2..the driver's max; SSAA k*k)."""

    kind: str
    samples: int

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ShadingError(f"unknown sampling kind {self.kind!r}; one of {', '.join(KINDS)}")
        if self.kind == "single" and self.samples != 1:
            raise ShadingError(f"single sampling has 1 sample a pixel, not {self.samples}")
        if self.kind == "msaa" and self.samples < 2:
            raise ShadingError(f"MSAA needs 2 or more samples a pixel, got {self.samples}")
        if self.kind == "ssaa" and (self.samples < 4 or math.isqrt(self.samples) ** 2 != self.samples):
            raise ShadingError(f"SSAA takes k*k samples a pixel (4, 9, 16, ...), got {self.samples}")

    @property
    def name(self) -> str:
        """The name in case keys, file names and tables: '1', 'msaa4', 'ssaa4'."""
        return "1" if self.kind == "single" else f"{self.kind}{self.samples}"

    @property
    def factor(self) -> int:
        """How many times wider and higher the picture is drawn (SSAA), else 1."""
        return math.isqrt(self.samples) if self.kind == "ssaa" else 1

    @property
    def shaded_samples(self) -> int:
        """Shaded samples a pixel: MSAA samples share one shading."""
        return self.samples if self.kind == "ssaa" else 1

    def describe(self) -> str:
        if self.kind == "single":
            return "1 sample a pixel"
        if self.kind == "msaa":
            return f"{self.samples}x MSAA (shaded once a pixel)"
        return f"{self.factor}x{self.factor} SSAA ({self.samples} shaded samples a pixel)"


SINGLE = Sampling("single", 1)


def parse_sampling(text: str) -> Sampling:
    """'1' -> one sample; '4' or 'msaa4' -> 4x MSAA; 'ssaa4' -> 2x2 SSAA, 'ssaa16' -> 4x4 SSAA."""
    t = str(text).strip().lower()
    fix = "give 1, msaa4 (a plain 4 means MSAA), ssaa4 or ssaa16"
    kind = "ssaa" if t.startswith("ssaa") else "msaa" if t.startswith("msaa") else None
    digits = t[4:] if kind else t
    if not digits.isdigit():
        raise ShadingError(f"samples {text!r} is not a sampling; {fix}")
    n = int(digits)
    if kind is None:
        kind = "single" if n == 1 else "msaa"
    if n < 1:
        raise ShadingError(f"samples {text!r}: at least 1 sample a pixel; {fix}")
    return Sampling(kind, n)


def parse_samplings(texts) -> tuple[Sampling, ...]:
    """Several samplings, duplicates dropped, in the order given."""
    out = []
    for t in texts:
        s = parse_sampling(t)
        if s not in out:
            out.append(s)
    if not out:
        raise ShadingError(f"no sampling given; {', '.join(DEFAULT_SAMPLINGS)} is the default")
    return tuple(out)
