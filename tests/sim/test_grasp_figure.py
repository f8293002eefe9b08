"""The grasp picture of a trial: the planned contacts measured against the true surface, the true surface
itself, the same bytes on every run, and a picture for a trial without a grasp too."""

from __future__ import annotations

import tomllib

import imageio.v3 as iio
import numpy as np
import pytest

import sim  # noqa: F401  (headless GL before mujoco)
from sim.scenario import parse_scenario, streams
from sim.transforms import invert, pose_to_matrix, transform_points
from sim.trials.grasp_figure import TRUTH_POINTS, grasp_view, write_grasp_figure
from sim.trials.trial import run_trial_detailed

SIZE = (0.060, 0.050, 0.120)
BOX = f"""
seed = 11
[object]
kind = "box"
size = [{SIZE[0]}, {SIZE[1]}, {SIZE[2]}]
density = 300.0
[completion]
method = "oracle"
"""


def _scenario(text: str):
    return parse_scenario(tomllib.loads(text), label="test.toml")


@pytest.fixture(scope="module")
def box_run():
    return _scenario(BOX), run_trial_detailed(_scenario(BOX), 0)


@pytest.mark.slow
@pytest.mark.ci
def test_the_truth_is_the_box_where_it_settled_and_the_oracle_contacts_lie_on_it(box_run) -> None:
    scenario, run = box_run
    assert run.result.lifted, run.result.detail
    view = grasp_view(run, streams(scenario.seed, 0).truth)
    # The true surface: every sample on a face of the 60 x 50 x 120 mm box in its settled pose.
    np.testing.assert_allclose(run.object_pose, run.result.phases["settled"], atol=1e-5)  # the pose it settled in
    local = transform_points(view.truth, invert(pose_to_matrix(run.object_pose)))
    lo, hi = (np.asarray(b) for b in run.snapshot.obj.visual.bounds)
    np.testing.assert_allclose(hi - lo, SIZE, atol=1e-9)
    assert view.truth.shape == (TRUTH_POINTS, 3)
    assert np.all((local >= lo - 1e-6) & (local <= hi + 1e-6))
    assert np.all(np.minimum(local - lo, hi - local).min(axis=1) < 1e-6)
    # The oracle cloud is the true mesh: the executed grasp's contacts lie on it (under 1.5 mm: the voxel
    # cloud's points and the truth's 1 mm sample spacing), and nothing was reconstructed.
    assert view.executed and view.pose is not None and len(view.contacts) == 2
    assert np.all(view.contact_offsets < 0.0015), view.contact_offsets
    assert view.reconstructed_median is None
    assert abs(view.width - run.result.planned_width_mm / 1000) < 1e-6
    assert abs(view.closed_width - run.result.closed_width_mm / 1000) < 1e-6
    # All observed: the fingers approached 12 mm wider than the grasp, as the rollout recorded it.
    assert abs(view.opening - run.result.preshape_width_mm / 1000) < 1e-9
    assert abs(view.opening - (view.width + 0.012)) < 2e-6


@pytest.mark.slow
@pytest.mark.ci
def test_the_picture_is_the_same_bytes_on_every_run_whatever_the_style_around_it(box_run, tmp_path) -> None:
    scenario, run = box_run
    a = write_grasp_figure(run, tmp_path / "a.png", streams(scenario.seed, 0).truth)
    from sim.trials.report import _plt

    _plt()  # the batch report's global matplotlib style must not change the picture
    write_grasp_figure(run, tmp_path / "b.png", streams(scenario.seed, 0).truth)
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    assert iio.imread(tmp_path / "a.png").shape[:2] == (594, 1620)
    assert np.array_equal(a.contact_offsets, grasp_view(run, streams(scenario.seed, 0).truth).contact_offsets)


@pytest.mark.slow
def test_a_contact_on_a_guessed_face_is_measured_against_the_true_surface() -> None:
    """The box seen by the D455 and completed by the default superquadric: one contact on a face it saw
    (its nearest cloud point observed), the other on a face it guessed (confidence 0.5). The picture
    measures both against the truth: the observed one within 2 mm, the guessed one within 4 mm (the render
    test's bound on reconstructed points)."""
    from scipy.spatial import cKDTree

    scenario = _scenario(BOX.replace('method = "oracle"', 'method = "superquadric"'))
    run = run_trial_detailed(scenario, 0)
    view = grasp_view(run, streams(scenario.seed, 0).truth)
    cloud = run.snapshot.cloud
    nearest = cloud.confidence[cKDTree(cloud.points).query(view.contacts)[1]]
    assert sorted(nearest.tolist()) == [0.5, 1.0]
    observed, guessed = view.contact_offsets[np.argsort(-nearest)]
    assert observed < 0.002 and guessed < 0.004, view.contact_offsets
    assert view.reconstructed_median is not None and view.reconstructed_median < 0.004


@pytest.mark.slow
def test_a_trial_without_a_grasp_has_a_picture_of_the_object_and_no_contacts(tmp_path) -> None:
    """A 100 mm cube: wider than the 2F-85's 85 mm every way, so no grasp; the picture shows the object."""
    scenario = _scenario(BOX.replace(f"size = [{SIZE[0]}, {SIZE[1]}, {SIZE[2]}]", "size = [0.1, 0.1, 0.1]"))
    run = run_trial_detailed(scenario, 0)
    assert run.result.failure is not None and run.result.failure.value == "no_grasp"
    view = write_grasp_figure(run, tmp_path / "none.png", streams(scenario.seed, 0).truth)
    assert view.pose is None and view.width is None and len(view.contacts) == 0 and not view.executed
    assert iio.imread(tmp_path / "none.png").shape[:2] == (594, 1620)
