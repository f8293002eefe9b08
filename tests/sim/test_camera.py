"""Virtual D455 on inline MJCF: analytic depth, intrinsics, noise statistics, invalid pixels, determinism."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
import pytest
from scipy import ndimage

from sim.errors import SimError
from sim.perception.camera import (
    CameraRenderer,
    Intrinsics,
    backproject,
    d455_intrinsics,
    look_at,
    optical_pose,
    project,
)
from sim.perception.depth_noise import D455_NOISE, DepthNoise, depth_sigma

SPHERE_C = np.array([0.10, 0.05, 0.05])
SPHERE_R = 0.05
BOX_C = np.array([-0.15, 0.0, 0.06])
BOX_HALF = np.array([0.03, 0.03, 0.06])

XML = f"""
<mujoco>
  <visual>
    <global offwidth="1280" offheight="720"/>
    <!-- fine tessellation so that the rendered sphere is within 0.1 mm of the analytic one -->
    <quality numslices="96" numstacks="96"/>
  </visual>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="4 4 0.01" rgba=".5 .5 .5 1"/>
    <geom name="ball" type="sphere" size="{SPHERE_R}" pos="{SPHERE_C[0]} {SPHERE_C[1]} {SPHERE_C[2]}" rgba="1 0 0 1"/>
    <geom name="block" type="box" size="{BOX_HALF[0]} {BOX_HALF[1]} {BOX_HALF[2]}"
          pos="{BOX_C[0]} {BOX_C[1]} {BOX_C[2]}" rgba="0 0 1 1"/>
    <site name="marker" pos="0 0 0.3" size="0.2" rgba="0 1 0 1"/>
  </worldbody>
</mujoco>
"""


@dataclass(frozen=True)
class Mount:
    """The fields of sim.world.scene.CameraMount that the renderer reads."""

    name: str
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    fovy: float = 58.0
    width: int = 848
    height: int = 480


def mount_at(eye, target, width=848, height=480) -> Mount:
    pos, quat = look_at(eye, target)
    return Mount("test", pos, quat, width=width, height=height)


@pytest.fixture(scope="module")
def world():
    model = mujoco.MjModel.from_xml_string(XML)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


@pytest.fixture(scope="module")
def cam848(world):
    with CameraRenderer(world[0], 848, 480) as cam:
        yield cam


def rays_world(frame):
    """(H, W, 3) ray directions (optical z = 1) in the world and (H, W) their length."""
    K = frame.intrinsics
    v, u = np.mgrid[0 : K.height, 0 : K.width]
    rc = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones(u.shape)], axis=-1)
    return rc @ frame.T_world_cam[:3, :3].T, np.linalg.norm(rc, axis=-1)


def test_d455_presets_keep_58_deg_vertical_fov_with_square_pixels():
    """848x480 and 1280x720 share fovy 58 deg; the horizontal FOV lands within the datasheet's 87 +- 3 deg."""
    for preset, (w, h) in {"848x480": (848, 480), "1280x720": (1280, 720)}.items():
        K = d455_intrinsics(preset)
        assert (K.width, K.height) == (w, h)
        assert K.fx == K.fy
        hfov, vfov = K.fov_deg
        assert vfov == pytest.approx(58.0, abs=1e-9)
        assert abs(hfov - 87.0) <= 3.0
    assert d455_intrinsics("848x480").fx == pytest.approx(240 / math.tan(math.radians(29)))
    with pytest.raises(SimError, match="allowed: 848x480, 1280x720"):
        d455_intrinsics("640x480")


def test_look_at_aims_the_optical_axis_at_the_target_with_level_image_rows():
    """The optical z axis points from eye to target, image x stays horizontal, image y points down."""
    eye, target = np.array([0.5, -0.4, 0.6]), np.array([0.0, 0.1, 0.05])
    T = optical_pose(*look_at(eye, target))
    np.testing.assert_allclose(T[:3, 2], (target - eye) / np.linalg.norm(target - eye), atol=1e-12)
    assert abs(T[2, 0]) < 1e-12
    assert T[2, 1] < 0
    np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
    with pytest.raises(SimError, match="parallel"):
        look_at((0, 0, 1), (0, 0, 0), up=(0, 0, 1))
    down = optical_pose(*look_at((0, 0, 1), (0, 0, 0)))  # default up falls back to +x looking straight down
    np.testing.assert_allclose(down[:3, 2], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(down[:3, 1], [-1, 0, 0], atol=1e-12)


def test_depth_is_distance_along_the_optical_axis_on_a_fronto_parallel_plane(world, cam848):
    """Looking straight down at the floor from 0.8 m, every floor pixel reads 0.8 m (not the ray length)."""
    model, data = world
    pos, quat = (1.5, 1.5, 0.8), (1.0, 0.0, 0.0, 0.0)  # MuJoCo camera looks along -z: straight down
    frame = cam848.render(data, Mount("down", pos, quat))
    floor = frame.seg == 0
    assert floor.mean() > 0.99
    np.testing.assert_allclose(frame.depth[floor], 0.8, atol=1e-4)


def test_depth_matches_the_analytic_distance_to_a_tilted_plane(world, cam848):
    """An oblique view of the floor: rendered depth equals the ray-plane intersection's z to 1 mm."""
    frame = cam848.render(world[1], mount_at((0.6, -0.5, 0.5), (0.0, 0.0, 0.0)))
    rw, _ = rays_world(frame)
    z_plane = -frame.T_world_cam[2, 3] / rw[..., 2]
    floor = frame.seg == 0
    assert floor.sum() > 100_000
    assert np.abs(frame.depth[floor] - z_plane[floor]).max() < 1e-3


def test_depth_matches_the_analytic_distance_to_a_sphere(world, cam848):
    """Every sphere pixel's depth equals the analytic ray-sphere hit (converted to z-depth) to 1 mm."""
    frame = cam848.render(world[1], mount_at((0.6, -0.3, 0.4), SPHERE_C))
    rw, rlen = rays_world(frame)
    rn = rw / np.linalg.norm(rw, axis=-1, keepdims=True)
    oc = frame.T_world_cam[:3, 3] - SPHERE_C
    b = rn @ oc
    disc = b * b - (oc @ oc - SPHERE_R**2)
    ball = frame.seg == 1
    assert ball.sum() > 2000
    assert (disc[ball] > 0).all()
    t_hit = -b - np.sqrt(np.maximum(disc, 0))
    z_sphere = t_hit / rlen
    # At grazing incidence the 96-slice polygon and the true sphere part by a lot of depth per
    # pixel; compare where the ray meets the surface within 75 deg of its normal (93 % of pixels).
    hit = frame.T_world_cam[:3, 3] + t_hit[..., None] * rn
    cos_incidence = -np.sum(rn * (hit - SPHERE_C) / SPHERE_R, axis=-1)
    face_on = ball & (cos_incidence > math.cos(math.radians(75)))
    assert face_on.sum() > 0.9 * ball.sum()
    assert np.abs(frame.depth[face_on] - z_sphere[face_on]).max() < 1e-3


def test_backprojected_sphere_pixels_lie_on_the_sphere(world, cam848):
    """Back-projection inverts the projection: sphere pixels land within 0.1 mm of the surface on average."""
    frame = cam848.render(world[1], mount_at((0.6, -0.3, 0.4), SPHERE_C))
    pts = backproject(frame, frame.seg == 1)
    dist = np.abs(np.linalg.norm(pts - SPHERE_C, axis=1) - SPHERE_R)
    assert len(pts) == (frame.seg == 1).sum()
    assert dist.mean() < 1e-4 and dist.max() < 1e-3


def test_projected_sphere_centre_is_the_centroid_of_its_pixels(world):
    """Intrinsics and pose agree with the image, also with non-square pixels and an off-centre principal point."""
    model, data = world
    mount = mount_at((0.5, -0.2, 0.5), (0.0, 0.0, 0.05))
    K = Intrinsics(848, 480, fx=470.0, fy=430.0, cx=400.0, cy=260.0)
    with CameraRenderer(model, 848, 480) as cam:
        for intr in (None, K):
            frame = cam.render(data, mount, intrinsics=intr)
            uv, _ = project(SPHERE_C, frame.intrinsics, frame.T_world_cam)
            v, u = np.nonzero(frame.seg == 1)
            # The centroid of a sphere's perspective image sits slightly off the projected centre;
            # at this distance and size the shift is well under a pixel.
            assert abs(u.mean() - uv[0, 0]) < 1.0 and abs(v.mean() - uv[0, 1]) < 1.0


def test_segmentation_names_geoms_and_hides_sites(world, cam848):
    """seg holds geom ids (floor 0, ball 1, block 2); the big site above the scene is not rendered."""
    frame = cam848.render(world[1], mount_at((0.7, -0.6, 0.7), (0.0, 0.0, 0.0)))
    assert set(np.unique(frame.seg)) <= {-1, 0, 1, 2}
    assert (frame.seg == 1).any() and (frame.seg == 2).any()
    # A site of radius 0.2 m at z = 0.3 would cover the middle of the image if it were drawn.
    mid = frame.seg[200:280, 380:470]
    assert not np.isin(mid, [-1]).any()


def _plane_noise(cam, data, z: float, seed: int):
    mount = Mount("down", (1.5, 1.5, z), (1.0, 0.0, 0.0, 0.0))
    ideal = cam.render(data, mount)
    noisy = cam.render(data, mount, rng=np.random.default_rng(seed))
    valid = noisy.depth > 0
    return (noisy.depth[valid].astype(np.float64) - ideal.depth[valid]), ideal.intrinsics.fx


@pytest.mark.parametrize("z", [0.6, 1.5])
def test_noise_standard_deviation_matches_the_stereo_model(world, cam848, z):
    """Measured depth noise on a plane at z matches sigma = z^2 s / (f B) within 10 %."""
    err, fx = _plane_noise(cam848, world[1], z, seed=3)
    expected = float(depth_sigma(z, fx))
    assert expected == pytest.approx(z * z * 0.08 / (fx * 0.095))
    assert len(err) > 300_000
    assert abs(err.mean()) < 0.05 * expected
    assert err.std() == pytest.approx(expected, rel=0.10)


def test_pixels_below_the_minimum_range_are_invalid_and_the_range_scales_with_resolution(world, cam848):
    """0.30 m: nothing valid at 848 px; 0.45 m: valid at 848 px (min 0.34) but not at 1280 px (min 0.51)."""
    data = world[1]
    rng = np.random.default_rng(0)
    near = cam848.render(data, Mount("down", (1.5, 1.5, 0.30), (1, 0, 0, 0)), rng=rng)
    assert (near.depth == 0).all()
    mid = cam848.render(data, Mount("down", (1.5, 1.5, 0.45), (1, 0, 0, 0)), rng=rng)
    assert (mid.depth > 0).mean() > 0.99
    assert D455_NOISE.min_range_for(1280) == pytest.approx(0.34 * 1280 / 848)
    with CameraRenderer(world[0], 1280, 720) as cam:
        hd = cam.render(data, Mount("down", (1.5, 1.5, 0.45), (1, 0, 0, 0), width=1280, height=720), rng=rng)
    assert (hd.depth == 0).all()


def test_depth_discontinuities_are_invalid_and_flat_surfaces_are_not(world, cam848):
    """Pixels on the block's outline against the floor are 0; interiors of the block top and floor stay valid."""
    frame = cam848.render(world[1], mount_at((0.35, -0.45, 0.5), BOX_C), rng=np.random.default_rng(1))
    ideal = cam848.render(world[1], mount_at((0.35, -0.45, 0.5), BOX_C))
    block = ideal.seg == 2
    outline = block & ~ndimage.binary_erosion(block)
    assert outline.sum() > 100
    # The block's silhouette against floor far behind it (a jump > 5 cm) is masked; where the
    # block stands on the floor there is no jump and the pixels may stay valid.
    floor_depth = np.where(ideal.seg == 0, ideal.depth, 0.0)
    behind = ndimage.maximum_filter(floor_depth, size=3) - ideal.depth > 0.05
    silhouette = outline & behind
    assert silhouette.sum() > 50
    assert (frame.depth[silhouette] == 0).mean() > 0.95
    inner = ndimage.binary_erosion(block, iterations=4)
    assert (frame.depth[inner] > 0).mean() > 0.99
    floor_inner = ndimage.binary_erosion(ideal.seg == 0, iterations=4)
    assert (frame.depth[floor_inner] > 0).mean() > 0.99


def test_same_seed_gives_identical_frames_and_another_seed_different_noise(world, cam848):
    """Rendering is bit-identical for one seed; a second seed changes the depth noise but not RGB or seg."""
    mount = mount_at((0.6, -0.3, 0.4), SPHERE_C)
    a = cam848.render(world[1], mount, rng=np.random.default_rng(7))
    b = cam848.render(world[1], mount, rng=np.random.default_rng(7))
    c = cam848.render(world[1], mount, rng=np.random.default_rng(8))
    np.testing.assert_array_equal(a.rgb, b.rgb)
    np.testing.assert_array_equal(a.depth, b.depth)
    np.testing.assert_array_equal(a.seg, b.seg)
    np.testing.assert_array_equal(a.rgb, c.rgb)
    np.testing.assert_array_equal(a.seg, c.seg)
    valid = (a.depth > 0) & (c.depth > 0)
    assert (a.depth[valid] != c.depth[valid]).mean() > 0.9


def test_renderer_refuses_a_frame_larger_than_the_offscreen_buffer_and_use_after_close(world):
    """A too-large frame names the <global offwidth/offheight> fix; render after close() is an error."""
    model, data = world
    with pytest.raises(SimError, match="offwidth"):
        CameraRenderer(model, 1920, 1080)
    cam = CameraRenderer(model, 848, 480)
    cam.close()
    with pytest.raises(SimError, match="after close"):
        cam.render(data, mount_at((0.6, -0.3, 0.4), SPHERE_C))


def test_depth_noise_rejects_bad_parameters():
    """Negative or implausible noise parameters are errors that name the field."""
    with pytest.raises(SimError, match="subpixel"):
        DepthNoise(subpixel=-0.1)
    with pytest.raises(SimError, match="baseline"):
        DepthNoise(baseline=95.0)
    with pytest.raises(SimError, match="min_range < max_range"):
        DepthNoise(min_range=7.0)


def test_stereo_shadow_blanks_a_band_left_of_a_nearer_object_as_wide_as_the_disparity_step(world, cam848):
    """Looking down on the block: floor pixels left of it are invalid over f B (1/z_top - 1/z_floor) px."""
    top = BOX_C[2] + BOX_HALF[2]
    mount = Mount("down", (BOX_C[0], BOX_C[1], 0.8), (1.0, 0.0, 0.0, 0.0))
    noisy = cam848.render(world[1], mount, rng=np.random.default_rng(4))
    ideal = cam848.render(world[1], mount)
    fx = ideal.intrinsics.fx
    band = fx * 0.095 * (1 / (0.8 - top) - 1 / 0.8)
    assert band == pytest.approx(9.07, abs=0.01)
    row = int(round(ideal.intrinsics.cy))
    cols = np.flatnonzero(ideal.seg[row] == 2)
    left_edge, right_edge = cols.min(), cols.max()
    invalid = noisy.depth[row] == 0
    left_run = np.flatnonzero(~invalid[:left_edge])[-1]  # last valid floor pixel left of the block
    right_run = right_edge + 1 + np.flatnonzero(~invalid[right_edge + 1 :])[0]
    assert left_edge - 1 - left_run == pytest.approx(band, abs=1.5)
    assert right_run - right_edge - 1 <= 3  # only the discontinuity band on the right
    no_shadow = cam848.render(world[1], mount, rng=np.random.default_rng(4), noise=DepthNoise(stereo_shadow=False))
    assert (no_shadow.depth[row, :left_edge] == 0).sum() <= 3


def test_msaa_and_shadows_are_opt_in_and_leave_the_model_untouched(world):
    """Default frames have no shadows or multisampling; asking for them changes RGB only, never the model."""
    model, data = world
    samples = model.vis.quality.offsamples
    mount = mount_at((0.35, -0.45, 0.5), BOX_C)
    with CameraRenderer(model, 848, 480) as cam:
        plain = cam.render(data, mount)
    with CameraRenderer(model, 848, 480, shadows=True, msaa=True) as cam:
        fancy = cam.render(data, mount)
    assert model.vis.quality.offsamples == samples
    assert not np.array_equal(plain.rgb, fancy.rgb)
    # The block's shadow darkens floor pixels (the light is overhead, the block casts onto the floor).
    floor = (plain.seg == 0) & (fancy.seg == 0)
    darker = plain.rgb[floor].astype(int).sum(axis=1) - fancy.rgb[floor].astype(int).sum(axis=1) > 30
    assert darker.sum() > 200
    np.testing.assert_array_equal(plain.seg, fancy.seg)
