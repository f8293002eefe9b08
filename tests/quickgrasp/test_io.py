"""Cloud files: every format reads back what was written; bad files raise InputError naming the fix."""

from __future__ import annotations

import hashlib
import zipfile

import numpy as np
import pytest

from quickgrasp.errors import InputError, QuickGraspError
from quickgrasp.io import SUPPORTED_SUFFIXES, CloudFile, load_cloud, save_ply


@pytest.fixture(scope="module")
def arrays():
    rng = np.random.default_rng(7)
    points = rng.normal(scale=0.05, size=(257, 3))
    normals = rng.normal(size=(257, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return points, normals, rng.random(257), rng.integers(0, 256, size=(257, 3), dtype=np.uint8)


def _header_and_body(path):
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    return data[:end].decode("ascii"), data[end:]


# ---------------------------------------------------------------- binary PLY writer


def test_binary_ply_round_trip_is_exact(tmp_path, arrays):
    """Positions, normals and confidence come back bit for bit (stored as double)."""
    points, normals, confidence, colors = arrays
    path = save_ply(tmp_path / "c.ply", points, normals=normals, colors=colors, confidence=confidence)
    cloud = load_cloud(path)
    np.testing.assert_array_equal(cloud.points, points)
    np.testing.assert_array_equal(cloud.normals, normals)
    np.testing.assert_array_equal(cloud.confidence, confidence)


def test_binary_ply_bytes_are_deterministic_and_laid_out_as_declared(tmp_path, arrays):
    """Same arrays -> same bytes; header declares little-endian doubles, body is N records."""
    points, normals, confidence, colors = arrays
    a = save_ply(tmp_path / "a.ply", points, normals=normals, colors=colors, confidence=confidence)
    b = save_ply(
        tmp_path / "sub" / "b.ply",
        points.copy(),
        normals=normals.copy(),
        colors=colors.copy(),
        confidence=confidence.copy(),
    )
    assert hashlib.sha256(a.read_bytes()).digest() == hashlib.sha256(b.read_bytes()).digest()
    header, body = _header_and_body(a)
    assert header.startswith("ply\nformat binary_little_endian 1.0\n")
    assert "element vertex 257\n" in header
    assert header.count("property double") == 7 and header.count("property uchar") == 3
    assert len(body) == 257 * (7 * 8 + 3)
    record = np.frombuffer(
        body,
        dtype=[
            ("x", "<f8"),
            ("y", "<f8"),
            ("z", "<f8"),
            ("nx", "<f8"),
            ("ny", "<f8"),
            ("nz", "<f8"),
            ("red", "u1"),
            ("green", "u1"),
            ("blue", "u1"),
            ("confidence", "<f8"),
        ],
    )
    np.testing.assert_array_equal(record["y"], points[:, 1])
    np.testing.assert_array_equal(record["green"], colors[:, 1])


def test_open3d_reads_our_ply_with_its_colours(tmp_path, arrays):
    """Interoperability: Open3D sees the same points, normals and colours."""
    import open3d as o3d

    points, normals, _, colors = arrays
    path = save_ply(tmp_path / "c.ply", points, normals=normals, colors=colors)
    pcd = o3d.io.read_point_cloud(str(path))
    np.testing.assert_array_equal(np.asarray(pcd.points), points)
    np.testing.assert_array_equal(np.asarray(pcd.normals), normals)
    np.testing.assert_array_equal(np.round(np.asarray(pcd.colors) * 255).astype(np.uint8), colors)


def test_save_ply_patch_labels_are_int_properties(tmp_path, arrays):
    points = arrays[0]
    labels = np.arange(len(points)) % 5 - 1
    header, body = _header_and_body(save_ply(tmp_path / "p.ply", points, patch=labels))
    assert "property int patch" in header
    record = np.frombuffer(body, dtype=[("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("patch", "<i4")])
    np.testing.assert_array_equal(record["patch"], labels)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"normals": np.zeros((3, 3))}, "normals"),
        ({"colors": np.zeros((10, 4))}, "colors"),
        ({"colors": np.full((10, 3), 300.0)}, "0..255"),
        ({"confidence": np.zeros(9)}, "confidence"),
        ({"patch": np.zeros(10)}, "patch"),
    ],
)
def test_save_ply_rejects_mismatched_arrays(tmp_path, kwargs, match):
    with pytest.raises(InputError, match=match):
        save_ply(tmp_path / "x.ply", np.zeros((10, 3)), **kwargs)


# ---------------------------------------------------------------- PLY reader


def test_ascii_ply_with_confidence_property_is_read(tmp_path):
    """A hand-written ascii PLY: float/int properties, a `scalar_confidence` field, an empty face
    element and a list element after (a PLY with faces is a mesh: see the mesh tests)."""
    text = (
        "ply\nformat ascii 1.0\ncomment hand written\nelement vertex 3\n"
        "property float x\nproperty float y\nproperty float z\nproperty uchar red\n"
        "property float scalar_confidence\nelement face 0\nproperty list uchar int vertex_indices\n"
        "element range_grid 1\nproperty list uchar int vertex_indices\n"
        "end_header\n0.5 0 0 255 1\n0 0.25 0 0 0.5\n0 0 -0.125 9 0\n3 0 1 2\n"
    )
    path = tmp_path / "a.ply"
    path.write_text(text)
    cloud = load_cloud(path)
    np.testing.assert_array_equal(cloud.points, [[0.5, 0, 0], [0, 0.25, 0], [0, 0, -0.125]])
    np.testing.assert_array_equal(cloud.confidence, [1.0, 0.5, 0.0])
    assert cloud.normals is None


def test_a_mesh_ply_is_sampled_on_its_surface_from_a_fixed_seed(tmp_path):
    """A PLY with faces is a mesh: mesh_points samples on its triangles, the same every time."""
    text = (
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"
    )
    (tmp_path / "m.ply").write_text(text)
    cloud = load_cloud(tmp_path / "m.ply", mesh_points=500)
    assert len(cloud) == 500 and cloud.normals is None
    p = cloud.points
    assert np.all(p[:, 2] == 0) and np.all(p[:, :2] >= 0) and np.all(p[:, 0] + p[:, 1] <= 1 + 1e-12)
    np.testing.assert_array_equal(load_cloud(tmp_path / "m.ply", mesh_points=500).points, p)


def test_big_endian_ply_after_a_face_element_is_read(tmp_path):
    """Binary big-endian float32 vertices stored after an element with list properties of two lengths."""
    pts = np.array([[0.1, 0.2, 0.3], [-0.1, 0.0, 0.05]], dtype=">f4")
    header = (
        "ply\nformat binary_big_endian 1.0\nelement range_grid 2\nproperty list uchar int vertex_indices\n"
        "element vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    )
    faces = (
        np.array([3], ">u1").tobytes()
        + np.array([0, 1, 1], ">i4").tobytes()
        + np.array([4], ">u1").tobytes()
        + np.array([1, 0, 1, 0], ">i4").tobytes()
    )
    path = tmp_path / "be.ply"
    path.write_bytes(header.encode() + faces + pts.tobytes())
    np.testing.assert_array_equal(load_cloud(path).points, pts.astype(np.float64))


def test_open3d_written_ply_and_pcd_files_are_read(tmp_path, arrays):
    """PLY (ascii, binary) and PCD (ascii, binary, compressed) written by Open3D."""
    import open3d as o3d

    points, normals = arrays[0], arrays[1]
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    pcd.normals = o3d.utility.Vector3dVector(normals)
    cases = [
        ("a.ply", dict(write_ascii=True), 1e-5),
        ("b.ply", dict(write_ascii=False), 0.0),
        ("a.pcd", dict(write_ascii=True), 1e-6),
        ("b.pcd", dict(write_ascii=False), 1e-6),
        ("c.pcd", dict(compressed=True), 1e-6),
    ]
    for name, kwargs, tol in cases:
        o3d.io.write_point_cloud(str(tmp_path / name), pcd, **kwargs)
        cloud = load_cloud(tmp_path / name)
        np.testing.assert_allclose(cloud.points, points, rtol=0, atol=tol, err_msg=name)
        np.testing.assert_allclose(cloud.normals, normals, rtol=0, atol=max(tol, 1e-6), err_msg=name)


def test_hand_written_pcd_files_keep_confidence_and_nan(tmp_path):
    """ascii PCD with an rgb field, a confidence field and a NaN point; binary PCD with mixed types."""
    head = (
        "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z rgb confidence\nSIZE 4 4 4 4 4\nTYPE F F F U F\n"
        "COUNT 1 1 1 1 1\nWIDTH 3\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA ascii\n"
    )
    (tmp_path / "a.pcd").write_text(head + "0.5 0 0 4278190080 1\nnan nan nan 0 0.25\n0 0 -0.125 7 0\n")
    cloud = load_cloud(tmp_path / "a.pcd")
    np.testing.assert_array_equal(cloud.points, [[0.5, 0, 0], [np.nan] * 3, [0, 0, -0.125]])
    np.testing.assert_array_equal(cloud.confidence, [1.0, 0.25, 0.0])
    rows = np.zeros(
        2,
        dtype=[
            ("x", "<f8"),
            ("y", "<f4"),
            ("z", "<f4"),
            ("h", "<u1", (3,)),
            ("normal_x", "<f4"),
            ("normal_y", "<f4"),
            ("normal_z", "<f4"),
        ],
    )
    rows["x"], rows["y"], rows["z"] = [0.1, -0.2], [0.25, 0.5], [1.0, 2.0]
    rows["normal_z"] = 1.0
    head = (
        "VERSION 0.7\nFIELDS x y z h normal_x normal_y normal_z\nSIZE 8 4 4 1 4 4 4\nTYPE F F F U F F F\n"
        "COUNT 1 1 1 3 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary\n"
    )
    (tmp_path / "b.pcd").write_bytes(head.encode() + rows.tobytes())
    cloud = load_cloud(tmp_path / "b.pcd")
    np.testing.assert_array_equal(cloud.points, [[0.1, 0.25, 1.0], [-0.2, 0.5, 2.0]])
    np.testing.assert_array_equal(cloud.normals, [[0, 0, 1.0], [0, 0, 1.0]])


@pytest.mark.parametrize(
    "header, body, match",
    [
        ("FIELDS x y\nSIZE 4 4\nTYPE F F\nCOUNT 1 1\nPOINTS 1\nDATA ascii\n", "0 0\n", "lacks field 'z'"),
        ("FIELDS x y z\nSIZE 4 4 4\nTYPE F F Q\nCOUNT 1 1 1\nPOINTS 1\nDATA ascii\n", "0 0 0\n", "corrupt PCD header"),
        ("FIELDS x y z\nSIZE 4 4\nTYPE F F\nCOUNT 1 1 1\nPOINTS 1\nDATA ascii\n", "0 0 0\n", "differ in length"),
        ("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nPOINTS 2\nDATA ascii\n", "0 0 0\n", "POINTS 2"),
        ("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nPOINTS 2\nDATA binary\n", "\0" * 12, "truncated"),
        ("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nPOINTS 1\nDATA zipped\n", "", "DATA 'zipped'"),
        ("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nPOINTS 0\nDATA ascii\n", "", "no points"),
    ],
)
def test_corrupt_pcd_files_are_rejected(tmp_path, header, body, match):
    (tmp_path / "c.pcd").write_text("VERSION 0.7\n" + header + body)
    with pytest.raises(InputError, match=match):
        load_cloud(tmp_path / "c.pcd")


# ---------------------------------------------------------------- text and numpy formats


def test_xyz_files_with_3_6_and_7_columns(tmp_path, arrays):
    points, normals, confidence, _ = arrays
    for cols, data in ((3, points), (6, np.c_[points, normals]), (7, np.c_[points, normals, confidence])):
        path = tmp_path / f"c{cols}.xyz"
        np.savetxt(path, data, fmt="%.17g", header="x y z ...")  # '#' header line is skipped
        cloud = load_cloud(path)
        np.testing.assert_array_equal(cloud.points, points)
        assert (cloud.normals is not None) == (cols >= 6)
        assert (cloud.confidence is not None) == (cols == 7)
    np.testing.assert_array_equal(cloud.confidence, confidence)


def test_npy_and_npz_round_trips_are_exact(tmp_path, arrays):
    points, normals, confidence, _ = arrays
    np.save(tmp_path / "p.npy", points)
    np.save(tmp_path / "pn.npy", np.c_[points, normals])
    np.savez(tmp_path / "c.npz", points=points, normals=normals, confidence=confidence)
    np.testing.assert_array_equal(load_cloud(tmp_path / "p.npy").points, points)
    both = load_cloud(tmp_path / "pn.npy")
    np.testing.assert_array_equal(both.normals, normals)
    z = load_cloud(tmp_path / "c.npz")
    np.testing.assert_array_equal(z.points, points)
    np.testing.assert_array_equal(z.normals, normals)
    np.testing.assert_array_equal(z.confidence, confidence)


def test_non_finite_values_are_kept_for_the_planner_to_drop(tmp_path):
    pts = np.array([[0.0, 0.0, 0.0], [np.nan, 1.0, 2.0], [np.inf, 0.0, 0.0]])
    np.save(tmp_path / "n.npy", pts)
    np.testing.assert_array_equal(load_cloud(tmp_path / "n.npy").points, pts)


# ---------------------------------------------------------------- bad files


def _write(tmp_path, name, content):
    path = tmp_path / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    return path


BAD_FILES = [
    ("empty.ply", b"", "empty"),
    ("empty.xyz", b"", "empty"),
    ("comments.xyz", "# nothing here\n\n", "no points"),
    ("four.xyz", "1 2 3 4\n", "4 columns"),
    ("ragged.xyz", "1 2 3\n1 2 3 4 5 6\n", "different numbers of columns"),
    ("words.xyz", "1 2 x\n", "not a number"),
    ("binary.xyz", b"\xff\xfe\x00\x01", "not a text file"),
    ("noheader.ply", "hello\n", "must start with 'ply'"),
    ("noend.ply", "ply\nformat ascii 1.0\nelement vertex 1\n", "end_header"),
    ("format.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n", "format"),
    ("type.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n", "cannot parse"),
    ("novertex.ply", "ply\nformat ascii 1.0\nelement face 0\nend_header\n", "no 'vertex'"),
    ("noxyz.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n", "lacks property 'y'"),
    (
        "zero.ply",
        "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n",
        "no vertices",
    ),
    (
        "short.ply",
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nend_header\n1 2 3\n",
        "promises 3 vertices",
    ),
    (
        "trunc.ply",
        b"ply\nformat binary_little_endian 1.0\nelement vertex 10\nproperty double x\n"
        b"property double y\nproperty double z\nend_header\n" + b"\0" * 100,
        "truncated",
    ),
    ("garbage.pcd", "not a pcd\n", "not a PCD"),
    ("garbage.npy", "not numpy at all", "cannot read"),
    ("garbage.npz", "not a zip", "not a valid .npz"),
]


@pytest.mark.parametrize("name, content, match", BAD_FILES, ids=[b[0] for b in BAD_FILES])
def test_bad_files_raise_input_error_naming_the_file(tmp_path, name, content, match):
    path = _write(tmp_path, name, content)
    with pytest.raises(InputError, match=match) as info:
        load_cloud(path)
    assert str(path) in str(info.value)
    assert isinstance(info.value, QuickGraspError)


@pytest.mark.parametrize(
    "array, match",
    [
        (np.zeros((10, 4)), r"\(N, 3\) or \(N, 6\)"),
        (np.zeros(30), r"\(N, 3\) or \(N, 6\)"),
        (np.zeros((0, 3)), "N > 0"),
        (np.array([["a", "b", "c"]]), "real numbers"),
    ],
)
def test_npy_arrays_of_the_wrong_shape_or_type_are_rejected(tmp_path, array, match):
    np.save(tmp_path / "w.npy", array)
    with pytest.raises(InputError, match=match):
        load_cloud(tmp_path / "w.npy")


def test_npz_without_points_lists_what_it_holds(tmp_path):
    np.savez(tmp_path / "k.npz", xyz=np.zeros((5, 3)), rgb=np.zeros((5, 3)))
    with pytest.raises(InputError, match=r"needs an array 'points'.*\['rgb', 'xyz'\]"):
        load_cloud(tmp_path / "k.npz")


def test_npz_with_mismatched_normals_is_rejected(tmp_path):
    np.savez(tmp_path / "m.npz", points=np.zeros((5, 3)), normals=np.zeros((4, 3)))
    with pytest.raises(InputError, match="normals"):
        load_cloud(tmp_path / "m.npz")


def test_npz_with_a_corrupt_member_is_rejected(tmp_path):
    path = tmp_path / "bad.npz"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("points.npy", b"\x93NUMPY garbage")
    with pytest.raises(InputError, match="unreadable|cannot|not a valid"):
        load_cloud(path)


def test_missing_file_directory_and_unknown_suffix(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        load_cloud(tmp_path / "missing.ply")
    (tmp_path / "dir.ply").mkdir()
    with pytest.raises(InputError, match="is not a file"):
        load_cloud(tmp_path / "dir.ply")
    path = _write(tmp_path, "mesh.dae", "<COLLADA/>\n")
    with pytest.raises(InputError, match="unknown point-cloud format '.dae'") as info:
        load_cloud(path)
    for suffix in SUPPORTED_SUFFIXES:
        assert suffix in str(info.value)


def test_cloud_file_validates_shapes():
    with pytest.raises(InputError, match=r"\(N, 3\)"):
        CloudFile(np.zeros((4, 2)))
    with pytest.raises(InputError, match="no points"):
        CloudFile(np.zeros((0, 3)))
    with pytest.raises(InputError, match="confidence"):
        CloudFile(np.zeros((4, 3)), confidence=np.zeros((4, 1)))
