"""`quickgrasp-sim run` stopped by Ctrl-C or SIGTERM keeps and summarises the trials that finished,
says what is left, and exits 130; stopped before any, it leaves the folder as it was."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import batch_fakes

import sim.trials.trial
from sim.cli import main

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def _stopping_after(n: int):
    """A fake trial that is interrupted when trial ``n`` starts."""

    def trial(scenario, index, *, planner="quickgrasp", video=None, picture=None, status=None):
        if index == n:
            raise KeyboardInterrupt
        return batch_fakes.fake_trial(scenario, index, planner=planner, video=video)

    return trial


def test_an_interrupted_run_keeps_the_finished_trials(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sim.trials.trial, "run_trial", _stopping_after(5))
    out = tmp_path / "run"
    assert main(["run", str(SCENARIOS / "box.toml"), "--out", str(out), "--trials", "6", "--first", "2"]) == 130
    lines = (out / "trials.jsonl").read_text().splitlines()
    assert [json.loads(line)["trial"] for line in lines] == [2, 3, 4]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trials"] == 3 and summary["not_run"] == [5, 6, 7]
    err = capsys.readouterr().err
    assert "interrupted after 3 of 6 trials; the rest: --first 5 --trials 3" in err and "Traceback" not in err


def test_a_run_interrupted_before_any_trial_leaves_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sim.trials.trial, "run_trial", _stopping_after(0))
    out = tmp_path / "run"
    assert main(["run", str(SCENARIOS / "box.toml"), "--out", str(out), "--trials", "2"]) == 130
    assert not (out / "trials.jsonl").exists() and not (out / "summary.json").exists()
    assert capsys.readouterr().err.strip().splitlines()[-1] == "quickgrasp-sim: interrupted"


def test_overwrite_leaves_no_video_or_picture_of_the_earlier_run(tmp_path, monkeypatch):
    monkeypatch.setattr(sim.trials.trial, "run_trial", _stopping_after(99))
    out = tmp_path / "run"
    out.mkdir()
    (out / "trials.jsonl").write_text("")
    (out / "trial_006.mp4").write_bytes(b"old")
    (out / "trial_006_grasp.png").write_bytes(b"old")
    assert main(["run", str(SCENARIOS / "box.toml"), "--out", str(out), "--overwrite"]) == 0
    assert not (out / "trial_006.mp4").exists() and not (out / "trial_006_grasp.png").exists()


def test_sigterm_stops_a_run_as_ctrl_c_does(tmp_path, monkeypatch, capsys):
    """`kill PID` while trial 1 runs: trial 0 is kept, exit 130, and SIGTERM's handler is restored."""

    def trial(scenario, index, *, planner="quickgrasp", video=None, picture=None, status=None):
        if index == 1:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)  # the handler raises before this ends
        return batch_fakes.fake_trial(scenario, index, planner=planner, video=video)

    monkeypatch.setattr(sim.trials.trial, "run_trial", trial)
    before = signal.getsignal(signal.SIGTERM)
    out = tmp_path / "run"
    assert main(["run", str(SCENARIOS / "box.toml"), "--out", str(out), "--trials", "3"]) == 130
    assert len((out / "trials.jsonl").read_text().splitlines()) == 1
    assert signal.getsignal(signal.SIGTERM) is before


def test_an_overwrite_interrupted_before_any_trial_leaves_no_results(tmp_path, monkeypatch):
    """The earlier run's results are replaced: stopped before the first new trial, none of them is left."""
    monkeypatch.setattr(sim.trials.trial, "run_trial", _stopping_after(0))
    out = tmp_path / "run"
    out.mkdir()
    for name in ("trials.jsonl", "summary.json", "trial_000.mp4"):
        (out / name).write_text("old")
    assert main(["run", str(SCENARIOS / "box.toml"), "--out", str(out), "--overwrite"]) == 130
    assert sorted(p.name for p in out.iterdir()) == []


def test_no_pictures_offers_the_trials_no_picture_path(tmp_path, monkeypatch):
    """`run` offers each trial out/trial_NNN_grasp.png, and with --no-pictures nothing."""
    offered = []

    def trial(scenario, index, *, planner="quickgrasp", video=None, picture=None, status=None):
        offered.append(picture)
        return batch_fakes.fake_trial(scenario, index, planner=planner, video=video)

    monkeypatch.setattr(sim.trials.trial, "run_trial", trial)
    assert main(["run", str(SCENARIOS / "box.toml"), "--out", str(tmp_path / "a"), "--trials", "2"]) == 0
    assert offered == [tmp_path / "a" / "trial_000_grasp.png", tmp_path / "a" / "trial_001_grasp.png"]
    offered.clear()
    assert main(["run", str(SCENARIOS / "box.toml"), "--out", str(tmp_path / "b"), "--no-pictures"]) == 0
    assert offered == [None]


def test_a_run_whose_first_trial_finds_bad_input_leaves_no_empty_results(tmp_path, monkeypatch, capsys):
    """A missing mesh found by the first trial: exit 2, one line, and no empty trials.jsonl to refuse a rerun."""
    from sim.errors import ScenarioError

    def trial(scenario, index, *, planner="quickgrasp", video=None, picture=None, status=None):
        raise ScenarioError("YCB folder /nowhere does not exist")

    monkeypatch.setattr(sim.trials.trial, "run_trial", trial)
    out = tmp_path / "run"
    assert main(["run", str(SCENARIOS / "box.toml"), "--out", str(out), "--trials", "2"]) == 2
    assert not (out / "trials.jsonl").exists()
    assert capsys.readouterr().err.strip().splitlines()[-1].startswith("quickgrasp-sim: error: YCB folder")
