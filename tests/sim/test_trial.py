"""Grasp trials in physics: lifts, slip, drops, unreachable objects, instability, determinism, the CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import sim  # noqa: F401  (headless GL before mujoco)
from sim.execution.recording import Recording
from sim.execution.rollout import RolloutOutcome, slip
from sim.scenario import load_scenario, parse_scenario
from sim.transforms import matrix_to_pose, pose_to_matrix, yaw_quat
from sim.trials.result import FailureReason, TrialResult
from sim.trials.trial import run_trial

ROOT = Path(__file__).resolve().parents[2]
TIMING_FIELDS = {"plan_ms", "ik_ms", "perception_s", "sim_wall_s", "realtime_factor", "total_s"}

BOX = """
seed = 11
[object]
kind = "box"
size = [0.060, 0.050, 0.120]
density = 300.0
[pose]
x = [-0.03, 0.03]
y = [-0.03, 0.03]
[completion]
method = "oracle"
"""


def _scenario(text: str, **tables):
    import tomllib

    data = tomllib.loads(text)
    for key, value in tables.items():
        data.setdefault(key, {}).update(value)
    return parse_scenario(data, label="test.toml")


def _deterministic(r: TrialResult) -> dict:
    return {k: v for k, v in r.to_dict().items() if k not in TIMING_FIELDS}


@pytest.mark.slow
@pytest.mark.ci
def test_a_box_trial_lifts_with_near_zero_slip_and_repeats_exactly() -> None:
    scenario = load_scenario(ROOT / "scenarios" / "box.toml")
    first = run_trial(scenario, 1)
    assert first.lifted and first.failure is None, first.detail
    assert first.lift_height_mm >= 100
    # Measured 0.8 - 2.1 mm on trials 0 - 3: 2.05 here with numpy 2.4.6, under 2 with the earlier installs.
    assert first.slip_total_mm < 3.0 and first.slip_hold_mm < 0.5
    assert first.pad_force_n > 10 * 0.108 * 9.81  # the pads squeeze far harder than the box weighs
    assert first.closing_displacement_mm < 5.0
    # One camera view completed by a superquadric: the back face is a guess, so the fingers approached
    # wider than the 12 mm past the planned width an observed pair gets: here fully open, 85.16 mm.
    assert first.planned_width_mm + 12.0 < 85.0 and first.preshape_width_mm == 85.16
    again = run_trial(scenario, 1)
    assert _deterministic(again) == _deterministic(first)
    assert TrialResult.from_json(first.to_json()) == first


def test_slip_is_zero_for_an_object_rigidly_carried_by_the_gripper_and_exact_for_a_known_shift() -> None:
    """The slip metric: object pose in the TCP frame. Carried rigidly -> 0; shifted 5 mm in the TCP -> 5 mm."""
    rng = np.random.default_rng(0)
    offset = pose_to_matrix([0.01, -0.02, 0.03, *yaw_quat(0.4)])
    tcp, phases = {}, {}
    for name in ("closed", "lifted", "held"):
        T = pose_to_matrix([*rng.normal(size=3), *(q := rng.normal(size=4)) / np.linalg.norm(q)])
        tcp[name] = T
        phases[name] = matrix_to_pose(T @ offset)
    shifted = offset.copy()
    shifted[:3, 3] += [0.0, 0.005, 0.0]
    phases["held"] = matrix_to_pose(tcp["held"] @ shifted)
    outcome = RolloutOutcome(
        Recording(), phases, tcp, None, None, (True, True), (True, True), [None, None], 0.05, None, None, 0.0, 0.0, 0
    )
    d, r = slip(outcome, "closed", "lifted")
    assert d == pytest.approx(0.0, abs=1e-9) and r == pytest.approx(0.0, abs=1e-5)
    d, r = slip(outcome, "lifted", "held")
    assert d == pytest.approx(5.0, abs=1e-9) and r == pytest.approx(0.0, abs=1e-5)


@pytest.mark.slow
@pytest.mark.ci
def test_a_heavy_slippery_box_is_dropped() -> None:
    """3 kg at friction 0.05: the pads' ~100 N give ~10 N of friction against ~29 N of weight."""
    scenario = _scenario(BOX.replace("density = 300.0", "mass = 3.0\nfriction = 0.05"))
    result = run_trial(scenario, 0)
    assert not result.lifted
    assert result.failure is FailureReason.DROPPED, result.detail
    assert result.lift_height_mm < 100


def test_an_object_out_of_reach_is_ik_unreachable_without_crashing() -> None:
    """The table (and the object) 1.4 m in front of the robot: the UR5e reaches 0.85 m."""
    scenario = _scenario(BOX, scene={"table_center": [1.45, 0.0], "table_size": [0.4, 0.4]})
    result = run_trial(scenario, 0)
    assert result.failure is FailureReason.IK_UNREACHABLE, result.detail
    assert result.grasps_tried == min(scenario.rollout.max_grasps, result.grasps_planned) > 0
    assert result.lift_height_mm is None and result.closing_displacement_mm is None
    json.loads(result.to_json())


def test_a_physics_blow_up_is_reported_as_sim_unstable(monkeypatch) -> None:
    """A NaN in the state halfway through the rollout is caught and classified, not propagated."""
    import mujoco

    from sim.execution import rollout

    real_step = mujoco.mj_step
    calls = {"n": 0}

    def step(model, data):
        calls["n"] += 1
        if calls["n"] == 400:
            data.qvel[-1] = np.nan
        real_step(model, data)

    scenario = _scenario(BOX)
    monkeypatch.setattr(rollout.mujoco, "mj_step", step)
    result = run_trial(scenario, 0)
    assert result.failure is FailureReason.SIM_UNSTABLE, result.detail
    assert not result.lifted


def test_no_grasp_is_a_result_with_the_planner_reason() -> None:
    """A 120 mm cube does not fit the 85 mm opening: no_grasp, with the planner's sentence."""
    scenario = _scenario(BOX.replace("[0.060, 0.050, 0.120]", "[0.12, 0.12, 0.12]"))
    result = run_trial(scenario, 0)
    assert result.failure is FailureReason.NO_GRASP
    assert "2f85" in result.detail or "wide" in result.detail
    assert result.grasps_planned == 0


@pytest.mark.slow
@pytest.mark.ci
def test_cli_run_writes_one_line_per_trial_a_summary_grasp_pictures_and_decodable_videos(tmp_path: Path) -> None:
    import imageio.v3 as iio

    env = {k: v for k, v in __import__("os").environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    out = tmp_path / "run"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "sim.cli",
            "run",
            str(ROOT / "scenarios" / "box.toml"),
            "--out",
            str(out),
            "--trials",
            "1",
            "--first",
            "1",
            "--video",
        ],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    assert "lifted" in proc.stdout and "1/1" in proc.stdout
    lines = (out / "trials.jsonl").read_text().splitlines()
    assert len(lines) == 1 and TrialResult.from_json(lines[0]).trial == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trials"] == 1 and summary["lifted"] == 1
    assert iio.imread(out / "trial_001_grasp.png").shape[:2] == (594, 1620)
    assert summary["pictures"] == [str(out / "trial_001_grasp.png")]
    frames = iio.imread(out / "trial_001.mp4")
    result = TrialResult.from_json(lines[0])
    # 30 fps at 2x real time over the rollout (plus the first frame).
    expected = int(result.sim_time_s / 2 * 30)
    assert abs(len(frames) - expected) <= 3 and frames.shape[1:] == (540, 960, 3)


@pytest.mark.slow
@pytest.mark.ci
def test_a_trial_is_the_same_on_a_cached_scene_as_on_a_fresh_one() -> None:
    """Trials of one object reuse the compiled model (object moved by its free joint): same result, bit for bit."""
    from sim.trials.snapshot import clear_scene_cache

    scenario = _scenario(BOX)
    clear_scene_cache()
    cold = run_trial(scenario, 2)
    run_trial(scenario, 0)  # leaves the cached model's object somewhere else
    warm = run_trial(scenario, 2)
    assert _deterministic(warm) == _deterministic(cold)


@pytest.mark.slow
@pytest.mark.ci
def test_tugs_a_grasp_holds_at_one_weight_and_loses_past_its_friction() -> None:
    """1 kg at friction 0.2 under ~60 N of pad force: ~24 N of friction. Held at rest and under a shake;
    tugs of 5 x its weight (49 N) pull it out: dropped."""
    heavy = BOX.replace("density = 300.0", "mass = 1.0\nfriction = 0.2")
    shaken = run_trial(_scenario(heavy, rollout={"disturbance": {"kind": "shake"}}), 0)
    assert shaken.lifted and shaken.failure is None, shaken.detail
    assert shaken.disturbance == "shake" and shaken.slip_disturbance_mm < 5.0
    tugged = run_trial(_scenario(heavy, rollout={"disturbance": {"kind": "tugs", "tug_multiple": 5.0}}), 0)
    assert tugged.failure is FailureReason.DROPPED, tugged.detail
    assert tugged.slip_hold_mm == shaken.slip_hold_mm  # identical up to the disturbance


def test_the_fingers_approach_with_the_opening_the_planner_checked() -> None:
    """GraspTarget.preshape: the planner's opening (QuickGrasp's, wider on doubted contacts), or the width
    plus 12 mm when a target has none; ``[rollout].preshape_clearance`` overrides both; at most the stroke."""
    from sim.execution.gripper import MAX_OPENING
    from sim.execution.rollout import GraspTarget, RolloutConfig

    pose, contacts = np.eye(4), np.zeros((2, 3))
    default = RolloutConfig()
    assert default.preshape_clearance is None
    assert GraspTarget(pose, 0.05, contacts, opening=0.074).preshape(default) == 0.074
    assert GraspTarget(pose, 0.05, contacts).preshape(default) == 0.05 + 0.012
    assert GraspTarget(pose, 0.05, contacts, opening=0.074).preshape(RolloutConfig(preshape_clearance=0.03)) == 0.08
    assert GraspTarget(pose, 0.08, contacts, opening=0.099).preshape(default) == MAX_OPENING


def test_quickgrasp_hands_the_trial_its_openings_and_the_sampler_its_preshaped_width() -> None:
    """The trial's planners pass on the opening each grasp approaches with: QuickGrasp's own (12 mm on
    observed contacts, 24 mm on a guessed one), the sampler's width plus 12 mm (it checks its hands fully
    open, so any pre-shape is within what it checked)."""
    from quickgrasp import shapes
    from sim.execution.gripper import MAX_OPENING
    from sim.perception.completion import CompletedCloud
    from sim.trials.planners import QuickGraspPlanner, SamplerPlanner

    for depth, guessed, extra in ((0.05, False, 0.012), (0.05, True, 0.024), (0.068, True, None)):
        # only the squeeze across x fits the opening; the +x face guessed, or nothing
        pts = shapes.box((depth, 0.11, 0.10), n=8000, rng=np.random.default_rng(0)).points + [0.0, 0.0, 0.05]
        conf = np.where(guessed & (pts[:, 0] > depth / 2 - 0.005), 0.5, 1.0)
        cloud = CompletedCloud(pts, conf, "superquadric", n_observed=int(np.sum(conf == 1)))
        out = QuickGraspPlanner().plan(cloud, np.random.default_rng(0))
        assert out.grasps, out.reason
        for g in out.grasps:
            assert abs(g.width - depth) < 0.002
            if extra is None:  # 68 + 24 mm is past the planners' 85 mm: fully open, the testbed's 85.16 mm
                assert g.opening == MAX_OPENING
            else:  # the contacts' confidence is a mean over their neighbourhoods: 1.0 and 0.5 within 0.002
                assert g.opening == pytest.approx(g.width + extra, abs=1e-4), (g.width, g.opening)
    sampled = SamplerPlanner().plan(cloud, np.random.default_rng(0))  # the 68 mm box: some hands reach 73 mm
    assert sampled.grasps and all(g.opening == g.width + 0.012 for g in sampled.grasps if g.width + 0.012 < 0.085)
    # Fully open in the planners' model (85 mm) is fully open in the testbed's (85.16 mm measured).
    wide = [g for g in sampled.grasps if g.width + 0.012 >= 0.085]
    assert wide and all(g.opening == MAX_OPENING for g in wide)


@pytest.mark.parametrize(
    "field, value",
    [("tip_offset", 0.5), ("tip_offset", float("nan")), ("preshape_clearance", -0.001), ("close_ramp", float("inf"))],
)
def test_rollout_settings_out_of_range_are_errors_naming_the_key(field: str, value: float) -> None:
    from sim.errors import ConfigError
    from sim.execution.rollout import RolloutConfig

    with pytest.raises(ConfigError, match=rf"\[rollout\]\.{field} must be in"):
        RolloutConfig(**{field: value})
