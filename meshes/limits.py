"""Bounds on what shadebench reads and allocates: every byte, triangle and memory limit, with its default and its
environment variable, and the one place that estimates memory before anything large is allocated.

Each refusal is one LimitError line that names the input, the limit (its variable) and the figure. A limit's
variable is read when the limit is used, so a test or a user sets it per command. Byte values take an integer
or one with a binary suffix: 1048576, 1024K, 512M, 2G (K, M, G, T, optionally followed by iB or B).

This module imports only the standard library and meshes.model (for MeshError). shading and bench call it for
what they read or draw: read_regular for a scene or suite file, check_picture before a framebuffer is made.
"""
from __future__ import annotations

import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path

from .model import MeshError

KIB, MIB, GIB = 1 << 10, 1 << 20, 1 << 30


class LimitError(MeshError):
    """An input or an allocation over one of the limits of this module; the message names the input, the
    limit with the variable that raises it, and the figure that was over it."""


@dataclass(frozen=True)
class Limit:
    """One bound: its environment variable, its default, and what it bounds (for messages and the README)."""

    variable: str
    default: float
    what: str
    kind: str = "bytes"  # "bytes" (integer, binary suffixes allowed), "count" (integer) or "ratio" (float)

    def value(self) -> float:
        """The bound in force: the variable's value where set, else the default. Refused (LimitError naming the
        variable) where the variable is not a positive number of this limit's kind."""
        text = os.environ.get(self.variable, "").strip()
        if not text:
            return self.default
        number = _parse(text, self.kind)
        if number is None or not number > 0:
            form = {"bytes": "a positive number of bytes such as 536870912 or 512M",
                    "count": "a positive integer", "ratio": "a positive number"}[self.kind]
            raise LimitError(f"environment variable {self.variable}={text!r}: must be {form} ({self.what}; "
                             f"default {self.shown(self.default)})")
        return number

    def shown(self, number: float) -> str:
        """A figure in this limit's unit, for messages: '512 MiB (536870912 bytes)', '16,000,000', '200x'."""
        if self.kind == "bytes":
            return human(number) + (f" ({int(number)} bytes)" if number >= KIB else "")
        return f"{int(number):,}" if self.kind == "count" else f"{number:.4g}x"

    def refuse(self, subject: str, found: float, fix: str) -> LimitError:
        """The LimitError for `subject` whose figure `found` is over this limit."""
        return LimitError(f"{subject} {self.shown(found)}, over the limit of {self.shown(self.value())} "
                          f"({self.what}); {fix}, or raise {self.variable}")


_SUFFIX = {"": 1, "K": KIB, "M": MIB, "G": GIB, "T": 1 << 40}


def _parse(text: str, kind: str) -> float | None:
    if kind == "ratio":
        try:
            number = float(text)
        except ValueError:
            return None
        return number if number == number and number != float("inf") else None
    m = re.fullmatch(r"(\d+)\s*([KMGT]?)(?:i?B)?", text, flags=re.IGNORECASE) if kind == "bytes" else \
        re.fullmatch(r"(\d+)()", text.replace("_", "").replace(",", ""))
    return int(m.group(1)) * _SUFFIX[m.group(2).upper()] if m else None


def human(count: float) -> str:
    """A byte count as '1.5 GiB', '512 MiB', '4 KiB' or '300 bytes'."""
    for unit, size in (("TiB", 1 << 40), ("GiB", GIB), ("MiB", MIB), ("KiB", KIB)):
        if count >= size:
            return f"{count / size:.3g} {unit}"
    return f"{int(count)} bytes"


#: Bytes read from any one file: a JSON part (a zip entry, inflated), a mesh file (OBJ, PLY, STL, glTF/GLB,
#: OFF), an MTL or glTF buffer, a scene or suite file, a downloaded file whose size the manifest does not say.
#: The GT-R's largest part is 1.7 MB; a binary STL of MAX_TRIANGLES triangles is 800 MB.
MAX_FILE_BYTES = Limit("SHADEBENCH_MAX_FILE_BYTES", 1 * GIB, "bytes read from one file")

#: Bytes read for one model, all its files together (an archive's entries counted inflated). The GT-R's 178
#: parts inflate to 22.6 MB; parsing costs up to MODEL_BYTES_PER_INPUT_BYTE of memory per byte on top.
MAX_MODEL_BYTES = Limit("SHADEBENCH_MAX_MODEL_BYTES", 1 * GIB, "bytes read for one model, archives inflated")

#: Largest inflated / compressed size of a zip archive (all its JSON entries together, and each entry over
#: ZIP_RATIO_FLOOR_BYTES). The GT-R's zip: 3.1x; a zip of zeros (a bomb) about 1000x, deflate's most.
MAX_ZIP_RATIO = Limit("SHADEBENCH_MAX_ZIP_RATIO", 200.0, "inflated over compressed size of a zip archive", "ratio")

#: Triangles in one model or LOD level: a builtin's detail, a level's triangles x 4 per subdivision step.
#: The GT-R (639,446 triangles) at x16 has 10.2M; 16M take about 0.4 GB as a level (LEVEL_BYTES_PER_TRIANGLE).
MAX_TRIANGLES = Limit("SHADEBENCH_MAX_TRIANGLES", 16_000_000, "triangles in one model or LOD level", "count")

#: The memory shadebench plans within, where set (bytes); by default the least room among the bounds the process
#: lives under (memory_room: free memory, the cgroup's limit, the address-space limit). Set it where that reading
#: is wrong, a container or swap the kernel does not count.
MEMORY_BYTES = Limit("SHADEBENCH_MEMORY_BYTES", 0, "the memory shadebench plans within; default: free memory")

#: Every limit, for the README's "Limits" table and for `shadebench --help`-like listings.
LIMITS = (MAX_FILE_BYTES, MAX_MODEL_BYTES, MAX_ZIP_RATIO, MAX_TRIANGLES, MEMORY_BYTES)

#: A download stops this many bytes past the size its manifest gives (a file that grew is then refused by its
#: SHA-256 with the count read, rather than read without end).
DOWNLOAD_MARGIN_BYTES = 64 * KIB

#: A zip entry of at most this many bytes is not held to MAX_ZIP_RATIO on its own (a short run of zeros
#: compresses 1000x); the archive's total still is.
ZIP_RATIO_FLOOR_BYTES = 1 * MIB

#: Peak memory of parsing a model per byte of its files, above the worst case measured with tracemalloc (a JSON
#: part of nothing but "0,"; docs/MEASUREMENTS.md, Memory estimates).
MODEL_BYTES_PER_INPUT_BYTE = 12

#: Memory a level keeps per triangle: float32 positions and normals (about half a vertex per triangle, 24
#: bytes a vertex) and uint32 indices (12 bytes), as tracemalloc confirms (docs/MEASUREMENTS.md, Memory estimates).
LEVEL_BYTES_PER_TRIANGLE = 24

#: Peak memory of one subdivision step per output triangle of the part being split, beyond what the level
#: keeps: midpoint (edges and their inverse in int64, float64 copies) and loop (trimesh's subdivide_loop, float64
#: and its caches), measured with tracemalloc and rounded up (docs/MEASUREMENTS.md, Memory estimates).
SUBDIVISION_PEAK_BYTES_PER_TRIANGLE = {"midpoint": 96, "loop": 1140}

#: The most values one raw list of a results row may hold (samples_ms, ratios, ...): the sweep times a case's
#: mode in at most this many frames (first pass and racing), as a median's bootstrap over more costs minutes.
MAX_ROW_SAMPLES = 100_000
#: The most seconds of timed frames `--budget` (a case) and `--total-budget` (a run) may ask: a million seconds is
#: 11.6 days, far past any sweep, and a bound where 1e300 was taken (with a warning) and run on.
MAX_BUDGET_SECONDS = 1_000_000

#: A part's vertices are indexed by uint32: a part may not have more vertices than this.
MAX_PART_VERTICES = (1 << 32) - 1

#: The most pixels a side a supersampled framebuffer may have (the limit bench/sweep/ checked on its own).
MAX_FRAMEBUFFER_SIDE = 16384
#: The fewest pixels a side a picture of a run may have (a smaller one holds no highlight worth measuring).
MIN_PICTURE_SIDE = 16

#: Memory of a picture per pixel: per sample of the k x k supersampled framebuffer RGBA8 colour (4), depth
#: (4) and the RGB read-back (3); then about 40 float64 maps of the picture in the metrics, 3 channels
#: (SSIM keeps ~10 arrays per call, FLIP its own).
PICTURE_BYTES_PER_SAMPLE = 11
PICTURE_BYTES_PER_PIXEL = 40 * 8 * 3


# Memory -------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Room:
    """Bytes this process may still allocate under one bound, and how a refusal says so.

    bytes : int >= 0
    said : the figure and what bounds it, for a message: '16 GiB is free', "the process's address-space limit
      (ulimit -v) leaves 2.1 GiB"
    remedy : what lifts the bound, for a message
    """

    bytes: int
    said: str
    remedy: str


_OVERRIDE_REMEDY = "set SHADEBENCH_MEMORY_BYTES where more can be used"

#: Where the process's memory bounds are read (replaced by tests with fake files).
PROC_MEMINFO, PROC_CGROUP, PROC_STATUS = Path("/proc/meminfo"), Path("/proc/self/cgroup"), Path("/proc/self/status")
CGROUP_ROOT = Path("/sys/fs/cgroup")

#: A cgroup v1 memory.limit_in_bytes at or above this is no limit (the kernel writes 2^63 less a page).
CGROUP_V1_UNLIMITED = 1 << 62


def memory_room() -> Room | None:
    """The least room among the bounds this process lives under: SHADEBENCH_MEMORY_BYTES where set (then alone);
    else the smallest of the system's MemAvailable (/proc/meminfo), the room left under the cgroup's memory limit
    (cgroup v2 or v1, this process's group and each above it) and under the address-space limit (ulimit -v);
    None where none can be read (then memory is not checked)."""
    override = MEMORY_BYTES.value()
    if override:
        return Room(int(override), f"{human(override)} is free", _OVERRIDE_REMEDY)
    found = [r for r in (_meminfo_available(), _cgroup_room(), _address_space_room()) if r is not None]
    return min(found, key=lambda r: r.bytes) if found else None


def available_memory() -> int | None:
    """Bytes this process may still allocate (memory_room), or None where no bound can be read."""
    room = memory_room()
    return None if room is None else room.bytes


def _meminfo_available(meminfo: Path | None = None) -> Room | None:
    """The system's MemAvailable, from /proc/meminfo (in kB)."""
    try:
        for line in (meminfo or PROC_MEMINFO).read_text().splitlines():
            if line.startswith("MemAvailable:"):
                free = int(line.split()[1]) * 1024
                return Room(free, f"{human(free)} is free", _OVERRIDE_REMEDY)
    except (OSError, ValueError, IndexError):
        pass
    return None


def _cgroup_room(proc_cgroup: Path | None = None, root: Path | None = None) -> Room | None:
    """The least room under the memory limits of this process's cgroup and each group above it: cgroup v2
    (ROOT/GROUP/memory.max less memory.current; 'max' is no limit) and v1 (ROOT/memory/GROUP/
    memory.limit_in_bytes less memory.usage_in_bytes; CGROUP_V1_UNLIMITED and above is no limit). GROUP comes
    from /proc/self/cgroup; where its folder is absent (a container that mounts its own group as the root) the
    root's files are read. None where no limit is set or nothing can be read."""
    try:
        lines = (proc_cgroup or PROC_CGROUP).read_text().splitlines()
    except OSError:
        return None
    root = root or CGROUP_ROOT
    rooms = []
    for line in lines:
        fields = line.split(":", 2)
        if len(fields) != 3:
            continue
        if fields[0] == "0" and fields[1] == "":
            rooms += _group_rooms(root, fields[2], "memory.max", "memory.current")
        elif "memory" in fields[1].split(","):
            rooms += _group_rooms(root / "memory", fields[2], "memory.limit_in_bytes", "memory.usage_in_bytes")
    return min(rooms, key=lambda r: r.bytes) if rooms else None


def _group_rooms(base: Path, group: str, limit_file: str, usage_file: str) -> list[Room]:
    """The room under each limit set on `group` (a path under `base`) and the groups above it, up to `base`."""
    folder = base / group.strip().lstrip("/")
    if not folder.is_dir():
        folder = base
    rooms = []
    while True:
        try:
            text = (folder / limit_file).read_text().strip()
            limit = None if text == "max" else int(text)
            if limit is not None and limit < CGROUP_V1_UNLIMITED:
                room = max(limit - int((folder / usage_file).read_text().strip()), 0)
                rooms.append(Room(room, f"the cgroup's memory limit ({folder / limit_file}) leaves {human(room)}",
                                  f"raise that limit, or {_OVERRIDE_REMEDY}"))
        except (OSError, ValueError):
            pass
        if folder == base or base not in folder.parents:
            return rooms
        folder = folder.parent


def _soft_address_limit() -> int | None:
    """This process's soft limit on its address space (RLIMIT_AS, what `ulimit -v` sets), in bytes; None for
    none (RLIM_INFINITY) or where the platform has no such limit."""
    try:
        import resource
        soft = resource.getrlimit(resource.RLIMIT_AS)[0]
        return None if soft == resource.RLIM_INFINITY or soft < 0 else int(soft)
    except (ImportError, AttributeError, OSError, ValueError):
        return None


def _address_space_room(soft: int | None = None, status: Path | None = None) -> Room | None:
    """The room under the address-space limit (soft, default _soft_address_limit()): the limit less the address
    space in use (VmSize of /proc/self/status, in kB). Past it every allocation fails, however much memory is
    free (numpy's "Unable to allocate"). None where no limit is set or the size in use cannot be read."""
    soft = _soft_address_limit() if soft is None else soft
    if soft is None:
        return None
    try:
        lines = (status or PROC_STATUS).read_text().splitlines()
        used = next(int(line.split()[1]) * 1024 for line in lines if line.startswith("VmSize:"))
    except (OSError, ValueError, IndexError, StopIteration):
        return None
    room = max(soft - used, 0)
    return Room(room, f"the process's address-space limit (ulimit -v) leaves {human(room)}",
                "raise it with ulimit -v")


def check_memory(need: int, subject: str, fix: str) -> None:
    """Refuse (LimitError) where `need` bytes are more than the room left under the bounds this process lives
    under (memory_room), saying which bound; `subject` says what needs them ("size 640x360", "LOD level x16 of
    nissan-gtr"), `fix` what to ask for instead."""
    room = memory_room()
    if room is not None and need > room.bytes:
        raise LimitError(f"{subject} needs about {human(need)} of memory and {room.said}; {fix} (or "
                         f"{room.remedy})")


def level_triangles(triangles: int, steps: int) -> int:
    """Triangles after `steps` subdivision steps, each splitting every triangle in 4 (exact, a Python int)."""
    return int(triangles) * 4 ** int(steps)


def level_bytes(triangles: int, largest_part: int, steps: int, method: str = "midpoint") -> int:
    """Peak memory of making a level of `steps` subdivision steps (`method`, a key of
    SUBDIVISION_PEAK_BYTES_PER_TRIANGLE) from a model of `triangles` triangles whose largest part has
    `largest_part`: what the level keeps, and the last step's working arrays on the largest part."""
    return (LEVEL_BYTES_PER_TRIANGLE * level_triangles(triangles, steps)
            + SUBDIVISION_PEAK_BYTES_PER_TRIANGLE[method] * level_triangles(largest_part, steps))


def check_level(subject: str, triangles: int, largest_part: int, steps: int, method: str = "midpoint") -> None:
    """Refuse, before any allocation, a level of `steps` subdivision steps over MAX_TRIANGLES, over uint32
    indices on its largest part, or over the free memory (level_bytes). subject names the level."""
    check_ladder(subject, triangles, largest_part, [steps], method)


def check_ladder(subject: str, triangles: int, largest_part: int, steps, method: str = "midpoint") -> None:
    """check_level for the subdivided levels of one ladder (`steps`, one count a level), which are all held
    at once: each under MAX_TRIANGLES and uint32 indices, and together (what each keeps, and the largest
    working arrays) under the free memory."""
    steps = [int(s) for s in steps]
    fix = "ask for fewer subdivision steps (a smaller level above 1)"
    for s in steps:
        made = level_triangles(triangles, s)
        if made > MAX_TRIANGLES.value():
            raise MAX_TRIANGLES.refuse(f"{subject}: {triangles:,} triangles x 4^{s} make", made, fix)
        if 3 * level_triangles(largest_part, s) > MAX_PART_VERTICES:
            raise LimitError(f"{subject}: its largest part would have {level_triangles(largest_part, s):,} "
                             f"triangles, more than uint32 indices can number; {fix}")
    if steps:
        keep = sum(level_bytes(triangles, 0, s, method) for s in steps)
        peak = level_bytes(0, largest_part, max(steps), method)
        check_memory(keep + peak, subject, fix)


def picture_bytes(width: int, height: int, supersampling: int = 1) -> int:
    """Memory of one width x height picture drawn at supersampling x supersampling samples a pixel, read back
    and measured: PICTURE_BYTES_PER_SAMPLE per sample and PICTURE_BYTES_PER_PIXEL per pixel."""
    k = int(supersampling)
    return int(width) * int(height) * (k * k * PICTURE_BYTES_PER_SAMPLE + PICTURE_BYTES_PER_PIXEL)


def check_picture(width: int, height: int, supersampling: int = 1, *, subject: str = "",
                  fix: str = "give a smaller size") -> None:
    """Refuse, before any GL work, a picture whose supersampled framebuffer is over MAX_FRAMEBUFFER_SIDE a side
    or whose memory (picture_bytes) is over the free memory. subject defaults to 'size WxH'."""
    subject = subject or f"size {width}x{height}"
    k = int(supersampling)
    if max(width, height) * k > MAX_FRAMEBUFFER_SIDE:
        raise LimitError(f"{subject}: drawn {k}x{k} times larger, {width * k}x{height * k}, it is over the "
                         f"{MAX_FRAMEBUFFER_SIDE} pixels a side GL allows; {fix} (at most "
                         f"{MAX_FRAMEBUFFER_SIDE // k} pixels a side)")
    check_memory(picture_bytes(width, height, k), subject, fix)


def check_archive(subject: str, inflated: int, compressed: int) -> None:
    """Refuse, before inflating, an archive whose entries inflate past MAX_MODEL_BYTES, by more than
    MAX_ZIP_RATIO over its compressed size (once over ZIP_RATIO_FLOOR_BYTES), or past the memory parsing
    them takes (model_bytes)."""
    fix = "rebuild the archive with fewer or smaller entries"
    if inflated > MAX_MODEL_BYTES.value():
        raise MAX_MODEL_BYTES.refuse(f"{subject}: its JSON entries inflate to", inflated, fix)
    ratio = inflated / max(compressed, 1)
    if inflated > ZIP_RATIO_FLOOR_BYTES and ratio > MAX_ZIP_RATIO.value():
        raise MAX_ZIP_RATIO.refuse(f"{subject}: its JSON entries would inflate to {human(inflated)} from "
                                   f"{human(compressed)} (a zip bomb?), a ratio of", ratio, fix)
    check_model_memory(subject, inflated)


def model_bytes(input_bytes: int) -> int:
    """Peak memory of parsing a model from `input_bytes` bytes of files (MODEL_BYTES_PER_INPUT_BYTE each)."""
    return MODEL_BYTES_PER_INPUT_BYTE * int(input_bytes)


def check_model_memory(subject: str, input_bytes: int) -> None:
    """Refuse, before parsing, a model whose files would take more memory to parse than is free."""
    check_memory(model_bytes(input_bytes), f"{subject}: parsing {human(input_bytes)} of model data",
                 "give a smaller model")


# Reading files --------------------------------------------------------------------------------------------------
def _not_regular(mode: int) -> str:
    for test, kind in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return kind
    return "not a regular file"


def open_regular(path):
    """The file at path opened for reading in binary, refused (LimitError) where it is not a regular file once
    opened (links followed): a FIFO, a device such as /dev/zero, a socket or a folder would block or never end.
    Opened without blocking, so a FIFO without a writer is refused rather than waited on."""
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise LimitError(f"{path}: is {_not_regular(mode)}, not a regular file; shadebench reads only regular "
                             "files (a pipe or device would block or never end), give the file itself")
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


class ReadBudget:
    """The bytes read so far for one model (`source`), held to MAX_MODEL_BYTES: read() and take() refuse the
    file or entry that would go over it, naming it and the total."""

    def __init__(self, source):
        self.source, self.used, self.limit = source, 0, MAX_MODEL_BYTES.value()

    def check(self, count: int, subject) -> None:
        if self.used + count > self.limit:
            raise MAX_MODEL_BYTES.refuse(f"{self.source}: with {subject}, the model's files come to",
                                         self.used + count, "give a smaller model")

    def take(self, count: int, subject) -> None:
        self.check(count, subject)
        self.used += count

    def read(self, path) -> bytes:
        return read_regular(path, budget=self)


def read_regular(path, *, budget: ReadBudget | None = None) -> bytes:
    """The bytes of the regular file at path (open_regular), at most MAX_FILE_BYTES, and counted in budget
    where one is given. Refused (LimitError) before reading where its size is over either; a file that grows
    while read is cut at the limit and refused."""
    limit = int(MAX_FILE_BYTES.value())
    with open_regular(path) as f:
        size = os.fstat(f.fileno()).st_size
        if size > limit:
            raise MAX_FILE_BYTES.refuse(f"{path}: its size is", size, "give a smaller file")
        if budget is not None:
            budget.check(size, path)
        data = f.read(limit + 1)
    if len(data) > limit:
        raise MAX_FILE_BYTES.refuse(f"{path}: it grew while read, to more than", limit, "give a smaller file")
    if budget is not None:
        budget.take(len(data), path)
    return data
