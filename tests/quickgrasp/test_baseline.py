"""The GPD-style sampler: seeded, geometric invariants on analytic shapes, both grippers."""

from __future__ import annotations

import numpy as np
import pytest

from quickgrasp import shapes
from quickgrasp.baselines import GPDSamplerConfig, finger_layout, sample_grasps
from quickgrasp.errors import ConfigError
from quickgrasp.gripper import ROBOTIQ_2F85, ROBOTIQ_3F_PINCH

BOX = (0.05, 0.07, 0.10)


@pytest.fixture(scope="module")
def box_cloud() -> shapes.ShapeCloud:
    return shapes.box(BOX, n=8000, rng=np.random.default_rng(1))


@pytest.fixture(scope="module")
def box_plan(box_cloud):
    return sample_grasps(box_cloud.points, rng=np.random.default_rng(0), gripper="2f85")


def test_same_seed_gives_identical_grasps(box_cloud, box_plan) -> None:
    """Bit-identical output for the same seed."""
    again = sample_grasps(box_cloud.points, rng=np.random.default_rng(0), gripper="2f85")
    np.testing.assert_array_equal(box_plan.grasps.contacts, again.grasps.contacts)
    np.testing.assert_array_equal(box_plan.grasps.poses, again.grasps.poses)
    np.testing.assert_array_equal(box_plan.grasps.scores, again.grasps.scores)


def test_different_seeds_give_different_top_grasps(box_cloud) -> None:
    """The sampler is random: its top grasp moves with the seed (GPD samples its hand seeds at random)."""
    tops = [
        sample_grasps(box_cloud.points, rng=np.random.default_rng(s), gripper="2f85").grasps.contacts[0]
        for s in range(4)
    ]
    assert len({t.round(6).tobytes() for t in tops}) > 1


def test_box_grasps_are_antipodal_on_the_surface(box_cloud, box_plan) -> None:
    """Every grasp: two cloud points on the box surface, unit inward normals that the sampler's
    own (estimated) normals call antipodal, width within the opening. Some grasps close across two
    opposite faces with exactly opposed normals and the box's width between them (others may pinch
    two vertical edges, whose averaged normals look antipodal: a known weakness of the score)."""
    g = box_plan.grasps
    assert len(g) == GPDSamplerConfig().max_grasps
    assert g.antipodal.all()
    assert np.all(np.diff(g.scores) <= 0)
    half = np.asarray(BOX) / 2
    face_grasps = 0
    for contacts, normals, width in zip(g.contacts, g.normals, g.widths):
        d = np.abs(np.abs(contacts) - half).min(axis=1)
        assert d.max() < 0.003  # on a face (voxel averaging moves points < 3 mm)
        np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-9)
        assert np.all(np.sum(normals * contacts, axis=1) < 0)  # inward: toward the centre
        assert 0 < width <= ROBOTIQ_2F85.max_opening
        if np.dot(normals[0], normals[1]) < -0.99:
            axis = int(np.argmax(np.abs(normals[0])))
            assert np.abs(contacts[:, axis]) == pytest.approx([half[axis]] * 2, abs=0.003)
            # The faces are the box's width apart (the contacts may be offset along the faces).
            assert abs(contacts[1, axis] - contacts[0, axis]) == pytest.approx(BOX[axis], abs=0.006)
            face_grasps += 1
    assert face_grasps >= 3
    assert g.scores[0] > 0.95


def test_poses_are_rigid_and_close_along_the_contact_line(box_plan) -> None:
    """Orthonormal right-handed TCP frames; x (finger 1 -> finger 2) along the contacts; TCP between them."""
    g = box_plan.grasps
    rot = g.poses[:, :3, :3]
    np.testing.assert_allclose(rot @ np.swapaxes(rot, 1, 2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-9)
    line = g.contacts[:, 1] - g.contacts[:, 0]
    along = np.sum(line * rot[:, :, 0], axis=1)
    np.testing.assert_allclose(along, g.widths, atol=1e-9)
    mid = 0.5 * (g.contacts[:, 0] + g.contacts[:, 1])
    off = mid - g.poses[:, :3, 3]
    # the TCP is at the contacts' midpoint along x; across (y, z) the contacts stay on the pads
    np.testing.assert_allclose(np.sum(off * rot[:, :, 0], axis=1), 0.0, atol=1e-9)
    assert np.all(np.abs(np.sum(off * rot[:, :, 2], axis=1)) <= 0.5 * ROBOTIQ_2F85.pad_height + 1e-9)


def test_grasps_stay_above_the_support_plane(box_cloud, box_plan) -> None:
    """No approach from below the box: the approach axis never points up."""
    approach = box_plan.grasps.poses[:, :3, 2]
    assert np.all(approach[:, 2] < 0.5)


def test_pinch_gripper_places_finger_a_against_b_and_c() -> None:
    """The 3-finger pinch: three contacts, B and C on the far side, 45 mm apart across the hand,
    spanning a 102 mm can the 2F-85 cannot."""
    can = shapes.cylinder(radius=0.051, height=0.14, n=8000, rng=np.random.default_rng(2))
    two = sample_grasps(can.points, rng=np.random.default_rng(0), gripper="2f85")
    assert not two.grasps.antipodal.any()
    three = sample_grasps(can.points, rng=np.random.default_rng(0), gripper="3f-pinch")
    g = three.grasps
    assert g.contacts.shape[1:] == (3, 3)
    assert g.antipodal[0]
    top, rot = g.contacts[0], g.poses[0, :3, :3]
    q = (top - g.poses[0, :3, 3]) @ rot
    assert q[0, 0] < 0 < min(q[1, 0], q[2, 0])
    assert q[1, 1] > 0 > q[2, 1]
    assert abs(q[1, 1] - q[2, 1]) <= ROBOTIQ_3F_PINCH.pinch_spacing + ROBOTIQ_3F_PINCH.pad_width
    assert 0.09 < g.widths[0] <= ROBOTIQ_3F_PINCH.max_opening
    sides, ys = finger_layout(ROBOTIQ_3F_PINCH)
    np.testing.assert_array_equal(sides, [-1, 1, 1])
    assert ys[1] - ys[2] == pytest.approx(ROBOTIQ_3F_PINCH.pinch_spacing)


def test_config_is_validated() -> None:
    """Nonsense parameters are ConfigErrors naming the field."""
    with pytest.raises(ConfigError, match="num_samples"):
        GPDSamplerConfig(num_samples=0)
    with pytest.raises(ConfigError, match="bin_size"):
        GPDSamplerConfig(bin_size=0.5)


def test_contacts_are_the_first_points_the_closing_pads_meet(box_cloud, box_plan) -> None:
    """On a convex box every cloud point inside a pad's footprint (TCP frame |y| <= pad_width/2,
    |z| <= pad_height/2) lies between the two contacts along the closing axis: the fingers touch
    the outermost points first."""
    from quickgrasp.cloud import prepare_cloud

    cloud = prepare_cloud(box_cloud.points).points  # the sampler's cleaned cloud
    g = box_plan.grasps
    for contacts, pose in zip(g.contacts, g.poses):
        q = (cloud - pose[:3, 3]) @ pose[:3, :3]
        c = (contacts - pose[:3, 3]) @ pose[:3, :3]
        strip = (np.abs(q[:, 1]) <= 0.5 * ROBOTIQ_2F85.pad_width) & (np.abs(q[:, 2]) <= 0.5 * ROBOTIQ_2F85.pad_height)
        assert strip.sum() > 10
        assert q[strip, 0].min() >= c[0, 0] - 1e-12
        assert q[strip, 0].max() <= c[1, 0] + 1e-12
