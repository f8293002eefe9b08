"""scripts/reproduce_table1.py end to end on two YCB objects, and the Table I library's invariants."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from quickgrasp.table1 import PAPER_TABLE1, Table1Config, contact_spread, run_table1
from quickgrasp.ycb import ycb_objects

REPO = Path(__file__).resolve().parents[2]
OBJECTS = ("061_foam_brick", "056_tennis_ball")

pytestmark = pytest.mark.skipif(
    not set(OBJECTS) <= set(ycb_objects()), reason="YCB meshes not found (set QUICKGRASP_YCB)"
)


def _script():
    spec = importlib.util.spec_from_file_location("reproduce_table1", REPO / "scripts" / "reproduce_table1.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while the script loads
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    out = tmp_path_factory.mktemp("table1")
    code = _script().main(
        [
            "--objects",
            *OBJECTS,
            "--out",
            str(out),
            "--runs",
            "3",
            "--trials",
            "50",
            "--no-progress",
            "--ceiling-samples",
            "300",
            "--resamples",
            "3",
        ]
    )
    return code, out


@pytest.mark.slow
@pytest.mark.ci
def test_script_writes_both_grippers_tables(table) -> None:
    """Exit 0; table1.md has the paper's layout and numbers and names the gripper; table1.json holds
    robust FC in [0, 1] at σ = 2, 5, 10 mm and the stress σ, for both planners and both grippers."""
    code, out = table
    assert code == 0
    md = (out / "table1.md").read_text()
    data = json.loads((out / "table1.json").read_text())
    assert set(data) == {"3f-pinch", "2f85"}
    assert "3-finger gripper in pinch mode" in md and "2f85 variant" in md
    assert "σ=2 mm ours" in md and "Stress" in md
    # The paper's own numbers beside ours: the foam brick's (paper ours | paper GPD) at each σ.
    brick = next(line for line in md.splitlines() if line.startswith("| Foam Brick | ") and "paper" not in line)
    assert brick.count("| 1.00 | 0.996 |") == 2 and "| 0.99 | 0.986 |" in brick
    for gripper, result in data.items():
        setup = result["setup"]
        assert setup["gripper"] == gripper
        assert setup["closure_test"] == "hull"
        assert setup["contact_model_eval"] == ("point" if gripper == "3f-pinch" else "soft")
        assert [r["object"] for r in result["objects"]] == list(OBJECTS)
        for row in result["objects"]:
            diag = row["bbox_diagonal_m"]
            np.testing.assert_allclose(row["sigmas_m"], [0.002, 0.005, 0.01, 0.02 * diag, 0.05 * diag, 0.1 * diag])
            ours = next(iter(row["ours"].values()))
            base = row["baseline"]
            assert ours["status"] == "ok"
            assert ours["contact_model"] in ("pinch3", "point", "soft") and ours["cost"] in ("paper", "sum", "max")
            for entry in (ours, base):
                for key in ("mm", "rel"):
                    values = entry[key]["robust_fc"]
                    assert len(values) == 3 and all(0.0 <= v <= 1.0 for v in values)
                assert entry["plan_ms"] > 0
            k = 3 if gripper == "3f-pinch" else 2
            assert np.asarray(ours["contacts"]).shape == (k, 3)
            best = row["best_achievable"]["mm"]
            assert len(best) == 3 and all(0.0 <= b <= 1.0 for b in best)
            assert np.asarray(row["best_achievable"]["detail"][0]["contacts"]).shape == (k, 3)
            for label in ("floating", "table"):
                assert row["resampled"][label]["runs"] == 3
                assert 0 <= row["resampled"][label]["found"] <= 3
        summary = result["summary"]["ceiling"]
        assert 0 <= summary["at_target"] <= summary["cells"]
    assert "ours / best" in md and "Stability under resampling" in md


@pytest.mark.slow
@pytest.mark.ci
def test_ours_repeats_exactly_and_the_sampler_does_not(table) -> None:
    """Repeatability as a result: our top grasp is bit-identical over runs (spread 0); the
    sampler's top grasp moves between seeds (spread > 0)."""
    _, out = table
    data = json.loads((out / "table1.json").read_text())
    for result in data.values():
        for row in result["objects"]:
            ours = next(iter(row["ours"].values()))
            assert ours["repeatable"] is True and ours["spread_m"] == 0.0
            assert row["baseline"]["repeatable"] is False and row["baseline"]["spread_m"] > 0.0


def test_table_is_deterministic_and_seeded() -> None:
    """Same seed: identical numbers; another seed: other clouds, perturbations and sampler seeds."""
    cfg = Table1Config(
        objects=("056_tennis_ball",),
        sigmas_mm=(10.0,),
        sigmas_rel=(),
        trials=30,
        runs=2,
        extra_tests=(),
        cloud_points=8000,
        reference_points=20000,
        ceiling_samples=200,
        resamples=2,
    )
    a = run_table1(cfg)["objects"][0]
    b = run_table1(cfg)["objects"][0]
    c = run_table1(cfg.__class__(**{**cfg.__dict__, "seed": 1}))["objects"][0]
    for row in (a, b, c):
        assert row["ours"]["default"]["status"] == "ok"
    assert a["ours"]["default"]["mm"] == b["ours"]["default"]["mm"]
    assert a["baseline"]["mm"] == b["baseline"]["mm"]
    assert a["ours"]["default"]["contacts"] == b["ours"]["default"]["contacts"]
    assert a["ours"]["default"]["contacts"] != c["ours"]["default"]["contacts"]
    assert a["best_achievable"] == b["best_achievable"] and a["resampled"] == b["resampled"]
    assert a["best_achievable"]["detail"][0]["contacts"] != c["best_achievable"]["detail"][0]["contacts"]


def test_contact_spread_matches_fingers_in_either_order() -> None:
    """Spread: 0 for identical grasps and for a two-finger grasp listed in swapped order; else the
    largest contact displacement [m]."""
    g = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0]])
    assert contact_spread([g, g.copy()]) == 0.0
    assert contact_spread([g, g[::-1]]) == 0.0
    moved = g + np.array([[0.0, 0.003, 0.0], [0.0, 0.0, 0.004]])
    assert contact_spread([g, g, moved]) == pytest.approx(0.004)


def test_unknown_object_is_a_clear_error(tmp_path, capsys) -> None:
    """A YCB id that is not there: exit 2 and a one-line error naming the known objects."""
    code = _script().main(["--objects", "999_unicorn", "--out", str(tmp_path), "--no-progress"])
    assert code == 2
    err = capsys.readouterr().err
    assert "999_unicorn" in err and "061_foam_brick" in err


def test_paper_numbers_are_the_published_table() -> None:
    """Spot checks of the copied Table I: 16 objects, the clamp has no 'Ours' entry."""
    assert len(PAPER_TABLE1) == 16
    assert PAPER_TABLE1["050_medium_clamp"]["ours"] is None
    assert PAPER_TABLE1["012_strawberry"]["ours"] == (0.18, 0.19, 0.17)
    assert PAPER_TABLE1["048_hammer"]["gpd"] == (0.578, 0.848, 0.928)
