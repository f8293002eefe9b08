"""Every file in scenarios/ loads; every single-trial scenario compiles, steps 1 s without a MuJoCo warning
and shows its object to the D455 (Menagerie's habit: one test over all the models it ships)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

import sim  # noqa: F401  (headless GL before mujoco)
from quickgrasp.ycb import ycb_objects
from sim.execution.stepping import check_warnings, settle
from sim.perception.camera import object_mask, render
from sim.scenario import camera_mount, load_scenario, sample_object_pose, streams
from sim.trials.batch import expand, load_batch
from sim.trials.result import FailureReason
from sim.trials.trial import run_trial
from sim.world.objects import make_object
from sim.world.scene import build_scene

SCENARIOS = sorted((Path(__file__).resolve().parents[2] / "scenarios").glob("*.toml"))


def _is_batch(path: Path) -> bool:
    return "objects" in tomllib.loads(path.read_text(encoding="utf-8"))


def _needs_ycb(path: Path) -> bool:
    return "ycb" in path.read_text(encoding="utf-8") and not ycb_objects()


def test_there_are_scenarios_and_batches() -> None:
    names = {p.stem for p in SCENARIOS}
    assert {"box", "bottle", "ellipsoid", "trio_batch", "ycb_batch"} <= names


@pytest.mark.parametrize("path", [p for p in SCENARIOS if not _is_batch(p)], ids=lambda p: p.stem)
def test_scenario_compiles_steps_without_warnings_and_shows_its_object(path: Path) -> None:
    if _needs_ycb(path):
        pytest.skip("no YCB meshes: set QUICKGRASP_YCB or run scripts/fetch_ycb.py")
    scenario = load_scenario(path)
    obj = make_object(scenario.object)
    mount = camera_mount(scenario)
    pose = sample_object_pose(scenario, obj, streams(scenario.seed, 0).pose)
    scene = build_scene(obj, object_pose=pose, cameras=[mount], spec=scenario.scene)
    settle(scene, duration=1.0)
    steps = int(round((1.0 - scene.data.time) / scene.model.opt.timestep))
    for _ in range(max(steps, 0)):
        import mujoco

        mujoco.mj_step(scene.model, scene.data)
    check_warnings(scene)
    assert scene.data.time == pytest.approx(1.0, abs=2 * scene.model.opt.timestep)
    frame = render(scene, mount)
    mask = object_mask(frame, scene.object_geom_ids) & (frame.depth > 0)
    assert mask.sum() > 500, f"{path.name}: the D455 sees {mask.sum()} object pixels"
    # The object rests on the table: its lowest point within 3 mm of the top.
    R = scene.data.xmat[scene.object_body_id].reshape(3, 3)
    lowest = min(float((h.vertices @ R.T + scene.data.xpos[scene.object_body_id])[:, 2].min()) for h in obj.hulls)
    assert lowest == pytest.approx(scene.table_top_z, abs=3e-3)


@pytest.mark.parametrize("path", [p for p in SCENARIOS if _is_batch(p)], ids=lambda p: p.stem)
def test_batch_file_expands_into_distinct_trials(path: Path) -> None:
    if _needs_ycb(path):
        pytest.skip("no YCB meshes: set QUICKGRASP_YCB or run scripts/fetch_ycb.py")
    units = expand(load_batch(path))
    assert len(units) > 0
    keys = [(u.digest, u.planner, u.pose) for u in units]
    assert len(set(keys)) == len(keys)
    assert np.all([u.planner in ("quickgrasp", "sampler") for u in units])


# Wall-clock fields of a TrialResult; everything else must repeat exactly.
_TIMINGS = {"plan_ms", "ik_ms", "perception_s", "sim_wall_s", "realtime_factor", "total_s"}


@pytest.mark.slow
@pytest.mark.parametrize("planner", ["quickgrasp", "sampler"])
@pytest.mark.parametrize("path", [p for p in SCENARIOS if not _is_batch(p)], ids=lambda p: p.stem)
def test_scenario_runs_whole_trials_that_repeat_exactly(path: Path, planner: str) -> None:
    """`make test-all`: two whole trials (render, complete, plan, IK, close, lift, hold) of every shipped
    scenario with each planner end in a classified outcome, never a crash or a physics blow-up, and running
    a trial again gives the same result (timings aside)."""
    if _needs_ycb(path):
        pytest.skip("no YCB meshes: set QUICKGRASP_YCB or run scripts/fetch_ycb.py")
    scenario = load_scenario(path)
    results = [run_trial(scenario, trial, planner=planner) for trial in (0, 1)]
    for r in results:
        assert r.failure not in (FailureReason.SIM_UNSTABLE, FailureReason.ERROR, FailureReason.CRASHED), r.detail
    again = run_trial(scenario, 0, planner=planner)
    plain = [{k: v for k, v in r.to_dict().items() if k not in _TIMINGS} for r in (results[0], again)]
    assert plain[0] == plain[1]
