"""The testbed benchmark's result: bench_sim.json's keys as before the records (MUJOCO_GL, pad_normal_force_N),
and read back to the same record and bytes."""

from __future__ import annotations

import json

import pytest

from quickgrasp.errors import InputError
from sim.trials.benchmark import BenchConfig, BenchMachine, BenchResult, ClosedGrasp


def _result() -> BenchResult:
    return BenchResult(
        compile_s={"box_first_in_process": 0.25, "box": 0.125, "006_mustard_bottle": 0.5},
        physics_us_per_step={"box_resting_gripper_open": 50.0, "gripper_closed_on_box": 60.5},
        render_ms_per_frame={"rgb": 10.0, "depth": 9.5, "seg": 9.0},
        grasp=ClosedGrasp(
            slip_mm_per_s_held=0.0375, pad_normal_force_n=92.25, contacts=12.0, realtime_factor_closed=33.0
        ),
        machine=BenchMachine(
            cpu="Xeon", cores="2", python="3.11.7", mujoco="4.0.1", mujoco_gl="osmesa", platform="Linux"
        ),
        config=BenchConfig(steps=20, repeats=1, width=64, height=48, frames=1, ycb_id=None),
    )


def test_json_keys_and_round_trip() -> None:
    result = _result()
    text = json.dumps(result.to_json(), indent=2)
    data = json.loads(text)
    assert list(data) == ["compile_s", "physics_us_per_step", "render_ms_per_frame", "grasp", "machine", "config"]
    assert list(data["grasp"]) == ["slip_mm_per_s_held", "pad_normal_force_N", "contacts", "realtime_factor_closed"]
    assert data["machine"]["MUJOCO_GL"] == "osmesa" and "mujoco_gl" not in data["machine"]
    assert data["config"] == {"steps": 20, "repeats": 1, "width": 64, "height": 48, "frames": 1, "ycb_id": None}
    back = BenchResult.from_json(data)
    assert back == result and json.dumps(back.to_json(), indent=2) == text


def test_a_malformed_result_names_the_bad_value() -> None:
    data = _result().to_json()
    del data["machine"]["MUJOCO_GL"]
    with pytest.raises(InputError, match=r"bench_sim\.json\.machine lacks 'MUJOCO_GL'"):
        BenchResult.from_json(data)
