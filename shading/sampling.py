"""Samples a pixel: one, multisampling (MSAA) or supersampling (SSAA), named so that a user sees which is which.

MSAA keeps coverage and depth per sample but shades once a pixel: it fixes the staircase on edges, not the
aliasing inside a small highlight. SSAA shades every sample (the picture is drawn k times wider and higher and
box-filtered down): it fixes both, at k*k times the fragment work.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from bench.results import vocabulary

from .errors import ShadingError

KINDS = vocabulary.SAMPLING_KINDS
#: The sweep's default: one sample, 4x MSAA, 2x2 SSAA.
DEFAULT_SAMPLINGS = ("1", "msaa4", "ssaa4")


@dataclass(frozen=True)
class Sampling:
    """kind : 'single', 'msaa' or 'ssaa'; samples : samples a pixel (1; MSAA 2..the driver's max; SSAA k*k)."""

    kind: str
    samples: int

    def __post_init__(self):
        problem = vocabulary.sampling_problem(self.kind, self.samples)
        if problem:
            raise ShadingError(problem)

    @property
    def name(self) -> str:
        """The name in case keys, file names and tables: '1', 'msaa4', 'ssaa4' (bench.results.vocabulary)."""
        return vocabulary.sampling_name(self.kind, self.samples)

    @property
    def factor(self) -> int:
        """How many times wider and higher the picture is drawn (SSAA), else 1."""
        return math.isqrt(self.samples) if self.kind == "ssaa" else 1

    @property
    def shaded_samples(self) -> int:
        """Shaded samples a pixel: MSAA samples share one shading."""
        return self.samples if self.kind == "ssaa" else 1

    def describe(self) -> str:
        words = vocabulary.sampling_words(self.name)
        if self.kind == "single":
            return words
        if self.kind == "msaa":
            return f"{words} (shaded once a pixel)"
        return f"{words} ({self.samples} shaded samples a pixel)"


SINGLE = Sampling("single", 1)


def parse_sampling(text: str) -> Sampling:
    """'1' -> one sample; '4' or 'msaa4' -> 4x MSAA; 'ssaa4' -> 2x2 SSAA, 'ssaa16' -> 4x4 SSAA
    (bench.results.vocabulary.read_sampling)."""
    try:
        return Sampling(*vocabulary.read_sampling(text))
    except ValueError as e:
        raise ShadingError(str(e)) from None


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
