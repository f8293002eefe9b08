"""`quickgrasp-sim run` stopped by Ctrl-C or SIGTERM keeps and summarises the trials that finished,
says what is left, and exits 130; stopped before any, it leaves the folder as it was."""

from __future__ import annotations

import json
from pathlib import Path

import batch_fakes
import pytest

import sim.trials.trial
from sim.cli import main

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def _stopping_after(n: int):
    """A fake trial that is interrupted when trial ``n`` starts."""

    def trial(scenario, index, *, planner="quickgrasp", video=None, status=None):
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


def test_overwrite_leaves_no_video_of_the_earlier_run(tmp_path, monkeypatch):
    monkeypatch.setattr(sim.trials.trial, "run_trial", _stopping_after(99))
    out = tmp_path / "run"
    out.mkdir()
    (out / "trials.jsonl").write_text("")
    (out / "trial_006.mp4").write_bytes(b"old")
    assert main(["run", str(SCENARIOS / "box.toml"), "--out", str(out), "--overwrite"]) == 0
    assert not (out / "trial_006.mp4").exists()


@pytest.mark.parametrize("seconds, text", [(59.9, "00:00:59"), (3 * 86400 + 3661, "3 d 01:01:01")])
def test_the_eta_counts_days(seconds, text):
    from sim.trials.runner import _duration

    assert _duration(seconds) == text
