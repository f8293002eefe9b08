"""Trial videos render from recorded states: the mp4 decodes, the fingers move, the planned grasp shows."""

from __future__ import annotations

import imageio.v3 as iio
import mujoco
import numpy as np
import pytest

import sim  # noqa: F401  (selects the headless GL backend before mujoco is imported)
from sim import constants as C
from sim.errors import SimError
from sim.execution.recording import RECORD_RATE_HZ, Recording
from sim.perception.camera import d455_mount
from sim.trials.video import (
    PlannedGraspOverlay,
    contact_sheet,
    key_frame_times,
    render_frame,
    render_trial_video,
)
from sim.world.objects import ObjectSpec, make_object
from sim.world.scene import build_scene, resting_pose

SIZE = (320, 180)
STRIP_ROWS = 24  # the text strip and timeline on top of a 180-row frame
BOX = (0.06, 0.05, 0.12)


@pytest.fixture(scope="module")
def trial():
    """A box on the table, the D455, and a recording of the gripper closing for 1 s at `home`."""
    obj = make_object(ObjectSpec("box", BOX))
    pose = resting_pose(obj, xy=(0.55, 0.0))
    target = np.array([0.55, 0.0, 0.80])
    mount = d455_mount(target + np.array([0.35, -0.35, 0.42]), target)
    scene = build_scene(obj, object_pose=pose, cameras=[mount])
    model, data = scene.model, mujoco.MjData(scene.model)
    mujoco.mj_resetDataKeyframe(model, data, scene.home_key_id)
    mujoco.mj_forward(model, data)
    act = model.actuator(C.GRIPPER_ACTUATOR).id
    rec = Recording()
    rec.mark("approach", data.time)
    per_sample = round(1.0 / (RECORD_RATE_HZ * model.opt.timestep))
    for i in range(100):
        if i == 30:
            rec.mark("close", data.time)
        data.ctrl[act] = C.GRIPPER_CTRL_CLOSED if i >= 30 else C.GRIPPER_CTRL_OPEN
        rec.add(data.time, data.qpos)
        for _ in range(per_sample):
            mujoco.mj_step(model, data)
    # The planned grasp: across the 50 mm faces at 2/3 of the box's height, approached from above.
    center = pose[:3] + np.array([0.0, 0.0, 0.08])
    contacts = center + np.array([[0.0, -BOX[1] / 2, 0.0], [0.0, BOX[1] / 2, 0.0]])
    T = np.eye(4)
    T[:3, :3] = [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]  # x = +y world, z = down
    T[:3, 3] = center
    overlay = PlannedGraspOverlay(contacts, [[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]], T, BOX[1])
    return scene, mount, rec, overlay


def _contact_pixels(img: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels of the contact spheres' green (strong G, weak R and B)."""
    rgb = img.astype(np.int32)
    return (rgb[..., 1] > 170) & (rgb[..., 0] < 120) & (rgb[..., 2] < 120)


def test_the_video_decodes_with_the_expected_frames_and_size(trial, tmp_path) -> None:
    """The mp4 holds one frame per 1/fps of the recording, at the requested size, and the fingers move."""
    scene, mount, rec, overlay = trial
    qpos_before = scene.data.qpos.copy()
    # zoom 1: the overview camera itself, which sees the gripper at `home` (zoom 2 frames the object).
    info = render_trial_video(
        scene, rec, tmp_path / "trial.mp4", d455=mount, grasp=overlay, fps=30, size=SIZE, title="box - test", zoom=1.0
    )
    expected = len(rec.resample(30)[0])
    assert info.frames == expected == 30
    assert info.size == SIZE and info.path.exists() and not list(tmp_path.glob("*.part.mp4"))
    frames = np.stack(list(iio.imiter(info.path, plugin="FFMPEG")))
    assert frames.shape == (expected, SIZE[1], SIZE[0], 3)
    # Below the text strip: frames before the close (sample 30 = frame 9) show one state, closing changes it.
    scene_part = frames[:, STRIP_ROWS:].astype(np.int32)
    still = np.abs(scene_part[8] - scene_part[0]).max(axis=-1)
    moved = np.abs(scene_part[-1] - scene_part[0]).max(axis=-1)
    assert (still > 40).sum() < 5 and (moved > 40).sum() > 50, ((still > 40).sum(), (moved > 40).sum())
    np.testing.assert_array_equal(scene.data.qpos, qpos_before)  # never touches the scene's own state


def test_the_planned_contacts_show_where_they_project(trial) -> None:
    """Pixels of the contact colour appear next to the projected near contact, and only with the overlay."""
    scene, _, rec, overlay = trial
    _, qpos = rec.arrays()
    size = (640, 360)
    with_overlay = render_frame(scene, qpos[0], C.OVERVIEW_CAMERA, size, overlay)
    without = render_frame(scene, qpos[0], C.OVERVIEW_CAMERA, size, None)
    assert _contact_pixels(without).sum() == 0
    # Project the contacts through the overview camera (MuJoCo convention: looks along -z, y up).
    data = mujoco.MjData(scene.model)
    data.qpos[:] = qpos[0]
    mujoco.mj_forward(scene.model, data)
    cam = scene.model.camera(C.OVERVIEW_CAMERA).id
    R, eye = data.cam_xmat[cam].reshape(3, 3), data.cam_xpos[cam]
    f = 0.5 * size[1] / np.tan(np.radians(scene.model.cam_fovy[cam]) / 2)
    mask = _contact_pixels(with_overlay)
    near = overlay.contacts[np.argmin(np.linalg.norm(overlay.contacts - eye, axis=1))]
    pc = (near - eye) @ R
    u, v = size[0] / 2 + f * pc[0] / -pc[2], size[1] / 2 - f * pc[1] / -pc[2]
    r = 6
    window = mask[int(v) - r : int(v) + r + 1, int(u) - r : int(u) + r + 1]
    assert window.sum() >= 3, f"no contact-green pixels near ({u:.0f}, {v:.0f}); {mask.sum()} in the frame"


def test_the_contact_sheet_shows_each_key_frame(trial, tmp_path) -> None:
    """The sheet has a tile per key frame (the phases present, then the end) and is written as a PNG."""
    scene, mount, rec, overlay = trial
    keys = key_frame_times(rec)
    assert [k for k, _ in keys] == ["close", "end"]
    sheet = contact_sheet(scene, rec, tmp_path / "sheet.png", d455=mount, grasp=overlay, tile_size=(320, 180))
    assert sheet.shape == (180, 2 * 320 + 4, 3)
    np.testing.assert_array_equal(iio.imread(tmp_path / "sheet.png"), sheet)


def test_bad_requests_say_what_to_fix(trial, tmp_path) -> None:
    """Odd sizes, unknown cameras and empty recordings raise SimError before any work."""
    scene, mount, rec, overlay = trial
    with pytest.raises(SimError, match="even"):
        render_trial_video(scene, rec, tmp_path / "a.mp4", d455=mount, grasp=None, size=(321, 180))
    with pytest.raises(SimError, match="not in the scene"):
        render_frame(scene, rec.qpos[0], "no_such_camera", SIZE)
    with pytest.raises(SimError, match="no samples"):
        render_trial_video(scene, Recording(), tmp_path / "b.mp4", d455=None, grasp=None, size=SIZE)
    with pytest.raises(SimError, match="normals"):
        PlannedGraspOverlay(overlay.contacts, np.zeros((3, 3)), overlay.transform_tcp_to_world, 0.05)
    assert not list(tmp_path.iterdir())


def test_a_zoom_target_fixes_the_view_on_a_point(trial) -> None:
    """Zoomed on the object's own centre (the default) or on that point given as the target: the same
    image; on a point 5 cm higher, the object moves down the frame; a bad target is refused."""
    scene, _, rec, _ = trial
    _, qpos = rec.arrays()
    data = mujoco.MjData(scene.model)
    data.qpos[:] = qpos[0]
    mujoco.mj_forward(scene.model, data)
    com = data.xipos[scene.model.body(C.OBJECT_BODY).id].copy()
    size = (320, 240)
    default = render_frame(scene, qpos[0], size=size, zoom=2.0)
    np.testing.assert_array_equal(render_frame(scene, qpos[0], size=size, zoom=2.0, target=com), default)
    higher = render_frame(scene, qpos[0], size=size, zoom=2.0, target=com + [0.0, 0.0, 0.05])

    def object_row(img: np.ndarray) -> float:  # mean row of the object's orange pixels
        px = img.astype(int)
        rows, _ = np.nonzero((px[..., 0] > 150) & (px[..., 1] < 110) & (px[..., 2] < 80))
        return float(rows.mean())

    assert object_row(higher) > object_row(default) + 10
    with pytest.raises(SimError, match="target"):
        render_frame(scene, qpos[0], size=size, zoom=2.0, target=[0.0, np.nan, 0.0])
