"""fetch_ycb against a local HTTP server: full download, resume after truncation, idempotence, bad archives."""

from __future__ import annotations

import io
import json
import socket
import struct
import subprocess
import sys
import tarfile
import threading
import zlib
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest

from sim.errors import DownloadError
from sim.world.ycb import ycb_entry
from sim.world.ycb_fetch import FETCH_OBJECTS, LOADER_FILES, MASSES_KG, archive_url, fetch_object

OBJECT = "061_foam_brick"
REPO = Path(__file__).resolve().parents[2]


def _png(width: int, height: int) -> bytes:
    """A valid RGB PNG of a colour gradient (no image library needed)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    rows = b"".join(b"\x00" + bytes(v for x in range(width) for v in (16 * x, 16 * y, 128)) for y in range(height))
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b"")


def _textured_cube_obj(edge: float = 0.05) -> bytes:
    """A textured OBJ as the google_16k archives hold it: a cube [m], one UV per vertex, 12 triangles."""
    h = edge / 2
    corners = [(x, y, z) for x in (-h, h) for y in (-h, h) for z in (-h, h)]
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    lines = ["mtllib textured.mtl", "usemtl material_0"]
    lines += [f"v {x} {y} {z}" for x, y, z in corners]
    lines += [f"vt {(i % 4) / 3:.4f} {(i // 4):.4f}" for i in range(8)]
    for a, b, c, d in quads:
        lines += [
            f"f {a + 1}/{a + 1} {b + 1}/{b + 1} {c + 1}/{c + 1}",
            f"f {a + 1}/{a + 1} {c + 1}/{c + 1} {d + 1}/{d + 1}",
        ]
    return ("\n".join(lines) + "\n").encode()


# A synthetic object in the archive's layout, so the suite needs no YCB download.
SOURCE = {
    "textured.obj": _textured_cube_obj(),
    "textured.mtl": b"newmtl material_0\nKa 1 1 1\nKd 1 1 1\nmap_Kd texture_map.png\n",
    "texture_map.png": _png(8, 8),
}
SOURCE_FACES = 12


def _tarball(files: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        for name, data in sorted(files.items()):
            info = tarfile.TarInfo(name)
            info.size = len(data)
            info.mtime = 0
            tar.addfile(info, io.BytesIO(data))
    return buf.getvalue()


@pytest.fixture(scope="module")
def archive() -> bytes:
    """A google_16k-style archive of a synthetic object, its .mtl with the trailing space of the real release."""
    mtl = SOURCE["textured.mtl"].decode().replace("map_Kd texture_map.png", "map_Kd texture_map.png ")
    files = {
        f"{OBJECT}/google_16k/textured.obj": SOURCE["textured.obj"],
        f"{OBJECT}/google_16k/textured.mtl": mtl.encode(),
        f"{OBJECT}/google_16k/texture_map.png": SOURCE["texture_map.png"],
        f"{OBJECT}/google_16k/kinbody.xml": b"<KinBody/>",
    }
    return _tarball(files)


class _Server:
    """Serves `files` by URL path with HTTP Range support; can cut a response short or ignore Range."""

    def __init__(self) -> None:
        self.files: dict[str, bytes] = {}
        self.log: list[tuple[str, str | None]] = []
        self.truncate: list[int] = []  # byte counts at which to cut the next responses
        self.ignore_range = False
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args) -> None:  # keep pytest output clean
                pass

            def do_GET(self) -> None:
                rng = self.headers.get("Range")
                server.log.append((self.path, rng))
                data = server.files.get(self.path)
                if data is None:
                    self.send_error(404)
                    return
                start, status = 0, 200
                if rng and not server.ignore_range:
                    start = int(rng.removeprefix("bytes=").split("-")[0])
                    if start >= len(data):
                        self.send_error(416)
                        return
                    status = 206
                body = data[start:]
                self.send_response(status)
                self.send_header("Content-Length", str(len(body)))
                if status == 206:
                    self.send_header("Content-Range", f"bytes {start}-{len(data) - 1}/{len(data)}")
                self.end_headers()
                if server.truncate:
                    cut = server.truncate.pop(0)
                    self.wfile.write(body[:cut])
                    self.wfile.flush()
                    self.connection.shutdown(socket.SHUT_RDWR)
                    self.close_connection = True
                    return
                self.wfile.write(body)

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.base_url = f"http://127.0.0.1:{self.httpd.server_address[1]}/data/"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)

    def path_of(self, object_id: str) -> str:
        return "/" + archive_url(self.base_url, object_id).split("/", 3)[3]


@pytest.fixture()
def server(archive: bytes) -> Iterator[_Server]:
    srv = _Server()
    srv.files[srv.path_of(OBJECT)] = archive
    srv.thread.start()
    yield srv
    srv.httpd.shutdown()
    srv.httpd.server_close()


def _assert_unpacked(out: Path) -> None:
    folder = out / OBJECT
    assert (folder / "textured.obj").read_bytes() == SOURCE["textured.obj"]
    assert (folder / "texture_map.png").read_bytes() == SOURCE["texture_map.png"]
    assert "map_Kd texture_map.png\n" in (folder / "textured.mtl").read_text()  # trailing space stripped
    assert sorted(p.name for p in folder.iterdir() if not p.name.startswith(".")) == sorted(LOADER_FILES)
    entry = ycb_entry(OBJECT, out)  # the loader finds mesh, texture and the table mass
    assert entry.texture == folder / "texture_map.png" and entry.mass == MASSES_KG[OBJECT]
    mesh, uv = entry.load_visual()
    assert len(mesh.faces) == SOURCE_FACES and uv is not None and uv.shape == (len(mesh.vertices), 2)
    assert not (out / ".downloads" / f"{OBJECT}_google_16k.tgz.part").exists()


def test_full_download_unpacks_into_the_loader_layout(server: _Server, archive: bytes, tmp_path: Path) -> None:
    result = fetch_object(OBJECT, tmp_path, base_url=server.base_url)
    assert result.status == "downloaded" and result.bytes_downloaded == len(archive)
    assert server.log == [(server.path_of(OBJECT), None)]
    _assert_unpacked(tmp_path)
    marker = json.loads((tmp_path / OBJECT / ".fetched.json").read_text())
    assert marker["bytes"] == len(archive)


def test_second_run_downloads_nothing(server: _Server, tmp_path: Path) -> None:
    fetch_object(OBJECT, tmp_path, base_url=server.base_url)
    before = list(server.log)
    again = fetch_object(OBJECT, tmp_path, base_url=server.base_url)
    assert again.status == "present" and again.bytes_downloaded == 0
    assert server.log == before  # not even a HEAD request


def test_truncated_download_resumes_with_a_range_request(server: _Server, archive: bytes, tmp_path: Path) -> None:
    """A connection cut at 40 % fails cleanly, keeps the partial file, and the next run fetches only the rest."""
    cut = int(0.4 * len(archive))
    server.truncate = [cut]
    with pytest.raises(DownloadError, match="run again to resume"):
        fetch_object(OBJECT, tmp_path, base_url=server.base_url, retries=0)
    part = tmp_path / ".downloads" / f"{OBJECT}_google_16k.tgz.part"
    assert part.stat().st_size == cut
    assert not (tmp_path / OBJECT).exists()
    result = fetch_object(OBJECT, tmp_path, base_url=server.base_url)
    assert server.log[-1] == (server.path_of(OBJECT), f"bytes={cut}-")
    assert result.bytes_downloaded == len(archive) - cut
    _assert_unpacked(tmp_path)


def test_dropped_connection_is_retried_in_the_same_run(server: _Server, archive: bytes, tmp_path: Path) -> None:
    cut = len(archive) // 3
    server.truncate = [cut]
    result = fetch_object(OBJECT, tmp_path, base_url=server.base_url, retries=1)
    assert [r for _, r in server.log] == [None, f"bytes={cut}-"]
    assert result.bytes_downloaded == len(archive)
    _assert_unpacked(tmp_path)


def test_server_ignoring_range_restarts_the_file_cleanly(server: _Server, archive: bytes, tmp_path: Path) -> None:
    cut = len(archive) // 2
    server.truncate = [cut]
    with pytest.raises(DownloadError):
        fetch_object(OBJECT, tmp_path, base_url=server.base_url, retries=0)
    server.ignore_range = True
    fetch_object(OBJECT, tmp_path, base_url=server.base_url)
    assert server.log[-1][1] == f"bytes={cut}-"
    _assert_unpacked(tmp_path)


def test_corrupt_archive_is_a_clear_error_and_is_discarded(server: _Server, tmp_path: Path) -> None:
    server.files[server.path_of(OBJECT)] = b"\x1f\x8b" + b"not really gzip" * 100
    with pytest.raises(DownloadError, match=r"not a valid \.tgz archive"):
        fetch_object(OBJECT, tmp_path, base_url=server.base_url)
    assert not (tmp_path / OBJECT).exists()
    assert not list((tmp_path / ".downloads").iterdir())  # next run starts afresh


def test_archive_without_the_mesh_files_is_rejected(server: _Server, tmp_path: Path) -> None:
    server.files[server.path_of(OBJECT)] = _tarball({f"{OBJECT}/google_16k/kinbody.xml": b"<KinBody/>"})
    with pytest.raises(DownloadError, match=r"lacks .*textured\.obj"):
        fetch_object(OBJECT, tmp_path, base_url=server.base_url)
    assert not (tmp_path / OBJECT).exists()


def test_unknown_object_is_a_404_error(server: _Server, tmp_path: Path) -> None:
    with pytest.raises(DownloadError, match="HTTP 404"):
        fetch_object("001_chips_can", tmp_path, base_url=server.base_url)


def test_unreachable_server_is_a_clear_error(tmp_path: Path) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(DownloadError, match="Cannot reach"):
        fetch_object(OBJECT, tmp_path, base_url=f"http://127.0.0.1:{port}/data/", timeout=5)


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(REPO / "scripts" / "fetch_ycb.py"), *args], capture_output=True, text=True, timeout=120
    )


def test_cli_fetches_then_reports_nothing_to_do(server: _Server, tmp_path: Path) -> None:
    first = _cli(OBJECT, "--out", str(tmp_path), "--base-url", server.base_url, "--no-progress")
    assert first.returncode == 0, first.stderr
    assert "1 downloaded, 0 already present, 0 failed" in first.stdout
    second = _cli(OBJECT, "--out", str(tmp_path), "--base-url", server.base_url, "--no-progress")
    assert second.returncode == 0 and "0 downloaded, 1 already present, 0 failed" in second.stdout
    assert len(server.log) == 1


def test_cli_error_exits_non_zero_without_a_traceback(server: _Server, tmp_path: Path) -> None:
    """One unknown id among good ones: the good one is fetched, the bad one reported, exit status 1."""
    done = _cli("999_nothing", OBJECT, "--out", str(tmp_path), "--base-url", server.base_url, "--no-progress")
    assert done.returncode == 1
    assert "fetch_ycb: error: could not fetch 999_nothing" in done.stderr and "HTTP 404" in done.stderr
    assert "1 downloaded, 0 already present, 1 failed" in done.stdout
    assert "Traceback" not in done.stderr


def test_every_object_fetched_by_default_has_a_mass() -> None:
    """The default download set (the paper's objects with a google_16k model) and the mass table agree."""
    assert set(FETCH_OBJECTS) == set(MASSES_KG) and "001_chips_can" not in FETCH_OBJECTS
