"""Issue 20 for meshes: every input has a limit (meshes.limits), readers take only regular files and a stated number
of bytes, the model cache is keyed by content, and JSON numbers are typed strictly. Small inputs; each limit is
lowered through its environment variable rather than met with gigabytes."""
import io
import json
import os
import re
import signal
import zipfile

import numpy as np
import pytest

import meshes
from meshes import MeshError, limits, loaders, lod
from meshes.limits import LimitError

TRI = {"alias": "tri", "vertices": [0, 0, 0, 1, 0, 0, 0, 1, 0], "indices": [0, 1, 2], "Ks": [0.5, 0.5, 0.5],
       "Ns": 10}


@pytest.fixture
def deadline():
    """A reader that blocks (a FIFO) fails the test after 10 s instead of hanging the run."""
    def expired(signum, frame):
        raise TimeoutError("blocked for 10 s: a reader waited on a FIFO or read without end")
    previous = signal.signal(signal.SIGALRM, expired)
    signal.alarm(10)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, previous)


def write_part(path, **changes):
    path.write_text(json.dumps({**TRI, **changes}))
    return path


# Limits and their variables --------------------------------------------------------------------------------------
@pytest.mark.parametrize("text, value", [("1048576", 1 << 20), ("512M", 512 << 20), ("2GiB", 2 << 30), ("4k", 4096)])
def test_a_byte_limit_takes_bytes_with_binary_suffixes(monkeypatch, text, value):
    monkeypatch.setenv("SHADEBENCH_MAX_FILE_BYTES", text)
    assert limits.MAX_FILE_BYTES.value() == value


@pytest.mark.parametrize("text", ["lots", "0", "-5", "1.5G"])
def test_a_bad_limit_variable_is_one_line_naming_it(monkeypatch, text):
    monkeypatch.setenv("SHADEBENCH_MAX_MODEL_BYTES", text)
    with pytest.raises(LimitError, match=rf"^environment variable SHADEBENCH_MAX_MODEL_BYTES={text!r}: must be a "
                                         r"positive number of bytes such as 536870912 or 512M \(.*default 1 GiB"):
        limits.MAX_MODEL_BYTES.value()


def test_every_limit_has_a_variable_and_a_default():
    assert [lim.variable for lim in limits.LIMITS] == [
        "SHADEBENCH_MAX_FILE_BYTES", "SHADEBENCH_MAX_MODEL_BYTES", "SHADEBENCH_MAX_ZIP_RATIO",
        "SHADEBENCH_MAX_TRIANGLES", "SHADEBENCH_MEMORY_BYTES"]
    assert limits.MAX_TRIANGLES.value() == 16_000_000 and limits.MAX_ZIP_RATIO.value() == 200.0
    assert issubclass(LimitError, MeshError)  # one line and exit 2 in the CLI, as every MeshError


# Readers: regular files only, bytes bounded ---------------------------------------------------------------------
def _not_regular(tmp_path, kind, name):
    path = tmp_path / name
    if kind == "fifo":
        os.mkfifo(path)
    else:
        path.symlink_to("/dev/zero")
    return path


@pytest.mark.parametrize("kind, said", [("fifo", "a FIFO (named pipe)"), ("zero", "a character device")])
@pytest.mark.parametrize("name", ["model.stl", "part1.json", "model.zip", "car.obj"])
def test_a_fifo_or_dev_zero_as_a_model_is_refused_not_waited_on(tmp_path, deadline, kind, said, name):
    path = _not_regular(tmp_path, kind, name)
    with pytest.raises(LimitError, match=rf"^{path}: is {re.escape(said)}, not a regular file; shadebench reads only regular "
                                         r"files \(a pipe or device would block or never end\), give the file"):
        meshes.load(path)


@pytest.mark.parametrize("kind", ["fifo", "zero"])
def test_a_fifo_or_dev_zero_among_a_folders_parts_is_refused(tmp_path, deadline, kind):
    folder = tmp_path / "car"
    folder.mkdir()
    write_part(folder / "part1.json")
    bad = _not_regular(folder, kind, "part2.json")
    with pytest.raises(LimitError, match=rf"^{bad}: is .*, not a regular file"):
        meshes.load(folder)


@pytest.mark.parametrize("kind", ["fifo", "zero"])
def test_an_mtl_that_is_a_fifo_or_dev_zero_is_refused(tmp_path, deadline, kind):
    (tmp_path / "m.obj").write_text("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n")
    bad = _not_regular(tmp_path, kind, "m.mtl")
    with pytest.raises(LimitError, match=rf"^{bad}: is .*, not a regular file"):
        meshes.load(tmp_path / "m.obj")


def test_a_file_over_the_per_file_limit_is_refused_before_it_is_read(tmp_path, monkeypatch):
    path = write_part(tmp_path / "big.json", vertices=[0.5] * 900, indices=list(range(300)) * 3)
    size = path.stat().st_size
    monkeypatch.setenv("SHADEBENCH_MAX_FILE_BYTES", "1000")
    with pytest.raises(LimitError, match=rf"^{path}: its size is {limits.human(size)} \({size} bytes\), over the "
                                         r"limit of 1000 bytes \(bytes read from one file\); give a smaller file, or "
                                         r"raise SHADEBENCH_MAX_FILE_BYTES$"):
        meshes.load(path, use_cache=False)


def test_a_model_over_the_total_limit_is_refused_at_the_file_that_passes_it(tmp_path, monkeypatch):
    folder = tmp_path / "car"
    folder.mkdir()
    sizes = [write_part(folder / f"part{i}.json").stat().st_size for i in (1, 2, 3)]
    monkeypatch.setenv("SHADEBENCH_MAX_MODEL_BYTES", str(sum(sizes) - 1))  # the third file passes it
    with pytest.raises(LimitError, match=rf"^{folder}: with {folder / 'part3.json'}, the model's files come to "
                                         rf"{sum(sizes)} bytes, over the limit of {sum(sizes) - 1} bytes"):
        meshes.load(folder, use_cache=False)
    monkeypatch.setenv("SHADEBENCH_MAX_MODEL_BYTES", str(sum(sizes)))
    assert meshes.load(folder, use_cache=False).triangle_count == 3


def _zeros_zip(path, entries: int, size: int = 1 << 20):
    """A zip of `entries` entries of `size` spaces each (valid to inflate, each compressing about 1000x)."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for i in range(1, entries + 1):
            z.writestr(f"part{i}.json", b" " * size)
    return path


def test_a_zip_of_many_1mib_entries_is_refused_by_its_total_ratio_before_inflating(tmp_path, monkeypatch):
    # The case scaled down: 1,500 entries of 1 MiB in 1.7 MB; here 24 of 1 MiB in about 25 KB. No entry
    # alone is held to the ratio (each is at ZIP_RATIO_FLOOR_BYTES), the archive's total is.
    z = _zeros_zip(tmp_path / "bomb.zip", 24)
    monkeypatch.setattr(loaders, "_inflate", lambda *a: pytest.fail("an entry was inflated"))
    with pytest.raises(LimitError, match=rf"^{z}: its JSON entries would inflate to 24 MiB from .* \(a zip bomb\?\), "
                                         r"a ratio of \d+x, over the limit of 200x .*raise SHADEBENCH_MAX_ZIP_RATIO$"):
        meshes.load(z, use_cache=False)


def test_a_zip_over_the_model_limit_is_refused_before_inflating(tmp_path, monkeypatch):
    z = _zeros_zip(tmp_path / "big.zip", 12)
    monkeypatch.setattr(loaders, "_inflate", lambda *a: pytest.fail("an entry was inflated"))
    monkeypatch.setenv("SHADEBENCH_MAX_MODEL_BYTES", "8M")
    monkeypatch.setenv("SHADEBENCH_MAX_ZIP_RATIO", "1e9")
    with pytest.raises(LimitError, match=rf"^{z}: its JSON entries inflate to 12 MiB \(12582912 bytes\), over the "
                                         r"limit of 8 MiB \(8388608 bytes\) .*raise SHADEBENCH_MAX_MODEL_BYTES$"):
        meshes.load(z, use_cache=False)


def test_a_zip_entry_over_the_per_file_limit_is_refused(tmp_path, monkeypatch):
    z = _zeros_zip(tmp_path / "one.zip", 1, size=4096)
    monkeypatch.setenv("SHADEBENCH_MAX_FILE_BYTES", "4000")
    with pytest.raises(LimitError, match=rf"^{z}: entry 'part1.json' would inflate to 4 KiB \(4096 bytes\), over the "
                                         r"limit of 3.91 KiB \(4000 bytes\)"):
        meshes.load(z, use_cache=False)


def test_the_nissan_zip_is_within_every_limit(nissan_zip):
    # 22.6 MB inflated from 7.2 MB (3.1x): far from MAX_MODEL_BYTES and MAX_ZIP_RATIO.
    infos = zipfile.ZipFile(nissan_zip).infolist()
    inflated, compressed = sum(i.file_size for i in infos), sum(i.compress_size for i in infos)
    assert inflated == 22_610_820 and 3.0 < inflated / compressed < 3.3
    limits.check_archive(str(nissan_zip), inflated, compressed)


# Memory: estimated before allocating ----------------------------------------------------------------------------
def test_parsing_a_model_that_would_not_fit_in_memory_is_refused(tmp_path, monkeypatch):
    path = write_part(tmp_path / "p.json")
    size = path.stat().st_size
    monkeypatch.setenv("SHADEBENCH_MEMORY_BYTES", "1000")
    # 12 bytes a byte of input (MODEL_BYTES_PER_INPUT_BYTE): over 1000 bytes for any part over 83 bytes
    with pytest.raises(LimitError, match=rf"^{path}: parsing {size} bytes of model data needs about "
                                         rf"{limits.human(12 * size)} of memory and 1000 bytes is free; give a smaller "
                                         r"model \(or set "
                                         r"SHADEBENCH_MEMORY_BYTES where more can be used\)$"):
        meshes.load(path, use_cache=False)


def test_picture_memory_is_the_sweeps_formula_and_refused_over_free_memory(monkeypatch):
    # bench/sweep/plan.py's _check_memory: w * h * (k * k * 11 + 40 * 8 * 3)
    assert limits.picture_bytes(640, 360, 4) == 640 * 360 * (16 * 11 + 960)
    assert limits.picture_bytes(16384, 16384) == 16384 * 16384 * (11 + 960)  # 242.75 GiB
    monkeypatch.setenv("SHADEBENCH_MEMORY_BYTES", "16G")
    limits.check_picture(640, 360, 4)
    with pytest.raises(LimitError, match=r"^size 16384x16384 needs about 243 GiB of memory and 16 GiB is free; "
                                         r"give a smaller size"):
        limits.check_picture(16384, 16384)
    with pytest.raises(LimitError, match=r"^size 8192x8192: drawn 4x4 times larger, 32768x32768, it is over the "
                                         r"16384 pixels a side GL allows; give a smaller size \(at most 4096 pixels"):
        limits.check_picture(8192, 8192, 4)


def test_available_memory_is_the_variable_where_set(monkeypatch):
    monkeypatch.setenv("SHADEBENCH_MEMORY_BYTES", "3G")
    assert limits.available_memory() == 3 << 30
    monkeypatch.delenv("SHADEBENCH_MEMORY_BYTES")
    free = limits.available_memory()
    assert free is None or 0 <= free  # MemAvailable and the cgroup's room, where this machine has them


# Issue 29 item 10: the memory checks count the limits the process lives under ------------------------------------
def _cgroups(root, files: dict) -> None:
    for name, text in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)


def test_the_cgroup_v2_room_is_the_least_along_the_group_and_those_above_it(tmp_path):
    proc = tmp_path / "cgroup"
    proc.write_text("0::/user.slice/app.scope\n")
    root = tmp_path / "fs"
    _cgroups(root, {"user.slice/app.scope/memory.max": "1073741824\n",
                    "user.slice/app.scope/memory.current": "104857600\n",
                    "user.slice/memory.max": "max\n", "user.slice/memory.current": "999\n"})
    room = limits._cgroup_room(proc, root)  # 1 GiB less 100 MiB; the slice above sets no limit
    assert room.bytes == (1 << 30) - 100 * (1 << 20)
    assert room.said == f"the cgroup's memory limit ({root}/user.slice/app.scope/memory.max) leaves 924 MiB"
    _cgroups(root, {"user.slice/memory.max": "536870912", "user.slice/memory.current": "268435456"})
    room = limits._cgroup_room(proc, root)  # the slice's 512 MiB less 256 MiB is less room
    assert room.bytes == 256 << 20 and room.said.startswith(f"the cgroup's memory limit ({root}/user.slice/memory.max)")
    _cgroups(root, {"user.slice/memory.max": "max", "user.slice/app.scope/memory.max": "max"})
    assert limits._cgroup_room(proc, root) is None  # 'max' everywhere: no limit


def test_the_cgroup_v1_room_and_its_unlimited_value(tmp_path):
    proc = tmp_path / "cgroup"
    proc.write_text("9:name=systemd:/\n4:memory:/docker/abc\n0::/\n")  # hybrid: v1 memory, v2 without it
    root = tmp_path / "fs"
    group = "memory/docker/abc/memory"
    _cgroups(root, {f"{group}.limit_in_bytes": "2147483648\n", f"{group}.usage_in_bytes": "3221225472\n"})
    assert limits._cgroup_room(proc, root).bytes == 0  # over its limit already: no room, not a negative one
    _cgroups(root, {f"{group}.usage_in_bytes": "1073741824"})
    room = limits._cgroup_room(proc, root)
    assert room.bytes == 1 << 30
    assert room.said == f"the cgroup's memory limit ({root}/{group}.limit_in_bytes) leaves 1 GiB"
    _cgroups(root, {f"{group}.limit_in_bytes": "9223372036854771712"})  # what v1 writes for no limit
    assert limits._cgroup_room(proc, root) is None
    # A container that mounts its own group as the root: the group's folder is absent, the root's files are its own.
    _cgroups(root, {"memory/memory.limit_in_bytes": "4294967296", "memory/memory.usage_in_bytes": "0"})
    proc.write_text("4:memory:/elsewhere/xyz\n")
    assert limits._cgroup_room(proc, root).bytes == 4 << 30
    assert limits._cgroup_room(tmp_path / "absent", root) is None


def test_the_address_space_room_is_the_soft_limit_less_the_size_in_use(tmp_path, monkeypatch):
    status = tmp_path / "status"
    status.write_text("Name:\tpython\nVmPeak:\t 1200000 kB\nVmSize:\t 1000000 kB\nVmRSS:\t 90000 kB\n")
    room = limits._address_space_room(6_000_000 * 1024, status)  # `ulimit -v 6000000` is in KiB too
    assert room.bytes == 5_000_000 * 1024
    assert room.said == "the process's address-space limit (ulimit -v) leaves 4.77 GiB"
    import resource
    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    assert limits._soft_address_limit() == (None if soft == resource.RLIM_INFINITY else soft)
    monkeypatch.setattr(limits, "_soft_address_limit", lambda: None)  # unlimited
    assert limits._address_space_room(status=status) is None


def _bounds(monkeypatch, tmp_path, *, free_kib: int, soft: int | None, vmsize_kib: int = 1_000_000):
    """This process's bounds made up: MemAvailable, no cgroup limit, the address-space soft limit and VmSize."""
    monkeypatch.delenv("SHADEBENCH_MEMORY_BYTES", raising=False)
    (tmp_path / "meminfo").write_text(f"MemTotal: {2 * free_kib} kB\nMemAvailable: {free_kib} kB\n")
    (tmp_path / "cgroup").write_text("0::/\n")
    (tmp_path / "status").write_text(f"VmSize:\t{vmsize_kib} kB\n")
    monkeypatch.setattr(limits, "PROC_MEMINFO", tmp_path / "meminfo")
    monkeypatch.setattr(limits, "PROC_CGROUP", tmp_path / "cgroup")
    monkeypatch.setattr(limits, "CGROUP_ROOT", tmp_path / "no-cgroup-fs")
    monkeypatch.setattr(limits, "PROC_STATUS", tmp_path / "status")
    monkeypatch.setattr(limits, "_soft_address_limit", lambda: soft)


def test_the_smallest_bound_decides_and_the_refusal_names_it(tmp_path, monkeypatch):
    _bounds(monkeypatch, tmp_path, free_kib=64 << 20, soft=None)  # 64 GiB free, no ulimit -v
    assert limits.memory_room().said == "64 GiB is free"
    limits.check_picture(8192, 8192)  # 8192 x 8192 x (11 + 960) bytes = 60.7 GiB
    _bounds(monkeypatch, tmp_path, free_kib=64 << 20, soft=6_000_000 * 1024)
    with pytest.raises(LimitError, match=r"^size 8192x8192 needs about 60.7 GiB of memory and the process's "
                                         r"address-space limit \(ulimit -v\) leaves 4.77 GiB; give a smaller size "
                                         r"\(or raise it with ulimit -v\)$"):
        limits.check_picture(8192, 8192)
    monkeypatch.setenv("SHADEBENCH_MEMORY_BYTES", "100G")  # the variable, where set, is the one bound
    limits.check_picture(8192, 8192)


def test_render_under_an_address_space_limit_is_refused_in_one_line(tmp_path, monkeypatch, capsys):
    # Issue 29 item 10, with the bounds made up: 2.1 GiB of address space left, 64 GiB free. Before: checked
    # against the free memory only, the picture was drawn and numpy's "Unable to allocate" ended it (exit 1).
    from bench.cli import main
    _bounds(monkeypatch, tmp_path, free_kib=64 << 20, soft=(1_000_000 << 10) + int(2.1 * (1 << 30)))
    assert main(["render", "--model", "builtin:sphere:8", "--mode", "vertex", "--size", "8192x8192", "--out",
                 str(tmp_path / "x.png")]) == 2
    # 8192 x 8192 x (2 modes x 11 + 24) bytes (shading.renderer.picture_memory) = 2.88 GiB
    assert capsys.readouterr().err == (
        "shadebench: error: a 8192x8192 picture at sampling 1 needs about 2.88 GiB of memory and the process's "
        "address-space limit (ulimit -v) leaves 2.1 GiB; give a smaller size or fewer samples (or raise it with "
        "ulimit -v)\n")
    assert not (tmp_path / "x.png").exists()


def test_render_under_a_real_ulimit_v_is_refused_in_one_line_without_a_traceback(tmp_path):
    # The command of issue 29 item 10, in a shell with 6 GB of address space: 16384 x 16384 needs 11.5 GiB.
    import subprocess
    import sys
    env = {k: v for k, v in os.environ.items() if k != "SHADEBENCH_MEMORY_BYTES"}
    command = (f"ulimit -v 6000000 && exec {sys.executable} -m bench.cli render --model builtin:sphere:8 --mode "
               f"vertex --size 16384x16384 --out {tmp_path / 'x.png'}")
    done = subprocess.run(["bash", "-c", command], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    assert lines[0].startswith("shadebench: error: a 16384x16384 picture at sampling 1 needs about 11.5 GiB of "
                               "memory and ")
    others = [r for r in (limits._meminfo_available(), limits._cgroup_room()) if r is not None]
    if all(r.bytes > 6_000_000 * 1024 for r in others):  # then the address space is the smallest bound
        assert "and the process's address-space limit (ulimit -v) leaves " in lines[0], lines[0]


def test_level_estimate_is_triangles_x4_per_step():
    # nissan-gtr: 639,446 triangles, largest part 52,320 (measured); x16 is two steps
    assert limits.level_triangles(639_446, 2) == 639_446 * 16
    assert limits.level_bytes(639_446, 52_320, 2) == 24 * 639_446 * 16 + 96 * 52_320 * 16
    assert limits.level_bytes(639_446, 52_320, 1, "loop") == 24 * 639_446 * 4 + 1140 * 52_320 * 4


@pytest.mark.parametrize("target, steps", [(1099511627776, 20), (1048576, 10)])
def test_a_huge_subdivision_is_refused_before_anything_is_allocated(monkeypatch, target, steps):
    ball = meshes.load("builtin:sphere:8")
    n = ball.triangle_count  # 224
    monkeypatch.setattr(lod, "midpoint_subdivide", lambda *a: pytest.fail("subdivided"))
    with pytest.raises(LimitError, match=rf"^model 'builtin:sphere' at LOD level\(s\) {re.escape(f'x{target:g}')}: {n} triangles "
                                         rf"x 4\^{steps} make {n * 4 ** steps:,}, over the limit of 16,000,000 "
                                         r"\(triangles in one model or LOD level\); ask for fewer subdivision steps "
                                         r".*raise SHADEBENCH_MAX_TRIANGLES$"):
        lod.lod_ladder(ball, (target,), use_cache=False)


def test_a_ladder_is_refused_when_its_levels_together_would_not_fit_in_memory(monkeypatch):
    ball = meshes.load("builtin:sphere:8")  # one part
    n = ball.triangle_count
    # x4 and x16 kept (24 bytes a triangle) and x16's working arrays on the part (96 a triangle):
    need = 24 * (4 * n + 16 * n) + 96 * 16 * n
    monkeypatch.setenv("SHADEBENCH_MEMORY_BYTES", str(need - 1))
    with pytest.raises(LimitError, match=rf"^model 'builtin:sphere' at LOD level\(s\) x4, x16 needs about "
                                         rf"{limits.human(need)} of memory"):
        lod.lod_ladder(ball, (1, 4, 16), use_cache=False)
    monkeypatch.setenv("SHADEBENCH_MEMORY_BYTES", str(need))
    assert [lv.achieved_triangles for lv in lod.lod_ladder(ball, (1, 4, 16), use_cache=False)] == [n, 4 * n, 16 * n]


@pytest.mark.parametrize("targets, message", [
    ((float("inf"),), "LOD level inf is not a finite number"),
    ((float("nan"),), "LOD level nan is not a finite number"),
    (("1e999",), "LOD level inf is not a finite number"),
    ((), "no LOD level given; give fractions of the original triangle count such as 0.05,0.25,1,4"),
    ((True,), "LOD level True is not a number"),
])
def test_targets_that_are_not_finite_fractions_are_one_line(targets, message):
    with pytest.raises(MeshError, match=f"^{message}"):
        lod.lod_ladder(meshes.load("builtin:sphere:8"), targets, use_cache=False)


def test_the_lod_command_refuses_a_level_over_the_triangle_limit_in_one_line(monkeypatch, capsys):
    from bench.cli import main
    monkeypatch.setenv("SHADEBENCH_MAX_TRIANGLES", "1000")
    assert main(["lod", "--model", "builtin:sphere:8", "--levels", "1,16", "--no-cache"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("shadebench: error: model 'builtin:sphere' at LOD level(s) "
                                                   "x16: 224 triangles x 4^2 make 3,584, over the limit of 1,000")


# The cache is keyed by content ----------------------------------------------------------------------------------
def _edit_keeping_size_and_time(path, old: bytes, new: bytes):
    stat = path.stat()
    data = path.read_bytes()
    assert len(old) == len(new) and data.count(old) == 1
    path.write_bytes(data.replace(old, new))
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))  # as cp -p, rsync -t and unzip do
    assert path.stat().st_size == stat.st_size and path.stat().st_mtime_ns == stat.st_mtime_ns


def test_a_part_edited_keeping_its_size_and_time_is_read_again(tmp_path):
    folder = tmp_path / "car"
    folder.mkdir()
    part = write_part(folder / "part1.json", Ks=[0.5, 0.5, 0.5])
    before = meshes.load(folder)
    assert before.parts[0].material.ks == (0.5, 0.5, 0.5)
    _edit_keeping_size_and_time(part, b"[0.5, 0.5, 0.5]", b"[0.0, 0.0, 0.0]")
    after = meshes.load(folder)
    assert after.parts[0].material.ks == (0.0, 0.0, 0.0) and after.content_hash != before.content_hash
    assert meshes.load(folder).content_hash == after.content_hash  # and that is cached in its turn


def test_an_mtl_edited_keeping_its_size_and_time_is_read_again(tmp_path):
    obj = tmp_path / "m.obj"
    obj.write_text("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl shiny\nf 1 2 3\n")
    mtl = tmp_path / "m.mtl"
    mtl.write_text("newmtl shiny\nKd 0.5 0.5 0.5\nKs 0.9 0.9 0.9\nNs 32\n")
    assert meshes.load(obj).parts[0].material.ks == (0.9, 0.9, 0.9)
    _edit_keeping_size_and_time(mtl, b"Ks 0.9 0.9 0.9", b"Ks 0.0 0.0 0.0")
    assert meshes.load(obj).parts[0].material.ks == (0.0, 0.0, 0.0)


def test_a_zip_entry_edited_keeping_the_archives_size_and_time_is_read_again(tmp_path):
    z = tmp_path / "car.zip"
    with zipfile.ZipFile(z, "w", zipfile.ZIP_STORED) as archive:  # stored: the bytes are in the file as written
        archive.writestr("part1.json", json.dumps({**TRI, "Ns": 32}))
    assert meshes.load(z).parts[0].material.ns == 32
    data = z.read_bytes()
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_STORED) as archive:
        archive.writestr("part1.json", json.dumps({**TRI, "Ns": 64}))
    fixed = buffer.getvalue()
    assert len(fixed) == len(data)  # same size, another CRC and content
    stat = z.stat()
    z.write_bytes(fixed)
    os.utime(z, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    assert meshes.load(z).parts[0].material.ns == 64


# JSON numbers: typed strictly, reported honestly ----------------------------------------------------------------
@pytest.mark.parametrize("changes, message", [
    ({"Ns": "32"}, r"field 'Ns' must be a number, got '32' \(a string; write numbers without quotes\)$"),
    ({"Ns": True}, r"field 'Ns' must be a number, got true \(a JSON boolean\)$"),
    ({"Ns": None}, r"field 'Ns' must be a number, got null$"),
    ({"d": "1"}, r"field 'd' must be a number, got '1' \(a string"),
    ({"Ks": [0, "1", 0]}, r"field 'Ks' must be a number, got '1' \(a string"),
    ({"Kd": [True, 0, 0]}, r"field 'Kd' must be a number, got true \(a JSON boolean\)$"),
    ({"indices": [0, 1, True]}, r"field 'indices' must hold only integers; found true \(a JSON boolean\)$"),
    ({"vertices": [0, 0, 0, 1, 0, 0, 0, False, 0]}, r"field 'vertices' must hold only numbers; found false \(a JSON "),
    ({"vertices": [0, 0, 0, 1, 0, 0, 0, 1, "0"]}, r"field 'vertices' must hold only numbers; found '0' \(a string"),
    ({"vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]]}, r"field 'vertices' must be a flat list of numbers \(it holds "),
])
def test_strings_and_booleans_are_not_numbers(tmp_path, changes, message):
    path = write_part(tmp_path / "part1.json", **changes)
    with pytest.raises(MeshError, match=f"^part1.json: {message}"):
        meshes.load(path, use_cache=False)


def test_a_400_digit_number_is_reported_as_too_large_with_its_first_digits(tmp_path):
    big = "1234567890" * 40  # 400 digits: json reads it as a Python int, beyond float64 and int64
    for field, text, dtype in (("vertices", f"[0, 0, 0, 1, 0, 0, 0, {big}, 0]", "float64"),
                               ("indices", f"[0, 1, {big}]", "int64")):
        obj = {**TRI, field: "@"}
        (tmp_path / "part1.json").write_text(json.dumps(obj).replace('"@"', text))
        with pytest.raises(MeshError, match=rf"^part1.json: field '{field}' holds 123456789012\.\.\. \(a number of 400 "
                                            rf"digits\), a number too large for {dtype}; fix or remove it$"):
            meshes.load(tmp_path / "part1.json", use_cache=False)
    (tmp_path / "part1.json").write_text(json.dumps({**TRI, "Ns": "@"}).replace('"@"', big))
    with pytest.raises(MeshError, match=r"^part1.json: field 'Ns' holds 123456789012\.\.\. \(a number of 400 digits\), "
                                        r"a number too large for float64$"):
        meshes.load(tmp_path / "part1.json", use_cache=False)


def test_a_number_of_more_digits_than_python_converts_is_one_line(tmp_path):
    (tmp_path / "part1.json").write_text(json.dumps(TRI).replace('"Ns": 10', '"Ns": ' + "9" * 5000))
    with pytest.raises(MeshError, match=r"^part1.json: Exceeds the limit \(4300 digits\) for integer string "
                                        r"conversion, a number too long to be a coordinate; fix or remove it$"):
        meshes.load(tmp_path / "part1.json", use_cache=False)


def test_a_material_made_in_code_refuses_strings_and_booleans_too():
    for field, value in (("ns", "32"), ("opacity", True), ("ks", (0, "1", 0))):
        with pytest.raises(MeshError, match=rf"^material 'm': field '{field}' must be (a number|3 numbers), got"):
            meshes.Material("m", **{field: value})
    with pytest.raises(MeshError, match=r"^material 'm': field 'ns' is 100000000000000000000000000000\.\.\. \(401 "
                                        r"characters\), a number too large for float64$"):
        meshes.Material("m", ns=10 ** 400)


# Every format the README lists loads; a missing library is a bug, not bad input ---------------------------------
TETRA = (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float),
         np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))


def _write_formats(folder):
    """A tetrahedron (4 triangles) in each format the README lists, written by trimesh's exporters, and an
    ASCII STL whose solid name is Latin-1 (1 triangle), as a CAD program writes it."""
    import trimesh
    mesh = trimesh.Trimesh(*TETRA, process=False)
    files = {"m.ply": mesh.export(file_type="ply"), "a.ply": trimesh.exchange.ply.export_ply(mesh, encoding="ascii"),
             "m.stl": mesh.export(file_type="stl"), "a.stl": trimesh.exchange.stl.export_stl_ascii(mesh),
             "m.glb": mesh.export(file_type="glb"), "m.off": mesh.export(file_type="off"),
             "m.obj": "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nusemtl shiny\nf 1 3 2\nf 1 2 4\nf 1 4 3\n"
                      "f 2 3 4\n", "m.mtl": "newmtl shiny\nKd 0.5 0.5 0.5\nKs 0.25 0.25 0.25\nNs 32\n",
             "latin.stl": "solid caf\xe9 cr\xe8me\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                          "vertex 0 1 0\nendloop\nendfacet\nendsolid caf\xe9 cr\xe8me\n"}
    files.update(mesh.export(file_type="gltf"))  # model.gltf and its buffers
    for name, data in files.items():
        (folder / name).write_bytes(data if isinstance(data, bytes) else data.encode("latin-1"))


@pytest.mark.parametrize("name, triangles", [("m.obj", 4), ("m.ply", 4), ("a.ply", 4), ("m.stl", 4), ("a.stl", 4),
                                             ("latin.stl", 1), ("model.gltf", 4), ("m.glb", 4), ("m.off", 4)])
def test_every_listed_format_loads(tmp_path, name, triangles):
    _write_formats(tmp_path)
    model = meshes.load(tmp_path / name, use_cache=False)
    assert model.triangle_count == triangles
    if name == "m.obj":  # the MTL's values, as written
        assert model.parts[0].material.ks == (0.25, 0.25, 0.25) and model.parts[0].material.ns == 32


def test_a_gltf_buffer_that_is_a_fifo_is_refused(tmp_path, deadline):
    _write_formats(tmp_path)
    buffer = next(tmp_path.glob("gltf_buffer*.bin"))
    buffer.unlink()
    os.mkfifo(buffer)
    with pytest.raises(LimitError, match=rf"{buffer.name}: is a FIFO \(named pipe\), not a regular file"):
        meshes.load(tmp_path / "model.gltf", use_cache=False)


def test_a_library_trimesh_cannot_import_is_a_bug_not_bad_input(tmp_path, monkeypatch):
    import trimesh
    _write_formats(tmp_path)

    def missing(*args, **kwargs):
        raise ModuleNotFoundError("No module named 'charset_normalizer'")
    monkeypatch.setattr(trimesh, "load", missing)
    with pytest.raises(ModuleNotFoundError) as caught:
        meshes.load(tmp_path / "latin.stl", use_cache=False)
    assert not isinstance(caught.value, MeshError)


def test_trimeshs_text_decoder_is_installed():
    # Declared in pyproject.toml: trimesh decodes an ASCII STL that is not UTF-8 with it (util.decode_text).
    import charset_normalizer
    assert charset_normalizer.detect("caf\xe9".encode("latin-1"))["encoding"]


def test_relative_cache_and_data_folders_are_made_absolute(monkeypatch, tmp_path):
    # A relative SHADEBENCH_CACHE or SHADEBENCH_DATA names the folder under the working folder of the process
    # that read it, so that a helper or a Dask worker started elsewhere uses the same one.
    from meshes.cache import cache_dir
    from meshes.fetch import data_dir
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("SHADEBENCH_CACHE", "rel-cache")
    monkeypatch.setenv("SHADEBENCH_DATA", "rel-data")
    assert cache_dir() == tmp_path / "rel-cache" and data_dir() == tmp_path / "rel-data"
