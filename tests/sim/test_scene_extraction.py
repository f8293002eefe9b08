"""quickgrasp.scene on what the testbed's D455 sees of a whole scene: the table found, the object kept."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from quickgrasp.scene import extract_object

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("name", ["box", "bottle", "ellipsoid"])
def test_the_object_the_camera_sees_is_what_the_scene_extraction_keeps(name):
    """Every valid depth pixel of the rendered scene within 30 cm of the object (a workspace crop, as a
    user's), with the D455's depth noise: the plane is the table (normal +z within 1 deg, at its height
    within 2 mm); the kept points are the object's pixels (the segmentation says so) but for at most 1 %,
    and hold at least 90 % of the object's pixels that stand above the plane's margin."""
    from sim.perception.camera import backproject
    from sim.scenario import load_scenario
    from sim.trials.snapshot import take_snapshot

    snap = take_snapshot(load_scenario(REPO / "scenarios" / f"{name}.toml"), trial=0)
    frame = snap.frame
    valid = frame.depth > 0
    points = backproject(frame)
    is_object = np.isin(frame.seg[valid], snap.scene.object_geom_ids)
    centre = points[is_object].mean(axis=0)
    crop = np.linalg.norm(points[:, :2] - centre[:2], axis=1) < 0.30
    points, is_object = points[crop], is_object[crop]
    found = extract_object(points)
    table = float(np.median(points[~is_object][:, 2]))
    assert np.degrees(np.arccos(found.plane_normal[2])) < 1.0
    assert abs(found.plane_offset - table) < 0.002
    kept = np.zeros(len(points), dtype=bool)
    kept[found.index] = True
    assert np.sum(kept & ~is_object) <= 0.01 * kept.sum()
    standing = is_object & (points @ found.plane_normal - found.plane_offset > found.margin)
    assert np.sum(kept & standing) >= 0.9 * standing.sum()
