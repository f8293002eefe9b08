"""The planner's own mesh readers (OBJ, STL, PLY, OFF): a unit cube in every format gives the same triangles,
area 6 and volume 1; YCB meshes read like trimesh reads them, and load_mesh gives the surfaces Open3D gave
(bit for bit); malformed files are refused naming the file and the problem."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from quickgrasp.errors import InputError
from quickgrasp.mesh import TriangleMesh, load_mesh, sample_surface, ycb_mesh_path
from quickgrasp.meshfile import merge_duplicate_vertices, read_mesh
from quickgrasp.ycb import ycb_objects

# Unit cube: vertex i at (i & 1, i >> 1 & 1, i >> 2 & 1); six quads wound counter-clockwise seen from outside.
CORNERS = np.array([[i & 1, i >> 1 & 1, i >> 2 & 1] for i in range(8)], dtype=np.float64)
QUADS = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
TRIS = np.array([(q[0], q[k], q[k + 1]) for q in QUADS for k in (1, 2)], dtype=np.int64)


def _area(v: np.ndarray, f: np.ndarray) -> float:
    return float(TriangleMesh(v, f).face_areas.sum())


def _volume(v: np.ndarray, f: np.ndarray) -> float:
    """Signed volume by the divergence theorem: sum of v0 . (v1 x v2) / 6 over the triangles."""
    t = v[f]
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)


def _obj() -> str:
    """One quad as a quad (fan-triangulated on reading), the others as two triangles; v/vt/vn and v//vn
    references, a negative index and every line kind the reader ignores."""
    lines = ["# unit cube", "mtllib cube.mtl", "o cube", "g side"]
    lines += [f"v {x:g} {y:g} {z:g}" for x, y, z in CORNERS]
    lines += ["vt 0 0", "vt 1 0", "vt 1 1", "vn 0 0 -1", "usemtl white", "s off"]
    q = QUADS[0]
    lines.append("f " + " ".join(f"{i + 1}/{k % 3 + 1}/1" for k, i in enumerate(q)))
    for a, b, c in TRIS[2:]:
        lines.append(f"f {a + 1}//1 {b + 1}//1 {c - 8}")  # c - 8: the same vertex, counted back from the last
    return "\n".join(lines) + "\n"


def _stl_ascii() -> str:
    facets = "".join(
        "  facet normal 0 0 0\n    outer loop\n"
        + "".join(f"      vertex {x:g} {y:g} {z:g}\n" for x, y, z in CORNERS[t])
        + "    endloop\n  endfacet\n"
        for t in TRIS
    )
    return f"solid cube\n{facets}endsolid cube\n"


def _stl_binary() -> bytes:
    rows = np.zeros(len(TRIS), dtype=[("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rows["v"] = CORNERS[TRIS]
    return b"solid but binary".ljust(80, b"\0") + np.uint32(len(TRIS)).tobytes() + rows.tobytes()


def _ply(fmt: str) -> bytes:
    header = (
        f"ply\nformat {fmt} 1.0\ncomment unit cube\nelement vertex 8\n"
        "property float x\nproperty float y\nproperty float z\n"
        f"element face {len(QUADS)}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode()
    if fmt == "ascii":
        body = "".join(f"{x:g} {y:g} {z:g}\n" for x, y, z in CORNERS) + "".join(
            "4 " + " ".join(map(str, q)) + "\n" for q in QUADS
        )
        return header + body.encode()
    e = "<" if fmt == "binary_little_endian" else ">"
    faces = np.zeros(len(QUADS), dtype=[("n", "u1"), ("i", e + "i4", (4,))])
    faces["n"], faces["i"] = 4, QUADS
    return header + CORNERS.astype(e + "f4").tobytes() + faces.tobytes()


def _off() -> str:
    return (
        "OFF\n# unit cube\n8 6 12\n"
        + "".join(f"{x:g} {y:g} {z:g}\n" for x, y, z in CORNERS)
        + "".join("4 " + " ".join(map(str, q)) + " 255 255 255\n" for q in QUADS)
    )


CUBES = {
    "cube.obj": _obj,
    "ascii.stl": _stl_ascii,
    "binary.stl": _stl_binary,
    "ascii.ply": lambda: _ply("ascii"),
    "le.ply": lambda: _ply("binary_little_endian"),
    "be.ply": lambda: _ply("binary_big_endian"),
    "cube.off": _off,
}


@pytest.mark.parametrize("name", list(CUBES))
def test_a_unit_cube_reads_the_same_in_every_format(tmp_path, name) -> None:
    """Every format: the 12 triangles, corner for corner, area 6, volume 1 (outward winding); the indexed
    formats give the 8 vertices and the fan-triangulated faces exactly; STL merges its 36 corners into 8."""
    data = CUBES[name]()
    raw = data.encode() if isinstance(data, str) else data
    vertices, faces = read_mesh(raw, "." + name.rsplit(".", 1)[1])
    assert vertices.dtype == np.float64 and faces.dtype == np.int64 and faces.shape == (12, 3)
    np.testing.assert_array_equal(vertices[faces], CORNERS[TRIS])
    if name.endswith(".stl"):
        assert len(vertices) == 8 and {tuple(v) for v in vertices} == {tuple(v) for v in CORNERS}
    else:
        np.testing.assert_array_equal(vertices, CORNERS)
        np.testing.assert_array_equal(faces, TRIS)
    assert _area(vertices, faces) == 6.0
    assert _volume(vertices, faces) == 1.0
    path = tmp_path / name
    path.write_bytes(raw)
    mesh = load_mesh(path)
    np.testing.assert_array_equal(mesh.vertices[mesh.faces], CORNERS[TRIS])
    assert _area(mesh.vertices, mesh.faces) == 6.0 and _volume(mesh.vertices, mesh.faces) == 1.0


def test_merging_is_exact_and_keeps_every_corner() -> None:
    """Bit-equal corners merge in order of first appearance; -0.0 and 0.0, or values 1 ulp apart, do not."""
    tiny = np.nextafter(1.0, 2.0)
    corners = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0], [-0.0, 0, 0], [tiny, 0, 0], [0, 1, 0], [0, 0, 0]])
    faces = np.arange(8 + 1).reshape(3, 3) % 8
    v, f = merge_duplicate_vertices(corners, faces)
    np.testing.assert_array_equal(v.view(np.uint64), corners[[0, 1, 2, 4, 5]].view(np.uint64))
    assert np.array_equal(v[f].view(np.uint64), corners[faces].view(np.uint64))
    np.testing.assert_array_equal(f, [[0, 1, 2], [1, 3, 4], [2, 0, 0]])


# ---------------------------------------------------------------- YCB, against trimesh and Open3D


YCB = [o for o in ("006_mustard_bottle", "037_scissors", "001_chips_can") if o in ycb_objects()]


@pytest.mark.ycb
@pytest.mark.parametrize("object_id", YCB or ["006_mustard_bottle"])
def test_ycb_meshes_read_as_trimesh_reads_them(object_id) -> None:
    """Our reader against trimesh (process=False, file order kept): the same vertex count (STL: trimesh's
    corners merged exactly), bounds and triangles exactly, area to 1e-9 m^2; load_mesh: the same triangles
    with OBJ coordinates at float32."""
    trimesh = pytest.importorskip("trimesh")
    path = ycb_mesh_path(object_id)
    vertices, faces = read_mesh(path.read_bytes(), path.suffix)
    tm = trimesh.load(str(path), force="mesh", process=False, maintain_order=True)
    tm_count = len(np.unique(tm.vertices, axis=0)) if path.suffix == ".stl" else len(tm.vertices)
    assert len(vertices) == tm_count
    np.testing.assert_array_equal(np.stack([vertices.min(axis=0), vertices.max(axis=0)]), tm.bounds)
    np.testing.assert_array_equal(vertices[faces], tm.vertices[tm.faces])
    assert abs(_area(vertices, faces) - tm.area) < 1e-9
    mesh = load_mesh(path)
    expect = vertices.astype(np.float32).astype(np.float64) if path.suffix == ".obj" else vertices
    np.testing.assert_array_equal(mesh.vertices[mesh.faces], expect[faces])


@pytest.mark.ycb
@pytest.mark.parametrize("object_id", YCB or ["006_mustard_bottle"])
def test_load_mesh_gives_the_surface_open3d_gave(object_id) -> None:
    """Interoperability with the reader load_mesh used before: Open3D's triangles, corner for corner and
    bit for bit, so seeded surface samples (Table I's clouds) are the same bytes."""
    o3d = pytest.importorskip("open3d")
    path = ycb_mesh_path(object_id)
    old = o3d.io.read_triangle_mesh(str(path), enable_post_processing=False)
    old_mesh = TriangleMesh(np.asarray(old.vertices, dtype=np.float64), np.asarray(old.triangles, dtype=np.int64))
    mesh = load_mesh(path)
    assert np.array_equal(mesh.vertices[mesh.faces].view(np.uint64), old_mesh.vertices[old_mesh.faces].view(np.uint64))
    for a, b in zip(
        sample_surface(mesh, 30000, np.random.default_rng(0)), sample_surface(old_mesh, 30000, np.random.default_rng(0))
    ):
        assert a.tobytes() == b.tobytes()


# ---------------------------------------------------------------- malformed files


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "line 4: a face names a vertex that does not exist"),
        ("zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "a face names a vertex that does not exist"),
        ("words.obj", "v 0 0 0\nv 1 x 0\nv 0 1 0\nf 1 2 3\n", "vertex 2 holds something that is not a number"),
        ("short.obj", "v 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "vertex 1 holds 2 values"),
        ("points.obj", "v 0 0 0\nv 1 0 0\n", "holds no faces"),
        (
            "words.stl",
            "solid x\nfacet normal 0 0 0\nouter loop\nvertex 0 0 0\nvertex 1 nan? 0\nvertex 0 1 0\n"
            "endloop\nendfacet\nendsolid x\n",
            "a vertex holds something that is not a number",
        ),  # fmt: skip
        (
            "range.ply",
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
            "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n",
            "a face names vertex 3, the file has vertices 0..2",
        ),  # fmt: skip
        (
            "cloud.ply",
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
            "end_header\n0 0 0\n",
            "holds no faces; it is a point cloud",
        ),  # fmt: skip
        ("range.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n", "face 0 names a vertex outside 0..2"),
        ("words.off", "OFF\n3 1 0\n0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n", "a vertex holds something that is not a number"),
        ("count.off", "OFF\n4 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "declares 4 vertices and 1 faces"),
        ("cube.dae", "<COLLADA/>", "unknown mesh format '.dae'; supported: .obj, .stl, .ply, .off"),
        ("empty.obj", "", "the file is empty"),
    ],
)
def test_malformed_mesh_files_name_the_file_and_the_problem(tmp_path, name, content, message) -> None:
    path = tmp_path / name
    path.write_text(content)
    with pytest.raises(InputError) as err:
        load_mesh(path)
    text = str(err.value)
    assert text.startswith(f"mesh file {path}: ") and message in text, text


def test_truncated_and_missing_files_are_refused(tmp_path) -> None:
    """A binary STL cut short: the count it declares against the bytes there; a missing file; a face
    element whose every face repeats a vertex."""
    path = tmp_path / "cut.stl"
    path.write_bytes(_stl_binary()[:-20])
    with pytest.raises(
        InputError, match=r"corrupt binary STL: it declares 12 triangles \(684 bytes\), the file holds 664"
    ):
        load_mesh(path)
    with pytest.raises(InputError, match="mesh file .*missing.obj does not exist"):
        load_mesh(tmp_path / "missing.obj")
    flat = tmp_path / "flat.obj"
    flat.write_text("v 0 0 0\nv 1 0 0\nf 1 1 2\n")
    with pytest.raises(InputError, match="holds no triangles"):
        load_mesh(flat)


def test_meshes_load_with_open3d_and_trimesh_unimportable(tmp_path) -> None:
    """The planner core needs neither: with both made unimportable, load_mesh and load_cloud read every format."""
    for name, make in CUBES.items():
        data = make()
        (tmp_path / name).write_bytes(data.encode() if isinstance(data, str) else data)
    code = (
        "import sys\n"
        "sys.modules['open3d'] = sys.modules['trimesh'] = None\n"
        "from pathlib import Path\n"
        "from quickgrasp.mesh import load_mesh\n"
        "from quickgrasp.io import load_cloud\n"
        f"for p in sorted(Path({str(tmp_path)!r}).iterdir()):\n"
        "    assert load_mesh(p).face_areas.sum() == 6.0, p\n"
        "    if p.suffix != '.off':\n"
        "        assert len(load_cloud(p, mesh_points=100)) == 100, p\n"
        "print(len(list(Path(" + repr(str(tmp_path)) + ").iterdir())))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == str(len(CUBES))
