"""The names every package shares, defined once: the grammar of sampling names ('1', 'msaa4', 'ssaa4') and their
words. shading.sampling builds its Sampling from it, bench.results.schema checks results files with it, and the answer
says them with it.

Like bench.results.files, this module is open to every package (docs/DESIGN.md) and imports the standard library only.
"""
from __future__ import annotations

import math
import re

#: The kinds of sampling: one sample a pixel, multisampling (coverage per sample, shaded once a pixel),
#: supersampling (shaded per sample, box-filtered down).
SAMPLING_KINDS = ("single", "msaa", "ssaa")
#: How a user may write a sampling: 1, a count (a plain 4 means MSAA), msaaN or ssaaK.
SAMPLING_FIX = "give 1, msaa4 (a plain 4 means MSAA), ssaa4 or ssaa16"
_NAME = re.compile(r"(msaa|ssaa)([1-9][0-9]{0,3})")


def sampling_problem(kind: str, samples: int) -> str | None:
    """Why (kind, samples) is not a sampling, in words; None where it is one."""
    if kind not in SAMPLING_KINDS:
        return f"unknown sampling kind {kind!r}; one of {', '.join(SAMPLING_KINDS)}"
    if kind == "single" and samples != 1:
        return f"single sampling has 1 sample a pixel, not {samples}"
    if kind == "msaa" and samples < 2:
        return f"MSAA needs 2 or more samples a pixel, got {samples}"
    if kind == "msaa" and samples & (samples - 1):  # GL drivers take powers of 2 (moderngl: "invalid" else)
        return f"MSAA takes a power of 2 samples a pixel (2, 4, 8, 16), got {samples}"
    if kind == "ssaa" and (samples < 4 or math.isqrt(samples) ** 2 != samples):
        return f"SSAA takes k*k samples a pixel (4, 9, 16, ...), got {samples}"
    return None


def sampling_name(kind: str, samples: int) -> str:
    """The name in case keys, file names and tables: '1', 'msaa4', 'ssaa4'."""
    return "1" if kind == "single" else f"{kind}{samples}"


def parse_sampling_name(name) -> tuple[str, int] | None:
    """(kind, samples) of a sampling's name as results files hold it ('1', 'msaaN' with N >= 2, 'ssaaK' with K
    a square >= 4), or None where `name` is not one."""
    if name == "1":
        return "single", 1
    m = _NAME.fullmatch(name) if isinstance(name, str) else None
    if m is None:
        return None
    kind, samples = m.group(1), int(m.group(2))
    return None if sampling_problem(kind, samples) else (kind, samples)


def read_sampling(text) -> tuple[str, int]:
    """(kind, samples) of a sampling as a user writes it: '1', '4' or 'msaa4' (MSAA), 'ssaa4' (2x2 SSAA);
    ValueError with the fix otherwise."""
    t = str(text).strip().lower()
    kind = "ssaa" if t.startswith("ssaa") else "msaa" if t.startswith("msaa") else None
    digits = t[4:] if kind else t
    if not digits.isdigit():
        raise ValueError(f"samples {text!r} is not a sampling; {SAMPLING_FIX}")
    n = int(digits)
    if n < 1:
        raise ValueError(f"samples {text!r}: at least 1 sample a pixel; {SAMPLING_FIX}")
    kind = kind or ("single" if n == 1 else "msaa")
    problem = sampling_problem(kind, n)
    if problem:
        raise ValueError(problem)
    return kind, n


def sampling_words(name: str) -> str:
    """'1' -> '1 sample a pixel', 'msaa4' -> '4x MSAA', 'ssaa4' -> '2x2 SSAA'."""
    parsed = parse_sampling_name(name)
    if parsed is None:
        return f"sampling {name}"
    kind, samples = parsed
    if kind == "msaa":
        return f"{samples}x MSAA"
    if kind == "ssaa":
        k = math.isqrt(samples)
        return f"{k}x{k} SSAA"
    return "1 sample a pixel"
