"""Seeded fuzzing of the CLI: mutated PLY/PCD/NPY/NPZ/XYZ/OBJ/STL/TOML files always end in exit
0, 2 or 3 (2 with exactly one stderr line), never a traceback, fast and in bounded memory."""

from __future__ import annotations

import contextlib
import io
import os
import re
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from quickgrasp import shapes
from quickgrasp.cli import main
from quickgrasp.io import save_ply

REPO = Path(__file__).resolve().parents[2]
SEED = 20240610
#: Whole in-process campaign; a case that would need more is a bug (hostile files are refused in < 1 s).
CAMPAIGN_SECONDS = 45.0
CASE_SECONDS = 3.0

TOML_VALUES = [
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e308",
    "-1e308",
    "2e5",
    "1000000",
    '"x"',
    "true",
    "[1, 2]",
    "[0, 0, 0]",
    "{a = 1}",
    "1979-05-27",
    "5",
    "0.5",
]
TOML_KEYS = [
    "friction",
    "torsion",
    "svd_threshold",
    "support_margin",
    "min_overlap_area",
    "cone_facets",
    "approach_steps",
    "min_patch_points",
    "up",
    "max_grasps",
    "confidence_weight",
    "voxel_size",
    "torque_length",
    "planner",
    "frction",
    "cost",
    "max_points",
]


def _base_files(folder: Path) -> dict[str, bytes]:
    """Valid small files of every format (a 600-point box, so planning is quick)."""
    import open3d as o3d

    box = shapes.box((0.06, 0.05, 0.12), n=600, rng=np.random.default_rng(1))
    pts, nrm = box.points, box.normals
    out: dict[str, bytes] = {}
    out["bin.ply"] = save_ply(folder / "b.ply", pts, normals=nrm, confidence=np.ones(len(pts))).read_bytes()
    body = "\n".join(" ".join(f"{v:.6g}" for v in row) for row in pts)
    out["ascii.ply"] = (
        f"ply\nformat ascii 1.0\nelement vertex {len(pts)}\nproperty float x\n"
        f"property float y\nproperty float z\nend_header\n{body}\n"
    ).encode()
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    pcd.normals = o3d.utility.Vector3dVector(nrm)
    for name, kwargs in (
        ("ascii.pcd", dict(write_ascii=True)),
        ("bin.pcd", dict(write_ascii=False)),
        ("comp.pcd", dict(compressed=True)),
    ):
        o3d.io.write_point_cloud(str(folder / name), pcd, **kwargs)
        out[name] = (folder / name).read_bytes()
    np.save(folder / "a.npy", np.c_[pts, nrm])
    out["a.npy"] = (folder / "a.npy").read_bytes()
    np.savez(folder / "a.npz", points=pts, normals=nrm)
    out["a.npz"] = (folder / "a.npz").read_bytes()
    np.savez_compressed(folder / "c.npz", points=pts, confidence=np.ones(len(pts)))
    out["comp.npz"] = (folder / "c.npz").read_bytes()
    out["a.xyz"] = body.encode() + b"\n"
    corners = np.array([[x, y, z] for x in (0, 0.06) for y in (0, 0.05) for z in (0, 0.12)])
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    out["box.obj"] = (
        "".join(f"v {x} {y} {z}\n" for x, y, z in corners)
        + "".join("f " + " ".join(str(i + 1) for i in q) + "\n" for q in quads)
    ).encode()
    tris = np.array([(q[0], q[k], q[k + 1]) for q in quads for k in (1, 2)])
    rows = np.zeros(len(tris), dtype=[("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rows["v"] = corners[tris]
    out["box.stl"] = b"\0" * 80 + np.uint32(len(tris)).tobytes() + rows.tobytes()
    out["planner.toml"] = b"[planner]\nfriction = 0.5\nmax_grasps = 3\nup = [0, 0, 1]\n"
    return out


def _mutate(data: bytes, rng: np.random.Generator, toml: bool) -> bytes:
    kind = int(rng.integers(0, 7 if not toml else 8))
    buf = bytearray(data)
    if kind == 0 and buf:  # flip a few bytes
        for i in rng.integers(0, len(buf), size=int(rng.integers(1, 9))):
            buf[i] ^= 1 << int(rng.integers(0, 8))
        return bytes(buf)
    if kind == 1:  # truncate
        return bytes(buf[: int(rng.integers(0, max(len(buf), 1)))])
    if kind == 2:  # edit a number in the header (huge, negative, zero, off by one)
        head_end = min(len(buf), 400)
        head = bytes(buf[:head_end])
        numbers = list(re.finditer(rb"\d+", head))
        if numbers:
            m = numbers[int(rng.integers(0, len(numbers)))]
            old = int(m.group())
            new = [10**12, 10**8, -1, 0, old + 1, max(old - 1, 0), 2**32 - 1, 2**63][int(rng.integers(0, 8))]
            return head[: m.start()] + str(new).encode() + head[m.end() :] + bytes(buf[head_end:])
        return bytes(buf)
    if kind == 3:  # append garbage
        return bytes(buf) + rng.integers(0, 256, size=int(rng.integers(1, 2000)), dtype=np.uint8).tobytes()
    if kind == 4:  # duplicate or drop a line
        lines = bytes(buf).split(b"\n")
        k = int(rng.integers(0, min(len(lines), 15)))
        lines = (
            lines[:k] + ([lines[k]] if rng.random() < 0.5 else []) + lines[k:]
            if rng.random() < 0.5
            else lines[:k] + lines[k + 1 :]
        )
        return b"\n".join(lines)
    if kind == 5:  # random bytes of the same length
        return rng.integers(0, 256, size=max(len(buf), 1), dtype=np.uint8).tobytes()
    if kind == 6:  # overwrite a block in the middle
        if len(buf) > 16:
            i = int(rng.integers(0, len(buf) - 8))
            buf[i : i + 8] = rng.integers(0, 256, size=8, dtype=np.uint8).tobytes()
        return bytes(buf)
    key = TOML_KEYS[int(rng.integers(0, len(TOML_KEYS)))]
    value = TOML_VALUES[int(rng.integers(0, len(TOML_VALUES)))]
    text = data.decode()
    if rng.random() < 0.5:
        return (text + f"{key} = {value}\n").encode()
    return (f"{key} = {value}\n" + text).encode()


def _cases(folder: Path, count: int) -> list[tuple[str, Path, list[str]]]:
    rng = np.random.default_rng(SEED)
    base = _base_files(folder)
    names = sorted(base)
    clouds = [n for n in names if not n.endswith(".toml")]
    cases = []
    for k in range(count):
        name = names[k % len(names)]
        toml = name.endswith(".toml")
        data = _mutate(base[name], rng, toml)
        path = folder / f"case{k:04d}_{name}"
        path.write_bytes(data)
        if toml:
            cloud = folder / "base_bin.ply"
            cloud.write_bytes(base["bin.ply"])
            argv = ["plan", str(cloud), "--config", str(path), "--out", str(folder / f"out{k}.json")]
        else:
            argv = ["plan", str(path), "--mesh-points", "3000", "--out", str(folder / f"out{k}.json")]
        cases.append((f"{k}:{name}", path, argv))
    del clouds
    return cases


def _run(argv: list[str]) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, err.getvalue()


def _check(case: str, code: int, err: str) -> None:
    assert code in (0, 2, 3), f"{case}: exit {code}: {err}"
    assert "Traceback" not in err, f"{case}: {err}"
    if code == 2:
        lines = err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("quickgrasp: error: "), f"{case}: {err!r}"
        assert "allow_pickle" not in err, f"{case}: {err}"


def test_mutated_files_never_escape_the_exit_code_contract(tmp_path):
    """~320 seeded mutations through main(): exit 0/2/3, one error line, each under a few
    seconds, the whole campaign time-bounded, and the process's peak memory barely grows."""
    cases = _cases(tmp_path, 320)
    _run(cases[0][2])  # warm imports before measuring
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    start = time.monotonic()
    codes = {0: 0, 2: 0, 3: 0}
    slow = []
    for case, _path, argv in cases:
        t0 = time.monotonic()
        code, err = _run(argv)
        dt = time.monotonic() - t0
        _check(case, code, err)
        codes[code] += 1
        if code == 2 and dt > CASE_SECONDS:
            slow.append((case, round(dt, 2), err.strip()))
        assert time.monotonic() - start < CAMPAIGN_SECONDS, f"campaign over {CAMPAIGN_SECONDS} s at {case}"
    grown_mb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0) / 1024
    assert not slow, slow
    assert grown_mb < 1024, f"peak RSS grew by {grown_mb:.0f} MB"
    assert codes[2] > 100 and codes[0] + codes[3] > 20, codes  # both refusals and accepted files


_LIMITED = """
import resource, sys
resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))
from quickgrasp.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_a_sample_of_mutated_files_through_a_real_process_with_a_memory_cap(tmp_path):
    """The same contract from a real process whose address space is capped at 3 GiB, with
    files that claim huge sizes: a 10^8-COUNT PCD, a 10^12-row .npy, a 10^9-vertex PLY."""
    cases = _cases(tmp_path, 320)[::40]
    huge = {
        "count.pcd": b"VERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 100000000\n"
        b"WIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary\n" + b"\0" * 72_000,
        "rows.npy": None,
        "verts.ply": b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000\nproperty float x\n"
        b"property float y\nproperty float z\nend_header\n" + b"\0" * 1200,
    }
    header = "{'descr': '<f8', 'fortran_order': False, 'shape': (1000000000000, 3), }"
    header += " " * (117 - len(header)) + "\n"
    huge["rows.npy"] = b"\x93NUMPY\x01\x00" + np.uint16(len(header)).tobytes() + header.encode() + b"\0" * 4800
    for name, data in huge.items():
        (tmp_path / name).write_bytes(data)
        cases.append((name, tmp_path / name, ["plan", str(tmp_path / name)]))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    for case, _path, argv in cases:
        t0 = time.monotonic()
        run = subprocess.run(
            [sys.executable, "-c", _LIMITED, *argv], capture_output=True, text=True, env=env, timeout=120
        )
        _check(case, run.returncode, run.stderr)
        if case in huge:
            assert run.returncode == 2 and time.monotonic() - t0 < 20, (case, run.stderr)


@pytest.mark.parametrize("name", ["count.pcd", "rows.npy", "verts.ply"])
def test_files_claiming_huge_sizes_are_refused_in_under_a_second(tmp_path, name):
    data = {
        "count.pcd": b"VERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 100000000\n"
        b"WIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary\n" + b"\0" * 72_000,
        "verts.ply": b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000\nproperty float x\n"
        b"property float y\nproperty float z\nend_header\n" + b"\0" * 1200,
    }.get(name)
    if data is None:
        header = "{'descr': '<f8', 'fortran_order': False, 'shape': (1000000000000, 3), }"
        header += " " * (117 - len(header)) + "\n"
        data = b"\x93NUMPY\x01\x00" + np.uint16(len(header)).tobytes() + header.encode() + b"\0" * 4800
    (tmp_path / name).write_bytes(data)
    _run(["plan", str(tmp_path / name)])  # warm
    t0 = time.perf_counter()
    code, err = _run(["plan", str(tmp_path / name)])
    assert code == 2 and time.perf_counter() - t0 < 1.0, err
    assert re.search(r"declares|claims|truncated|bytes", err), err
