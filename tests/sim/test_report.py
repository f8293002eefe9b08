"""Batch reports: every object and planner present, only valid images, self-contained HTML, a CSV row per trial,
Wilson intervals with known values, and re-run commands that point at the trial's exact scenario."""

from __future__ import annotations

import base64
import csv
import io
import re
from pathlib import Path

import batch_fakes
import numpy as np
import pytest

from sim.errors import SimError
from sim.scenario import load_scenario, scenario_digest
from sim.trials.batch import parse_batch
from sim.trials.report import FIGURES, wilson_interval, write_report
from sim.trials.runner import run_batch
from sim.trials.store import ResultStore

FIXTURE = {
    "name": "fixture",
    "description": "report test",
    "seed": 5,
    "poses": 3,
    "planners": ["quickgrasp", "sampler"],
    "objects": [
        {"name": "carton", "kind": "box", "size": [0.06, 0.05, 0.12]},
        {"name": "can", "kind": "cylinder", "size": [0.033, 0.1]},
        {"name": "egg", "kind": "ellipsoid", "size": [0.045, 0.035, 0.025]},
    ],
    "grid": {"object.friction": [0.6, 1.0]},
}


@pytest.fixture(scope="module")
def batch_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("batch")
    batch = parse_batch(FIXTURE, label="fixture.toml")
    store = ResultStore(root)
    store.write_meta(batch, command=["quickgrasp-sim", "batch", "fixture.toml", "--out", str(root)])
    run_batch(batch, store, trial_fn=batch_fakes.raising_trial, workers=1)
    store.close()
    write_report(root)
    return root


def _decode_png(data: bytes) -> np.ndarray:
    import matplotlib.image

    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return matplotlib.image.imread(io.BytesIO(data), format="png")


def test_wilson_interval_matches_known_values() -> None:
    np.testing.assert_allclose(wilson_interval(5, 10), (0.2366, 0.7634), atol=1e-4)
    np.testing.assert_allclose(wilson_interval(0, 10), (0.0, 0.2775), atol=1e-4)
    np.testing.assert_allclose(wilson_interval(10, 10), (0.7225, 1.0), atol=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_report_names_every_object_and_planner(batch_dir: Path) -> None:
    md = (batch_dir / "report.md").read_text()
    page = (batch_dir / "report.html").read_text()
    for text in (md, page):
        for label in ("carton", "can", "egg"):
            for friction in ("0.6", "1.0"):
                assert f"{label} [object.friction={friction}]" in text
        for planner in ("quickgrasp", "sampler"):
            assert planner in text
        assert "error" in text  # the raising trials are reported as such
    assert "| quickgrasp | 18 |" in md and "| sampler | 18 |" in md


def test_report_images_are_valid_pngs_and_the_html_is_self_contained(batch_dir: Path) -> None:
    page = (batch_dir / "report.html").read_text()
    srcs = re.findall(r'src="([^"]+)"', page)
    assert len(srcs) == len(FIGURES)
    assert all(s.startswith("data:image/png;base64,") for s in srcs)
    assert not re.search(r'(href|src)="(https?:|//|[^d#])', page)  # nothing to fetch
    for src in srcs:
        image = _decode_png(base64.b64decode(src.split(",", 1)[1]))
        assert image.ndim == 3 and image.shape[0] >= 300 and image.shape[1] >= 500
    for name in FIGURES:
        image = _decode_png((batch_dir / "figures" / name).read_bytes())
        assert image.std() > 0.01  # not blank
    assert re.findall(r"!\[[^]]*\]\(([^)]+)\)", (batch_dir / "report.md").read_text()) == [
        f"figures/{n}" for n in FIGURES
    ]


def test_csv_has_one_row_per_trial(batch_dir: Path) -> None:
    with open(batch_dir / "trials.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 36
    assert {r["planner"] for r in rows} == {"quickgrasp", "sampler"}
    assert {r["failure"] for r in rows} >= {"", "error"}
    assert all(r["lifted"] in ("True", "False") for r in rows)


def test_rerun_command_points_at_the_trials_own_scenario(batch_dir: Path) -> None:
    """The worst trials' commands name a scenario file written at batch start whose digest is the trial's."""
    md = (batch_dir / "report.md").read_text()
    commands = re.findall(r"`(quickgrasp-sim run [^`]+)`", md)
    assert len(commands) == 10
    digests = {r.scenario_digest for r in ResultStore(batch_dir)}
    for command in commands:
        parts = command.split()
        scenario = load_scenario(parts[2])
        assert scenario_digest(scenario) in digests
        assert "--video" in parts and parts[parts.index("--trials") + 1] == "1"
    assert "commit" in md and "root seed**: 5" in md


def test_report_of_an_empty_folder_says_what_to_run(tmp_path: Path) -> None:
    with pytest.raises(SimError, match="quickgrasp-sim batch"):
        write_report(tmp_path)
