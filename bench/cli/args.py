"""The CLI's argument types: paths made absolute where they enter, files checked writable before any work, and
the parsers of numbers, sizes, levels, samplings and targets (argparse types: a bad value is argparse's one-line
error with the usage)."""
from __future__ import annotations

import argparse
import math
import os
import tempfile
import warnings
from pathlib import Path

from ..values import MAX_BATCH, MAX_ROUNDS, parse_lod, parse_size, shown


class _Renamed(argparse.Action):
    """An option's old spelling, kept for one release: it sets the new option's value and warns, naming the new
    spelling; given beside the new spelling, it must agree with it (_given)."""

    def __init__(self, option_strings, dest, *, new: str, **kwargs):
        super().__init__(option_strings, dest, **kwargs)
        self.new = new

    def __call__(self, parser, namespace, values, option_string=None):
        _given(namespace, self, option_string, values, (option_string, self.new))
        warnings.warn(f"{option_string} is now {self.new}; the old spelling goes in the next release",
                      FutureWarning, stacklevel=2)
        setattr(namespace, self.dest, values)


class _Respelled(argparse._StoreAction):
    """An option that has an old spelling (renamed()): stored as argparse stores it, after _given."""

    old: str = ""

    def __call__(self, parser, namespace, values, option_string=None):
        _given(namespace, self, option_string, values, (self.old, option_string))
        super().__call__(parser, namespace, values, option_string)


#: Where a parse keeps the values each spelling of a renamed option was given (dest -> {spelling: value}).
_SPELLINGS = "_spellings"


def _given(namespace, action, spelling: str, values, pair: tuple[str, str]) -> None:
    """Refuse (argparse's one line) an option's old and new spelling given with different values: which one
    wins would be a matter of order. Given alike, they are one value."""
    given = vars(namespace).setdefault(_SPELLINGS, {}).setdefault(action.dest, {})
    for other, value in given.items():
        if other != spelling and value != values:
            old, new = pair
            written = {spelling: values, other: value}
            raise argparse.ArgumentError(action, f"{old} {_written(written[old])} and {new} {_written(written[new])} "
                                                 f"disagree: {old} is the old spelling of {new}; give {new} alone")
    given[spelling] = values


def _written(value) -> str:
    """A parsed value as the command line writes it: lists comma-separated, numbers without trailing zeros."""
    if isinstance(value, (tuple, list)):
        return ",".join(_written(v) for v in value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def renamed(p: argparse.ArgumentParser, old: str, new: str) -> None:
    """Add `old` to parser `p` as the old spelling of its option `new` (added before): the same type and
    destination, hidden from the help, a warning when used, refused beside `new` unless the two agree."""
    action = next(a for a in p._actions if new in a.option_strings)
    if type(action) is not argparse._StoreAction:
        raise TypeError(f"renamed({old!r}, {new!r}): {new} must be a plain stored option")
    action.__class__, action.old = _Respelled, old  # still argparse's store, which now says what it was given
    p.add_argument(old, dest=action.dest, type=action.type, choices=action.choices, action=_Renamed, new=new,
                   metavar=action.metavar, help=argparse.SUPPRESS)


def absolute(text: str) -> Path:
    """A path as the user gave it, made absolute where it enters (a relative one from the working folder): every
    process that later reads it (the case-work helper, a Dask worker) then names the same file. Links are kept
    as named (messages name what the user gave), and so is '..' (which the system resolves after a link)."""
    try:
        path = Path(text).expanduser().absolute()
    except (RuntimeError, OSError) as e:  # ~nobody (no such user), a working folder that is gone
        raise argparse.ArgumentTypeError(f"{text!r} is not a usable path ({e})") from None
    try:
        path.resolve()  # a link loop (`ln -s b a; ln -s a b`) anywhere on it: RuntimeError before 3.13, ELOOP after
    except (RuntimeError, OSError):
        raise argparse.ArgumentTypeError(f"{path}: a loop of symbolic links (Too many levels of symbolic links) "
                                         "on this path; give a path that leads to a file or folder") from None
    return path


def model_source(text: str) -> str:
    """--model: a builtin or a fetched name as it is, any other text a path made absolute (absolute())."""
    from meshes.fetch import SOURCES
    if not text.strip():  # Path("") is the working folder, whose JSON files would be read as parts
        raise argparse.ArgumentTypeError("--model is empty; give a model path, a fetched name such as nissan-gtr, "
                                         "or builtin:car")
    if text.startswith("builtin:") or text in SOURCES:
        return text
    return str(absolute(text))


def output_file(flag: str):
    """A parser of a file to write (--out FILE.png, --json FILE): absolute, not a folder, and in a folder this
    process can write in, checked before any work so that a long benchmark's result is not lost at the end."""
    def parse(text: str) -> Path:
        path = absolute(text)
        if text.endswith(("/", os.sep)) and not path.is_dir():  # Path drops the slash: a file there was replaced
            raise argparse.ArgumentTypeError(f"{text!r} ends with '/', the name of a folder, and {flag} is a file; "
                                             f"give a file name, e.g. {path / 'out'}")
        if path.is_dir():
            raise argparse.ArgumentTypeError(f"{path} is a folder; give a file name in it, e.g. {path / 'out'}")
        _check_writable(path)
        return path
    parse.__name__ = flag.lstrip("-")  # argparse names the type in its own messages
    return parse


def _check_writable(path: Path) -> None:
    """Refuse a file that could not be made: its nearest existing folder must be a folder this process can make
    a file in (tried: a probe file is made and removed), as write_atomic would."""
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise argparse.ArgumentTypeError(f"cannot write {path}: {folder} is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".shadebench-probe-")
    except OSError as e:
        raise argparse.ArgumentTypeError(f"cannot write {path}: no file can be made in {folder} "
                                         f"({e.strerror or e})") from None
    os.close(fd)
    os.unlink(probe)


def _items(flag: str, text: str) -> list[str]:
    """The items of a comma-separated list option, as written; [] where there is none at all (each parser says
    what it takes), and an empty item among others (0.9,,0.95, or a trailing comma) refused, naming it."""
    items = text.split(",")
    if not any(t.strip() for t in items):
        return []
    empty = [i for i, t in enumerate(items, 1) if not t.strip()]
    if empty:
        raise argparse.ArgumentTypeError(f"{flag} {shown(text)}: item {empty[0]} of {len(items)} is empty; remove "
                                         "the extra comma")
    return items


def level_list(flag: str):
    """A parser of comma-separated levels (each as parse_lod takes it), at least one."""
    def parse(text: str) -> tuple[float, ...]:
        items = _items(flag, text)
        if not items:
            raise argparse.ArgumentTypeError(f"{flag} takes comma-separated levels such as 0.02,0.1,1,4 or "
                                             f"2%,original,x4; got {text!r}")
        try:
            return tuple(parse_lod(t) for t in items)
        except argparse.ArgumentTypeError as e:
            raise argparse.ArgumentTypeError(f"{flag} {text!r}: {e}") from None
    parse.__name__ = flag.lstrip("-")
    return parse


def positive(kind, name: str, *, zero: bool = False, maximum=None):
    """A parser of a finite number > 0 (or >= 0), at most `maximum` where given."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            value = None
        # ints compare exactly (math.isfinite of a 400-digit int overflows); floats must be finite
        if value is None or (isinstance(value, float) and not math.isfinite(value)) or value < 0 or \
                (value == 0 and not zero):
            raise argparse.ArgumentTypeError(f"{name} takes a finite number {'>= 0' if zero else '> 0'}, got "
                                             f"{shown(text)}")
        if maximum is not None and value > maximum:
            raise argparse.ArgumentTypeError(f"{name} takes at most {maximum:,}, got {shown(text)}")
        return value
    return parse


def rounds(text: str) -> int:
    """--rounds (and its old spelling --frames): a whole number of rounds from bench.timing.MIN_ROUNDS, the fewest
    whose median has a 95% interval (fewer would report an interval, and a precision, of no width), to
    MAX_ROUNDS."""
    from ..timing import MIN_ROUNDS
    value = positive(int, "--rounds", maximum=MAX_ROUNDS)(text)
    if value < MIN_ROUNDS:
        raise argparse.ArgumentTypeError(f"--rounds takes at least {MIN_ROUNDS}, the fewest rounds whose median has "
                                         f"a 95% interval (fewer would report a precision of no width), got "
                                         f"{shown(text)}; give --rounds {MIN_ROUNDS} or more")
    return value


def sizes(text: str) -> list[tuple[int, int]]:
    items = _items("--sizes", text)
    if not items:
        raise argparse.ArgumentTypeError(f"--sizes takes comma-separated WIDTHxHEIGHT such as 640x360,1280x720; "
                                         f"got {text!r}")
    return [parse_size(t) for t in items]


def samplings(text: str) -> tuple[str, ...]:
    from shading import ShadingError
    from shading.sampling import parse_samplings
    try:
        return tuple(s.name for s in parse_samplings(_items("--samples", text)))
    except ShadingError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def accuracy_targets(text: str) -> tuple[float, ...]:
    """--targets: highlight SSIMs, each as a results file takes one (bench.results.schema.is_target: the one rule)."""
    from bench.results.schema import is_target
    try:
        values = tuple(float(t) for t in _items("--targets", text))
    except ValueError:
        values = ()
    if not values or not all(is_target(v) for v in values):
        raise argparse.ArgumentTypeError(f"--targets takes highlight SSIMs in (0, 1] such as 0.9,0.95,0.99; "
                                         f"got {text!r}")
    return tuple(sorted(set(values)))


def batch_sizes(text: str) -> tuple[int, ...]:
    """--batches: comma-separated batch sizes, each a whole number from 1 to MAX_BATCH."""
    items = _items("--batches", text)
    if not items:
        raise argparse.ArgumentTypeError(f"--batches takes comma-separated batch sizes such as 1,2,4,8; got {text!r}")
    return tuple(positive(int, "--batches", maximum=MAX_BATCH)(t) for t in items)


def tolerance(kind: str):
    """The type of a gate tolerance option ('time' or 'ssim'): one set of checks (bench.gate.tolerance: finite
    and in range, else argparse's one line)."""
    from ..gate import tolerance as check

    def parse(text: str) -> float:
        try:
            return check(kind, float(text) if _is_number(text) else text)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None
    parse.__name__ = f"{kind}-tolerance"
    return parse


def tolerance_arguments(p: argparse.ArgumentParser) -> None:
    """The gate's tolerances (--time-tolerance, --ssim-tolerance), for `gate` and for `compare`, which words the
    gate's verdicts."""
    from ..gate import DEFAULT_SSIM_TOLERANCE, DEFAULT_TIME_TOLERANCE, TOLERANCES
    p.add_argument("--time-tolerance", type=tolerance("time"), default=DEFAULT_TIME_TOLERANCE, metavar="FRACTION",
                   help=f"relative slow-down allowed beyond noise, {TOLERANCES['time'][2]} "
                        f"(default {DEFAULT_TIME_TOLERANCE})")
    p.add_argument("--ssim-tolerance", type=tolerance("ssim"), default=DEFAULT_SSIM_TOLERANCE, metavar="DELTA",
                   help=f"absolute drop in SSIM (or rise in FLIP) allowed, {TOLERANCES['ssim'][2]} "
                        f"(default {DEFAULT_SSIM_TOLERANCE})")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
