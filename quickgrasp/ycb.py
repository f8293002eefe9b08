"""The YCB folder layout, one owner for the planner and the testbed: where it is, which objects, which files.

A YCB folder holds one folder per object, ``<root>/<object_id>/``, with its visual mesh (the first of
:data:`VISUAL_FILES` present), ``texture_map.png`` beside an OBJ, optional ``collision_*.stl`` pieces,
and ``objects.json`` at the root (mass, bounding box, centre of mass per object). ``scripts/fetch_ycb.py``
writes this layout from the official google_16k archives; an archive unpacked as it comes
(``<object_id>/google_16k/textured.obj``) is read too. Nothing here raises: callers turn a missing
object into their own package's error.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

__all__ = [
    "METADATA_FILE",
    "PAPER_OBJECTS",
    "TEXTURE_FILE",
    "VISUAL_FILES",
    "YCB_ENV",
    "visual_file",
    "ycb_metadata",
    "ycb_objects",
    "ycb_root",
]

#: Environment variable naming the YCB folder.
YCB_ENV = "QUICKGRASP_YCB"
#: Per-object metadata at the folder's root.
METADATA_FILE = "objects.json"
#: Visual mesh files, in order of preference: the google_16k OBJ as fetch_ycb.py unpacks it, the
#: chips can's STL/PLY (it has no google_16k model), then the OBJ inside an archive unpacked as it comes.
VISUAL_FILES: tuple[str, ...] = ("textured.obj", "nontextured.stl", "nontextured.ply", "google_16k/textured.obj")
#: The texture beside a textured OBJ.
TEXTURE_FILE = "texture_map.png"
#: The 16 objects of the paper's Table I, in the paper's order.
PAPER_OBJECTS: tuple[str, ...] = (
    "061_foam_brick",
    "009_gelatin_box",
    "016_pear",
    "001_chips_can",
    "035_power_drill",
    "056_tennis_ball",
    "006_mustard_bottle",
    "002_master_chef_can",
    "005_tomato_soup_can",
    "003_cracker_box",
    "011_banana",
    "048_hammer",
    "010_potted_meat_can",
    "037_scissors",
    "012_strawberry",
    "050_medium_clamp",
)


def ycb_root() -> Path:
    """The YCB folder: ``$QUICKGRASP_YCB`` if set, else ``<repo>/../shared/ycb``."""
    env = os.environ.get(YCB_ENV)
    if env:
        return Path(env).expanduser()
    return Path(__file__).resolve().parents[2] / "shared" / "ycb"


def visual_file(folder: Path) -> Path | None:
    """The visual mesh in an object's folder (the first of :data:`VISUAL_FILES` present), or None."""
    return next((folder / name for name in VISUAL_FILES if (folder / name).is_file()), None)


def ycb_objects(root: str | Path | None = None) -> list[str]:
    """Sorted object ids (``"006_mustard_bottle"``, ...) with a visual mesh under ``root``; [] if no folder."""
    root = Path(root) if root is not None else ycb_root()
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir() if p.is_dir() and visual_file(p) is not None)


def ycb_metadata(root: str | Path | None = None) -> dict[str, Any]:
    """``objects.json`` at the folder's root, or {} if absent.

    Raises:
        ValueError (json.JSONDecodeError): the file is not valid JSON.
    """
    root = Path(root) if root is not None else ycb_root()
    path = root / METADATA_FILE
    return json.loads(path.read_text()) if path.is_file() else {}
