"""`shadebench fetch` against a local HTTP server on 127.0.0.1: success, checksum mismatch, cut download, and the
CLI's progress lines and one-line errors."""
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
    with pytest.raises(MeshError, match=r"^http://127\.0\.0\.1:\d+/part2\.json: SHA-256 [0-9a-f]{16}\.\.\. does not "
                                        r"match the expected [0-9a-f]{16}\.\.\.; the file changed") as caught:
        fetch.fetch("small", tmp_path / "dest", base_url=url)
    assert "download failed" not in str(caught.value)  # said once, not wrapped in a network error
    assert sorted(p.name for p in (tmp_path / "dest").iterdir()) == ["part1.json"]


def test_cut_download_leaves_no_file(server, small_source, tmp_path):
    root, url = server
    for name, data in small_source.items():
        (root / name).write_bytes(data)
    _Handler.cut = {"part3.json"}
    size = len(small_source["part3.json"])
    with pytest.raises(MeshError, match=r"part3\.json: download (cut short \(%d of %d bytes\)|failed \(.*Incomplete)"
                                        % (size // 2, size)):
        fetch.fetch("small", tmp_path / "dest", base_url=url)
    assert sorted(p.name for p in (tmp_path / "dest").iterdir()) == ["part1.json", "part2.json"]


def test_unreachable_server_is_a_clear_error(small_source, tmp_path):
    with pytest.raises(MeshError, match="download failed"):
        fetch.fetch("small", tmp_path / "dest", base_url="http://127.0.0.1:9/", timeout=2)


def test_a_folder_that_cannot_be_written_is_the_os_error_not_a_network_one(server, small_source, tmp_path):
    root, url = server
    for name, data in small_source.items():
        (root / name).write_bytes(data)
    dest = tmp_path / "dest"
    dest.mkdir()
    (dest / ".part1.json.part").mkdir()  # the temporary file's name is taken by a folder
    with pytest.raises(IsADirectoryError):
        fetch.fetch("small", dest, base_url=url)


def test_the_cli_fetches_with_a_line_a_file_or_quietly(server, small_source, tmp_path, capsys):
    from bench.cli import main
    root, url = server
    for name, data in small_source.items():
        (root / name).write_bytes(data)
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
