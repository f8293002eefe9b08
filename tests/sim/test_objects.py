"""Objects: procedural volumes, masses and inertia against formulas; YCB loading; clear errors on bad input."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from sim.errors import AssetError, ConfigError
from sim.world.objects import ObjectSpec, make_object
from sim.world.shapes import analytic_volume, procedural_shape
from sim.world.ycb import ycb_dir, ycb_ids

YCB = ycb_dir()
HAVE_YCB = (YCB / "objects.json").is_file()
META = json.loads((YCB / "objects.json").read_text()) if HAVE_YCB else {}
needs_ycb = pytest.mark.skipif(not HAVE_YCB, reason=f"no YCB meshes at {YCB} (set QUICKGRASP_YCB)")

CONVEX_SPECS = [
    ("box", (0.05, 0.07, 0.1)),
    ("cylinder", (0.033, 0.12)),
    ("ellipsoid", (0.03, 0.04, 0.05)),
]


@pytest.mark.parametrize(
    ("kind", "size"), CONVEX_SPECS + [("bottle", (0.033, 0.21)), ("bottle", (0.04, 0.2, 0.012, 0.03, 0.05))]
)
def test_procedural_volume_and_mass_match_the_formula(kind: str, size: tuple[float, ...]) -> None:
    """Mesh volume is within 0.3 % of the analytic solid (tessellation error) and mass = density * volume."""
    obj = make_object(ObjectSpec(kind, size, density=700.0))
    exact = analytic_volume(kind, size)
    assert obj.visual.is_watertight
    assert obj.visual.volume == pytest.approx(exact, rel=3e-3)
    assert obj.mass == pytest.approx(700.0 * obj.visual.volume, rel=1e-12)
    assert obj.visual.bounds[0, 2] == pytest.approx(0.0, abs=1e-12)  # rests on z = 0


def test_box_mass_properties_are_the_textbook_ones() -> None:
    """A 0.05 x 0.07 x 0.1 m box of 0.3 kg: COM at half height, I = m (b^2 + c^2) / 12 on the axes."""
    x, y, z = 0.05, 0.07, 0.1
    obj = make_object(ObjectSpec("box", (x, y, z), mass=0.3))
    np.testing.assert_allclose(obj.com, [0.0, 0.0, z / 2], atol=1e-12)
    expected = 0.3 / 12 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])
    np.testing.assert_allclose(obj.inertia, expected, rtol=1e-9, atol=1e-15)
    assert len(obj.hulls) == 1 and obj.hulls[0].is_convex


def test_cylinder_inertia_matches_the_formula() -> None:
    """Solid cylinder: Izz = m r^2 / 2, Ixx = m (3 r^2 + h^2) / 12, within the 96-gon tessellation error."""
    r, h, m = 0.03, 0.1, 0.25
    obj = make_object(ObjectSpec("cylinder", (r, h), mass=m))
    np.testing.assert_allclose(np.diag(obj.inertia), [m * (3 * r * r + h * h) / 12] * 2 + [m * r * r / 2], rtol=3e-3)
    np.testing.assert_allclose(obj.com, [0, 0, h / 2], atol=1e-9)


def test_bottle_hulls_are_an_exact_convex_decomposition() -> None:
    """The bottle's two pieces (body+shoulder, neck) are convex and their volumes add up to the bottle's."""
    shape = procedural_shape("bottle", (0.033, 0.21))
    assert len(shape.hulls) == 2
    assert all(h.is_convex and h.is_watertight for h in shape.hulls)
    assert sum(h.volume for h in shape.hulls) == pytest.approx(shape.mesh.volume, rel=1e-9)


def test_mug_is_a_watertight_cup_with_an_open_cavity_and_a_handle() -> None:
    """Mug = cylinder minus cavity plus handle: closed, hollow at the centre, solid in the wall and handle."""
    r, h, wall = 0.04, 0.1, 0.004
    mesh = procedural_shape("mug", (r, h, wall)).mesh
    assert mesh.is_watertight
    cup = analytic_volume("mug", (r, h, wall))
    assert cup < mesh.volume < cup + 2 * math.pi**2 * (0.3 * h) * max(0.75 * wall, 0.004) ** 2
    inside = mesh.contains(
        [
            [0.0, 0.0, h / 2],
            [0.0, 0.0, wall / 2],
            [r - wall / 2, 0.0, h / 2],
            [r + 0.45 * h - wall, 0.0, h / 2],
            [r + 0.01, 0.0, h / 2],
        ]
    )
    assert inside.tolist() == [False, True, True, True, False]  # cavity, bottom, wall, handle tube, handle hole


def test_sample_surface_is_on_the_surface_with_outward_normals_and_repeatable() -> None:
    """Samples lie on the box faces, normals are unit and point away from the centre; same seed -> same samples."""
    obj = make_object(ObjectSpec("box", (0.05, 0.07, 0.1)))
    p, n = obj.sample_surface(2000, np.random.default_rng(3))
    assert p.shape == n.shape == (2000, 3)
    half = np.array([0.025, 0.035, 0.05])
    centred = p - [0, 0, 0.05]
    assert np.all(np.isclose(np.abs(centred), half, atol=1e-12).any(axis=1))
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    assert np.all(np.einsum("ij,ij->i", centred, n) > 0)
    p2, n2 = obj.sample_surface(2000, np.random.default_rng(3))
    np.testing.assert_array_equal(p, p2)
    np.testing.assert_array_equal(n, n2)
    assert not np.array_equal(p, obj.sample_surface(2000, np.random.default_rng(4))[0])


@needs_ycb
@pytest.mark.parametrize("object_id", ycb_ids(YCB) if HAVE_YCB else ())
def test_ycb_objects_load_with_table_mass_shipped_hulls_and_texture(object_id: str) -> None:
    """Every YCB folder loads: mass from objects.json, its collision pieces, texture when shipped, COM from the mesh."""
    obj = make_object(ObjectSpec("ycb", ycb_id=object_id))
    meta = META[object_id]
    assert obj.mass == pytest.approx(meta["mass_kg"])
    # The pieces present on disk are used (objects.json may list more than a copy ships), and together they
    # span the visual mesh to within 5 mm on every side.
    shipped = sorted((YCB / object_id).glob("collision_*.stl"))
    assert len(obj.hulls) == len(shipped) > 0
    lo = np.min([h.bounds[0] for h in obj.hulls], axis=0)
    hi = np.max([h.bounds[1] for h in obj.hulls], axis=0)
    np.testing.assert_allclose([lo, hi], obj.visual.bounds, atol=0.005)
    assert all(h.is_convex for h in obj.hulls)
    np.testing.assert_allclose(obj.visual.bounds, [meta["bbox_min"], meta["bbox_max"]], atol=1e-4)
    if meta["visual"].get("textured"):
        assert obj.texture is not None and obj.texture.name == "texture_map.png"
        assert obj.uv is not None and obj.uv.shape == (len(obj.visual.vertices), 2)
    else:
        assert obj.texture is None and obj.uv is None
    if meta.get("center_mass_m") is not None:
        np.testing.assert_allclose(obj.com, meta["center_mass_m"], atol=1e-4)
    # inertia scaled to the mass: trace / mass is a squared length of the object's size
    extent = np.linalg.norm(obj.extents)
    assert 0.01 * extent**2 < np.trace(obj.inertia) / obj.mass < extent**2


@pytest.mark.ycb
def test_explicit_mass_overrides_the_ycb_table() -> None:
    """ObjectSpec.mass wins over objects.json and the inertia scales with it."""
    ref = make_object(ObjectSpec("ycb", ycb_id="061_foam_brick"))
    heavy = make_object(ObjectSpec("ycb", ycb_id="061_foam_brick", mass=10 * ref.mass))
    np.testing.assert_allclose(heavy.inertia, 10 * ref.inertia, rtol=1e-12)


@pytest.mark.ycb
def test_missing_ycb_object_names_the_available_ones_and_the_fetch_script() -> None:
    with pytest.raises(AssetError, match=r"not in .*Available: .*061_foam_brick.*fetch_ycb"):
        make_object(ObjectSpec("ycb", ycb_id="999_unobtainium"))


def test_missing_ycb_folder_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(AssetError, match="QUICKGRASP_YCB"):
        make_object(ObjectSpec("ycb", ycb_id="061_foam_brick"), ycb_dir=tmp_path / "absent")


def test_folder_without_a_visual_mesh_is_a_missing_mesh_error(tmp_path: Path) -> None:
    (tmp_path / "061_foam_brick").mkdir()
    with pytest.raises(AssetError, match="has no visual mesh"):
        make_object(ObjectSpec("ycb", ycb_id="061_foam_brick"), ycb_dir=tmp_path)


@pytest.mark.parametrize("content", [b"", b"v 0 0 0\nv garbage\nf 1 2 3\n", b"\x00\x01binary junk" * 50])
def test_broken_mesh_is_an_asset_error_naming_the_file(tmp_path: Path, content: bytes) -> None:
    """An empty or corrupt textured.obj fails with AssetError that names the file and the fix."""
    folder = tmp_path / "061_foam_brick"
    folder.mkdir()
    (folder / "textured.obj").write_bytes(content)
    for f in (YCB / "061_foam_brick").glob("collision_*.stl"):
        shutil.copy(f, folder / f.name)
    with pytest.raises(AssetError, match=r"textured\.obj.*re-download"):
        make_object(ObjectSpec("ycb", ycb_id="061_foam_brick"), ycb_dir=tmp_path)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(kind="sphere"), "unknown"),
        (dict(kind="box", size=(0.1, 0.1)), r"box needs size = \(x, y, z\)"),
        (dict(kind="cylinder", size=(0.03, -0.1)), "positive"),
        (dict(kind="bottle", size=(0.03, 0.2, 0.04)), "neck_radius"),
        (dict(kind="ycb"), "needs ycb_id"),
        (dict(kind="box", size=(0.1, 0.1, 0.1), mass=-1.0), "mass"),
        (dict(kind="box", size=(0.1, 0.1, 0.1), friction=0.0), "friction"),
    ],
)
def test_bad_object_specs_are_rejected_with_the_reason(kwargs: dict, message: str) -> None:
    # ObjectSpec's own checks are ConfigErrors; the shape builders' checks of the sizes are AssetErrors.
    with pytest.raises((ConfigError, AssetError), match=message):
        make_object(ObjectSpec(**kwargs))
