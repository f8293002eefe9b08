"""The YCB mesh folder: where it is, which objects it holds, their metadata and visual meshes."""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from quickgrasp.ycb import (
    METADATA_FILE,
    TEXTURE_FILE,
    VISUAL_FILES,
    YCB_ENV,
    visual_file,
    ycb_metadata,
    ycb_objects,
    ycb_root,
)
from sim.errors import AssetError

__all__ = ["YCB_ENV", "YcbEntry", "ycb_dir", "ycb_entry", "ycb_ids"]

log = logging.getLogger(__name__)

# The folder layout (YCB_ENV, METADATA_FILE, VISUAL_FILES, TEXTURE_FILE) is quickgrasp.ycb's; this module
# turns it into assets for the testbed and AssetErrors.


def ycb_dir() -> Path:
    """YCB folder: env ``QUICKGRASP_YCB``, else ``<repo root>/../shared/ycb`` (resolved in one
    place for the planner and the testbed: :func:`quickgrasp.mesh.ycb_root`)."""
    return ycb_root()


def _check_root(root: Path) -> Path:
    if not root.is_dir():
        raise AssetError(
            f"YCB folder {root} does not exist. Set {YCB_ENV} to a folder of <object_id>/textured.obj "
            "meshes, or download them with `python scripts/fetch_ycb.py --out <folder>`."
        )
    return root


def ycb_ids(root: Path | None = None) -> tuple[str, ...]:
    """Sorted ids (e.g. ``"006_mustard_bottle"``) of the object folders in ``root`` holding a visual mesh."""
    root = _check_root(root if root is not None else ycb_dir())
    return tuple(ycb_objects(root))


def _metadata(root: Path) -> dict:
    try:
        return ycb_metadata(root)
    except (OSError, json.JSONDecodeError) as exc:
        raise AssetError(
            f"{root / METADATA_FILE} is not valid JSON ({exc}); restore it or delete it "
            "(masses then come from density)."
        ) from exc


@dataclass(frozen=True)
class YcbEntry:
    """One YCB object on disk.

    folder: the object's folder; visual: its visual mesh file; texture: its PNG or None;
    mass: kg from objects.json, or None when unknown. Texture and collision pieces are read
    beside ``visual`` (the object's folder, or its google_16k folder for an archive unpacked as it comes).
    """

    object_id: str
    folder: Path
    visual: Path
    texture: Path | None
    mass: float | None

    def load_visual(self) -> tuple[trimesh.Trimesh, np.ndarray | None]:
        """The visual mesh [m, YCB scan frame] and its (V, 2) UV coordinates (OBJ convention) or None."""
        try:
            loaded = trimesh.load(self.visual, process=False, force="mesh")
        except Exception as exc:
            raise AssetError(
                f"YCB mesh {self.visual} cannot be read ({type(exc).__name__}: {exc}). The file is broken: "
                f"re-download {self.object_id} with scripts/fetch_ycb.py."
            ) from exc
        if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
            raise AssetError(
                f"YCB mesh {self.visual} holds no triangles. The file is broken: re-download {self.object_id} "
                "with scripts/fetch_ycb.py."
            )
        uv = None
        visual = getattr(loaded, "visual", None)
        if self.texture is not None and visual is not None and visual.kind == "texture" and visual.uv is not None:
            uv = np.asarray(visual.uv, dtype=np.float64)
            if uv.shape != (len(loaded.vertices), 2):
                uv = None
        # Without UVs, weld duplicate vertices (an STL stores three per triangle): same surface, 6x fewer vertices.
        mesh = trimesh.Trimesh(vertices=np.asarray(loaded.vertices), faces=np.asarray(loaded.faces), process=uv is None)
        return mesh, uv


def ycb_entry(object_id: str, root: Path | None = None) -> YcbEntry:
    """Locate ``<root>/<object_id>``: its visual mesh, texture and table mass; AssetError if absent."""
    root = _check_root(root if root is not None else ycb_dir())
    folder = root / object_id
    if not folder.is_dir():
        known = ycb_ids(root)
        raise AssetError(
            f"YCB object {object_id!r} is not in {root}. Available: {', '.join(known) or 'none'}. "
            f"Fetch it with `python scripts/fetch_ycb.py {object_id} --out {root}`."
        )
    visual = visual_file(folder)
    if visual is None:
        raise AssetError(
            f"YCB object folder {folder} has no visual mesh (expected one of {', '.join(VISUAL_FILES)}). "
            f"Re-fetch it with `python scripts/fetch_ycb.py {object_id} --out {root}`."
        )
    beside = visual.parent / TEXTURE_FILE
    texture = beside if visual.suffix == ".obj" and beside.is_file() else None
    meta = _metadata(root).get(object_id, {})
    mass = meta.get("mass_kg")
    return YcbEntry(object_id, folder, visual, texture, float(mass) if mass is not None else None)
