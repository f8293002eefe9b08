"""One exception tree: bad configuration values are ConfigErrors (ScenarioErrors, exit 2), a wrong RNG type is a
TypeError of the package's own tree everywhere, and the exit code follows the error class."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from quickgrasp.errors import InputError, InputTypeError
from quickgrasp.exitcodes import EXIT_BAD_INPUT, EXIT_FAILURE
from sim.errors import (
    AssetError,
    ConfigError,
    DownloadError,
    OutputError,
    ScenarioError,
    SceneError,
    SimError,
    SimTypeError,
    UnstableError,
    exit_code,
)
from sim.execution.ik import IKConfig
from sim.execution.motion import MotionLimits
from sim.execution.rollout import Disturbance, RolloutConfig
from sim.perception.completion import CompletionConfig
from sim.perception.depth_noise import DepthNoise, apply_depth_noise
from sim.world.objects import ObjectSpec, make_object
from sim.world.scene import CameraMount, SceneSpec

BAD_CONFIGS = {
    "ObjectSpec": lambda: ObjectSpec("box", (0.05, 0.05, 0.05), friction=-1.0),
    "SceneSpec": lambda: SceneSpec(timestep=0.01),
    "CameraMount": lambda: CameraMount("c", (0, 0, 1), (1, 0, 0, 0), 190.0, 848, 480),
    "CompletionConfig": lambda: CompletionConfig(views=1),
    "DepthNoise": lambda: DepthNoise(min_range=2.0, max_range=1.0),
    "RolloutConfig": lambda: RolloutConfig(max_grasps=0),
    "Disturbance": lambda: Disturbance(kind="earthquake"),
    "IKConfig": lambda: IKConfig(max_iterations=0),
    "MotionLimits": lambda: MotionLimits(min_duration=-1.0),
}


@pytest.mark.parametrize("name", sorted(BAD_CONFIGS))
def test_a_bad_configuration_value_is_a_config_error_and_bad_input(name: str) -> None:
    with pytest.raises(ConfigError) as info:
        BAD_CONFIGS[name]()
    assert isinstance(info.value, ScenarioError) and exit_code(info.value) == EXIT_BAD_INPUT


def test_a_wrong_rng_type_is_the_same_type_error_everywhere() -> None:
    """A seed or a legacy RandomState where a Generator is needed: SimTypeError (a SimError and a TypeError)."""
    obj = make_object(ObjectSpec("box", (0.05, 0.05, 0.05)))
    calls = [
        lambda rng: obj.sample_surface(10, rng),
        lambda rng: apply_depth_noise(np.ones((4, 4), np.float32), 100.0, rng, DepthNoise()),
    ]
    for call in calls:
        for wrong in (0, np.random.RandomState(0)):
            with pytest.raises(SimTypeError, match="numpy.random.Generator"):
                call(wrong)
    from quickgrasp.baselines import sample_grasps
    from quickgrasp.shapes import box

    with pytest.raises(InputTypeError, match="numpy.random.Generator"):
        sample_grasps(box().points, rng=0)  # type: ignore[arg-type]
    assert issubclass(SimTypeError, TypeError) and issubclass(InputTypeError, TypeError)


def test_the_exit_code_follows_the_error_class() -> None:
    bad_input = [ScenarioError("x"), AssetError("x"), SceneError("x"), OutputError("x"), InputError("x")]
    assert all(exit_code(e) == EXIT_BAD_INPUT for e in bad_input)
    assert exit_code(DownloadError("x")) == EXIT_FAILURE and exit_code(SimError("x")) == EXIT_FAILURE
    assert exit_code(UnstableError("x")) == EXIT_BAD_INPUT  # a SceneError: the scene cannot be simulated as asked
    assert not issubclass(OutputError, ScenarioError)  # refusing to overwrite is not a bad scenario


def test_run_trials_refuses_an_unusable_out_folder_before_any_trial(tmp_path):
    """A Python caller of run_trials gets the testbed's OutputError (exit 2) with the CLI's wording:
    a file where the folder should be, a folder under a file, and a file system that takes no file
    (the probe writes and removes one: permission bits alone say yes to root)."""
    from sim.scenario import load_scenario
    from sim.trials.run import run_trials

    scenario = load_scenario(Path(__file__).resolve().parents[2] / "scenarios" / "box.toml")
    a_file = tmp_path / "taken.txt"
    a_file.write_text("x")
    cases = {
        a_file: "is a file, but a folder is wanted",
        a_file / "sub": "is a file, so no folder can be",
        "/proc/quickgrasp-out": "nothing can be written in /proc",
    }
    for out, message in cases.items():
        with pytest.raises(OutputError, match=message) as info:
            run_trials(scenario, range(3), out=out)
        assert exit_code(info.value) == EXIT_BAD_INPUT
    assert a_file.read_text() == "x" and sorted(p.name for p in tmp_path.iterdir()) == ["taken.txt"]
