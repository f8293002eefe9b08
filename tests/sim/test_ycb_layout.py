"""The YCB folder layout has one owner (quickgrasp.ycb): the planner and the testbed see the same objects."""

from __future__ import annotations

from pathlib import Path

import pytest

from quickgrasp.ycb import VISUAL_FILES, ycb_objects
from sim.errors import AssetError
from sim.world.ycb import ycb_entry, ycb_ids

_CUBE_OBJ = "\n".join(
    [f"v {x} {y} {z}" for x in (0, 0.05) for y in (0, 0.05) for z in (0, 0.05)]
    + ["f 1 2 4", "f 1 4 3", "f 5 7 8", "f 5 8 6", "f 1 5 6", "f 1 6 2"]
    + ["f 3 4 8", "f 3 8 7", "f 1 3 7", "f 1 7 5", "f 2 6 8", "f 2 8 4"]
)


def _folder(tmp_path: Path) -> Path:
    """One object per accepted layout, plus a folder without a mesh."""
    for i, name in enumerate(VISUAL_FILES):
        path = tmp_path / f"{i:03d}_object" / name
        path.parent.mkdir(parents=True)
        path.write_text(_CUBE_OBJ if name.endswith(".obj") else "")
    (tmp_path / "999_empty").mkdir()
    return tmp_path


def test_planner_and_testbed_list_the_same_objects(tmp_path: Path) -> None:
    """Every accepted layout (fetch_ycb's, the chips can's STL/PLY, an archive unpacked as it comes) is listed
    by both packages, sorted; a folder without a mesh by neither."""
    root = _folder(tmp_path)
    expected = [f"{i:03d}_object" for i in range(len(VISUAL_FILES))]
    assert ycb_objects(root) == expected and list(ycb_ids(root)) == expected


def test_an_archive_unpacked_as_it_comes_is_loaded_with_its_texture(tmp_path: Path) -> None:
    """<id>/google_16k/textured.obj: the testbed finds the mesh and the texture beside it."""
    root = _folder(tmp_path)
    google = root / f"{VISUAL_FILES.index('google_16k/textured.obj'):03d}_object"
    (google / "google_16k" / "texture_map.png").write_bytes(b"")
    entry = ycb_entry(google.name, root)
    assert entry.visual == google / "google_16k" / "textured.obj"
    assert entry.texture == google / "google_16k" / "texture_map.png"
    mesh, _ = entry.load_visual()
    assert len(mesh.faces) == 12
    with pytest.raises(AssetError, match="no visual mesh"):
        ycb_entry("999_empty", root)
