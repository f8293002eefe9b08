"""The planner finds a grasp on every YCB object of the paper (complete clouds from the meshes)."""

import numpy as np
import pytest

import quickgrasp as qg
from quickgrasp.mesh import load_mesh, sample_surface, ycb_mesh_path
from quickgrasp.quality import grip_load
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


def test_on_a_table_the_2f85_grasps_the_hammer_near_its_com():
    """The hammer lying on a table, six 30 000-point samples: the top grasp needs at most 3 x
    the squeeze force of one through the COM (quickgrasp.quality.grip_load); the lift term
    off, it needed 13 - 17 x (the handle's far end, which turns out of the pads in physics)."""
    if "048_hammer" not in OBJECTS:
        pytest.skip("no 048_hammer mesh")
    mesh = load_mesh(ycb_mesh_path("048_hammer"))
    com = ycb_metadata()["048_hammer"]["center_mass_m"]
    for seed in range(6):
        pts = sample_surface(mesh, 30000, np.random.default_rng(seed))[0]
        plan = qg.plan(pts, com=com)
        assert grip_load(plan.grasps.contacts[0], com, (0, 0, 1), 0.5, 0.005) <= 3.0, f"seed {seed}"


def test_on_a_table_the_pinch_takes_the_hammer_near_its_com():
    """The same six samples, the 3F pinch: its fingers B and C hold torque about the closing line
    as a couple (quickgrasp.quality.grip_load's spacing). The top pinch needs at most 4.5 x the
    squeeze force of one through the COM, and on 4 of the 6 samples no more than that one. Without
    the lift term (gravity_weight 0, as the pinch planned before it had one) it needed 2.3 - 7.3 x
    (70 - 160 mm along the handle), on no sample less than 2 x."""
    if "048_hammer" not in OBJECTS:
        pytest.skip("no 048_hammer mesh")
    mesh = load_mesh(ycb_mesh_path("048_hammer"))
    com = ycb_metadata()["048_hammer"]["center_mass_m"]
    loads = []
    for seed in range(6):
        pts = sample_surface(mesh, 30000, np.random.default_rng(seed))[0]
        c = qg.plan(pts, com=com, gripper="3f-pinch").grasps.contacts[0]  # fingers A, B, C
        loads.append(float(grip_load(np.stack([c[0], c[1:].mean(axis=0)]), com, (0, 0, 1), 0.5, 0.005, 0.045)))
    assert max(loads) <= 4.5, loads
    assert sum(f <= 1.0 + 1e-9 for f in loads) >= 4, loads


@pytest.mark.skipif("037_scissors" not in OBJECTS, reason="no YCB scissors")
def test_the_scissors_are_squeezed_beside_their_grip_texture(monkeypatch):
    """Table I's floating 2F-85 cell the fine relief (quickgrasp.planner.fine_loss) decides: on
    the table's 30 000-point scissors cloud the top squeeze stays force closure under 2 mm contact
    errors on 0.92 of the trials (the mesh's 0.3-0.5 mm grip texture, which the 3 mm voxels
    average away, is beside it); ranked without the fine relief, the top squeeze sits on the
    texture (0.50)."""
    import quickgrasp.planner as planner
    from quickgrasp.table1 import Table1Config, Variant, run_table1

    config = Table1Config(
        objects=("037_scissors",),
        gripper="2f85",
        variants=(Variant("default", qg.PlannerConfig(support_plane="none")),),
        sigmas_mm=(2.0,),
        sigmas_rel=(),
        extra_tests=(),
        runs=1,
        ceiling=False,
        resamples=0,
    )

    def cell() -> float:
        row = run_table1(config).objects[0]
        return row.ours["default"].mm["robust_fc"][0]

    assert cell() >= 0.85
    monkeypatch.setattr(planner, "BAND_NOISE", -1.0)  # no cloud is clean enough: no fine relief
    assert cell() <= 0.6


def _table1_resamples(object_id: str) -> list[np.ndarray]:
    """Table I's six resampled clouds of ``object_id`` (its stability table's, clean)."""
    from quickgrasp.table1 import Table1Config, _object_seeds, resampled_clouds

    config = Table1Config()
    return resampled_clouds(load_mesh(ycb_mesh_path(object_id)), config, _object_seeds(config.seed, object_id)[5])[0]


@pytest.mark.skipif("037_scissors" not in OBJECTS, reason="no YCB scissors")
def test_on_a_table_the_2f85_leaves_room_in_its_opening_on_the_scissors(monkeypatch):
    """Table I's six resampled scissors on a table: the 2F-85's top squeeze is at most 77 mm wide,
    opening_margin (3 mm) inside the widest it takes (85 mm less 5 mm of clearance). Without the
    margin's cost two of them were squeezes across both handle rings, 79.6 and 79.9 mm wide, which a
    camera's view of the rings' edges puts 5-7 mm short of their width. Either rule alone keeps them
    out: the cost, or the boxes under the pads (quickgrasp.pose._opening_boxes: the rings there reach
    past the 80 mm); with neither they are back."""
    from quickgrasp import pose

    com = ycb_metadata()["037_scissors"]["center_mass_m"]
    clouds = _table1_resamples("037_scissors")

    def widths(weight: float) -> list[float]:
        config = qg.PlannerConfig(opening_weight=weight)
        return [float(qg.plan(p, com=com, config=config).grasps.widths[0]) for p in clouds]

    default = qg.PlannerConfig().opening_weight
    assert max(both := widths(default)) <= 0.077, both
    assert max(boxes_only := widths(0.0)) <= 0.077, boxes_only
    monkeypatch.setattr(pose, "_opening_boxes", lambda gripper, boxes, lo, hi, shrink: (lo, hi))
    assert max(cost_only := widths(default)) <= 0.077, cost_only
    neither = widths(0.0)
    assert sum(w > 0.079 for w in neither) == 2, neither


@pytest.mark.skipif("011_banana" not in OBJECTS, reason="no YCB banana")
def test_on_a_table_the_2f85_squeezes_the_banana_at_one_place(monkeypatch):
    """Table I's six resampled bananas on a table: the 2F-85's top grasps' squeeze-line midpoints
    within 10 mm up to the banana's symmetry (8.3 mm), with the lines through the COM that lean
    (quickgrasp.candidates.COM_LINE_TILTS); level ones only, 11.6 mm: where the table blocked the
    sample's leaning squeezes, a level one 11 mm along the banana won."""
    import quickgrasp.candidates as candidates
    from quickgrasp.evaluation import reference_surface
    from quickgrasp.gripper import get_gripper
    from quickgrasp.symmetry import find_symmetry
    from quickgrasp.table1 import Table1Config, _object_seeds, gripper_contacts, midpoint_spread

    com = ycb_metadata()["011_banana"]["center_mass_m"]
    clouds = _table1_resamples("011_banana")
    config = Table1Config()
    seeds = _object_seeds(config.seed, "011_banana")
    surface = reference_surface(
        load_mesh(ycb_mesh_path("011_banana")),
        rng=np.random.Generator(np.random.PCG64(seeds[1])),
        n=config.reference_points,
    )
    symmetry = find_symmetry(surface.points[::10])
    spec = get_gripper("2f85")

    def spread() -> float:
        tops = []
        for pts in clouds:
            g = qg.plan(pts, com=com, gripper=spec).grasps
            tops.append(gripper_contacts(g.contacts[:1], g.normals[:1], g.poses[:1], spec)[0][0])
        return midpoint_spread(tops, symmetry)

    assert spread() <= 0.010
    monkeypatch.setattr(candidates, "COM_LINE_TILTS", ())
    assert spread() > 0.011
