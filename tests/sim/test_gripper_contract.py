"""The planner <-> 2F-85 contract on the compiled model: pads land on +-x of the planner frame, sizes match."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import sim  # noqa: F401  (headless GL before mujoco)
from quickgrasp.gripper import ROBOTIQ_2F85
from sim import constants as C
from sim.execution.gripper import PAD_TABLE, calibrate, ctrl_for_width, pad_frames, pinch_target
from sim.execution.ik import ArmIK
from sim.world.objects import ObjectSpec, make_object
from sim.world.scene import build_scene, resting_pose


@pytest.fixture(scope="module")
def scene():
    cube = make_object(ObjectSpec("box", (0.03, 0.03, 0.03)))
    return build_scene(cube, object_pose=resting_pose(cube, xy=(0.8, 0.35)))  # far from the gripper


def test_calibration_table_matches_the_compiled_model(scene) -> None:
    data = mujoco.MjData(scene.model)
    mujoco.mj_resetDataKeyframe(scene.model, data, scene.home_key_id)
    cal = calibrate(scene.model, data, PAD_TABLE[::3, 0], settle_s=1.5)
    np.testing.assert_allclose(cal.table[:, 1:], PAD_TABLE[::3, 1:], atol=3e-4)
    np.testing.assert_allclose(cal.pad_lateral, 0.0, atol=3e-4)
    # The pads are the GripperSpec's: 22 mm across the approach, 37.5 mm along it; the full stroke is 85 mm.
    assert cal.pad_width == pytest.approx(ROBOTIQ_2F85.pad_width, abs=1e-6)
    assert cal.pad_height == pytest.approx(ROBOTIQ_2F85.pad_height, abs=1e-6)
    assert PAD_TABLE[0, 1] == pytest.approx(ROBOTIQ_2F85.max_opening, abs=0.5e-3)


@pytest.mark.parametrize("width", [0.07, 0.05, 0.03])
def test_pads_land_on_plus_minus_x_of_the_planner_frame(scene, width: float) -> None:
    """Reach a tilted planner TCP pose with IK, close to ``width``: the pads' centres sit at -+width/2 on x."""
    model = scene.model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, scene.home_key_id)
    mujoco.mj_forward(model, data)
    # x (closing) horizontal, z (approach) tilted 30 deg off straight down.
    a = np.radians(30)
    z = np.array([np.sin(a), 0.0, -np.cos(a)])
    x = np.array([0.0, 1.0, 0.0])
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = [0.5, 0.05, 0.95]
    ik = ArmIK(model)
    sol = ik.solve(pinch_target(T, width), data.qpos.copy())
    assert sol.converged
    arm = [model.actuator(a).id for a in C.ARM_ACTUATORS]
    data.qpos[ik.arm_qpos] = sol.q
    data.ctrl[arm] = sol.q
    data.ctrl[model.actuator(C.GRIPPER_ACTUATOR).id] = ctrl_for_width(width)
    for _ in range(1500):
        mujoco.mj_step(model, data)
    centres, _ = pad_frames(model, data)
    local = (centres - T[:3, 3]) @ T[:3, :3]  # pad centres in the planner frame
    half_thickness = model.geom_size[model.geom(C.GRIPPER_PAD_GEOMS[0]).id][1]
    # finger 1 (right pad) at -x, finger 2 at +x, inner faces width apart; on the y and z axes of the frame.
    np.testing.assert_allclose(local[:, 0], [-(width / 2 + half_thickness), width / 2 + half_thickness], atol=1.5e-3)
    np.testing.assert_allclose(local[:, 1:], 0.0, atol=1.5e-3)


def test_nothing_of_the_gripper_reaches_between_the_pads_closer_than_the_spec_finger_length(scene) -> None:
    """The planner keeps objects ``finger_length`` short of the palm: nothing between the pad planes is nearer."""
    model = scene.model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, scene.home_key_id)
    act = model.actuator(C.GRIPPER_ACTUATOR).id
    for width in (0.085, 0.05):
        data.ctrl[act] = ctrl_for_width(width)
        for _ in range(1500):
            mujoco.mj_step(model, data)
        site = model.site(C.PINCH_SITE).id
        from sim.execution.gripper import T_pinch_tcp

        Tw = np.eye(4)
        Tw[:3, :3] = data.site_xmat[site].reshape(3, 3)
        Tw[:3, 3] = data.site_xpos[site]
        Ti = np.linalg.inv(Tw @ T_pinch_tcp(width))
        pads = {model.geom(n).id for n in C.GRIPPER_PAD_GEOMS}
        for g in range(model.ngeom):
            body = model.body(model.geom_bodyid[g]).name
            if g in pads or not body.startswith(C.GRIPPER_PREFIX) or model.geom_contype[g] == 0:
                continue
            if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH:
                continue
            mid = model.geom_dataid[g]
            v = model.mesh_vert[model.mesh_vertadr[mid] : model.mesh_vertadr[mid] + model.mesh_vertnum[mid]]
            p = (v @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]) @ Ti[:3, :3].T + Ti[:3, 3]
            inner = p[(np.abs(p[:, 0]) < width / 2 - 1e-3) & (np.abs(p[:, 1]) < ROBOTIQ_2F85.pad_width / 2)]
            if len(inner):
                assert inner[:, 2].max() <= -ROBOTIQ_2F85.finger_length, (body, inner[:, 2].max())
