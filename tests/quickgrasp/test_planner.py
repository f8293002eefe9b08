"""plan() on analytic shapes: contacts on the surface, opposed normals, COM, poses, determinism."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

import quickgrasp as qg
from quickgrasp import closure, shapes
from quickgrasp.cloud import Cloud
from quickgrasp.contact import pinch3_contacts
from quickgrasp.gripper import ROBOTIQ_2F85, ROBOTIQ_3F_PINCH
from quickgrasp.planner import PINCH_LEVELS, PINCH_MARGIN
from quickgrasp.pose import approach_frames
from quickgrasp.quality import grip_load

MU = qg.PlannerConfig().friction


def _rot(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


SHAPES = {
    "box": lambda: shapes.box((0.06, 0.05, 0.12), n=20000, rng=np.random.default_rng(1)),
    "cylinder": lambda: shapes.cylinder(0.03, 0.16, n=20000, rng=np.random.default_rng(2)),
    "sphere": lambda: shapes.sphere(0.032, n=12000, rng=np.random.default_rng(3)),
    "ellipsoid": lambda: shapes.ellipsoid((0.035, 0.025, 0.045), n=12000, rng=np.random.default_rng(4)),
}


@pytest.fixture(scope="module", params=sorted(SHAPES))
def planned(request):
    shape = SHAPES[request.param]()
    return shape, qg.plan(shape.points)


def test_a_grasp_is_found_with_contacts_on_the_surface(planned):
    """Every returned contact lies on the analytic surface (within half a voxel)."""
    shape, plan = planned
    assert plan.ok, plan.reason
    dist = shape.distance(plan.grasps.contacts.reshape(-1, 3))
    assert dist.max() < 0.5 * plan.stats["voxel"]


def test_contact_normals_are_opposed_within_the_friction_cone(planned):
    """The line between the contacts lies inside both friction cones (Nguyen)."""
    _, plan = planned
    c, n = plan.grasps.contacts, plan.grasps.normals
    line = c[:, 1] - c[:, 0]
    line /= np.linalg.norm(line, axis=1, keepdims=True)
    half = np.arctan(MU)
    assert np.all(np.arccos(np.clip(np.sum(n[:, 0] * line, 1), -1, 1)) < half)
    assert np.all(np.arccos(np.clip(np.sum(-n[:, 1] * line, 1), -1, 1)) < half)
    assert plan.grasps.closure["nguyen"].all()


def test_best_contact_line_passes_near_the_centre_of_mass(planned):
    """The top grasp's contact line passes within 5 mm of the COM (the origin)."""
    _, plan = planned
    c1, c2 = plan.grasps.contacts[0]
    u = (c2 - c1) / np.linalg.norm(c2 - c1)
    assert np.linalg.norm(np.cross(-c1, u)) < 0.005


def test_widths_fit_the_opening_and_poses_are_orthonormal(planned):
    """Widths fit the 2F-85; every pose is a rigid transform with x along the contact line."""
    _, plan = planned
    g = plan.grasps
    assert np.all(g.widths <= ROBOTIQ_2F85.max_opening) and np.all(g.widths > 0)
    rot = g.poses[:, :3, :3]
    np.testing.assert_allclose(rot @ np.swapaxes(rot, 1, 2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-9)
    np.testing.assert_array_equal(g.poses[:, 3], np.broadcast_to([0, 0, 0, 1], (len(g), 4)))
    line = g.contacts[:, 1] - g.contacts[:, 0]
    np.testing.assert_allclose(rot[:, :, 0], line / np.linalg.norm(line, axis=1, keepdims=True), atol=1e-9)


def test_box_contacts_are_on_opposite_faces():
    """On a box, the two contacts sit on opposite faces, across the 60 or 50 mm side."""
    shape = SHAPES["box"]()
    plan = qg.plan(shape.points)
    c = plan.grasps.contacts[0]
    axis = int(np.argmax(np.abs(c[1] - c[0])))
    assert axis in (0, 1)
    half = np.array([0.03, 0.025, 0.06])[axis]
    np.testing.assert_allclose(np.sort(c[:, axis]), [-half, half], atol=1e-3)
    assert plan.grasps.widths[0] == pytest.approx(2 * half, abs=1e-3)


def _miss(contacts: np.ndarray, com: np.ndarray) -> float:
    """Distance [m] from the COM to the squeeze line through the two contacts."""
    line = (contacts[1] - contacts[0]) / np.linalg.norm(contacts[1] - contacts[0])
    rel = contacts.mean(axis=0) - com
    return float(np.linalg.norm(rel - (rel @ line) * line))


def test_the_squeeze_line_passes_through_the_com_between_the_voxel_layers():
    """A downsampled cloud's points lie on voxel layers (4.3 mm apart on this box); the
    2F-85's top contacts slide along their faces onto the COM's projection, so the squeeze
    line passes within 0.5 mm of the COM wherever it sits between the layers (each contact
    nearest the COM alone misses it by up to 3.6 mm), and the contacts stay on the faces."""
    shape = shapes.box((0.06, 0.05, 0.12), n=6000, rng=np.random.default_rng(0))
    half = np.array([0.03, 0.025, 0.06])
    for dz in np.linspace(-0.004, 0.004, 9):
        com = np.array([0.0, 0.0, dz])
        plan = qg.plan(shape.points, com=com, config=qg.PlannerConfig(support_plane="none"))
        c = plan.grasps.contacts[0]
        assert _miss(c, com) < 0.0005, f"COM at dz = {dz * 1000:.1f} mm"
        axis = int(np.argmax(np.abs(c[1] - c[0])))
        np.testing.assert_allclose(np.abs(c[:, axis]), half[axis], atol=1e-9)


def _lying_handle(seed: int) -> np.ndarray:
    """A 28 mm round handle, 200 mm long along x, lying on a table (z up): 20 000 samples."""
    shape = shapes.cylinder(0.014, 0.2, n=20000, rng=np.random.default_rng(seed))
    return shape.points[:, [2, 1, 0]] * np.array([-1.0, 1.0, 1.0])  # the cylinder's z axis -> x


def test_the_lines_through_the_com_are_fixed_to_the_object():
    """An object on a table gets level closing lines through its COM (and one voxel to either side),
    and lines through it leaning COM_LINE_TILTS up and down, the contacts where a line crosses the
    surface. On a round handle the level line across it through the COM meets the surface at the
    COM's x and height, on both sides, the same on every sample."""
    from quickgrasp.candidates import COM_LINE_SPAN, COM_LINE_TILTS, COM_LINES, Candidates, com_line_candidates
    from quickgrasp.cloud import prepare_cloud
    from quickgrasp.segment import soft_region_growing

    config = qg.PlannerConfig(support_plane="auto")
    com = np.array([0.02, 0.0, 0.004])  # toward one end, and above the axis
    across = []
    for seed in range(6):
        cloud = prepare_cloud(_lying_handle(seed), com=com, config=config)
        lines = com_line_candidates(Candidates.empty(), cloud, soft_region_growing(cloud, config), ROBOTIQ_2F85, config)
        per_direction = 1 + 2 * max(1, int(COM_LINE_SPAN // max(cloud.voxel, cloud.spacing)))
        assert lines is not None and 0 < len(lines) <= (per_direction + 2 * len(COM_LINE_TILTS)) * COM_LINES
        c = lines.points
        direction = (c[:, 1] - c[:, 0]) / np.linalg.norm(c[:, 1] - c[:, 0], axis=1, keepdims=True)
        level = np.abs(direction[:, 2]) < 1e-9
        # The leaning lines pass through the COM at the tilts' angles, both ways.
        lean = c[~level]
        assert len(lean) > 0
        np.testing.assert_allclose(np.linalg.norm(np.cross(lean[:, 0] - com, direction[~level]), axis=1), 0, atol=1e-9)
        angles = np.degrees(np.arcsin(np.abs(direction[~level, 2])))
        assert np.all(np.min(np.abs(angles[:, None] - np.array(COM_LINE_TILTS)), axis=1) < 1e-6), angles
        # Up and down: a line's contacts run from near to far, so a line leaning down has its far
        # contact lower; both kinds are among them.
        assert (direction[~level, 2] > 0).any() and (direction[~level, 2] < 0).any()
        c, direction = c[level], direction[level]
        assert len(c) <= per_direction * COM_LINES
        np.testing.assert_allclose(c[..., 2], com[2], atol=1e-12)  # level, at the COM's height
        through = np.abs(np.cross(c[:, 0] - com, direction)[:, 2]) < 1e-9  # the lines through the COM
        straight = through & (np.abs(direction[:, 1]) > 0.999)  # and across the handle
        assert straight.sum() == 1
        across.append(c[straight][0])
    across = np.array(across)  # (6, 2, 3)
    # On the true surface (radius 14 mm about the x axis) at the COM's x: within a voxel's sagitta.
    np.testing.assert_allclose(np.hypot(across[..., 1], across[..., 2]), 0.014, atol=0.0005)
    # At the COM's x, to within the footprint axis's sampling error (the lines turn with it).
    np.testing.assert_allclose(across[..., 0], com[0], atol=1e-4)
    # The same contacts on every sample.
    assert np.ptp(across, axis=0).max() < 0.0005


def _across_lines(
    points: np.ndarray, com: np.ndarray, gripper: qg.GripperSpec = ROBOTIQ_2F85, robustness_sigma: float | None = None
) -> tuple[np.ndarray, Cloud]:
    """The level lines ``gripper`` is offered across y (the closing direction within 1 degree of it)
    on an object on a table: (L, 2, 3) contacts, and the prepared cloud."""
    from quickgrasp.candidates import Candidates, com_line_candidates
    from quickgrasp.cloud import prepare_cloud
    from quickgrasp.segment import soft_region_growing

    config = qg.PlannerConfig(support_plane="auto")
    if robustness_sigma is not None:
        config = config.replace(robustness_sigma=robustness_sigma)
    cloud = prepare_cloud(points, com=com, config=config)
    lines = com_line_candidates(Candidates.empty(), cloud, soft_region_growing(cloud, config), gripper, config)
    assert lines is not None
    c = lines.points
    direction = (c[:, 1] - c[:, 0]) / np.linalg.norm(c[:, 1] - c[:, 0], axis=1, keepdims=True)
    return c[np.abs(direction[:, 1]) > np.cos(np.radians(1.0))], cloud


def test_level_lines_beside_the_com_cross_one_part_only():
    """Beside the lines through the COM, level lines every voxel out to COM_LINE_SPAN to either side:
    across a round handle they squeeze it up to 20 mm from the COM, level at its height. Across two
    rods side by side (the COM in the gap between them) a line meets four surfaces, and only the lines
    through the COM and one voxel beside it are offered: a squeeze across a gap holds the parts only
    through the object's own structure (the scissors' handle rings dropped in the testbed)."""
    from quickgrasp.candidates import COM_LINE_SPAN

    com = np.array([0.0, 0.0, 0.0])
    across, cloud = _across_lines(_lying_handle(0), com)
    voxel = cloud.voxel
    x = across[:, :, 0].mean(axis=1)
    assert x.min() < -COM_LINE_SPAN + voxel and x.max() > COM_LINE_SPAN - voxel
    np.testing.assert_allclose(across[..., 2], com[2], atol=1e-12)
    np.testing.assert_allclose(np.hypot(across[..., 1], across[..., 2]), 0.014, atol=0.0005)

    rod = _lying_handle(1)[::2] * np.array([1.0, 0.5, 0.5])  # 7 mm radius, 10 000 points
    rods = np.concatenate([rod + [0.0, 0.015, 0.0], rod - [0.0, 0.015, 0.0]])  # 16 mm apart
    across, cloud = _across_lines(rods, com)
    voxel = cloud.voxel
    assert len(across) == 3 and np.abs(across[:, :, 0]).max() < 1.1 * voxel  # through the COM and one voxel beside
    np.testing.assert_allclose(np.abs(across[..., 1]), 0.022, atol=0.0005)  # the rods' outer sides


def test_the_pinch_takes_the_lines_through_the_com_and_robustness_sigma_beside_it():
    """The pinch's level lines run through the COM and, to either side of it, robustness_sigma away
    where that is less than a voxel (a voxel where it is not, or where sigma is 0): across a round
    handle, squeezes across it at the COM's x and those offsets from it, level at the COM's height,
    none farther out; the 2F-85's run on every voxel to COM_LINE_SPAN. (com_line_candidates keeps the
    first of lines whose contacts' nearest points coincide, so a line beside the COM by less than a
    voxel may be dropped as the COM's own.)"""
    from quickgrasp.candidates import COM_LINE_SPAN

    com = np.array([0.0, 0.0, 0.0])
    for gripper, sigma in (
        (ROBOTIQ_3F_PINCH, 0.002),
        (ROBOTIQ_3F_PINCH, 0.02),
        (ROBOTIQ_3F_PINCH, 0.0),
        (ROBOTIQ_2F85, 0.002),
    ):
        across, cloud = _across_lines(_lying_handle(0), com, gripper, sigma)
        np.testing.assert_allclose(across[..., 2], com[2], atol=1e-12)
        offset = np.abs(across[:, :, 0].mean(axis=1))
        voxel = max(cloud.voxel, cloud.spacing)  # the handle's: 3.3 mm
        if gripper is ROBOTIQ_2F85:
            assert offset.max() > COM_LINE_SPAN - voxel
            continue
        aside = sigma if 0 < sigma < voxel else voxel
        assert np.min(offset) < 1e-6  # through the COM
        assert np.all((offset < 1e-6) | (np.abs(offset - aside) < 1e-4)), offset  # and beside it only
        assert np.any(np.abs(offset - aside) < 1e-4)


def test_marching_along_lines_asks_point_by_point_only_near_the_surface():
    """candidates._march looks for the surface along lines coarse to fine (the middle of every
    MARCH_GROUP points first, with a bound that covers the group): the same hits and nearest points
    as asking every point, on lines through a handle, grazing it and missing it, of any length."""
    from quickgrasp.candidates import MARCH_GROUP, _march
    from quickgrasp.cloud import prepare_cloud

    cloud = prepare_cloud(_lying_handle(0), config=qg.PlannerConfig(support_plane="auto"))
    step = 0.5 * max(cloud.voxel, cloud.spacing)
    rng = np.random.default_rng(7)
    direction = rng.normal(size=(60, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    origin = rng.uniform(-0.03, 0.03, size=(60, 3))  # inside, beside and outside the 14 mm handle
    for t in (np.arange(-0.12, 0.12, step), np.arange(2 * step, 0.09, step), np.arange(3) * step):
        line, hit, near = _march(cloud, origin, direction, t, step)
        dist, index = cloud.tree.query(line.reshape(-1, 3), distance_upper_bound=3 * step)
        np.testing.assert_array_equal(hit.ravel(), np.isfinite(dist))
        np.testing.assert_array_equal(near.ravel(), np.where(np.isfinite(dist), index, 0))
        assert hit.any() and not hit.all()
    assert MARCH_GROUP % 2 == 1


def test_a_lift_on_a_handle_squeezes_across_the_com_on_every_sample():
    """The 2F-85 lifting a round handle from a table squeezes it where the weight needs the least
    squeeze, across the COM, on each of 6 samples: the squeeze line within 4 mm of the COM (without
    the level lines through the COM, 17.7 mm on one sample: the pairs near the COM come and go)."""
    com = np.array([0.02, 0.0, 0.0])
    for seed in range(6):
        plan = qg.plan(_lying_handle(seed), com=com, config=qg.PlannerConfig(support_plane="auto"))
        assert _miss(plan.grasps.contacts[0], com) < 0.004, f"sample {seed}"


def test_sphere_contacts_are_diametrically_opposite():
    """On a sphere, the contacts are antipodes: their midpoint is the centre."""
    shape = SHAPES["sphere"]()
    plan = qg.plan(shape.points)
    c = plan.grasps.contacts[0]
    assert np.linalg.norm(c.mean(axis=0)) < 0.003
    assert plan.grasps.widths[0] == pytest.approx(0.064, abs=0.003)


def test_two_runs_give_byte_identical_json():
    """The planner has no randomness: the same cloud gives the same JSON, bit for bit."""
    shape = SHAPES["ellipsoid"]()
    a = qg.plan(shape.points).to_json(timings=False)
    b = qg.plan(shape.points.copy()).to_json(timings=False)
    assert a == b


def test_best_is_the_first_row_of_the_arrays_and_serialises_as_the_json_does():
    """plan.best (a qg.Grasp) holds row 0 of plan.grasps; its to_dict is the JSON's first grasp."""
    import json

    plan = qg.plan(SHAPES["box"]().points)
    best, g = plan.best, plan.grasps
    assert isinstance(best, qg.Grasp)
    np.testing.assert_array_equal(best.contacts, g.contacts[0])
    np.testing.assert_array_equal(best.pose, g.poses[0])
    assert best.width == float(g.widths[0]) and best.score == float(g.scores[0])
    assert best.force_closure == {k: bool(v[0]) for k, v in g.closure.items()}
    assert json.loads(plan.to_json())["grasps"][0] == json.loads(json.dumps(best.to_dict(0)))


def test_a_rigid_transform_of_the_input_transforms_the_output():
    """Rotating and translating the cloud moves the grasps with it: the moved plan's best
    grasp is one of the base plan's grasps, moved, with the same cost (equal-cost grasps,
    such as a box's two face pairs through the centre, may swap rank)."""
    shape = SHAPES["box"]()
    rot = _rot([0.3, -0.5, 0.8], 0.7)
    shift = np.array([0.4, -0.2, 0.1])
    base = qg.plan(shape.points, config=qg.PlannerConfig(support_plane="none"))
    moved_cfg = qg.PlannerConfig(support_plane="none", up=tuple(rot @ np.array([0, 0, 1.0])))
    moved = qg.plan(shape.points @ rot.T + shift, config=moved_cfg)
    assert base.ok and moved.ok
    expect = base.grasps.contacts @ rot.T + shift  # (M, 2, 3)
    got = moved.grasps.contacts[0]
    # Voxel grids differ after rotation, so contacts move by up to a couple of voxels.
    tol = 2.5 * max(base.stats["voxel"], moved.stats["voxel"])
    err = np.minimum(np.abs(expect - got).max(axis=(1, 2)), np.abs(expect - got[::-1]).max(axis=(1, 2)))
    match = int(np.argmin(err))
    assert err[match] < tol
    assert moved.grasps.widths[0] == pytest.approx(base.grasps.widths[match], abs=2e-3)
    # Equal up to the voxel grid's re-sampling of the faces (well below a real difference).
    assert moved.grasps.scores[0] == pytest.approx(base.grasps.scores[0], abs=5e-3)


def test_object_wider_than_the_opening_is_no_grasp_with_a_reason():
    """A 20 cm sphere cannot be spanned by the 85 mm 2F-85: status no_grasp and why."""
    plan = qg.plan(shapes.sphere(0.1, n=8000).points)
    assert plan.status is qg.Status.NO_GRASP
    assert "wider than the 2f85 opening" in plan.reason
    assert len(plan.grasps) == 0


def test_the_pinch_gripper_spans_what_the_2f85_cannot():
    """A 102 mm can: no grasp for the 2F-85, a force-closure pinch for the 3-finger gripper."""
    can = shapes.cylinder(0.051, 0.14, n=20000)
    assert not qg.plan(can.points).ok
    plan = qg.plan(can.points, gripper="3f-pinch")
    assert plan.ok
    assert plan.grasps.contacts.shape[1:] == (3, 3)
    assert plan.grasps.closure["hull"][0] and plan.grasps.closure["svd"][0]


def test_a_pinch_on_a_standing_can_squeezes_it_at_its_com_on_every_sample():
    """A soup can (66 x 101 mm) standing on a table: the palm keeps the pinch off a level approach
    at mid-height, so it comes from above at 30 degrees and fingers B and C straddle the curved
    side. On all 12 samples the top pinch is force closure with the friction margin at the COM's
    height, within 5 mm. While a pinch whose B and C could not both land on contact 2's patch was
    tried only when no on-patch pinch was force closure, one sample in 12 squeezed the can 23 mm
    higher, where an on-patch pinch just passed the margin."""
    heights = []
    for seed in range(12):
        can = shapes.cylinder(0.033, 0.101, n=30000, rng=np.random.default_rng(seed))
        plan = qg.plan(can.points, gripper="3f-pinch", config=qg.PlannerConfig(support_plane="auto"))
        assert plan.ok, plan.reason
        g = plan.grasps
        margin = PINCH_MARGIN * MU
        assert closure.hull(
            g.contacts[:1],
            g.normals[:1],
            com=plan.stats["com"],
            friction=margin,
            torque_length=plan.stats["torque_length"],
        )[0]
        heights.append(g.contacts[0, :, 2].mean())
    assert np.abs(heights).max() < 0.005, np.round(np.asarray(heights) * 1000, 1)


def test_a_pinch_on_a_standing_egg_closes_level_from_above_on_every_sample():
    """An egg (60 x 80 x 140 mm) standing on a table: the pinch closes across its 60 mm from above,
    fingers B and C side by side at the equator, on all 6 samples, and no other approach about the
    closing line gives three contacts that need less friction (quickgrasp.planner.PINCH_LEVELS).
    While the first free approach was kept, two samples in 6 came 60 degrees off the vertical with B
    and C 18-20 mm below and above the equator (seed 0: robust force closure at 10 mm 0.905, against
    0.948 now)."""
    levels = np.asarray(PINCH_LEVELS) * MU
    for seed in range(6):
        egg = shapes.ellipsoid((0.03, 0.04, 0.07), n=15000, rng=np.random.default_rng(seed))
        plan = qg.plan(egg.points, gripper="3f-pinch", config=qg.PlannerConfig(support_plane="auto"))
        assert plan.ok, plan.reason
        g = plan.grasps
        assert g.poses[0][2, 2] < -0.99, (seed, g.poses[0][:3, 2])  # the approach points down
        assert np.abs(g.contacts[0, :, 2]).max() < 0.005, (seed, np.round(g.contacts[0] * 1000, 1))
        # The same closing line turned about itself to each approach the planner tries.
        frames = approach_frames(g.poses[0][:3, 0], up=[0.0, 0.0, 1.0], steps=qg.PlannerConfig().approach_steps)
        turned, _ = pinch3_contacts(
            np.broadcast_to(g.contacts[0, [0, 1]], (len(frames), 2, 3)),
            np.broadcast_to(g.normals[0, [0, 1]], (len(frames), 2, 3)),
            frames[:, :, 1],
            ROBOTIQ_3F_PINCH.pinch_spacing,
        )
        # Scored on the true surface: each contact at its nearest sample, with that sample's normal.
        tree = cKDTree(egg.points)
        _, ours = tree.query(g.contacts[0])
        _, others = tree.query(turned)
        kw = dict(com=plan.stats["com"], torque_length=plan.stats["torque_length"])
        need = closure.least_friction(egg.points[ours], -egg.normals[ours], levels, **kw)
        least = closure.least_friction(egg.points[others], -egg.normals[others], levels, **kw).min()
        assert need <= least + 1, (seed, need, least)


def test_a_pinch_is_not_turned_away_from_a_requested_direction_of_travel(monkeypatch):
    """With ``approach_from`` (a robot's reach hint) the pinch keeps the first free approach in that
    order: the turn to the least friction, which may leave it, does not run."""
    egg = shapes.ellipsoid((0.03, 0.04, 0.07), n=15000, rng=np.random.default_rng(0))
    calls = []
    original = closure.least_friction
    monkeypatch.setattr(closure, "least_friction", lambda *a, **k: calls.append(1) or original(*a, **k))
    qg.plan(egg.points, gripper="3f-pinch", config=qg.PlannerConfig(support_plane="auto"))
    assert calls  # turned without a hint
    calls.clear()
    hinted = qg.PlannerConfig(support_plane="auto", approach_from=(0.0, 1.0, 0.0))
    plan = qg.plan(egg.points, gripper="3f-pinch", config=hinted)
    assert plan.ok and not calls


def test_contacts_prefer_observed_surface():
    """With one side of the box marked as guessed (low confidence), the grasp avoids it."""
    shape = SHAPES["box"]()
    conf = np.ones(len(shape.points))
    conf[np.abs(shape.points[:, 0]) > 0.0299] = 0.1  # the +-x faces (the 60 mm span)
    plan = qg.plan(shape.points, confidence=conf)
    c = plan.grasps.contacts[0]
    assert np.argmax(np.abs(c[1] - c[0])) == 1  # grasps across y, on observed faces
    assert plan.grasps.confidence[0] > 0.9


def test_timings_cover_every_stage_and_the_total():
    """timing_ms has each stage and a total at least their sum."""
    plan = qg.plan(SHAPES["sphere"]().points)
    stages = ["preprocess", "segment", "candidates", "quality", "pose"]
    assert all(s in plan.timing_ms for s in stages)
    assert plan.timing_ms["total"] >= sum(plan.timing_ms[s] for s in stages) - 1e-6


def test_a_grasp_at_the_edge_of_its_friction_cones_loses_to_a_centred_one():
    """With the back of a cylinder marked as reconstructed (confidence 0.5, what the testbed's
    completions give a surface they guessed), the grasp still spans the diameter (normals along
    the line) instead of a chord at the edge of the friction cones between observed points. (A
    back guessed at 0.2 makes the chord 12 degrees off the normals win with the default
    ``confidence_weight`` 1.0: observed contacts are worth that much.)"""
    shape = shapes.cylinder(0.035, 0.12, n=20000, rng=np.random.default_rng(6))
    conf = np.where(shape.points[:, 1] < 0, 0.5, 1.0)
    plan = qg.plan(shape.points, confidence=conf, config=qg.PlannerConfig(support_plane="none"))
    c, n = plan.grasps.contacts[0], plan.grasps.normals[0]
    line = (c[1] - c[0]) / np.linalg.norm(c[1] - c[0])
    assert np.degrees(np.arccos(min(n[0] @ line, -n[1] @ line))) < 8.0
    assert plan.grasps.widths[0] == pytest.approx(0.07, abs=0.003)


def test_predicted_loss_matches_the_tilt_law_mid_face_and_grows_at_an_edge():
    """Mid-face on a box the predicted loss is the contact-line tilt term
    exp(-(mu w)^2 / (4 s^2)); a contact 1 mm from an edge adds the neighbours beyond it."""
    from quickgrasp.planner import predicted_loss

    shape = shapes.box((0.02, 0.08, 0.08), n=60000, rng=np.random.default_rng(8))
    config = qg.PlannerConfig(voxel_size=0.002, max_points=6000, robustness_sigma=0.004)
    cloud = qg.prepare_cloud(shape.points, config=config)
    line = np.array([[1.0, 0.0, 0.0]])
    middle = np.array([[[-0.01, 0.0, 0.0], [0.01, 0.0, 0.0]]])
    loss = predicted_loss(cloud, middle, line, config)[0]
    tilt = np.exp(-((0.5 * 0.02) ** 2) / (4 * 0.004**2))
    assert loss == pytest.approx(tilt, abs=0.01)
    edge = np.array([[[-0.01, 0.0, 0.039], [0.01, 0.0, 0.039]]])
    assert predicted_loss(cloud, edge, line, config)[0] > loss + 0.3


def _corrugated_slab(n: int, wavelength: float, slope: float, rng: np.random.Generator) -> np.ndarray:
    """A 60 x 60 mm slab, 20 mm thick: a flat underside, and a top corrugated along x as
    z = t + a sin(2 pi x / wavelength) whose slope swings between -slope and +slope."""
    a = slope * wavelength / (2 * np.pi)
    top = (rng.random((n // 2, 2)) - 0.5) * 0.06
    bottom = (rng.random((n - n // 2, 2)) - 0.5) * 0.06
    return np.concatenate(
        [np.c_[top, 0.02 + a * np.sin(2 * np.pi * top[:, 0] / wavelength)], np.c_[bottom, np.zeros(len(bottom))]]
    )


@pytest.mark.parametrize("n, low", [(30000, 0.52), (100000, 2 / 3 - 0.05)])
def test_fine_loss_sees_relief_finer_than_a_voxel(n, low):
    """A top corrugated with a 4 mm wavelength and slopes up to 1 (45 degrees), under 3 mm voxels:
    the voxel normals average it away (the face term predicts no loss), the input points' own
    normals see it. On a sinusoid the share of the surface steeper than mu = 0.5 (outside the
    friction cone) is (2 / pi) arccos(mu / slope) = 2/3: so the loss of a squeeze from the flat
    underside to the top, over every phase, on 100 000 points; a little less on 30 000, whose
    normals average over about 1 mm, a quarter of the wavelength. A flat top loses nothing."""
    from quickgrasp.planner import fine_loss, predicted_loss

    config = qg.PlannerConfig()
    rng = np.random.default_rng(9)
    cloud = qg.prepare_cloud(_corrugated_slab(n, 0.004, 1.0, rng), config=config)
    assert cloud.voxel == pytest.approx(0.003, rel=0.05)
    # Squeezes from the underside to the top at a quarter wavelength apart (every phase).
    x = np.arange(8)[:, None] * 0.001
    across = np.stack([np.c_[x, 0 * x, 0 * x], np.c_[x, 0 * x, 0 * x + 0.02]], axis=1)
    line = np.tile([0.0, 0.0, 1.0], (len(x), 1))
    inward = np.stack([line, -line], axis=1)
    assert low <= fine_loss(cloud, across, inward, config, 0.002).mean() <= 2 / 3 + 0.05
    assert predicted_loss(cloud, across, line, config.replace(robustness_sigma=0.002)).max() < 0.05
    smooth = qg.prepare_cloud(_corrugated_slab(n, 0.004, 0.0, rng), config=config)
    assert np.all(fine_loss(smooth, across, inward, config, 0.002) == 0.0)


def test_fine_relief_is_looked_for_only_in_dense_clean_input():
    """The input shows relief finer than a voxel only when it is at least FINE_DENSITY times
    denser than the voxel cloud and no noisier than BAND_NOISE: a 30 000-point slab, not a
    4 000-point one, nor the dense one with 1 mm of noise."""
    from quickgrasp.planner import BAND_NOISE, sees_fine_relief
    from quickgrasp.segment import surface_noise

    rng = np.random.default_rng(10)
    dense = qg.prepare_cloud(_corrugated_slab(30000, 0.004, 1.0, rng))
    sparse = qg.prepare_cloud(_corrugated_slab(4000, 0.004, 1.0, rng))
    assert sees_fine_relief(dense, surface_noise(dense)[0])
    assert not sees_fine_relief(sparse, surface_noise(sparse)[0])
    assert not sees_fine_relief(dense, 1.5 * BAND_NOISE)


def test_contacts_lie_on_the_outer_face_of_a_thin_wall():
    """A cup with a 1 mm wall (30 mm outer radius): the voxel averages the wall's two faces,
    but the returned contacts are where the pads meet it, on the outer face (within 0.2 mm of
    the faceted radius: the best grasp, and 90 % of all contacts; none deeper than 0.5 mm),
    and the width spans the outer faces."""
    from quickgrasp.mesh import cup_mesh, sample_surface

    pts = sample_surface(cup_mesh(), 30000, np.random.default_rng(0))[0]
    plan = qg.plan(pts, config=qg.PlannerConfig(support_plane="none"))
    assert plan.ok
    radius = np.linalg.norm(plan.grasps.contacts[:, :, :2], axis=2)  # (M, 2)
    on_wall = plan.grasps.contacts[:, :, 2] > 0.005
    outer = 0.03 * np.cos(np.pi / 96)  # mid-facet radius
    miss = np.abs(radius[on_wall] - outer)
    assert np.all(np.abs(radius[0] - outer) < 0.0002)  # the best grasp
    assert np.mean(miss < 0.0002) >= 0.9 and np.all(miss < 0.0005)
    assert plan.grasps.widths[0] == pytest.approx(np.linalg.norm(np.diff(plan.grasps.contacts[0], axis=0)), abs=1e-9)


def _outer_face_by_contact(cloud, index, outward):
    """quickgrasp.cloud.outer_face's definition, one contact at a time (its former loop)."""
    from quickgrasp.cloud import LAYER_GAP, LAYER_GAP_RATIO

    out = np.zeros(len(index))
    order, starts = cloud.raw_runs
    reach = max(cloud.voxel, cloud.spacing)
    for m, (i, normal) in enumerate(zip(index, outward)):
        rows = np.concatenate([order[starts[c] : starts[c + 1]] for c in cloud.neighbors[i, :9]])
        rel = cloud.raw_points[rows] - cloud.points[i]
        d = rel @ normal
        side = rel - d[:, None] * normal
        dm = np.sort(d[(np.linalg.norm(side, axis=1) < reach) & (d > -reach)])
        if len(dm) < 4:
            continue
        gaps = np.diff(dm)
        lo = max(1, len(dm) // 5)
        inner = gaps[lo - 1 : len(dm) - lo]
        if len(inner) == 0:
            continue
        cut = lo - 1 + int(np.argmax(inner))
        if gaps[cut] >= max(LAYER_GAP, LAYER_GAP_RATIO * float(np.median(gaps))) and dm[cut + 1] > 0:
            out[m] = dm[cut + 1 :].mean()
    return out


def test_outer_face_of_every_contact_at_once_is_its_definition_contact_by_contact():
    """The batched layer search gives each contact the offset its one-contact definition gives
    (to round-off of the offsets along the normal), on a thin-walled cup (two layers almost
    everywhere on the wall) and a box (one layer), and finds the cup's outer layers."""
    from quickgrasp.cloud import outer_face
    from quickgrasp.mesh import cup_mesh, sample_surface

    for pts in (
        sample_surface(cup_mesh(), 30000, np.random.default_rng(0))[0],
        shapes.box((0.06, 0.05, 0.08), n=20000, rng=np.random.default_rng(1)).points,
    ):
        cloud = qg.prepare_cloud(pts)
        index = np.arange(0, len(cloud), 3)
        outward = cloud.normals[index]
        got = outer_face(cloud, index, outward)
        want = _outer_face_by_contact(cloud, index, outward)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert np.mean(got > 0) < 0.05 and np.mean(want > 0) < 0.05  # the box: one layer
    cup = qg.prepare_cloud(sample_surface(cup_mesh(), 30000, np.random.default_rng(0))[0])
    assert np.mean(outer_face(cup, np.arange(len(cup)), cup.normals) > 0.0002) > 0.2


def test_approach_from_ranks_the_approaches_along_it_first():
    """A tall box cannot be grasped from above: of the side approaches to its best contacts, the
    one along ``approach_from`` comes first, and reversing the hint reverses the approach (same
    contacts, same closing axis)."""
    pts = shapes.box((0.06, 0.05, 0.25), n=8000, rng=np.random.default_rng(0)).points
    free = qg.plan(pts)
    assert free.ok
    closing = free.grasps.poses[0][:3, 0]
    side = np.cross([0.0, 0.0, 1.0], closing)
    side /= np.linalg.norm(side)  # horizontal, across the closing axis: both ways reach the faces
    plus = qg.plan(pts, config=qg.PlannerConfig(approach_from=tuple(side)))
    minus = qg.plan(pts, config=qg.PlannerConfig(approach_from=tuple(-2.0 * side)))  # any length
    assert plus.ok and minus.ok
    assert plus.grasps.poses[0][:3, 2] @ side > 0.99 and minus.grasps.poses[0][:3, 2] @ side < -0.99
    np.testing.assert_allclose(np.abs(plus.grasps.poses[0][:3, 0]), np.abs(minus.grasps.poses[0][:3, 0]), atol=1e-9)
    np.testing.assert_allclose(np.abs(plus.grasps.poses[0][:3, 0]), np.abs(closing), atol=1e-9)
    with pytest.raises(qg.ConfigError, match="approach_from"):
        qg.PlannerConfig(approach_from=(0.0, 0.0, 0.0))


def test_the_2f85_approaches_preshaped_and_the_pinch_fully_open():
    """The 2F-85's finger boxes sit at half the grasp width plus 6 mm, as the testbed drives it; the
    pinch's (not executed anywhere) at half its full opening."""
    from dataclasses import replace

    from quickgrasp.gripper import PRESHAPE_CLEARANCE, ROBOTIQ_3F_PINCH
    from quickgrasp.pose import gripper_boxes

    boxes = gripper_boxes(ROBOTIQ_2F85, 0.04)
    assert boxes[0, 1, 0] == pytest.approx(-(0.04 + PRESHAPE_CLEARANCE) / 2)  # finger 1's inner face
    assert boxes[1, 0, 0] == pytest.approx((0.04 + PRESHAPE_CLEARANCE) / 2)
    assert gripper_boxes(ROBOTIQ_3F_PINCH, 0.04)[1, 0, 0] == pytest.approx(ROBOTIQ_3F_PINCH.max_opening / 2)
    open_2f85 = replace(ROBOTIQ_2F85, preshape_clearance=None)
    assert gripper_boxes(open_2f85, 0.04)[1, 0, 0] == pytest.approx(ROBOTIQ_2F85.max_opening / 2)


def test_a_preshaped_gripper_fits_a_gap_a_fully_open_one_does_not():
    """A 40 mm wide block (too long and too tall to grasp another way) with a second block 25 mm
    beside it: the pre-closed fingers (26-38 mm from the centre) fit the gap; fully open (42.5 mm
    and out) they land on the neighbour, and the plan says the cloud blocks every approach."""
    from dataclasses import replace

    block = shapes.box((0.04, 0.11, 0.10), n=12000, rng=np.random.default_rng(7)).points
    neighbour = shapes.box((0.05, 0.11, 0.10), n=12000, rng=np.random.default_rng(8)).points + [0.07, 0.0, 0.0]
    cloud = np.concatenate([block, neighbour])
    config = qg.PlannerConfig(support_plane="none")
    preshaped = qg.plan(cloud, config=config, com=np.zeros(3))
    assert preshaped.ok, preshaped.reason
    line = preshaped.grasps.contacts[0, 1] - preshaped.grasps.contacts[0, 0]
    assert abs(line[0]) / np.linalg.norm(line) > 0.95  # across the 40 mm block
    assert np.all(np.abs(preshaped.grasps.contacts[0, :, 0]) < 0.021)  # on the block, not the neighbour
    open_2f85 = replace(ROBOTIQ_2F85, preshape_clearance=None)
    fully_open = qg.plan(cloud, config=config, com=np.zeros(3), gripper=open_2f85)
    assert not fully_open.ok and fully_open.cause == qg.Cause.COLLISION


def test_the_fingers_approach_wider_where_the_contacts_are_doubted():
    """The same block and gap (the confidence's own ranking penalty off, so that only the pre-shape
    differs): observed (confidence 1), the fingers approach 12 mm wider than the 40 mm grasp and fit the
    gap (inner faces 26 mm from the centre, outer 38 mm, the neighbour at 45 mm). Guessed (confidence 0.5
    on the block, a completion's points), they would approach 12 + 0.024 * 2 * (1 - 0.5) = 36 mm wider,
    outer faces at 50 mm, on the neighbour: the block's grasps collide, and the plan takes the observed
    neighbour from its free side. With ``preshape_per_doubt = 0`` the guessed block is grasped as the
    observed one. The plan states the opening it checked."""
    from dataclasses import replace

    from quickgrasp.gripper import PRESHAPE_CLEARANCE, PRESHAPE_PER_DOUBT

    block = shapes.box((0.04, 0.11, 0.10), n=12000, rng=np.random.default_rng(7)).points
    neighbour = shapes.box((0.05, 0.11, 0.10), n=12000, rng=np.random.default_rng(8)).points + [0.07, 0.0, 0.0]
    cloud = np.concatenate([block, neighbour])
    config = qg.PlannerConfig(support_plane="none", confidence_weight=0.0)
    observed = qg.plan(cloud, config=config, com=np.zeros(3), confidence=np.ones(len(cloud)))
    assert observed.ok, observed.reason
    g = observed.grasps
    assert np.all(np.abs(g.contacts[0, :, 0]) < 0.021) and np.all(g.confidence == 1.0)  # on the block
    np.testing.assert_array_equal(g.openings, g.widths + PRESHAPE_CLEARANCE)  # bit for bit
    assert observed.best.opening == g.openings[0] and observed.to_dict()["grasps"][0]["opening"] == g.openings[0]

    guessed_conf = np.concatenate([np.full(len(block), 0.5), np.ones(len(neighbour))])
    guessed = qg.plan(cloud, config=config, com=np.zeros(3), confidence=guessed_conf)
    assert guessed.ok, guessed.reason
    assert np.all(guessed.grasps.contacts[:, :, 0] > 0.04)  # every grasp on the neighbour
    assert guessed.rejections["collision"] > observed.rejections["collision"]
    np.testing.assert_array_equal(guessed.grasps.openings, guessed.grasps.widths + PRESHAPE_CLEARANCE)

    trusting = replace(ROBOTIQ_2F85, preshape_per_doubt=0.0)
    trusted = qg.plan(cloud, config=config, com=np.zeros(3), confidence=guessed_conf, gripper=trusting)
    assert trusted.ok and np.all(np.abs(trusted.grasps.contacts[0, :, 0]) < 0.021), trusted.reason
    np.testing.assert_allclose(trusted.grasps.confidence[0], 0.5, atol=1e-12)
    # The opening the default 2F-85 would have approached that grasp with: 24 mm more, within the stroke.
    w = float(trusted.grasps.widths[0])
    assert ROBOTIQ_2F85.approach_opening(w, 1.0) == pytest.approx(w + PRESHAPE_CLEARANCE + PRESHAPE_PER_DOUBT)


def test_approach_opening_adds_the_clearances_and_caps_at_the_stroke():
    from dataclasses import replace

    from quickgrasp.gripper import ROBOTIQ_3F_PINCH

    spec = ROBOTIQ_2F85
    assert spec.approach_opening(0.05) == 0.05 + 0.012  # observed: the pre-shape clearance alone
    assert spec.approach_opening(0.05, 0.5) == pytest.approx(0.05 + 0.012 + 0.012)  # one contact at 0.5
    assert spec.approach_opening(0.03, 1.0) == pytest.approx(0.03 + 0.012 + 0.024)  # both guessed (0.5)
    assert spec.approach_opening(0.05, 1.0) == spec.max_opening  # both guessed, 86 mm: capped at 85 mm
    assert replace(spec, preshape_clearance=0.0).approach_opening(0.05) == 0.05 + spec.clearance  # the boxes' floor
    assert ROBOTIQ_3F_PINCH.approach_opening(0.05, 1.0) == ROBOTIQ_3F_PINCH.max_opening  # approaches fully open
    assert replace(spec, preshape_clearance=None).approach_opening(0.02) == spec.max_opening
    with pytest.raises(qg.ConfigError, match="preshape_per_doubt"):
        replace(spec, preshape_per_doubt=-0.001)


@pytest.mark.parametrize("native", [True, False], ids=["compiled", "numpy"])
@pytest.mark.parametrize("height", [0.1, 0.6], ids=["within-reach", "beyond-reach"])
@pytest.mark.parametrize("gripper", ["2f85", "3f-pinch"])
def test_find_pose_takes_the_first_approach_free_of_every_box(gripper, height, native, monkeypatch):
    """Against the definition, point by point over the whole cloud: without a support plane, the pose
    find_pose returns is the first approach (in the preferred order) with no cloud point strictly
    inside any of its boxes (shrunk by half a voxel, but the fingers' sides across the closing axis
    grown by PAD_SIDE_CLEARANCE); when every approach has one, the first that is free once backed
    off just far enough for the palm to clear the cloud (at most PALM_BACKOFF x the pad height), and
    there is no pose only when none is; with
    the plane, the pose it returns (backed off or not) is free of the cloud too. On a scene within
    the gripper's reach and on one beyond it (then only the points near the grasp are looked at),
    with the compiled collision test and with its NumPy twin."""
    from quickgrasp import pose as pose_module
    from quickgrasp.cloud import prepare_cloud
    from quickgrasp.gripper import get_gripper
    from quickgrasp.pose import PAD_SIDE_CLEARANCE, PALM_BACKOFF, approach_frames, find_pose, gripper_boxes

    if not native:
        monkeypatch.setattr(pose_module, "NATIVE", None)

    spec = get_gripper(gripper)
    config = qg.PlannerConfig()
    rng = np.random.default_rng(21)
    # A box beside a ball: the fingers and the palm meet the neighbour from some sides only.
    pts = np.concatenate(
        [
            shapes.box((0.05, 0.04, height), n=int(40000 * height), rng=rng).points,
            shapes.sphere(0.03, n=2000, rng=rng).points + [0.0, 0.075, 0.0],
        ]
    )
    cloud = prepare_cloud(pts)
    reach = float(np.max(np.linalg.norm(gripper_boxes(spec, spec.max_opening).reshape(-1, 3), axis=1)))
    assert (cloud.radius < reach) == (height < 0.5)  # the whole cloud within reach of some grasps, or of none
    plane = float(np.min(cloud.points @ np.asarray(config.up)))
    outcomes = []
    # Random pairs (mostly blocked), and squeezes across the box's faces (some free).
    pairs = []
    for _ in range(40):
        c1 = cloud.points[rng.integers(len(cloud))]
        pairs.append((c1, c1 + rng.normal(size=3) * 0.03))
    for z in (0.0, 0.5 * height - 0.015):
        pairs += [(np.array([-0.025, 0.0, z]), np.array([0.025, 0.0, z]))]
        pairs += [(np.array([0.0, -0.02, z]), np.array([0.0, 0.02, z]))]
    for c1, c2 in pairs:
        width = float(np.linalg.norm(c2 - c1))
        origin = 0.5 * (c1 + c2)
        frames = approach_frames((c2 - c1) / width, up=config.up, steps=config.approach_steps)
        boxes = gripper_boxes(spec, width, sweep_gap=max(0.004, 1.5 * cloud.voxel))

        lo, hi = boxes[:, 0] + 0.5 * cloud.voxel, boxes[:, 1] - 0.5 * cloud.voxel
        # The fingers' and sweeps' sides across the closing axis grow instead.
        side = [b for b in range(len(boxes)) if b != 2]
        lo[side, 1] = boxes[side, 0, 1] - PAD_SIDE_CLEARANCE
        hi[side, 1] = boxes[side, 1, 1] + PAD_SIDE_CLEARANCE
        lo[:2, 2] = hi[2, 2]  # the fingers reach back to the palm: no gap between the shrunk boxes
        # Fingers that open beyond the widest grasp (max_opening - clearance, centred): under each pad,
        # from that limit (plus half a voxel) to where the finger's shrunk box begins, nothing either.
        half, inner, s = 0.5 * (spec.max_opening - spec.clearance), -boxes[0, 1, 0], 0.5 * cloud.voxel
        if inner > half:
            tip = 0.5 * spec.pad_height - s
            lo = np.vstack([lo, [-inner - s, lo[0, 1], -tip], [half + s, lo[1, 1], -tip]])
            hi = np.vstack([hi, [-half - s, hi[0, 1], tip], [inner + s, hi[1, 1], tip]])

        def free(pose, lo=lo, hi=hi):
            local = (cloud.points - pose[:3, 3]) @ pose[:3, :3]  # TCP frame
            return not np.any(np.all((local[:, None] > lo) & (local[:, None] < hi), axis=2))

        def at(rot, shift=0.0, origin=origin):
            pose = np.eye(4)
            pose[:3, :3], pose[:3, 3] = rot, origin - shift * rot[:, 2]
            return pose

        def palm_clear(rot, lo=lo[2], hi=hi[2], origin=origin):
            """The back-off that takes every point out of the palm's box through its face, or None."""
            local = (cloud.points - origin) @ rot
            inside = np.all((local > lo) & (local < hi), axis=1)
            return float(np.max(hi[2] - local[inside, 2])) + 1e-9 if inside.any() else None

        limit = PALM_BACKOFF * spec.pad_height
        first = next((at(frames[s]) for s in range(len(frames)) if free(at(frames[s]))), None)
        if first is None:  # every approach blocked: backed off for the palm, by at most the limit
            needs = [palm_clear(frames[s]) for s in range(len(frames))]
            first = next(
                (
                    at(frames[s], need)
                    for s, need in enumerate(needs)
                    if need is not None and need <= limit and free(at(frames[s], need))
                ),
                None,
            )
        pose, why = find_pose(cloud, np.stack([c1, c2]), spec, config, frames=frames)
        outcomes.append(first is not None)
        if first is None:
            assert pose is None and why == "collision"
        else:
            np.testing.assert_allclose(pose, first, rtol=0, atol=1e-12)
        pose, why = find_pose(cloud, np.stack([c1, c2]), spec, config, plane_height=plane, frames=frames)
        assert (pose is None and why in ("collision", "support_plane")) or (why == "" and free(pose))
    assert any(outcomes) and not all(outcomes)


@pytest.mark.parametrize("native", [True, False], ids=["compiled", "numpy"])
def test_a_can_wider_than_twice_the_finger_depth_is_closed_lower_on_the_pads(native, monkeypatch):
    """The 2F-85 closing across the middle of a 75 mm can from the side: its palm, 32 mm behind the
    pad centres, would sit inside the can (37.5 mm radius), so the TCP backs off by the 5.5 mm
    minus the half-voxel the boxes shrink, and the pads close that far toward their tips. With no
    back-off allowed every approach collides. With the compiled collision test and its NumPy twin."""
    from quickgrasp import pose as pose_module
    from quickgrasp.cloud import prepare_cloud
    from quickgrasp.gripper import get_gripper

    if not native:
        monkeypatch.setattr(pose_module, "NATIVE", None)

    spec = get_gripper("2f85")
    config = qg.PlannerConfig(support_plane="none")
    cloud = prepare_cloud(shapes.cylinder(0.0375, 0.25, n=30000, rng=np.random.default_rng(3)).points)
    i = int(np.argmin(np.linalg.norm(cloud.points - [0.0375, 0.0, 0.0], axis=1)))
    j = int(np.argmin(np.linalg.norm(cloud.points - [-0.0375, 0.0, 0.0], axis=1)))
    contacts = cloud.points[[i, j]]
    pose, why = pose_module.find_pose(cloud, contacts, spec, config)
    assert why == "" and pose is not None
    back = float((contacts.mean(axis=0) - pose[:3, 3]) @ pose[:3, 2])  # TCP behind the contacts' midpoint
    radius_along = float(np.max(np.abs((cloud.points - contacts.mean(axis=0)) @ pose[:3, 2])))
    assert back == pytest.approx(radius_along - spec.finger_length - 0.5 * cloud.voxel, abs=0.5 * cloud.voxel)
    assert 0.0 < back <= pose_module.PALM_BACKOFF * spec.pad_height
    monkeypatch.setattr(pose_module, "PALM_BACKOFF", 0.0)
    assert pose_module.find_pose(cloud, contacts, spec, config) == (None, "collision")


@pytest.mark.parametrize("native", [True, False], ids=["compiled", "numpy"])
def test_a_finger_goes_down_beside_a_rim_only_with_clearance_to_spare(native, monkeypatch):
    """A 30 mm block squeezed across x, with two rims (sheets across y, as in a handle ring) on either
    side of where finger 1 goes down: with the rims 1.5 mm beyond the pad's sides (half a voxel: the
    faces that meet the surface may come that close) no approach is free, from above the pad would
    rub them and from the side they lie in its path; with them 4.5 mm away the gripper comes from
    above. With the compiled collision test and its twin."""
    from quickgrasp import pose as pose_module
    from quickgrasp.cloud import prepare_cloud
    from quickgrasp.gripper import get_gripper

    if not native:
        monkeypatch.setattr(pose_module, "NATIVE", None)
    assert 0.0015 < pose_module.PAD_SIDE_CLEARANCE < 0.0045  # the two rims' spares straddle it
    spec = get_gripper("2f85")
    config = qg.PlannerConfig(support_plane="none")
    rng = np.random.default_rng(5)
    block = shapes.box((0.03, 0.03, 0.03), n=6000, rng=rng).points
    sheet = rng.uniform([-0.045, 0.0, -0.015], [-0.02, 0.0, 0.015], size=(1500, 3))
    outcomes = []
    for spare in (0.0015, 0.0045):  # beyond the pad's side [m]
        y = 0.5 * spec.pad_width + spare
        cloud = prepare_cloud(np.concatenate([block, sheet + [0.0, y, 0.0], sheet - [0.0, y, 0.0]]))
        assert cloud.voxel == pytest.approx(0.003)  # the 3 mm floor: half a voxel is the lesser spare
        contacts = np.array([[-0.015, 0.0, 0.0], [0.015, 0.0, 0.0]])
        pose, why = pose_module.find_pose(cloud, contacts, spec, config)
        outcomes.append((pose is not None, why))
        if pose is not None:
            np.testing.assert_allclose(abs(pose[:3, 1] @ [0.0, 1.0, 0.0]), 1.0, atol=1e-9)  # pads' sides face the rims
    assert outcomes == [(False, "collision"), (True, "")]


@pytest.mark.parametrize("native", [True, False], ids=["compiled", "numpy"])
def test_what_lies_under_the_pads_must_fit_the_widest_grasp(native, monkeypatch):
    """A block 79 mm across x, the widest the 2F-85 takes being 80 (85 mm opening less 5 mm of clearance),
    with a ridge on its +x face 8 mm off the contact, protruding 4 mm (a handle ring's rim beside the
    contact): every approach puts part of the ridge under the pad, where the object is then 83 mm wide,
    beyond the 80 mm the gripper takes, so there is no pose; without the ridge the gripper comes from
    above. A 70 mm block with a flange 42 mm from the TCP under the pad (past the 40 mm limit plus half a
    voxel, short of the finger's box: the fingers pre-close to 82 mm) has none either; a 60 mm block
    with the 4 mm ridge keeps its pose: its fingers pre-close to 72 mm, inside the limit. With the compiled
    collision test and its twin."""
    from quickgrasp import pose as pose_module
    from quickgrasp.cloud import prepare_cloud
    from quickgrasp.gripper import get_gripper

    if not native:
        monkeypatch.setattr(pose_module, "NATIVE", None)
    spec = get_gripper("2f85")
    assert spec.max_opening - spec.clearance == pytest.approx(0.080)
    config = qg.PlannerConfig(support_plane="none")
    rng = np.random.default_rng(8)
    outcomes = []
    for width, ridge in ((0.079, "rib"), (0.079, None), (0.070, "flange"), (0.060, "rib")):
        block = shapes.box((width, 0.03, 0.03), n=8000, rng=rng).points
        if ridge == "rib":  # across the face, out to 4 mm beyond it
            lo, hi = [0.5 * width, 0.008, -0.015], [0.5 * width + 0.004, 0.008, 0.015]
        else:  # parallel to the face, 42 mm from the TCP, 6-10 mm off the contact
            lo, hi = [0.042, 0.006, -0.015], [0.042, 0.010, 0.015]
        sheet = rng.uniform(lo, hi, size=(600, 3))
        cloud = prepare_cloud(np.concatenate([block, sheet]) if ridge else block)
        contacts = np.array([[-0.5 * width, 0.0, 0.0], [0.5 * width, 0.0, 0.0]])
        pose, why = pose_module.find_pose(cloud, contacts, spec, config)
        outcomes.append((pose is not None, why))
    assert outcomes == [(False, "collision"), (True, ""), (False, "collision"), (True, "")]


@pytest.mark.parametrize("gripper", ["2f85", "3f-pinch"])
def test_plane_shifts_lift_the_lowest_corner_to_the_margin(gripper):
    """The back-off plane_shifts gives each approach puts the lowest corner of the fingers and the
    palm (gripper_boxes, wider by each pair's doubt) exactly ``support_margin`` above the plane, 0
    where they clear it and inf where backing off does not climb; a batch gives the bits of one pair
    at a time."""
    from quickgrasp.gripper import get_gripper
    from quickgrasp.pose import approach_frames, gripper_boxes, plane_shifts

    spec = get_gripper(gripper)
    config = qg.PlannerConfig()
    up = np.asarray(config.up)
    rng = np.random.default_rng(5)
    c1 = rng.normal(size=(30, 3)) * 0.05
    contacts = np.stack([c1, c1 + rng.normal(size=(30, 3)) * 0.03], axis=1)
    line = contacts[:, 1] - contacts[:, 0]
    frames = approach_frames(line / np.linalg.norm(line, axis=1, keepdims=True), up=up, steps=16)
    plane = -0.02
    doubts = np.where(np.arange(30) % 3 == 0, 0.0, rng.uniform(0.0, 1.0, 30))  # a third observed
    shifts = plane_shifts(spec, contacts, frames, config, plane, doubts)
    kinds = set()
    for c in range(len(contacts)):
        one = plane_shifts(spec, contacts[c : c + 1], frames[c : c + 1], config, plane, float(doubts[c]))[0]
        np.testing.assert_array_equal(shifts[c], one)
        boxes = gripper_boxes(spec, float(np.linalg.norm(line[c])), doubt=float(doubts[c]))[:3]
        corners = np.array([[b[i, 0], b[j, 1], b[k, 2]] for b in boxes for i in (0, 1) for j in (0, 1) for k in (0, 1)])
        for s, shift in enumerate(shifts[c]):
            origin = contacts[c].mean(axis=0)
            low = float(np.min((corners @ frames[c, s].T + origin) @ up))
            climb = -float(frames[c, s, :, 2] @ up)
            if shift == 0:
                kinds.add("clear")
                assert low >= plane + config.support_margin - 1e-12
            elif np.isinf(shift):
                kinds.add("stuck")
                assert low < plane + config.support_margin and climb <= 1e-6
            else:
                kinds.add("backed off")
                assert low + shift * climb == pytest.approx(plane + config.support_margin, abs=1e-12)
    assert kinds == {"clear", "stuck", "backed off"}


def _bar_with_a_knob(seed: int) -> np.ndarray:
    """A round handle (28 mm across, x from -250 to 50 mm) lying on z = 0 with a flat-faced
    40 x 60 x 30 mm knob at its end (x < -250 mm)."""
    rng = np.random.default_rng(seed)
    h = shapes.cylinder(radius=0.014, height=0.30, n=5000, rng=rng).points
    h = np.c_[h[:, 2] - 0.10, h[:, 1], h[:, 0] + 0.014]
    knob = shapes.box((0.04, 0.06, 0.03), n=3000, rng=rng).points + [-0.27, 0.0, 0.015]
    return np.concatenate([h[h[:, 0] > -0.25], knob])


def test_on_a_table_the_2f85_grasps_a_handle_where_the_lift_holds():
    """The COM over the round handle, 270 mm from the knob: with the lift term the squeeze is
    within 25 mm of the COM's vertical and needs at most 2.5 x the force a squeeze through it
    needs (measured: 1.0 on all 4 samples; 1.0 - 2.1 at a weight of 0.1); without it, grasps
    needing over 10 x come first (the knob's flat faces, 270 mm away: 13 and 27 x)."""
    com = np.array([0.0, 0.0, 0.014])
    loads = {}
    for weight in (qg.PlannerConfig().gravity_weight, 0.0):
        loads[weight] = []
        for seed in range(4):
            plan = qg.plan(_bar_with_a_knob(seed), com=com, config=qg.PlannerConfig(gravity_weight=weight))
            c = plan.grasps.contacts[0]
            loads[weight].append(float(grip_load(c, com, (0, 0, 1), 0.5, 0.005)))
            if weight > 0:
                assert np.linalg.norm(c.mean(axis=0)[:2] - com[:2]) < 0.025
    assert max(loads[qg.PlannerConfig().gravity_weight]) <= 2.5
    assert max(loads[0.0]) > 10.0


def test_the_opening_cost_rises_as_the_square_of_the_way_into_the_margin():
    """The 2F-85 takes grasps up to 80 mm (85 mm less 5 mm of clearance): nothing up to 77 mm
    (opening_margin 3 mm), a quarter of opening_weight half way into the margin, all of it at 80."""
    from quickgrasp.gripper import get_gripper
    from quickgrasp.planner import opening_cost

    spec, config = get_gripper("2f85"), qg.PlannerConfig()
    widths = np.array([0.040, 0.077, 0.0785, 0.080])
    np.testing.assert_allclose(opening_cost(widths, spec, config), [0.0, 0.0, 0.25, 1.0], atol=1e-12)
    np.testing.assert_allclose(
        opening_cost(widths, spec, config.replace(opening_weight=2.0)), [0, 0, 0.5, 2.0], atol=1e-12
    )
    assert not opening_cost(widths, spec, config.replace(opening_margin=0.0)).any()
