"""The planner finds a grasp on every YCB object of the paper (complete clouds from the meshes)."""

import numpy as np
import pytest

import quickgrasp as qg
from quickgrasp.mesh import load_mesh, sample_surface, ycb_mesh_path
from quickgrasp.ycb import ycb_metadata, ycb_objects

OBJECTS = ycb_objects()
pytestmark = pytest.mark.skipif(not OBJECTS, reason="no YCB meshes (set QUICKGRASP_YCB)")


@pytest.mark.parametrize("object_id", OBJECTS)
def test_every_ycb_object_gets_a_force_closure_grasp(object_id):
    """A seeded 30k-point complete cloud of each object gives a grasp whose best contacts
    lie on the mesh and pass Nguyen's test (2F-85 where it fits, else the 3-finger pinch)."""
    mesh = load_mesh(ycb_mesh_path(object_id))
    pts, _, _ = sample_surface(mesh, 30000, np.random.default_rng(0))
    com = ycb_metadata().get(object_id, {}).get("center_mass_m")
    config = qg.PlannerConfig(support_plane="none")
    plan = qg.plan(pts, com=com, config=config)
    if not plan.ok:
        plan = qg.plan(pts, com=com, config=config, gripper="3f-pinch")
    assert plan.ok, f"{object_id}: {plan.reason}"
    assert plan.grasps.closure["nguyen"][0]
    ref, _, _ = sample_surface(mesh, 200000, np.random.default_rng(1))
    from scipy.spatial import cKDTree

    d, _ = cKDTree(ref).query(plan.grasps.contacts[0])
    assert d.max() < 0.004
