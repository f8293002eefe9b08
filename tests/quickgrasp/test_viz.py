"""Plan pictures: valid, non-blank PNGs that show the contacts; fixed patch colours."""

from __future__ import annotations

import numpy as np
import pytest

import quickgrasp as qg
from quickgrasp import shapes
from quickgrasp.errors import InputError
from quickgrasp.viz import PALETTE, UNPATCHED, plot_plan, segment_colors

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def box_plan():
    plan, details = qg.plan_with_details(shapes.box(n=4000).points, gripper="2f85")
    assert plan.ok
    return plan, details


@pytest.fixture(scope="module")
def sphere_plan():
    plan, details = qg.plan_with_details(shapes.sphere(0.1, n=4000).points, gripper="2f85")
    assert not plan.ok
    return plan, details


def _read_png(path):
    import matplotlib.image as mpimg

    assert path.read_bytes()[:8] == PNG_SIGNATURE
    return mpimg.imread(path)  # (H, W, 3|4) float in [0, 1]


def _has_colour(image, hex_colour, tol=0.03, min_pixels=20):
    rgb = np.array([int(hex_colour[i : i + 2], 16) for i in (1, 3, 5)]) / 255.0
    close = np.all(np.abs(image[..., :3] - rgb) < tol, axis=-1)
    return int(close.sum()) >= min_pixels


def test_segment_colors_are_the_fixed_palette_and_grey_for_no_patch():
    labels = np.array([-1, 0, 1, 2, len(PALETTE), len(PALETTE) + 1, -1])
    colors = segment_colors(labels)
    assert colors.dtype == np.uint8 and colors.shape == (7, 3)
    np.testing.assert_array_equal(colors[0], UNPATCHED)
    np.testing.assert_array_equal(colors[6], UNPATCHED)
    np.testing.assert_array_equal(colors[1:4], PALETTE[:3])
    np.testing.assert_array_equal(colors[4:6], PALETTE[:2])  # cycles
    # every palette colour is distinct and none is the grey of unpatched points
    assert len({tuple(c) for c in PALETTE}) == len(PALETTE)
    assert not any(np.array_equal(c, UNPATCHED) for c in PALETTE)


def test_segment_colors_reject_non_labels():
    with pytest.raises(InputError, match="integer"):
        segment_colors(np.array([0.5, 1.0]))
    with pytest.raises(InputError, match=">= -1"):
        segment_colors(np.array([0, -2]))


def test_plan_png_is_valid_sized_and_not_blank(tmp_path, box_plan):
    """A real plan on a box: 1600x600 PNG, high pixel variance, contact colours drawn."""
    plan, details = box_plan
    path = plot_plan(plan, details.cloud, details.patches, tmp_path / "deep" / "plan.png", gripper="2f85")
    image = _read_png(path)
    assert image.shape[:2] == (600, 1600)
    gray = image[..., :3].mean(axis=-1)
    assert gray.std() > 0.08  # a blank or single-colour canvas has ~0
    assert (gray < 0.5).mean() > 0.005  # dark ink: wireframe, axes, text
    assert _has_colour(image, "#d62728")  # finger 1 contact and arrow
    assert _has_colour(image, "#1f77b4")  # finger 2 contact and arrow
    # at least three patch colours are visible (the box has six faces)
    # (tol 0.04: the patch colours are drawn with a depth fade and partly under the gripper outline)
    seen = sum(_has_colour(image, "#{:02x}{:02x}{:02x}".format(*c), tol=0.04, min_pixels=50) for c in PALETTE)
    assert seen >= 3


def test_plan_png_bytes_are_deterministic(tmp_path, box_plan):
    plan, details = box_plan
    a = plot_plan(plan, details.cloud, details.patches, tmp_path / "a.png", gripper="2f85")
    b = plot_plan(plan, details.cloud, details.patches, tmp_path / "b.png", gripper="2f85")
    assert a.read_bytes() == b.read_bytes()


def test_no_grasp_png_shows_the_cloud_and_the_reason(tmp_path, sphere_plan):
    plan, details = sphere_plan
    image = _read_png(plot_plan(plan, details.cloud, details.patches, tmp_path / "no.png", gripper="2f85"))
    assert image[..., :3].mean(axis=-1).std() > 0.08
    assert _has_colour(image, "#b00000", tol=0.08, min_pixels=30)  # the red NO GRASP line
    assert not _has_colour(image, "#d62728", tol=0.01)  # no contacts drawn


def test_pinch_plan_draws_three_contacts(tmp_path):
    plan, details = qg.plan_with_details(shapes.cylinder(0.051, 0.12, n=4000).points, gripper="3f-pinch")
    assert plan.ok and plan.grasps.contacts.shape[1] == 3
    image = _read_png(plot_plan(plan, details.cloud, details.patches, tmp_path / "p.png", gripper="3f-pinch"))
    for colour in ("#d62728", "#1f77b4", "#2ca02c"):
        assert _has_colour(image, colour)


def test_plot_plan_accepts_an_array_and_no_patches(tmp_path, box_plan):
    plan, details = box_plan
    path = plot_plan(plan, details.cloud.points, None, tmp_path / "grey.png", gripper="2f85")
    assert _read_png(path)[..., :3].std() > 0.05


def test_plot_plan_rejects_labels_of_another_cloud(tmp_path, box_plan):
    plan, details = box_plan
    with pytest.raises(InputError, match="do not match"):
        plot_plan(plan, details.cloud.points[:-1], details.patches, tmp_path / "x.png", gripper="2f85")


def test_low_confidence_points_change_the_picture_full_confidence_does_not(tmp_path, box_plan):
    """Dots shrink with confidence: all-ones draws exactly like no confidence at all."""
    from types import SimpleNamespace

    plan, details = box_plan
    pts = details.cloud.points
    plain = plot_plan(plan, pts, details.patches, tmp_path / "plain.png").read_bytes()
    ones = SimpleNamespace(points=pts, confidence=np.ones(len(pts)))
    half = SimpleNamespace(points=pts, confidence=np.where(pts[:, 0] > 0, 0.1, 1.0))
    assert plot_plan(plan, ones, details.patches, tmp_path / "ones.png").read_bytes() == plain
    assert plot_plan(plan, half, details.patches, tmp_path / "half.png").read_bytes() != plain


def test_patches_png_shows_the_patch_colours(tmp_path, box_plan):
    """The Fig. 2 picture: the box faces facing the three views appear in their palette colours."""
    from quickgrasp.viz import plot_patches

    _, details = box_plan
    image = _read_png(plot_patches(details.cloud, details.patches, tmp_path / "patches.png"))
    assert image.shape[:2] == (600, 1600)
    labels = details.patches.labels
    big = [int(i) for i in np.unique(labels[labels >= 0]) if (labels == i).sum() >= 100]
    assert len(big) >= 4
    # -x, -y and +z face the cameras (perspective from -x -y +z, top view, view from -x);
    # the other faces are behind or edge-on.
    shown = [
        _has_colour(image, "#{:02x}{:02x}{:02x}".format(*PALETTE[i % len(PALETTE)]), tol=0.06, min_pixels=200)
        for i in big
    ]
    assert sum(shown) >= 3
    with pytest.raises(InputError, match="needs patches"):
        plot_patches(details.cloud, None, tmp_path / "x.png")
