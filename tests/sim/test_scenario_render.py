"""Every shipped scenario builds, settles and shows its whole object to the D455, with the cloud on the object."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from sim.perception.camera import object_mask
from sim.perception.completion import oracle_cloud
from sim.scenario import load_scenario
from sim.trials.snapshot import take_snapshot

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


@pytest.mark.parametrize("name", ["box", "bottle", "ellipsoid", pytest.param("ycb_mustard", marks=pytest.mark.ycb)])
def test_shipped_scenario_sees_the_whole_object_and_its_cloud_lies_on_it(name):
    """The object mask is large, clear of the image border, mostly valid depth; cloud points sit on the mesh."""
    snap = take_snapshot(load_scenario(SCENARIOS / f"{name}.toml"))
    mask = object_mask(snap.frame, snap.scene.object_geom_ids)
    assert mask.sum() > 1500
    assert not (mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())
    assert (snap.frame.depth[mask] > 0).mean() > 0.8
    # The object rests on the table after settling (it did not fall or tip over the edge).
    assert abs(snap.scene.object_pose()[2] - snap.scene.table_top_z) < 0.01
    surface = oracle_cloud(snap.obj, snap.scene.object_pose(), 200_000, np.random.default_rng(0))
    dist, _ = cKDTree(surface).query(snap.cloud.points)
    observed = snap.cloud.confidence == 1.0
    assert dist[observed].mean() < 0.002
    if (~observed).any():  # mirrored points of the symmetric trio
        assert dist[~observed].mean() < 0.005
