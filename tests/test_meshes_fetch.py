"""`shadebench fetch` against a local HTTP server on 127.0.0.1: success, checksum mismatch, cut download, the
CLI's progress lines and one-line errors, and (issue 20) downloads bounded by the manifest's sizes that leave no
partial file on any exit."""
import hashlib
import http.server
import os
import signal
import subprocess
import sys
import threading
import time
import zipfile
from pathlib import Path

import pytest

import meshes
from meshes import MeshError, fetch
from meshes.limits import LimitError


class _Handler(http.server.SimpleHTTPRequestHandler):
    cut: set = set()

    def log_message(self, *args):
        pass

    def do_GET(self):
        name = Path(self.path).name
        if name in self.cut:  # promise the whole file, send half of it, then close
            data = (Path(self.directory) / name).read_bytes()
            self.send_response(200)
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data[: len(data) // 2])
            self.close_connection = True
            return
        super().do_GET()


@pytest.fixture
def server(tmp_path):
    root = tmp_path / "served"
    root.mkdir()
    handler = lambda *a, **k: _Handler(*a, directory=str(root), **k)  # noqa: E731
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield root, f"http://127.0.0.1:{httpd.server_address[1]}/"
    httpd.shutdown()
    _Handler.cut = set()


@pytest.fixture
def small_source(tmp_path, monkeypatch):
    """A three-file model served instead of the car, with its own manifest."""
    files = {f"part{i}.json": (f'{{"vertices": [0,0,0, 1,0,0, 0,{i},0], "indices": [0,1,2]}}').encode()
             for i in (1, 2, 3)}
    manifest = "".join(f"{hashlib.sha256(d).hexdigest()}  {n}\n" for n, d in files.items())
    (Path(fetch.__file__).parent / "small-test.sha256").write_text(manifest)
    monkeypatch.setitem(fetch.SOURCES, "small", fetch.Source("small", "http://unused/", "small-test.sha256"))
    yield files
    (Path(fetch.__file__).parent / "small-test.sha256").unlink()


@pytest.fixture
def served(server, small_source):
    """The server with the small source's files in its folder: (folder, url)."""
    root, url = server
    for name, data in small_source.items():
        (root / name).write_bytes(data)
    return root, url


def test_fetch_verifies_and_registers(served, tmp_path):
    root, url = served
    folder = fetch.fetch("small", tmp_path / "dest", base_url=url)
    assert sorted(p.name for p in folder.iterdir()) == ["part1.json", "part2.json", "part3.json"]
    assert fetch.resolve_registered("small") == folder.resolve()
    assert meshes.load("small").triangle_count == 3


def test_checksum_mismatch_leaves_no_file(served, tmp_path):
    root, url = served
    (root / "part2.json").write_bytes(b'{"vertices": [], "indices": []}')
    with pytest.raises(MeshError, match=r"^http://127\.0\.0\.1:\d+/part2\.json: SHA-256 [0-9a-f]{16}\.\.\. does not "
                                        r"match the expected [0-9a-f]{16}\.\.\.; the file changed") as caught:
        fetch.fetch("small", tmp_path / "dest", base_url=url)
    assert "download failed" not in str(caught.value)  # said once, not wrapped in a network error
    assert sorted(p.name for p in (tmp_path / "dest").iterdir()) == ["part1.json"]


def test_cut_download_leaves_no_file(served, small_source, tmp_path):
    root, url = served
    _Handler.cut = {"part3.json"}
    size = len(small_source["part3.json"])
    with pytest.raises(MeshError, match=r"part3\.json: download (cut short \(%d of %d bytes\)|failed \(.*Incomplete)"
                                        % (size // 2, size)):
        fetch.fetch("small", tmp_path / "dest", base_url=url)
    assert sorted(p.name for p in (tmp_path / "dest").iterdir()) == ["part1.json", "part2.json"]


def test_unreachable_server_is_a_clear_error(small_source, tmp_path):
    with pytest.raises(MeshError, match="download failed"):
        fetch.fetch("small", tmp_path / "dest", base_url="http://127.0.0.1:9/", timeout=2)


def test_a_folder_that_cannot_be_written_is_the_os_error_not_a_network_one(served, tmp_path):
    root, url = served
    dest = tmp_path / "dest"
    dest.mkdir()
    (dest / ".part1.json.part").mkdir()  # the temporary file's name is taken by a folder
    with pytest.raises(IsADirectoryError):
        fetch.fetch("small", dest, base_url=url)


def test_the_cli_fetches_with_a_line_a_file_or_quietly(served, tmp_path, capsys):
    from bench.cli import main
    root, url = served
    dest = tmp_path / "dest"
    assert main(["fetch", "small", "--dest", str(dest), "--base-url", url]) == 0
    out, err = capsys.readouterr()
    assert out == f"small: {dest} (use --model small)\n"
    assert [line.split(" (")[0] for line in err.splitlines()] == ["fetch 1/3", "fetch 2/3", "fetch 3/3"]
    assert err.splitlines()[-1].endswith("s) part3.json")
    assert main(["fetch", "small", "--dest", str(dest), "--base-url", url, "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_the_cli_says_a_failed_download_in_one_line(small_source, tmp_path, capsys):
    from bench.cli import main
    assert main(["fetch", "small", "--dest", str(tmp_path / "d"), "--base-url", "http://127.0.0.1:9/"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("shadebench: error: http://127.0.0.1:9/part1.json: download failed (")
    assert main(["fetch", "small", "--dest", str(tmp_path / "d"), "--base-url", "nowhere/"]) == 2
    assert "nowhere/part1.json: not a URL to download from" in capsys.readouterr().err


def test_unfetched_name_says_how_to_fetch(monkeypatch, tmp_path):
    monkeypatch.setenv("SHADEBENCH_DATA", str(tmp_path / "empty"))
    with pytest.raises(MeshError, match="run `shadebench fetch nissan-gtr` first"):
        meshes.load("nissan-gtr")


@pytest.mark.slow
def test_fetch_nissan_gtr_from_a_mirror(server, nissan_zip, tmp_path, monkeypatch):
    root, url = server
    with zipfile.ZipFile(nissan_zip) as z:
        z.extractall(root)
    monkeypatch.setenv("SHADEBENCH_DATA", str(tmp_path / "data"))
    folder = fetch.fetch("nissan-gtr", base_url=url)
    assert len(list(folder.glob("part*.json"))) == 178
    model = meshes.load("nissan-gtr")
    assert (len(model.parts), model.triangle_count) == (178, 639_446)


# Issue 20: downloads stop at the manifest's size (plus a margin) and leave no partial file on any exit ------------
class _Endless(http.server.BaseHTTPRequestHandler):
    """A server that never stops sending (no Content-Length), for at most 10 s; "promise" promises a terabyte;
    "trickle" sends 4 KiB every 20 ms."""

    def log_message(self, *args):
        pass

    def do_GET(self):
        self.send_response(200)
        if "promise" in self.path:
            self.send_header("Content-Length", str(1 << 40))
        self.end_headers()
        block, pause = (b"\0" * 4096, 0.02) if "trickle" in self.path else (b"\0" * (1 << 16), 0.0)
        deadline = time.monotonic() + 10
        try:
            while time.monotonic() < deadline:
                self.wfile.write(block)
                time.sleep(pause)
        except OSError:  # the client stopped reading, as it should
            pass


@pytest.fixture
def endless():
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _Endless)
    httpd.daemon_threads = True
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}/"
    httpd.shutdown()
    httpd.server_close()


def _source(tmp_path, monkeypatch, lines: str, name="big"):
    manifest = tmp_path / f"{name}.sha256"  # an absolute manifest path is taken as it is
    manifest.write_text(lines)
    monkeypatch.setitem(fetch.SOURCES, name, fetch.Source(name, "http://unused/", str(manifest)))


def test_a_server_that_never_stops_is_cut_at_the_manifests_size_and_leaves_nothing(endless, tmp_path, monkeypatch):
    _source(tmp_path, monkeypatch, f"{'0' * 64}  100  endless.bin\n")
    start = time.monotonic()
    with pytest.raises(LimitError, match=r"endless\.bin: the server sent more than 65636 bytes, more than the 65636 "
                                         r"bytes this file may have \(its size in the manifest plus 65536 bytes"):
        fetch.fetch("big", tmp_path / "dest", base_url=endless)
    assert time.monotonic() - start < 5  # it stopped, rather than waiting for the server's 10 s
    assert list((tmp_path / "dest").iterdir()) == []  # no .part file


def test_a_manifest_without_sizes_caps_a_download_at_the_file_limit(endless, tmp_path, monkeypatch):
    _source(tmp_path, monkeypatch, f"{'0' * 64}  endless.bin\n")
    monkeypatch.setenv("SHADEBENCH_MAX_FILE_BYTES", "100000")
    with pytest.raises(LimitError, match=r"the server sent more than 100000 bytes, .*or SHADEBENCH_MAX_FILE_BYTES "
                                         r"where it gives none\); stopped, check --base-url$"):
        fetch.fetch("big", tmp_path / "dest", base_url=endless)
    assert list((tmp_path / "dest").iterdir()) == []


def test_a_promise_of_more_than_the_manifests_size_is_refused_before_reading(endless, tmp_path, monkeypatch):
    _source(tmp_path, monkeypatch, f"{'0' * 64}  100  promise.bin\n")
    with pytest.raises(LimitError, match=r"promise\.bin: the server promises 1099511627776 bytes, more than the 65636"):
        fetch.fetch("big", tmp_path / "dest", base_url=endless)
    assert list((tmp_path / "dest").iterdir()) == []


def test_a_file_of_another_size_than_the_manifests_is_refused(server, tmp_path, monkeypatch):
    root, url = server
    (root / "a.json").write_bytes(b"12345")
    _source(tmp_path, monkeypatch, f"{hashlib.sha256(b'12345').hexdigest()}  4  a.json\n")
    with pytest.raises(MeshError, match=r"a\.json: 5 bytes received where the manifest expects 4; the file changed"):
        fetch.fetch("big", tmp_path / "dest", base_url=url)


def test_a_stale_part_file_left_by_sigkill_is_removed(served, tmp_path):
    root, url = served
    dest = tmp_path / "dest"
    dest.mkdir()
    os.mkfifo(dest / ".part1.json.part")  # what a killed fetch left, or worse: opening a FIFO would block
    fetch.fetch("small", dest, base_url=url)
    assert sorted(p.name for p in dest.iterdir()) == ["part1.json", "part2.json", "part3.json"]


_FETCH = """
import sys
from pathlib import Path
from meshes import fetch
fetch.SOURCES["big"] = fetch.Source("big", "http://unused/", sys.argv[1])
try:
    fetch.fetch("big", Path(sys.argv[2]), base_url=sys.argv[3], timeout=30)
except KeyboardInterrupt:
    print("interrupted")
    sys.exit(130)
"""


def test_sigterm_during_a_download_deletes_its_partial_file(endless, tmp_path):
    manifest = tmp_path / "big.sha256"
    manifest.write_text(f"{'0' * 64}  1000000000  trickle.bin\n")  # a large file: the cap is not what stops it
    dest = tmp_path / "dest"
    env = {**os.environ, "SHADEBENCH_DATA": str(tmp_path / "data")}
    process = subprocess.Popen([sys.executable, "-c", _FETCH, str(manifest), str(dest), endless],
                               cwd=Path(__file__).resolve().parents[1], env=env, stdout=subprocess.PIPE, text=True)
    part = dest / ".trickle.bin.part"
    try:
        deadline = time.monotonic() + 20
        while not (part.exists() and part.stat().st_size > 0):
            assert time.monotonic() < deadline and process.poll() is None, "the download never started"
            time.sleep(0.05)
        process.send_signal(signal.SIGTERM)
        out, _ = process.communicate(timeout=20)
    finally:
        process.kill()
    assert (process.returncode, out) == (130, "interrupted\n")
    assert not part.exists() and list(dest.iterdir()) == []


def test_the_nissan_manifest_gives_every_files_size():
    entries = fetch.SOURCES["nissan-gtr"].files()
    # 178 parts, 22,610,820 bytes: the entries of ../shared/meshes/nissan-gtr.zip, whose SHA-256s match
    assert len(entries) == 178 and sum(e.size for e in entries) == 22_610_820
    assert max(e.size for e in entries) == 1_761_765
