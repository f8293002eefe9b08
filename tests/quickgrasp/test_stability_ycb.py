"""Every Table I object, resampled: the same answer (grasp or no grasp) on six 30 000-point
surface samples (seeds 0-5), floating and on a table, and the top grasp's squeeze-line
midpoint within 10 mm up to the object's symmetry (a can's grasps around its axis are one
grasp); the same across densities (2 000 to 100 000 points, floating); and with 1 mm of
depth-camera-like noise along the normals, on a table.
The cases listed below with their reason are open work."""

from __future__ import annotations

import functools

import numpy as np
import pytest

import quickgrasp as qg
from quickgrasp.gripper import get_gripper
from quickgrasp.mesh import load_mesh, sample_surface, ycb_mesh_path
from quickgrasp.symmetry import Symmetry, find_symmetry
from quickgrasp.table1 import PAPER_TABLE1, RESAMPLE_NOISE_M, _object_seeds, gripper_contacts, midpoint_spread
from quickgrasp.ycb import ycb_metadata, ycb_objects

pytestmark = pytest.mark.ycb

SEEDS = range(6)
#: (object, gripper, support) -> why the spread exceeds 10 mm (measured, not yet fixed).
SPREAD_OPEN = {
    ("035_power_drill", "3f-pinch", "auto"): "drill: body and handle grasps within the score band (73 mm)",
    # (The pinch's drill floating, 66 mm apart while a pinch whose B and C could not both land on
    # contact 2's patch was searched only when no other was force closure, is within 10 mm, 7 mm,
    # since the tier is the three contacts' force closure alone, quickgrasp.planner._search.)
    # (The 2F-85's drill on a table, 32 mm apart while the lift term's level squeeze 20-25 mm beside the
    # COM came from the per-patch level seeds of some samples only, is within 10 mm, 6 mm, since level
    # lines run beside the COM too, quickgrasp.candidates.COM_LINE_SPAN.)
    ("003_cracker_box", "2f85", "none"): "60 mm sides: either end, folded by the mirrors still 18 mm",
    ("011_banana", "2f85", "none"): "curved: many near-equal double normals along the banana (17 mm)",
    # (The pinch's banana on a table, 47 mm apart before the pinch had the lift term, is within 10 mm,
    # 9.5 mm: the fragment pairs and the lines through the COM join its first search,
    # quickgrasp.planner.lifts.)
    ("011_banana", "3f-pinch", "none"): "curved: many near-equal double normals along the banana (12 mm)",
    # (The 2F-85's hammer on a table, 28 mm apart before the level lines through the COM
    # (quickgrasp.candidates.COM_LINES) and 11 mm after, is within 10 mm, 7 mm, since the returned
    # grasps are ranked again with the fine relief, quickgrasp.planner.fine_loss.)
    ("048_hammer", "2f85", "none"): "handle grasps within the score band (40 mm)",
    # (The 2F-85's hammer on a table, 7 mm apart before the level lines beside the COM (COM_LINE_SPAN)
    # and 11 mm after, one of them scoring best on one sample and moving the band's anchor, is within
    # 10 mm, 1.6 mm, since the lines through the COM lean too, quickgrasp.candidates.COM_LINE_TILTS.)
    # (The pinch's hammer on a table, 107 mm apart before the lift term and 91 mm after it, with the
    # level pinches across the handle at the COM in the second tier on some samples, is within 10 mm,
    # 5.2 mm, since the first tier's friction margin is 0.75 of mu and the pinch's lines beside the COM
    # lie robustness_sigma from it: quickgrasp.planner.PINCH_MARGIN.)
    ("048_hammer", "3f-pinch", "none"): "handle grasps within the score band (18 mm)",
    ("037_scissors", "3f-pinch", "none"): "thin blades and rings: patches change with the sample (29 mm)",
    # (The pinch's scissors on a table, 12 mm apart before the pinch had the lift term, are within
    # 10 mm, 9.9 mm.)
    # (The 2F-85's cracker box on a table, 13 mm apart when the pads' lower part reached deeper from
    # above, is within 10 mm since the lift term weighs 0.5.) With the pads' sides kept
    # quickgrasp.pose.PAD_SIDE_CLEARANCE from the rims the scissors were within 10 mm at a lift term of
    # 0.1; at 0.5 it weighs the level squeezes across the handle rings over those along the blades.
    # (Those across both rings, 79.8 mm wide on one sample and 18 mm from the others, are within 10 mm,
    # 8.7 mm, since a grasp near the widest the gripper takes costs more, PlannerConfig.opening_margin.)
    # (The pinch's medium clamp on a table, 12 mm apart along the arm tips while the better family of
    # pinches made the friction margin on some samples only, is within 10 mm, 9.2 mm, with
    # PINCH_MARGIN 0.75.)
}
#: (object, gripper, support) -> why grasp existence depends on the sample.
EXISTENCE_OPEN: dict[tuple[str, str, str], str] = {}
OBJECTS = [o for o in PAPER_TABLE1 if o in ycb_objects()]
CASES = [(o, g, s) for o in OBJECTS for g in ("2f85", "3f-pinch") for s in ("none", "auto")]


@functools.cache
def _symmetry(object_id: str) -> Symmetry:
    """The mesh's mirror planes and round axes, from a 20 000-point sample (seed 100)."""
    mesh = load_mesh(ycb_mesh_path(object_id))
    return find_symmetry(sample_surface(mesh, 20000, np.random.default_rng(100))[0])


@functools.cache
def _clouds(object_id: str) -> tuple[np.ndarray, ...]:
    mesh = load_mesh(ycb_mesh_path(object_id))
    return tuple(sample_surface(mesh, 30000, np.random.default_rng(s))[0] for s in SEEDS)


def _top(object_id: str, pts: np.ndarray, gripper: str, support: str = "auto") -> np.ndarray | None:
    """The top grasp's contacts where the gripper's pads meet the object (None: no grasp)."""
    com = ycb_metadata().get(object_id, {}).get("center_mass_m")
    plan = qg.plan(pts, com=com, gripper=gripper, config=qg.PlannerConfig(support_plane=support))
    if not plan.ok:
        return None
    g = plan.grasps
    return gripper_contacts(g.contacts[:1], g.normals[:1], g.poses[:1], get_gripper(gripper))[0][0]


def _tops(object_id: str, gripper: str, support: str) -> list[np.ndarray | None]:
    return [_top(object_id, pts, gripper, support) for pts in _clouds(object_id)]


def _mark(case, table, what):
    return (
        pytest.param(*case, marks=pytest.mark.xfail(reason=f"open ({what}): {table[case]}", strict=False))
        if case in table
        else case
    )


@pytest.mark.parametrize("object_id, gripper, support", [_mark(c, EXISTENCE_OPEN, "existence") for c in CASES])
def test_resampled_clouds_agree_on_grasp_existence(object_id, gripper, support):
    """A grasp on all six samples or on none."""
    found = [t is not None for t in _tops(object_id, gripper, support)]
    assert all(found) or not any(found), f"grasp on {sum(found)}/6 samples"


@pytest.mark.parametrize("object_id, gripper, support", [_mark(c, SPREAD_OPEN, "spread") for c in CASES])
def test_resampled_clouds_give_the_same_grasp(object_id, gripper, support):
    """With a grasp on every sample, the top grasps' squeeze-line midpoints within 10 mm."""
    tops = _tops(object_id, gripper, support)
    if not all(t is not None for t in tops):
        pytest.skip(f"a grasp on {sum(t is not None for t in tops)}/6 samples (the existence test's case)")
    assert midpoint_spread(tops, _symmetry(object_id)) <= 0.010


DENSITIES = (2000, 6000, 30000, 100000)
#: (object, gripper) -> why the top grasp moves more than 10 mm between densities (floating clouds).
DENSITY_SPREAD_OPEN = {
    ("035_power_drill", "2f85"): "drill: body and handle grasps within the score band (91 mm)",
    ("035_power_drill", "3f-pinch"): "drill: body and handle grasps within the score band (38 mm)",
    ("006_mustard_bottle", "2f85"): "shoulder and base grasps within the score band (36 mm)",
    ("003_cracker_box", "2f85"): "60 mm sides: either end, folded by the mirrors still 11 mm",
    ("011_banana", "2f85"): "curved: near-equal double normals along the banana (14 mm)",
    ("048_hammer", "2f85"): "handle grasps within the score band (29 mm)",
    ("048_hammer", "3f-pinch"): "handle grasps within the score band (46 mm)",
    (
        "011_banana",
        "3f-pinch",
    ): "curved: near-equal double normals along the banana (13 mm; 5 while a pinch whose "
    "B and C left contact 2's patch was searched only when no other was force closure)",
    ("037_scissors", "2f85"): "thin blades and rings: patches change with the sample (18 mm)",
    ("050_medium_clamp", "2f85"): "thin jaws: patches change with the sample (36 mm)",
    ("050_medium_clamp", "3f-pinch"): "thin jaws: patches change with the sample (51 mm)",
}
DENSITY_CASES = [(o, g) for o in OBJECTS for g in ("2f85", "3f-pinch")]


@functools.cache
def _density_tops(object_id: str, gripper: str) -> list[np.ndarray | None]:
    mesh = load_mesh(ycb_mesh_path(object_id))
    return [_top(object_id, sample_surface(mesh, n, np.random.default_rng(n))[0], gripper, "none") for n in DENSITIES]


@pytest.mark.parametrize("object_id, gripper", DENSITY_CASES)
def test_grasp_existence_does_not_depend_on_the_density(object_id, gripper):
    """2 000 to 100 000 surface points, floating: a grasp at every density or at none."""
    found = [t is not None for t in _density_tops(object_id, gripper)]
    assert all(found) or not any(found), f"grasp at {sum(found)}/{len(found)} densities"


@pytest.mark.parametrize("object_id, gripper", [_mark(c, DENSITY_SPREAD_OPEN, "density") for c in DENSITY_CASES])
def test_top_grasp_stays_put_across_densities(object_id, gripper):
    """With a grasp at every density, the top grasps' squeeze-line midpoints lie within 10 mm."""
    tops = _density_tops(object_id, gripper)
    if not all(t is not None for t in tops):
        pytest.skip("no grasp at any density (the existence test covers it)")
    assert midpoint_spread(tops, _symmetry(object_id)) <= 0.010


#: Noise of the noisy samples along the surface normal [m] (Table I's RESAMPLE_NOISE_M: the
#: testbed's D455 depth noise at about 0.7 m).
NOISE_M = 0.001
#: (object, gripper) -> why grasp existence depends on the noisy sample (measured, not yet fixed).
NOISY_EXISTENCE_OPEN: dict[tuple[str, str], str] = {}
#: (object, gripper) -> why the noisy samples' top grasps spread more than 10 mm.
#: The band of equal scores widens with the measured noise (quickgrasp.planner.rank_band), so the
#: ties that 1 mm of depth noise would break by noise are broken by the geometric key, as on clean
#: samples; what stays open are the clean samples' own open cases and a few near-ties of the key.
NOISY_SPREAD_OPEN: dict[tuple[str, str], str] = {
    # (The pinch's banana and clamp, 33 and 34 mm apart before the pinch had the lift term, are
    # within 10 mm, 2.2 and 9.3 mm.)
    ("035_power_drill", "3f-pinch"): "74 mm: body and handle grasps (as clean; 163 mm before the lift term)",
    ("003_cracker_box", "2f85"): "21 mm (as clean: 60 mm sides)",
    # (The pinch's hammer, 61 mm apart as on clean samples, is within 10 mm, 4.7 mm, with PINCH_MARGIN 0.75.)
    ("037_scissors", "2f85"): "28 mm: thin blades and rings",
}
NOISY_CASES = [(o, g) for o in OBJECTS for g in ("2f85", "3f-pinch")]


@functools.cache
def _noisy_tops(object_id: str, gripper: str) -> list[np.ndarray | None]:
    """Top grasps on the six samples of :func:`_clouds`, each moved along its face normals by
    N(0, NOISE_M^2) (seed 1000 + sample seed), on a table."""
    mesh = load_mesh(ycb_mesh_path(object_id))
    tops = []
    for s in SEEDS:
        pts, normals, _ = sample_surface(mesh, 30000, np.random.default_rng(s))
        pts = pts + normals * np.random.default_rng(1000 + s).normal(0.0, NOISE_M, (len(pts), 1))
        tops.append(_top(object_id, pts, gripper))
    return tops


@pytest.mark.parametrize("object_id, gripper", [_mark(c, NOISY_EXISTENCE_OPEN, "noisy existence") for c in NOISY_CASES])
def test_grasp_existence_survives_depth_camera_noise(object_id, gripper):
    """1 mm of noise along the normals (a D455 at 0.7 m), on a table: a grasp on all six samples or on none."""
    found = [t is not None for t in _noisy_tops(object_id, gripper)]
    assert all(found) or not any(found), f"grasp on {sum(found)}/6 noisy samples"


@pytest.mark.parametrize("object_id, gripper", [_mark(c, NOISY_SPREAD_OPEN, "noisy spread") for c in NOISY_CASES])
def test_top_grasp_survives_depth_camera_noise(object_id, gripper):
    """With a grasp on every noisy sample, the top grasps' squeeze-line midpoints within 10 mm."""
    tops = _noisy_tops(object_id, gripper)
    if not all(t is not None for t in tops):
        pytest.skip("a grasp on some noisy samples only (the existence test's case)")
    assert midpoint_spread(tops, _symmetry(object_id)) <= 0.010


def test_noisy_chips_can_gets_the_same_pinch_on_every_resample():
    """The chips can on a table under Table I's six noisy resamples (its seeds, 1 mm of noise
    along the normals; here, as in the survey, each cloud's centroid is its COM, where Table I
    gives all six the main cloud's): the pinch's top grasps within 10 mm up to the can's axis
    (6.9 mm). Where the first approach that lands fingers B and C on contact 2's patch gives a
    pinch short of the friction margin, another on-patch approach whose pinch makes it is taken:
    keeping the first, pinches near the COM fell to the second tier on 2-6 candidates a sample
    and the top grasps spread 11.2 mm."""
    object_id = "001_chips_can"
    mesh = load_mesh(ycb_mesh_path(object_id))
    seq = _object_seeds(0, object_id)[5]
    samples = [sample_surface(mesh, 30000, np.random.Generator(np.random.PCG64(q)))[:2] for q in seq.spawn(6)]
    tops = []
    for (pts, normals), q in zip(samples, seq.spawn(6)):  # the noise from streams spawned after the samples'
        noise = np.random.Generator(np.random.PCG64(q)).normal(0.0, RESAMPLE_NOISE_M, (len(pts), 1))
        tops.append(_top(object_id, pts + normals * noise, "3f-pinch"))
    assert all(t is not None for t in tops)
    assert midpoint_spread(tops, _symmetry(object_id)) <= 0.010
