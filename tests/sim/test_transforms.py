"""sim.transforms agrees with MuJoCo's own quaternion routines and with the analytic rotations."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from sim import transforms as T


@pytest.fixture
def quats() -> np.ndarray:
    q = np.random.default_rng(0).normal(size=(200, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_quat_to_mat_matches_mujoco(quats: np.ndarray) -> None:
    for q in quats:
        ref = np.zeros(9)
        mujoco.mju_quat2Mat(ref, q)
        np.testing.assert_allclose(T.quat_to_mat(q), ref.reshape(3, 3), atol=1e-14)


def test_mat_to_quat_inverts_quat_to_mat_including_near_pi(quats: np.ndarray) -> None:
    near_pi = np.array([[1e-9, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1e-12], [0.0, 0.6, 0.0, 0.8]])
    for q in np.vstack([quats, near_pi / np.linalg.norm(near_pi, axis=1, keepdims=True)]):
        back = T.mat_to_quat(T.quat_to_mat(q))
        assert back[0] >= 0
        np.testing.assert_allclose(back, q if q[0] >= 0 else -q, atol=1e-9)


def test_quat_mul_matches_mujoco_and_composes_rotations(quats: np.ndarray) -> None:
    for a, b in zip(quats[::2], quats[1::2]):
        ref = np.zeros(4)
        mujoco.mju_mulQuat(ref, a, b)
        np.testing.assert_allclose(T.quat_mul(a, b), ref, atol=1e-15)
        np.testing.assert_allclose(T.quat_to_mat(T.quat_mul(a, b)), T.quat_to_mat(a) @ T.quat_to_mat(b), atol=1e-14)


def test_pose_round_trip_inverse_and_points() -> None:
    pose = np.array([0.1, -0.2, 0.3, *T.yaw_quat(math.pi / 2)])
    M = T.pose_to_matrix(pose)
    np.testing.assert_allclose(T.matrix_to_pose(M), pose, atol=1e-15)
    np.testing.assert_allclose(T.invert(M) @ M, np.eye(4), atol=1e-15)
    # A 90 deg yaw maps x onto y, then the translation applies.
    np.testing.assert_allclose(T.transform_points([[1.0, 0.0, 0.0]], pose), [[0.1, 0.8, 0.3]], atol=1e-15)


@pytest.mark.parametrize("angle", [0.0, 1e-8, 0.3, math.pi / 2, math.pi - 1e-7, math.pi])
def test_rotation_angle_is_the_angle_of_an_axis_angle_rotation(angle: float) -> None:
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    q = np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])
    assert T.rotation_angle(T.quat_to_mat(q)) == pytest.approx(angle, abs=1e-7)


def test_look_at_points_minus_z_at_the_target_and_keeps_x_horizontal() -> None:
    eye, target = np.array([1.0, -1.0, 1.5]), np.array([0.5, 0.0, 0.8])
    pos, quat = T.look_at(eye, target)
    R = T.quat_to_mat(quat)
    np.testing.assert_allclose(pos, eye)
    np.testing.assert_allclose(-R[:, 2], (target - eye) / np.linalg.norm(target - eye), atol=1e-12)
    assert abs(R[2, 0]) < 1e-12 and R[2, 1] > 0
