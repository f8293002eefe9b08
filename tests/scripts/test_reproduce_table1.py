"""scripts/reproduce_table1.py end to end on two YCB objects, and the Table I library's invariants."""

from __future__ import annotations

import functools
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from quickgrasp.config import COSTS
from quickgrasp.contact_models import GRIPPER_CONTACT_MODELS
from quickgrasp.exitcodes import EXIT_BAD_INPUT
from quickgrasp.table1 import PAPER_TABLE1, Table1Config, _fmt, contact_spread, run_table1, table1_markdown
from quickgrasp.ycb import PAPER_OBJECTS, ycb_objects

REPO = Path(__file__).resolve().parents[2]
OBJECTS = ("061_foam_brick", "056_tennis_ball")

needs_ycb = pytest.mark.skipif(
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


@needs_ycb
@pytest.mark.slow
@pytest.mark.ci
def test_script_writes_both_grippers_tables(table) -> None:
    """Exit 0; table1.md has the paper's layout and numbers and names the gripper; table1.json holds
    robust FC in [0, 1] at σ = 2, 5, 10 mm and the stress σ, for both planners and both grippers."""
    code, out = table
    assert code == 0
    md = (out / "table1.md").read_text()
    # The pictures the markdown links, each a PNG.
    grippers = ("3f-pinch", "2f85")
    tiles = [f"table1_{kind}_{g}.png" for kind in ("grasps", "resampled") for g in grippers]
    for name in ("table1.png", "table1_stability.png", *tiles):
        assert (out / name).read_bytes()[:4] == b"\x89PNG" and f"]({name})" in md
    data = json.loads((out / "table1.json").read_text())
    assert set(data) == {"3f-pinch", "2f85"}
    assert "3-finger gripper in pinch mode" in md and "2f85 variant" in md
    assert "σ=2 mm ours" in md and "Stress" in md
    # The paper's own numbers stand beside ours, in the row of their object: each σ's cell group
    # ends with PAPER_TABLE1's (ours, GPD) pair, as the table formats it.
    for oid in OBJECTS:
        paper = PAPER_TABLE1[oid]
        row = next(line for line in md.splitlines() if line.startswith(f"| {paper.name} | "))
        cells = [c.strip() for c in row.strip("|").split("|")][1:]
        for i in range(3):
            assert cells[4 * i + 2 : 4 * i + 4] == [_fmt(paper.ours[i]), _fmt(paper.gpd[i], 3)]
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
            assert ours["contact_model"] in GRIPPER_CONTACT_MODELS and ours["cost"] in COSTS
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


@needs_ycb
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


@needs_ycb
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
    a = run_table1(cfg).objects[0]
    b = run_table1(cfg).objects[0]
    c = run_table1(cfg.__class__(**{**cfg.__dict__, "seed": 1})).objects[0]
    for row in (a, b, c):
        assert row.ours["default"].status == "ok"
    assert a.ours["default"].mm == b.ours["default"].mm
    assert a.baseline.mm == b.baseline.mm
    assert a.ours["default"].contacts == b.ours["default"].contacts
    assert a.ours["default"].contacts != c.ours["default"].contacts
    assert a.best_achievable == b.best_achievable and a.resampled == b.resampled
    assert a.best_achievable is not None and c.best_achievable is not None
    assert a.best_achievable.detail[0].contacts != c.best_achievable.detail[0].contacts


def test_contact_spread_matches_fingers_in_either_order() -> None:
    """Spread: 0 for identical grasps and for a two-finger grasp listed in swapped order; else the
    largest contact displacement [m]."""
    g = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0]])
    assert contact_spread([g, g.copy()]) == 0.0
    assert contact_spread([g, g[::-1]]) == 0.0
    moved = g + np.array([[0.0, 0.003, 0.0], [0.0, 0.0, 0.004]])
    assert contact_spread([g, g, moved]) == pytest.approx(0.004)


@needs_ycb
def test_unknown_object_is_a_clear_error(tmp_path, capsys) -> None:
    """A YCB id that is not there: exit 2 and a one-line error naming the known objects."""
    code = _script().main(["--objects", "999_unicorn", "--out", str(tmp_path), "--no-progress"])
    assert code == 2
    err = capsys.readouterr().err
    assert "999_unicorn" in err and "061_foam_brick" in err


def test_paper_table_covers_the_paper_objects_with_well_formed_entries() -> None:
    """PAPER_TABLE1 is keyed by quickgrasp.ycb.PAPER_OBJECTS, in order; every entry has a name and, for ours
    and GPD, either None (the paper's "-") or three fractions in [0, 1], one per σ."""
    assert tuple(PAPER_TABLE1) == PAPER_OBJECTS
    for entry in PAPER_TABLE1.values():
        assert entry.name
        for values in (entry.ours, entry.gpd):
            assert values is None or (len(values) == 3 and all(0.0 <= v <= 1.0 for v in values))


def test_from_json_that_is_missing_or_not_a_table_is_one_line_and_exit_2(tmp_path, capsys) -> None:
    """--from-json names a missing file or a file that is not a table1.json: one line on stderr, exit 2."""
    bad = tmp_path / "bad.json"
    bad.write_text('{"2f85": [1, 2]}')
    for path in (tmp_path / "missing.json", bad):
        code = _script().main(["--from-json", str(path), "--out", str(tmp_path / "out")])
        err = capsys.readouterr().err
        assert code == EXIT_BAD_INPUT and "Traceback" not in err
        assert len(err.strip().splitlines()) == 1 and err.startswith("reproduce_table1: error:") and str(path) in err


def _small(**changes) -> Table1Config:
    """One object, one σ, few trials: a Table I small enough to run twice in a test."""
    base = {
        "objects": ("056_tennis_ball",),
        "gripper": "2f85",
        "sigmas_mm": (10.0,),
        "sigmas_rel": (),
        "trials": 30,
        "runs": 2,
        "extra_tests": (),
        "cloud_points": 8000,
        "reference_points": 20000,
        "ceiling_samples": 200,
        "ceiling_trials": 60,
        "resamples": 2,
    }
    return Table1Config(**{**base, **changes})


@functools.cache
def _tennis_ball_surface():
    """The tennis ball's reference surface in ``_small``'s table: the object's second stream, 20 000 samples."""
    from quickgrasp.evaluation import reference_surface
    from quickgrasp.mesh import load_mesh, ycb_mesh_path
    from quickgrasp.table1 import _object_seeds

    seq = _object_seeds(0, "056_tennis_ball")[1]
    return reference_surface(
        load_mesh(ycb_mesh_path("056_tennis_ball")), rng=np.random.Generator(np.random.PCG64(seq)), n=20000
    )


def _tennis_ball_fc(row, contacts, streams, trials: int) -> tuple[float, ...]:
    """``contacts`` on the tennis ball of ``_small``'s table, robust_force_closure with the 2F-85's test at
    each of the first ``len(streams)`` σ of ``row``, each σ on its own stream, as Table I scores a grasp."""
    from quickgrasp.evaluation import robust_force_closure
    from quickgrasp.gripper import get_gripper
    from quickgrasp.table1 import default_closure

    return tuple(
        robust_force_closure(
            np.array(contacts),
            _tennis_ball_surface(),
            sigma=row.sigmas_m[i],
            rng=np.random.Generator(np.random.PCG64(stream)),
            trials=trials,
            closure=default_closure(get_gripper("2f85")),
            com=np.array(row.com),
        ).fraction
        for i, stream in enumerate(streams)
    )


def _without_timings(table) -> dict:
    """table.to_json() without what a run's timing or its reuse changes."""

    def strip(x):
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items() if k not in ("plan_ms", "plan_ms_runs", "wall_s", "reused")}
        return [strip(v) for v in x] if isinstance(x, list) else x

    return strip(table.to_json())


@needs_ycb
def test_reusing_an_earlier_run_gives_its_table_without_running_the_sampler_or_the_ceiling(monkeypatch) -> None:
    """Table1Config.reuse: the sampler's results and the best-achievable estimates come from the earlier
    run (neither the sampler nor the ceiling runs: both are replaced by functions that fail), our planner
    and the resamples run again, and the table is the earlier one's but for the timings."""
    import quickgrasp.table1 as table1

    earlier = run_table1(_small())

    def must_not_run(*args, **kwargs):
        raise AssertionError("reused results were computed again")

    monkeypatch.setattr(table1, "sample_grasps", must_not_run)
    monkeypatch.setattr(table1, "best_achievable", must_not_run)
    again = run_table1(_small(reuse=earlier))
    assert again.setup.reused == ("056_tennis_ball",) and earlier.setup.reused is None
    assert _without_timings(again) == _without_timings(earlier)
    assert "taken from an earlier run" in table1.table1_markdown(again)


@needs_ycb
@pytest.mark.parametrize(
    "change, named",
    [
        ({"trials": 20}, "trials"),
        ({"seed": 1}, "seed"),
        ({"ceiling_samples": 100}, "ceiling_samples"),
        ({"ceiling_min_candidates": 50}, "ceiling_min_candidates"),
        ({"ceiling_trials": 500}, "ceiling_trials"),
    ],
)
def test_an_earlier_run_of_other_settings_is_refused_naming_the_setting(change, named) -> None:
    """A run whose settings differ from the earlier one's where its sampler or ceiling depend on them
    is refused before any work, and the error names the setting and both values."""
    from quickgrasp.errors import ConfigError

    earlier = run_table1(_small(resamples=0))
    with pytest.raises(ConfigError, match=rf"its {named} is .*, this run's "):
        run_table1(_small(reuse=earlier, resamples=0, **change))


@needs_ycb
def test_ours_and_the_best_are_compared_on_the_comparisons_own_trials() -> None:
    """ceiling_trials: the best's winner and ours' top grasp are scored on that many trials (fractions
    in steps of 1/40), the main table on ``trials`` (steps of 1/30); the comparison's cells take ours'
    own score, and ours there is the same grasp scored again, so it differs from the main table's by
    the trials' noise only."""
    from quickgrasp.table1 import ceiling_cells

    table = run_table1(_small(resamples=0, ceiling_trials=40, sigmas_mm=(5.0, 10.0)))
    row = table.objects[0]
    ours = row.ours["default"]
    assert table.setup.ceiling_trials == 40 and ours.ceiling_mm is not None and row.best_achievable is not None

    def steps(values, n):
        return [round(v * n, 9) == round(v * n) for v in values]

    assert all(steps(ours.ceiling_mm, 40)) and all(steps(row.best_achievable.mm, 40))
    assert all(steps(ours.mm["robust_fc"], 30))
    assert [c.ours for c in ceiling_cells(table)] == list(ours.ceiling_mm)
    # The same grasp on 40 and on 30 trials: within 3 standard errors of the difference.
    for a, b in zip(ours.ceiling_mm, ours.mm["robust_fc"]):
        p = 0.5 * (a + b)
        assert abs(a - b) <= 3.0 * np.sqrt(p * (1 - p) * (1 / 40 + 1 / 30)) + 1e-12
    without = run_table1(_small(resamples=0, ceiling=False))
    assert without.setup.ceiling_trials is None and without.objects[0].ours["default"].ceiling_mm is None
    # The same count as the main table's: ours is still its own stream's, and the markdown says so.
    same = run_table1(_small(resamples=0, ceiling_trials=30))
    text = table1_markdown(same)
    assert "Ours: its top grasp on 30 trials of its own" in text and "standard error of up to" not in text


def test_the_first_six_streams_do_not_depend_on_the_seventh() -> None:
    """_object_seeds spawns a seventh stream (ours' trials against the ceiling): the cloud, reference,
    trials, sampler, ceiling and resampling streams are those of six, so earlier tables' numbers hold."""
    import zlib

    from quickgrasp.table1 import _object_seeds

    six = np.random.SeedSequence(entropy=0, spawn_key=(zlib.crc32(b"037_scissors"),)).spawn(6)
    seven = _object_seeds(0, "037_scissors")
    assert len(seven) == 7
    for a, b in zip(six, seven):
        assert np.array_equal(a.generate_state(8), b.generate_state(8))


@needs_ycb
def test_an_earlier_file_without_ceiling_trials_lends_only_to_its_own_count() -> None:
    """A table written before ceiling_trials scored the comparison on ``trials``: a run asking for that
    many reuses it; one asking for more is refused, naming ceiling_trials and both counts."""
    import dataclasses

    from quickgrasp.errors import ConfigError

    earlier = run_table1(_small(resamples=0, ceiling_trials=30))
    older = dataclasses.replace(earlier, setup=dataclasses.replace(earlier.setup, ceiling_trials=None))
    assert run_table1(_small(reuse=older, resamples=0, ceiling_trials=30)).setup.reused
    with pytest.raises(ConfigError, match=r"its ceiling_trials is 30, this run's 60"):
        run_table1(_small(reuse=older, resamples=0))


@needs_ycb
def test_each_resampled_top_is_scored_on_the_mesh_as_the_main_table_scores_ours() -> None:
    """ResampleCount.robust_fc: each sample's top grasp, robust_force_closure with the main table's
    test, trials and streams (the object's third stream, one child per σ) at the σ in mm, in order."""
    from quickgrasp.table1 import _object_seeds

    table = run_table1(_small(ceiling=False, sigmas_mm=(5.0, 10.0), sigmas_rel=(0.05,)))
    row = table.objects[0]
    trial_seqs = _object_seeds(0, "056_tennis_ball")[2].spawn(len(row.sigmas_m))
    assert row.resampled is not None
    for entry in (row.resampled.floating, row.resampled.table, row.resampled.noisy):
        assert entry is not None and entry.tops is not None and entry.robust_fc is not None
        assert len(entry.robust_fc) == entry.runs == 2
        for top, held in zip(entry.tops, entry.robust_fc):
            if top is None:
                assert held is None
                continue
            # The σ in mm only (not the relative one), each with its own stream.
            assert held == _tennis_ball_fc(row, top, trial_seqs[:2], 30)


@needs_ycb
def test_best_achievable_estimates_of_the_earlier_rule_are_not_reused() -> None:
    """A table written before the ceiling recorded ceiling_min_candidates drew its candidates once and
    scored a pinch from its fingers' positions beside the surface: its estimates are not reused."""
    import dataclasses

    from quickgrasp.errors import ConfigError

    earlier = run_table1(_small(resamples=0))
    older = dataclasses.replace(earlier, setup=dataclasses.replace(earlier.setup, ceiling_min_candidates=None))
    with pytest.raises(ConfigError, match="earlier rule"):
        run_table1(_small(reuse=older, resamples=0))
    assert run_table1(_small(reuse=older, resamples=0, ceiling=False)).setup.reused


@needs_ycb
def test_reuse_from_a_file_without_the_gripper_is_one_line_and_exit_2(tmp_path, capsys) -> None:
    """--reuse-from a table1.json that has no table for a gripper asked for: exit 2 before any work, one
    line naming the gripper and what the file has."""
    from quickgrasp.table1 import tables_to_json

    path = tmp_path / "table1.json"
    path.write_text(json.dumps(tables_to_json({"2f85": run_table1(_small(resamples=0))})))
    code = _script().main(["--grippers", "3f-pinch", "--reuse-from", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert "3f-pinch" in err and "it has 2f85" in err and not (tmp_path / "out").exists()


@needs_ycb
def test_an_earlier_run_of_another_mesh_is_refused() -> None:
    """An earlier table whose object has another COM (another mesh folder or objects.json) lends nothing:
    an error names the object."""
    from dataclasses import replace

    from quickgrasp.errors import InputError

    earlier = run_table1(_small(resamples=0))
    other = replace(earlier, objects=(replace(earlier.objects[0], com=(0.0, 0.0, 0.0)),))
    with pytest.raises(InputError, match="056_tennis_ball: the earlier run's COM or σ differ"):
        run_table1(_small(reuse=other, resamples=0))


@needs_ycb
def test_an_earlier_run_whose_sigma_differs_in_the_last_bit_is_reused() -> None:
    """The relative σ of another shell's run can differ by 1 ulp (OpenBLAS's kernel for the CPU type
    rounds the bounding-box diagonal's norm): that run lends its numbers; a σ 1e-6 apart (another
    mesh) does not."""
    from dataclasses import replace

    from quickgrasp.errors import InputError

    small = {"resamples": 0, "sigmas_rel": (0.05,)}
    earlier = run_table1(_small(**small))
    row = earlier.objects[0]
    ulp = replace(row, sigmas_m=tuple(np.nextafter(s, 1.0) for s in row.sigmas_m))
    again = run_table1(_small(reuse=replace(earlier, objects=(ulp,)), **small))
    assert again.setup.reused == ("056_tennis_ball",)
    mine, theirs = again.objects[0].ours["default"], row.ours["default"]
    assert (mine.mm, mine.rel, mine.contacts, mine.ceiling_mm) == (
        theirs.mm,
        theirs.rel,
        theirs.contacts,
        theirs.ceiling_mm,
    )
    assert again.objects[0].best_achievable == row.best_achievable
    far = replace(row, sigmas_m=tuple(s * (1 + 1e-6) for s in row.sigmas_m))
    with pytest.raises(InputError, match="COM or σ differ"):
        run_table1(_small(reuse=replace(earlier, objects=(far,)), **small))


@needs_ycb
def test_each_best_grasp_is_scored_at_every_sigma_on_ours_trials(monkeypatch) -> None:
    """CeilingGrasp.across: each σ's best grasp, robust_force_closure with the headline test at every σ in
    mm on ours' ``ceiling_trials`` trials of the comparison (the object's seventh stream, one child per
    σ: the noise ours' top grasp is scored on, ``ceiling_mm``). At its own σ that is the same grasp scored
    again: within the trials' noise of the best's own fraction. A reused file written before ``across``
    gets the same numbers without running the ceiling again."""
    import dataclasses

    import quickgrasp.table1 as table1
    from quickgrasp.table1 import _object_seeds

    table = run_table1(_small(resamples=0, ceiling_trials=40, sigmas_mm=(5.0, 10.0)))
    row = table.objects[0]
    assert row.best_achievable is not None
    versus = _object_seeds(0, "056_tennis_ball")[6].spawn(2)
    for i, grasp in enumerate(row.best_achievable.detail):
        assert grasp.across == _tennis_ball_fc(row, grasp.contacts, versus, 40)
        p = 0.5 * (grasp.across[i] + grasp.fraction)
        assert abs(grasp.across[i] - grasp.fraction) <= 3.0 * np.sqrt(p * (1 - p) * 2 / 40) + 1e-12
    older_best = dataclasses.replace(
        row.best_achievable, detail=tuple(dataclasses.replace(g, across=None) for g in row.best_achievable.detail)
    )
    older = dataclasses.replace(table, objects=(dataclasses.replace(row, best_achievable=older_best),))

    def must_not_run(*args, **kwargs):
        raise AssertionError("reused results were computed again")

    monkeypatch.setattr(table1, "best_achievable", must_not_run)
    again = run_table1(_small(reuse=older, resamples=0, ceiling_trials=40, sigmas_mm=(5.0, 10.0)))
    assert again.objects[0].best_achievable == row.best_achievable
