"""`shadebench fetch` against a local HTTP server on 127.0.0.1: success, checksum mismatch, cut download."""
import hashlib
import http.server
import threading
import zipfile
from pathlib import Path

import pytest

import meshes
from meshes import MeshError, fetch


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


def test_fetch_verifies_and_registers(server, small_source, tmp_path):
    root, url = server
    for name, data in small_source.items():
        (root / name).write_bytes(data)
    folder = fetch.fetch("small", tmp_path / "dest", base_url=url)
    assert sorted(p.name for p in folder.iterdir()) == ["part1.json", "part2.json", "part3.json"]
    assert fetch.resolve_registered("small") == folder.resolve()
    assert meshes.load("small").triangle_count == 3


def test_checksum_mismatch_leaves_no_file(server, small_source, tmp_path):
    root, url = server
    for name, data in small_source.items():
        (root / name).write_bytes(data)
    (root / "part2.json").write_bytes(b'{"vertices": [], "indices": []}')
    with pytest.raises(MeshError, match="part2.json: SHA-256 .* does not match"):
        fetch.fetch("small", tmp_path / "dest", base_url=url)
    assert sorted(p.name for p in (tmp_path / "dest").iterdir()) == ["part1.json"]


def test_cut_download_leaves_no_file(server, small_source, tmp_path):
    root, url = server
    for name, data in small_source.items():
        (root / name).write_bytes(data)
    _Handler.cut = {"part3.json"}
    with pytest.raises(MeshError, match="part3.json: download (cut short|failed)"):
        fetch.fetch("small", tmp_path / "dest", base_url=url)
    assert sorted(p.name for p in (tmp_path / "dest").iterdir()) == ["part1.json", "part2.json"]


def test_unreachable_server_is_a_clear_error(small_source, tmp_path):
    with pytest.raises(MeshError, match="download failed"):
        fetch.fetch("small", tmp_path / "dest", base_url="http://127.0.0.1:9/", timeout=2)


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
