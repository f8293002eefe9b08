"""Batches: strict TOML, expansion as a pure function, an append-only store, and a runner that survives
raising, hanging and dying trials, SIGKILL of the whole batch and resumes; Ray gives the same results."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import tomllib
from pathlib import Path

import batch_fakes
import pytest

from sim.errors import ScenarioError
from sim.trials.batch import expand, load_batch, object_seed, parse_batch
from sim.trials.result import FailureReason, TrialResult
from sim.trials.runner import Progress, run_batch
from sim.trials.store import ResultStore, StoreError

REPO = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent

# Two cheap procedural objects x 2 poses x 2 planners = 8 trials (nothing is built until a trial runs).
SMALL = {
    "name": "small",
    "seed": 11,
    "poses": 2,
    "planners": ["quickgrasp", "sampler"],
    "timeout_s": 60.0,
    "defaults": {"completion": {"method": "oracle", "oracle_points": 1024}},
    "objects": [
        {"name": "carton", "kind": "box", "size": [0.06, 0.05, 0.12], "density": 300.0},
        {"name": "can", "kind": "cylinder", "size": [0.033, 0.1]},
    ],
}

# Fields a rerun must reproduce exactly (timings and the worker's pid differ).
_VOLATILE = {"plan_ms", "ik_ms", "perception_s", "sim_wall_s", "realtime_factor", "total_s", "extra"}


def deterministic(result: TrialResult) -> dict:
    d = {k: v for k, v in result.to_dict().items() if k not in _VOLATILE}
    d["batch"] = {k: v for k, v in result.extra.get("batch", {}).items() if k not in ("wall_s", "cpu_s")}
    return d


def by_key(results) -> dict:
    return {r.key: deterministic(r) for r in results}


def small(**over) -> object:
    return parse_batch({**SMALL, **over}, label="small.toml")


# -- batch files ------------------------------------------------------------------------------------


def test_batch_expands_objects_poses_planners_and_grid_in_order() -> None:
    """8 units for 2 objects x 2 poses x 2 planners; a 2 x 2 grid makes 32; every key is unique."""
    batch = small()
    units = expand(batch)
    assert len(units) == batch.n_trials == 8
    assert [(u.label, u.pose, u.planner) for u in units[:4]] == [
        ("carton", 0, "quickgrasp"),
        ("carton", 0, "sampler"),
        ("carton", 1, "quickgrasp"),
        ("carton", 1, "sampler"),
    ]
    assert [u.index for u in units] == list(range(8))
    assert len({u.key for u in units}) == 8
    grid = small(grid={"object.friction": [0.5, 1.0], "completion.method": ["oracle", "none"]})
    gunits = expand(grid)
    assert len(gunits) == 32 and len({u.key for u in gunits}) == 32
    assert {u.scenario.object.friction for u in gunits} == {0.5, 1.0}
    assert {u.scenario.completion.method for u in gunits} == {"oracle", "none"}
    assert gunits[0].grid == (("object.friction", 0.5), ("completion.method", "oracle"))


def test_expansion_is_pure_and_seeds_depend_on_root_seed_and_label_only() -> None:
    """Same file, same units; planners and grid points of an object share its seed (paired poses);
    reordering objects changes nothing; another root seed changes every seed."""
    a, b = expand(small()), expand(small())
    assert [u.key for u in a] == [u.key for u in b]
    assert {u.scenario.seed for u in a if u.label == "carton"} == {object_seed(11, "carton")}
    swapped = expand(small(objects=SMALL["objects"][::-1]))
    assert {u.key for u in swapped} == {u.key for u in a}
    other = expand(small(seed=12))
    assert not {u.scenario.seed for u in other} & {u.scenario.seed for u in a}
    grid = expand(small(grid={"object.friction": [0.5, 1.0]}))
    assert len({u.scenario.seed for u in grid if u.label == "can"}) == 1


def test_the_shipped_trio_batch_parses_to_3_objects_x_20_poses_x_2_planners() -> None:
    """As in box/bottle/ellipsoid.toml."""
    trio = load_batch(REPO / "scenarios" / "trio_batch.toml")
    assert [e.label for e in trio.objects] == ["box", "bottle", "ellipsoid"]
    assert trio.n_trials == 120 and trio.planners == ("quickgrasp", "sampler")
    box = tomllib.loads((REPO / "scenarios" / "box.toml").read_text())
    assert trio.objects[0].scenario.object.size == tuple(box["object"]["size"])
    assert trio.objects[0].scenario.completion.method == box["completion"]["method"]


@pytest.mark.ycb
def test_the_shipped_ycb_batch_parses_to_16_objects_x_10_poses_x_2_planners() -> None:
    """Its objects' meshes are looked up when it is read: it needs the YCB folder."""
    ycb = load_batch(REPO / "scenarios" / "ycb_batch.toml")
    assert len(ycb.objects) == 16 and ycb.n_trials == 320
    assert all(e.scenario.object.kind == "ycb" and e.scenario.completion.method == "oracle" for e in ycb.objects)


@pytest.mark.ycb
def test_the_shipped_ycb_camera_batch_differs_from_the_ycb_batch_only_in_the_cloud() -> None:
    """The same 16 objects and 10 poses each (the same root seed, so the same object seeds), planned
    on one D455 view with the superquadric completion instead of the oracle's complete cloud."""
    oracle = load_batch(REPO / "scenarios" / "ycb_batch.toml")
    camera = load_batch(REPO / "scenarios" / "ycb_camera_batch.toml")
    assert camera.n_trials == oracle.n_trials == 320 and camera.planners == oracle.planners
    assert [e.label for e in camera.objects] == [e.label for e in oracle.objects]
    for cam, ora in zip(camera.objects, oracle.objects):
        assert cam.scenario.completion.method == "superquadric" and ora.scenario.completion.method == "oracle"
        assert dataclasses.replace(cam.scenario, completion=ora.scenario.completion) == ora.scenario


def _camera_batch_trial(label: str, pose: int, seed: int | None = None):
    """ycb_camera_batch's QuickGrasp trial of object ``label`` on ``pose`` (with root ``seed`` instead of
    the file's when given): (its unit, its result)."""
    from sim.trials.batch import parse_batch
    from sim.trials.trial import run_trial

    path = REPO / "scenarios" / "ycb_camera_batch.toml"
    if seed is None:
        units = expand(load_batch(path))
    else:
        units = expand(
            parse_batch({**tomllib.loads(path.read_text()), "seed": seed}, label=str(path), root=path.parent)
        )
    unit = next(u for u in units if u.label == label and u.pose == pose and u.planner == "quickgrasp")
    return unit, run_trial(unit.scenario, unit.pose, planner=unit.planner)


@pytest.mark.ycb
@pytest.mark.parametrize("pose", [0, 5, 7])
def test_a_standing_cracker_box_seen_by_the_d455_is_lifted(pose: int) -> None:
    """ycb_camera_batch's cracker box on poses 0, 5 and 7, planned on one D455 view with the superquadric:
    the fit is at most 81 mm deep (true 72; its faces bulge), so QuickGrasp finds a grasp and the 2F-85
    lifts and holds it. Before the fit's footprint starts the box came out 88 mm deep on pose 0 and there
    was no grasp (8 of the 10 poses); on poses 5 and 7, a large face seen face-on, 100 and 90 mm deep and
    no grasp until the free space weighed 5 times the points (the fit's back 77 and 34 mm into it)."""
    _, result = _camera_batch_trial("003_cracker_box", pose)
    assert result.completion == "superquadric" and not result.oracle
    assert result.lifted and result.failure is None, result.detail
    assert result.slip_total_mm < 10.0


@pytest.mark.ycb
@pytest.mark.parametrize("pose", [3, 6])
def test_a_foam_brick_seen_end_on_is_grasped_across_its_width_and_lifted(pose: int) -> None:
    """ycb_camera_batch's foam brick (50 x 75 x 50 mm) on poses 3 and 6, its 50 mm end seen face-on: the fit
    is 68-69 mm long, and a grasp across that length (one contact observed, one on the far end) outranked
    one across the 50 mm width (both contacts on sides seen edge-on), and failed (dropped, missed). With the
    sides' reconstructed points bounded by the silhouette (confidence 0.85), the width wins and is lifted."""
    _, result = _camera_batch_trial("061_foam_brick", pose)
    assert result.completion == "superquadric" and not result.oracle
    assert abs(result.planned_width_mm - 50.0) < 3.0
    assert result.lifted and result.failure is None, result.detail


@pytest.mark.ycb
@pytest.mark.parametrize("pose", [4, 9])
def test_a_drill_on_its_side_seen_by_the_d455_is_lifted_and_held(pose: int) -> None:
    """ycb_camera_batch's power drill on poses 4 and 9, completed from one D455 view by superquadrics fitted to
    its handle, body and battery apart (the cuts that free the most box volume): QuickGrasp's grasp lifts it and
    it slips less than 10 mm. Cut into four equal counts along the drill, one piece held handle and body and
    left no far face on the handle at the centre of mass: pose 4's grasp at the drill's end dropped it, and
    pose 9 had no grasp."""
    _, result = _camera_batch_trial("035_power_drill", pose)
    assert result.completion == "superquadric" and not result.oracle
    assert result.lifted and result.failure is None, result.detail
    assert result.slip_total_mm < 10.0


@pytest.mark.ycb
@pytest.mark.parametrize("pose", [0, 5])
def test_a_strawberry_seen_end_on_is_completed_tapered_and_held(pose: int) -> None:
    """ycb_camera_batch's strawberry on poses 0 and 5, seen end-on: the untapered superquadric came out
    31-32 mm deep (on pose 0, 43.3 mm in truth), QuickGrasp squeezed it along the view against that short
    far side, the pads closed 12-15 mm off the planned contacts and it fell. Tapered along its axis, the
    completion follows it: the planned contacts are where the pads close (within 5 mm), and it is held."""
    _, result = _camera_batch_trial("012_strawberry", pose)
    assert result.completion == "superquadric" and not result.oracle
    assert result.contact_error_mm < 5.0
    assert result.lifted and result.failure is None, result.detail


@pytest.mark.ycb
def test_the_strawberry_seen_end_on_on_seed_2027_pose_3_is_squeezed_between_its_bounded_sides() -> None:
    """ycb_camera_batch on root seed 2027, the strawberry on pose 3, seen end-on: the completion's far end
    is a guess (confidence 0.5) that falls 10 mm short, its sides beside the silhouette are bounded (0.85).
    With confidence_weight 0.5 the top grasp squeezed along the view between the observed end and the
    guessed one, planned 35.9 mm wide: the pads closed at 45.9 mm and it fell (measured, not re-run here).
    At 1.0 (the default) the squeeze between the bounded sides ranks first, 43.9 mm wide, and the 2F-85
    lifts and holds it with that grasp. (The strawberry seen end-on on seed 2025's poses 0 and 5 still falls.)"""
    _, result = _camera_batch_trial("012_strawberry", 3, seed=2027)
    assert result.completion == "superquadric" and not result.oracle
    assert result.grasp_rank == 0 and result.planned_width_mm > 40.0
    assert result.lifted and result.failure is None, result.detail


@pytest.mark.ycb
def test_a_mustard_bottle_whose_first_grasps_are_out_of_reach_is_lifted_by_a_later_one() -> None:
    """ycb_camera_batch's mustard bottle on pose 7: the first 8 of QuickGrasp's 10 grasps are out of the
    arm's reach or their paths hit the object; the rollout tries all 10 (it tried 5 and gave up:
    ik_unreachable), and the 9th lifts and holds it."""
    unit, result = _camera_batch_trial("006_mustard_bottle", 7)
    assert unit.scenario.rollout.max_grasps == 10
    assert result.grasp_rank is not None and result.grasp_rank >= 5
    assert result.lifted and result.failure is None, result.detail


@pytest.mark.parametrize(
    ("change", "names"),
    [
        ({"sed": 1}, "unknown key sed"),
        ({"seed": None}, "missing key seed"),
        ({"seed": -1}, "seed = -1"),
        ({"poses": 0}, "poses = 0"),
        ({"planners": ["quickgrasp", "gpd"]}, "planners: 'gpd' is unknown; allowed: quickgrasp, sampler"),
        ({"timeout_s": 0}, "timeout_s"),
        ({"objects": []}, "missing key objects"),
        ({"objects": [{"kind": "box", "size": [0.1, 0.1, 0.1], "colour": "red"}]}, "unknown key objects[0].colour"),
        ({"objects": [{"kind": "boxx"}]}, "objects[0]"),
        ({"objects": [{"kind": "box", "size": [0.1, 0.1, 0.1], "pose": {"yaw": [0, 1]}}]}, "[pose].yaw"),
        ({"objects": [{"scenario": "nope.toml"}]}, "objects[0].scenario"),
        (
            {
                "objects": [
                    {"name": "a", "kind": "box", "size": [0.1] * 3},
                    {"name": "a", "kind": "cylinder", "size": [0.03, 0.1]},
                ]
            },
            "label 'a' is used twice",
        ),
        ({"defaults": {"camera": {"preset": "640x480"}}}, "[camera].preset"),
        ({"defaults": {"robot": {}}}, "unknown key [defaults.robot]"),
        ({"grid": {"object.fricton": [0.5]}}, 'unknown key grid."object.fricton"'),
        ({"grid": {"object.friction": []}}, 'grid."object.friction"'),
        ({"grid": {"object.friction": ["high"]}}, "object.friction"),
        ({"grid": {"object.friction": [9.0]}}, 'grid."object.friction" = 9.0'),
        ({"grid": {"completion.method": ["magic"]}}, 'grid."completion.method"'),
        # What the trial would find only when it builds the scene:
        ({"objects": [{"kind": "box", "size": [0.06, -0.05, 0.1]}]}, "objects[0]: box size y must be a positive"),
        ({"objects": [{"kind": "box", "size": [0.06, 0.05]}]}, "objects[0]: A box needs size = (x, y, z)"),
        ({"objects": [{"kind": "box", "size": [2.0, 2.0, 2.0]}]}, "larger than the table (0.8 x 1 m) at every yaw"),
        # A plate lying flat (its narrowest extent, 0.12 m, is its height) and a rod that fits no yaw:
        ({"objects": [{"kind": "box", "size": [2.0, 2.0, 0.12]}]}, "(2 x 2 m from above at its best yaw)"),
        ({"objects": [{"kind": "box", "size": [1.5, 0.05, 0.1]}]}, "larger than the table (0.8 x 1 m) at every yaw"),
        ({"objects": [{"kind": "ellipsoid", "size": [0.6, 0.45, 0.1]}]}, "larger than the table"),
        ({"grid": {"object.size": [[0.06, 0.05, 0.1], [1.5, 1.5, 0.1]]}}, 'grid."object.size" = (1.5, 1.5, 0.1)'),
        ({"objects": [{"kind": "ycb", "ycb_id": "999_nothing"}]}, "objects[0]: YCB "),
        ({"poses": 10**9}, "poses = 1000000000 must be an integer in [1, 100000]"),
        ({"poses": 50_000}, "trials (objects x grid points x poses x planners) is more than 100000"),
        ({"defaults": {"completion": {"method": "nope"}}}, "[defaults]: "),
        # A scenario given where a batch is wanted: the wrong kind of file, and what to run instead.
        ({"objects": None, "object": {"kind": "box", "size": [0.1] * 3}}, "a scenario file ([object]), not a batch"),
    ],
)
def test_malformed_batch_files_give_one_line_errors_naming_the_key(change: dict, names: str) -> None:
    data = {**SMALL, **change}
    data = {k: v for k, v in data.items() if v is not None}
    with pytest.raises(ScenarioError) as err:
        parse_batch(data, label="bad.toml", root=REPO / "scenarios")
    message = str(err.value)
    assert "\n" not in message and message.startswith("batch bad.toml: ")
    assert names in message


def test_batch_file_that_is_not_toml_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "b.toml"
    path.write_text("seed = = 3\n")
    with pytest.raises(ScenarioError, match=r"^batch b.toml: not valid TOML") as err:
        load_batch(path)
    assert "\n" not in str(err.value)


# -- store ------------------------------------------------------------------------------------------


def _results(n: int = 3) -> list[TrialResult]:
    return [_finish_like(u) for u in expand(small())[:n]]


def _finish_like(unit) -> TrialResult:
    return batch_fakes.fake_trial(unit.scenario, unit.trial, planner=unit.planner)


def test_store_round_trips_and_discards_a_half_written_last_line(tmp_path: Path) -> None:
    """Lines are read back equal; a torn last line is cut off (the file ends on a newline again)."""
    with ResultStore(tmp_path) as store:
        for r in _results(3):
            store.append(r)
    full = (tmp_path / "trials.jsonl").read_bytes()
    assert full.count(b"\n") == 3
    with open(tmp_path / "trials.jsonl", "ab") as fh:
        fh.write(_results(4)[3].to_json().encode()[:57])  # killed mid-write
    store = ResultStore(tmp_path)
    assert len(store) == 3 and store.discarded == 57
    assert [r.to_json() for r in store] == [r.to_json() for r in _results(3)]
    assert (tmp_path / "trials.jsonl").read_bytes() == full
    store.append(_results(4)[3])
    store.close()
    assert len(ResultStore(tmp_path)) == 4


def test_store_refuses_a_corrupt_middle_line_and_another_batch(tmp_path: Path) -> None:
    lines = [r.to_json() for r in _results(3)]
    lines[1] = lines[1][:20]
    (tmp_path / "trials.jsonl").write_text("\n".join(lines) + "\n")
    with pytest.raises(StoreError, match="line 2"):
        ResultStore(tmp_path)
    other = tmp_path / "other"
    store = ResultStore(other)
    meta = store.write_meta(small())
    assert meta["batch"]["n_trials"] == 8 and meta["provenance"]["quickgrasp_version"]
    assert len(meta["scenarios"]) == 2 and meta["provenance"]["packages"]["numpy"]
    assert store.write_meta(small()) == meta  # same batch: resume
    with pytest.raises(StoreError, match="another batch"):
        store.write_meta(small(seed=99))


# -- runner -----------------------------------------------------------------------------------------


def test_batch_of_8_on_2_workers_runs_each_trial_once_reusing_workers(tmp_path: Path) -> None:
    """Every unit lands once; a rerun runs nothing; 2 worker processes served all 8 trials."""
    store = ResultStore(tmp_path)
    summary = run_batch(small(), store, trial_fn=batch_fakes.fake_trial, workers=2)
    assert summary.ran == 8 and summary.skipped == 0 and not summary.interrupted
    assert sorted(r.key for r in store) == sorted(u.key for u in expand(small()))
    assert len({r.extra["pid"] for r in store}) <= 2
    assert all(r.extra["batch"]["object"] in ("carton", "can") for r in store)
    again = run_batch(small(), ResultStore(tmp_path), trial_fn=batch_fakes.fake_trial, workers=2)
    assert again.ran == 0 and again.skipped == 8
    assert len((tmp_path / "trials.jsonl").read_text().splitlines()) == 8


def test_workers_share_the_cpus_out_and_the_parent_environment_is_untouched(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Each of N workers caps its libraries' threads at cpus // N; the parent's own variables are unchanged."""
    from sim.trials.runner import worker_threads

    for name in ("OMP_NUM_THREADS", "LP_NUM_THREADS"):
        monkeypatch.delenv(name, raising=False)
    store = ResultStore(tmp_path)
    run_batch(expand(small())[:2], store, trial_fn=batch_fakes.env_trial, workers=2)
    expected = str(worker_threads(2))
    assert all(r.extra["threads"] == {"OMP_NUM_THREADS": expected, "LP_NUM_THREADS": expected} for r in store)
    assert "OMP_NUM_THREADS" not in os.environ


def test_trial_that_raises_is_recorded_and_the_others_finish(tmp_path: Path) -> None:
    store = ResultStore(tmp_path)
    run_batch(small(), store, trial_fn=batch_fakes.raising_trial, workers=2)
    assert len(store) == 8
    errors = [r for r in store if r.failure is FailureReason.ERROR]
    assert {(r.object, r.trial, r.planner) for r in errors} == {
        (u.scenario.object.name, 1, "quickgrasp") for u in expand(small())
    }
    assert all("ValueError: boom" in r.detail for r in errors)
    assert sum(r.detail == "fake trial" for r in store) == 6


def test_trial_past_its_time_limit_is_recorded_as_timeout(tmp_path: Path) -> None:
    store = ResultStore(tmp_path)
    t0 = time.monotonic()
    run_batch(small(), store, trial_fn=batch_fakes.hanging_trial, workers=2, timeout_s=1.5)
    assert time.monotonic() - t0 < 30
    assert len(store) == 8
    timeouts = [r for r in store if r.failure is FailureReason.TIMEOUT]
    assert {(r.trial, r.planner) for r in timeouts} == {(1, "quickgrasp")} and len(timeouts) == 2
    assert "1.5 s time limit" in timeouts[0].detail
    assert all(1.5 <= r.extra["batch"]["wall_s"] < 10 for r in timeouts)


def test_worker_killed_mid_trial_is_recorded_as_crashed_and_the_pool_recovers(tmp_path: Path) -> None:
    """os._exit and SIGKILL of the worker both become CRASHED; the other 4 trials still finish."""
    store = ResultStore(tmp_path)
    run_batch(small(), store, trial_fn=batch_fakes.exiting_trial, workers=2)
    assert len(store) == 8
    crashed = [r for r in store if r.failure is FailureReason.CRASHED]
    assert {(r.trial, r.planner) for r in crashed} == {(1, "quickgrasp"), (1, "sampler")} and len(crashed) == 4
    details = " ".join(r.detail for r in crashed)
    assert "exit status 3" in details and "SIGKILL" in details
    assert sum(r.detail == "fake trial" for r in store) == 4


def test_workers_that_die_before_starting_a_trial_stop_the_batch_without_blaming_a_trial(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A worker that cannot even load the trial function is not a CRASHED trial: after 3 such deaths in a
    row the batch stops with an error, and nothing is recorded."""
    from sim.errors import SimError

    monkeypatch.setenv("QG_FAKE_BROKEN_IMPORT", "1")
    store = ResultStore(tmp_path)
    with pytest.raises(SimError, match="before starting a trial"):
        run_batch(small(), store, trial_fn=batch_fakes.fake_trial, workers=1)
    assert len(store) == 0 and not (tmp_path / "trials.jsonl").exists()


def test_result_of_the_wrong_trial_is_an_error(tmp_path: Path) -> None:
    store = ResultStore(tmp_path)
    run_batch(expand(small())[:2], store, trial_fn=batch_fakes.wrong_trial, workers=1)
    assert [r.failure for r in store] == [FailureReason.ERROR] * 2
    assert "returned trial" in store.results[0].detail


_KILLED_SCRIPT = """
import sys
from sim.trials.batch import parse_batch
from sim.trials.runner import run_batch
from sim.trials.store import ResultStore
import batch_fakes, json
batch = parse_batch(json.loads(sys.argv[2]), label="small.toml")
store = ResultStore(sys.argv[1])
store.write_meta(batch)
run_batch(batch, store, trial_fn=batch_fakes.fake_trial, workers=2)
"""


def test_batch_killed_with_sigkill_and_resumed_ends_with_each_trial_once_and_the_same_results(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """SIGKILL the batch's whole process group mid-run (plus a torn last line), resume: 8 trials, each
    once, deterministic fields equal to an uninterrupted run's."""
    killed = tmp_path / "killed"
    env = {
        **os.environ,
        "QG_FAKE_SLEEP": "1.0",  # the batch must still be running when the kill lands, also on a loaded machine
        "PYTHONPATH": os.pathsep.join([str(REPO), str(HERE), os.environ.get("PYTHONPATH", "")]),
    }
    proc = subprocess.Popen(
        [sys.executable, "-c", _KILLED_SCRIPT, str(killed), json.dumps(SMALL)],
        env=env,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    trials = killed / "trials.jsonl"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if trials.exists() and trials.read_bytes().count(b"\n") >= 3:
            break
        if proc.poll() is not None:
            pytest.fail(f"batch ended early: {proc.stderr.read().decode()}")
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    done = trials.read_bytes().count(b"\n")
    assert 3 <= done < 8, done
    with open(trials, "ab") as fh:
        fh.write(b'{"scenario":"carton","seed":')  # as if the kill had torn a line
    monkeypatch.setenv("QG_FAKE_SLEEP", "0")
    store = ResultStore(killed)
    assert store.discarded > 0 and len(store) == done
    store.write_meta(small())
    resumed = run_batch(small(), store, trial_fn=batch_fakes.fake_trial, workers=2)
    assert resumed.skipped == done and resumed.ran == 8 - done
    lines = trials.read_text().splitlines()
    keys = [TrialResult.from_json(line).key for line in lines]
    assert len(lines) == 8 and len(set(keys)) == 8

    clean = ResultStore(tmp_path / "clean")
    run_batch(small(), clean, trial_fn=batch_fakes.fake_trial, workers=2)
    assert by_key(ResultStore(killed)) == by_key(clean)


# Ctrl-C as a terminal's foreground job gets it: a job started in the background by a shell without
# job control (`make test &`, a CI runner's) inherits SIGINT ignored, and the batch rightly keeps that.
_INTERRUPTED_SCRIPT = (
    "import signal\nsignal.signal(signal.SIGINT, signal.default_int_handler)\n"
    + _KILLED_SCRIPT.replace(
        "run_batch(batch, store, trial_fn=batch_fakes.fake_trial, workers=2)",
        "s = run_batch(batch, store, trial_fn=batch_fakes.fake_trial, workers=2)\n"
        "print(s.interrupted, s.ran, flush=True)",
    )
)


class _InterruptedWhileWriting(ResultStore):
    """A store whose first append is hit by Ctrl-C just after its line reached the disk."""

    hit = False

    def append(self, result: TrialResult) -> None:
        super().append(result)
        if not self.hit:
            self.hit = True
            os.kill(os.getpid(), signal.SIGINT)  # delivered before the next line of Python runs


@pytest.mark.parametrize("foreground", [True, False])
def test_ctrl_c_while_a_trial_is_written_counts_it(tmp_path: Path, monkeypatch, foreground) -> None:
    """Ctrl-C the moment a finished trial's line is on disk: in the foreground the run still counts it
    (the summary and the store agree) and the batch stops there; where SIGINT is ignored (a job started
    in the background, a CI runner's) it stays ignored and the batch runs to its end."""
    monkeypatch.setenv("QG_FAKE_SLEEP", "0")
    store = _InterruptedWhileWriting(tmp_path / "b")
    previous = signal.signal(signal.SIGINT, signal.default_int_handler if foreground else signal.SIG_IGN)
    try:
        summary = run_batch(small(), store, trial_fn=batch_fakes.fake_trial, workers=1)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert summary.interrupted is foreground
    assert summary.ran == len(ResultStore(tmp_path / "b")) == (1 if foreground else 8)
    assert sum(summary.failures.values()) == summary.ran


def test_ctrl_c_stops_the_batch_cleanly_keeping_finished_trials(tmp_path: Path) -> None:
    """SIGINT to the whole process group (as a terminal sends it): the batch returns promptly, reports the
    interruption, leaves no worker behind and a store whose every line is whole."""
    out = tmp_path / "b"
    env = {
        **os.environ,
        # Long enough that the batch is still running when the signal arrives on a loaded machine (with
        # 0.5 s trials a CI run beside another job once saw the batch finish first).
        "QG_FAKE_SLEEP": "1.5",
        "PYTHONPATH": os.pathsep.join([str(REPO), str(HERE), os.environ.get("PYTHONPATH", "")]),
    }
    proc = subprocess.Popen(
        [sys.executable, "-c", _INTERRUPTED_SCRIPT, str(out), json.dumps(SMALL)],
        env=env,
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    trials = out / "trials.jsonl"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (trials.exists() and trials.read_bytes().count(b"\n") >= 2):
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=20)
    interrupted, ran = stdout.split()
    assert proc.returncode == 0 and interrupted == "True" and 2 <= int(ran) < 8, (stdout, stderr)
    store = ResultStore(out)
    assert store.discarded == 0 and len(store) == int(ran)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:  # no process of the group is left (helpers exit with their parent)
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        left = subprocess.run(["ps", "-o", "pid,args", "-g", str(proc.pid)], capture_output=True, text=True).stdout
        pytest.fail(f"processes left behind:\n{left}")


def test_progress_prints_one_line_per_n_trials_off_a_terminal(tmp_path: Path) -> None:
    import io

    out = io.StringIO()
    progress = Progress(8, 0, stream=out, every=4, name="small")
    run_batch(small(), ResultStore(tmp_path), trial_fn=batch_fakes.fake_trial, workers=2, progress=progress)
    lines = out.getvalue().splitlines()
    assert len(lines) == 2 and lines[-1].startswith("small: 8/8 trials (100 %)")
    assert "trials/min" in lines[0] and "ETA" in lines[0]


def test_progress_on_a_terminal_is_a_bar_with_rate_and_eta() -> None:
    import io

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    out = Terminal()
    progress = Progress(8, 2, stream=out, name="small")
    for r in _results(3):
        progress(r)
    progress.close()
    text = out.getvalue()
    assert "small:" in text and "5/8" in text and ("trial/s" in text or "s/trial" in text)
    assert "<" in text  # tqdm's elapsed<remaining (the ETA)


def test_video_every_k_passes_a_path_to_every_kth_unit(tmp_path: Path) -> None:
    store = ResultStore(tmp_path)
    run_batch(small(), store, trial_fn=batch_fakes.fake_trial, workers=1, video_every=3)
    with_video = sorted(r.extra["batch"]["unit"] for r in store if r.extra["video"])
    assert with_video == [0, 3, 6]
    assert all(Path(r.extra["video"]).parent == tmp_path / "videos" for r in store if r.extra["video"])


def test_every_unit_is_offered_its_own_picture_path_and_only_drawn_ones_are_named(tmp_path: Path) -> None:
    """The trial function gets pictures/<unit>.png for every unit; a result names a picture only when its trial
    drew it and returned (not when it raised: that picture is removed), a stale one from an unfinished run is
    removed, and ``pictures=False`` (``--no-pictures``) offers none."""
    stale = tmp_path / "pictures" / "00000_carton_quickgrasp_pose0.png"
    stale.parent.mkdir()
    stale.write_bytes(b"old")
    store = ResultStore(tmp_path)
    run_batch(small(), store, trial_fn=batch_fakes.fake_trial, workers=1)
    paths = [Path(r.extra["picture_path"]) for r in store]
    assert len(set(paths)) == 8 and all(p.parent == tmp_path / "pictures" for p in paths)
    assert not stale.exists() and not any("picture" in r.extra for r in store)
    drawn = ResultStore(tmp_path / "drawn")
    run_batch(small(), drawn, trial_fn=batch_fakes.drawing_trial, workers=1)
    named = {(r.extra["batch"]["object"], r.trial, r.planner): r.extra.get("picture") for r in drawn}
    # pose 0 of each object drew and returned: named; pose 1 drew and raised: an error, its picture removed
    assert named[("carton", 0, "quickgrasp")] == "pictures/00000_carton_quickgrasp_pose0.png"
    assert named[("carton", 1, "quickgrasp")] is None and named[("carton", 0, "sampler")] is None
    assert sorted(p.name for p in (tmp_path / "drawn" / "pictures").iterdir()) == [
        "00000_carton_quickgrasp_pose0.png",
        "00004_can_quickgrasp_pose0.png",
    ]
    off = ResultStore(tmp_path / "off")
    run_batch(small(), off, trial_fn=batch_fakes.fake_trial, workers=1, pictures=False)  # --no-pictures
    assert all(r.extra["picture_path"] == "None" for r in off) and not (tmp_path / "off" / "pictures").exists()


@pytest.mark.slow
def test_a_real_batch_draws_the_failed_trials_only(tmp_path: Path) -> None:
    """A 100 mm cube (no grasp: wider than the 2F-85 every way) and the carton (lifted, held): the cube's
    result names its picture, a PNG in pictures/, and the report shows it; the carton has none."""
    spec = {**BOXES, "poses": 1, "planners": ["quickgrasp"], "objects": [
        {"name": "cube", "kind": "box", "size": [0.1, 0.1, 0.1], "density": 300.0},
        {"name": "carton", "kind": "box", "size": [0.06, 0.05, 0.12], "density": 300.0},
    ]}  # fmt: skip
    batch = parse_batch(spec, label="cube.toml", root=REPO / "scenarios")
    store = ResultStore(tmp_path)
    store.write_meta(batch)
    run_batch(batch, store, workers=1)
    by = {r.extra["batch"]["object"]: r for r in store}
    assert by["cube"].failure == FailureReason.NO_GRASP and by["carton"].ok
    assert by["cube"].extra["picture"] == "pictures/00000_cube_quickgrasp_pose0.png"
    assert (tmp_path / by["cube"].extra["picture"]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "picture" not in by["carton"].extra
    assert sorted(p.name for p in (tmp_path / "pictures").iterdir()) == ["00000_cube_quickgrasp_pose0.png"]
    from sim.trials.report import write_report

    paths = write_report(tmp_path)
    md, page = paths["report.md"].read_text(), paths["report.html"].read_text()
    assert "## The worst trials as the planner saw them" in md
    assert (
        "(pictures/00000_cube_quickgrasp_pose0.png)" in md and 'src="pictures/00000_cube_quickgrasp_pose0.png"' in page
    )
    assert md.count("![cube") == 1  # the held carton is not drawn


# -- Ray --------------------------------------------------------------------------------------------


def test_ray_backend_gives_the_same_results_as_the_local_backend(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A local Ray instance with 2 CPUs runs the same trial function into the same kind of store, and resumes
    a store the local backend started: only the missing trials run, and all equal the local run's."""
    pytest.importorskip("ray")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(REPO), str(HERE), os.environ.get("PYTHONPATH", "")]))
    local = ResultStore(tmp_path / "local")
    run_batch(small(), local, trial_fn=batch_fakes.raising_trial, workers=2)
    lines = (tmp_path / "local" / "trials.jsonl").read_text().splitlines()
    (tmp_path / "ray").mkdir()
    (tmp_path / "ray" / "trials.jsonl").write_text("\n".join(lines[:3]) + "\n")
    ray_store = ResultStore(tmp_path / "ray")
    summary = run_batch(small(), ray_store, trial_fn=batch_fakes.raising_trial, workers=2, backend="ray")
    assert summary.skipped == 3 and summary.ran == 5
    assert by_key(ResultStore(tmp_path / "ray")) == by_key(local)
    assert sum(r.failure is FailureReason.ERROR for r in ray_store) == 2


def test_batch_planners_are_the_trial_layers_planners() -> None:
    from sim.trials.batch import PLANNERS
    from sim.trials.planners import PLANNERS as REGISTERED

    assert set(PLANNERS) == set(REGISTERED)


# -- real trials (sim.trials.trial.run_trial) -----------------------------------------------------------

BOXES = {
    "name": "boxes",
    "seed": 21,
    "poses": 2,
    "planners": ["quickgrasp", "sampler"],
    "timeout_s": 300.0,
    "objects": [{"scenario": "box.toml"}],
}


@pytest.mark.slow
@pytest.mark.ci
def test_real_box_trials_on_2_workers_match_the_same_trials_run_in_process(tmp_path: Path) -> None:
    """4 procedural box trials through the worker pool: no runner failure, and each result equals (timings
    aside) run_trial called directly here: workers and their caches change nothing."""
    from sim.trials.trial import run_trial

    batch = parse_batch(BOXES, label="boxes.toml", root=REPO / "scenarios")
    store = ResultStore(tmp_path)
    store.write_meta(batch)
    summary = run_batch(batch, store, workers=2)
    assert summary.ran == 4
    assert not [r for r in store if r.failure in (FailureReason.ERROR, FailureReason.TIMEOUT, FailureReason.CRASHED)]
    assert all(r.total_s and r.perception_s and r.plan_ms for r in store)
    for unit in expand(batch)[:2]:
        direct = run_trial(unit.scenario, unit.trial, planner=unit.planner)
        stored = next(r for r in store if r.key == unit.key)
        assert {k: v for k, v in direct.to_dict().items() if k not in _VOLATILE} == {
            k: v for k, v in stored.to_dict().items() if k not in _VOLATILE
        }
    from sim.trials.report import write_report

    paths = write_report(tmp_path)
    assert "box" in paths["report.md"].read_text()


@pytest.mark.slow
def test_real_batch_sigkilled_and_resumed_equals_an_uninterrupted_run(tmp_path: Path) -> None:
    """The CLI on 8 real box trials, SIGKILLed after 2 results, resumed by the same command: 8 trials once,
    equal to an uninterrupted run; the Ray backend on the same batch gives the same results too."""
    pytest.importorskip("ray")
    path = tmp_path / "boxes.toml"
    path.write_text(
        textwrap.dedent(f"""
        name = "boxes"
        seed = 21
        poses = 4
        planners = ["quickgrasp", "sampler"]
        [[objects]]
        scenario = "{REPO / "scenarios" / "box.toml"}"
    """)
    )
    killed = tmp_path / "killed"
    command = [sys.executable, "-m", "sim.cli", "batch", str(path), "--out", str(killed), "--workers", "2"]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        command, env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    trials = killed / "trials.jsonl"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if trials.exists() and trials.read_bytes().count(b"\n") >= 2:
            break
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    assert trials.read_bytes().count(b"\n") < 8
    assert subprocess.run(command, env=env, capture_output=True, timeout=600).returncode == 0
    keys = [TrialResult.from_json(line).key for line in trials.read_text().splitlines()]
    assert len(keys) == 8 and len(set(keys)) == 8
    clean = ResultStore(tmp_path / "clean")
    batch = load_batch(path)
    run_batch(batch, clean, workers=2)
    assert by_key(ResultStore(killed)) == by_key(clean)
    ray_store = ResultStore(tmp_path / "ray")
    env_path = os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = env_path
    try:
        run_batch(batch, ray_store, workers=2, backend="ray")
    finally:
        if old is None:
            os.environ.pop("PYTHONPATH")
        else:
            os.environ["PYTHONPATH"] = old
    assert by_key(ray_store) == by_key(clean)


# -- one writer, read-only reports, foreign lines -----------------------------------------------------


def test_one_batch_at_a_time_writes_a_folder(tmp_path: Path) -> None:
    """A second store locking the same folder is refused before it reads anything (a second batch
    would run every trial again, and could cut off the line the first is writing); closing the first
    releases it."""
    with ResultStore(tmp_path) as store:
        store.append(_results(1)[0])
    first = ResultStore(tmp_path, lock=True)
    with open(tmp_path / "trials.jsonl", "ab") as fh:
        fh.write(_results(2)[1].to_json().encode()[:30])  # the first batch, writing its next line
    with pytest.raises(StoreError, match="another batch is writing to"):
        ResultStore(tmp_path, lock=True)
    assert (tmp_path / "trials.jsonl").read_bytes().endswith(_results(2)[1].to_json().encode()[:30])
    first.close()
    ResultStore(tmp_path, lock=True).close()


def test_a_report_reads_without_changing_the_folder(tmp_path: Path) -> None:
    """A read-only store skips a half-written last line instead of cutting it off, and takes no trial."""
    with ResultStore(tmp_path) as store:
        for r in _results(2):
            store.append(r)
    with open(tmp_path / "trials.jsonl", "ab") as fh:
        fh.write(_results(3)[2].to_json().encode()[:40])  # a batch writing its next line
    before = (tmp_path / "trials.jsonl").read_bytes()
    store = ResultStore(tmp_path, read_only=True)
    assert len(store) == 2 and store.discarded == 40
    assert (tmp_path / "trials.jsonl").read_bytes() == before
    with pytest.raises(StoreError, match="read-only"):
        store.append(_results(3)[2])


def test_a_corrupt_batch_json_is_one_line(tmp_path: Path) -> None:
    (tmp_path / "batch.json").write_text('{"batch": ')
    with pytest.raises(StoreError, match=r"batch.json is not valid JSON .*move the folder away") as err:
        _ = ResultStore(tmp_path).meta
    assert "\n" not in str(err.value)


def test_a_batch_refuses_a_folder_holding_another_batchs_lines(tmp_path: Path, capsys) -> None:
    """Lines appended from another batch are found before any trial runs (not counted as 'N+4 of N')."""
    from sim.trials.batch_cli import BatchArgs, batch_command

    path = tmp_path / "small.toml"
    path.write_text(
        'name = "mini"\nseed = 3\nposes = 1\n[[objects]]\nkind = "box"\nsize = [0.06, 0.05, 0.12]\n'
        '[objects.completion]\nmethod = "oracle"\noracle_points = 512\n'
    )
    out = tmp_path / "out"
    store = ResultStore(out)
    store.write_meta(load_batch(path))
    store.append(_results(1)[0])  # a trial of SMALL's batch, not of mini's
    store.close()
    with pytest.raises(StoreError, match=r"holds 1 trial\(s\) that are not of this batch"):
        batch_command(BatchArgs(path, out, workers=1))
    ResultStore(out, lock=True).close()  # the refused batch let its lock go


def test_a_batch_refuses_a_folder_another_batch_is_writing(tmp_path: Path) -> None:
    from sim.trials.batch_cli import BatchArgs, batch_command

    path = tmp_path / "small.toml"
    path.write_text('seed = 3\n[[objects]]\nkind = "box"\nsize = [0.06, 0.05, 0.12]\n')
    out = tmp_path / "out"
    out.mkdir()
    with ResultStore(out, lock=True), pytest.raises(StoreError, match="another batch is writing to"):
        batch_command(BatchArgs(path, out, workers=1))
    assert not (out / "batch.json").exists()


@pytest.mark.parametrize("seconds, text", [(59.9, "00:00:59"), (3 * 86400 + 3661, "3 d 01:01:01")])
def test_the_progress_eta_counts_days(seconds: float, text: str) -> None:
    from sim.trials.runner import _duration

    assert _duration(seconds) == text


def test_more_local_workers_than_cpus_is_warned_about(tmp_path: Path, capsys, monkeypatch) -> None:
    from sim.trials import batch_cli

    monkeypatch.setattr(batch_cli, "_default_workers", lambda: 2)
    path = tmp_path / "b.toml"
    path.write_text('seed = 3\n[[objects]]\nkind = "box"\nsize = [0.06, 0.05, 0.12]\n')
    with ResultStore(tmp_path / "out", lock=True), pytest.raises(StoreError):  # stops before any trial
        batch_cli.batch_command(batch_cli.BatchArgs(path, tmp_path / "out", workers=8))
    assert "warning: --workers 8 on 2 CPUs" in capsys.readouterr().err
