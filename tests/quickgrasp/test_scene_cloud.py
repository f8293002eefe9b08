"""quickgrasp.scene: the support plane of a scene cloud found and dropped, the object on it kept."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quickgrasp import shapes
from quickgrasp.cli import EXIT_BAD_INPUT, EXIT_OK, main
from quickgrasp.errors import InputError
from quickgrasp.io import save_ply
from quickgrasp.scene import extract_object


def _scene(noise=0.001, seed=0):
    """A 60 x 50 x 120 mm box and a 30 mm-radius, 80 mm can standing 150 mm apart on a 40 x 40 cm table
    at z = 0.70 m, the table's points with ``noise`` along z: (points, box rows, can rows)."""
    rng = np.random.default_rng(seed)
    box = shapes.box((0.06, 0.05, 0.12), n=6000, rng=rng).points
    box = box - [0.0, 0.0, box[:, 2].min() - 0.70]
    can = shapes.cylinder(0.03, 0.08, n=4000, rng=rng).points
    can = can + [0.15, 0.0, 0.70 - can[:, 2].min()]
    # What the camera sees of the bottom faces is the table: no points under the objects.
    box, can = box[box[:, 2] > 0.7005], can[can[:, 2] > 0.7005]
    table = np.column_stack([rng.uniform(-0.3, 0.2, 30000), rng.uniform(-0.2, 0.2, 30000), np.full(30000, 0.70)])
    table[:, 2] += rng.normal(0.0, noise, len(table))
    points = np.vstack([table, box, can])
    n_t, n_b = len(table), len(box)
    return points, np.arange(n_t, n_t + n_b), np.arange(n_t + n_b, len(points))


def test_the_table_is_found_and_the_largest_object_kept():
    """The plane: z = 0.70 within 0.2 mm, normal +z within 0.2 deg, its RMS the 1 mm noise; two objects
    on it; the box (the larger) kept: box points but for a few of the table's beside it (0.2 %), and 99 %
    of the box above the margin."""
    points, box, _ = _scene()
    found = extract_object(points)
    assert np.degrees(np.arccos(found.plane_normal[2])) < 0.2
    assert abs(found.plane_offset - 0.70) < 2e-4 and found.plane_rms == pytest.approx(0.001, rel=0.1)
    assert found.clusters == 2 and found.margin == pytest.approx(2.5 * found.plane_rms)
    # The box, and at most a few of the table's noisiest points beside its foot.
    assert len(set(found.index.tolist()) - set(box.tolist())) <= 0.002 * len(found.index)
    high = box[points[box, 2] > 0.70 + found.margin]
    assert len(found.index) >= 0.99 * len(high)


def test_pick_chooses_the_object_nearest_it():
    points, _, can = _scene()
    found = extract_object(points, pick=(0.15, 0.0, 0.75))
    assert len(set(found.index.tolist()) - set(can.tolist())) <= 0.002 * len(found.index)
    assert len(found.index) > 0.9 * len(can)


def test_the_same_points_in_another_order_give_the_same_object():
    """Shuffled rows: the same object (as rows of the input), the plane to the bit, the same grasps."""
    points, _, _ = _scene()
    order = np.random.default_rng(1).permutation(len(points))
    a = extract_object(points)
    b = extract_object(points[order])
    assert np.array_equal(np.sort(order[b.index]), a.index)
    assert np.array_equal(a.plane_normal, b.plane_normal) and a.plane_offset == b.plane_offset
    import quickgrasp as qg
    from quickgrasp.config import PlannerConfig

    config = PlannerConfig(up=tuple(float(v) for v in a.plane_normal))
    plan_a = qg.plan(points[a.index], config=config)
    plan_b = qg.plan(points[order][b.index], config=config)
    # The same grasps: the planner's own sums see the object's points in the file's order (1 ulp).
    assert np.allclose(plan_a.grasps.contacts, plan_b.grasps.contacts, rtol=0, atol=1e-12)


def test_a_leaning_table_is_fitted():
    """The whole scene turned 10 deg about x: the plane's normal is the turned +z within 0.3 deg."""
    points, box, _ = _scene()
    c, s = np.cos(np.radians(10)), np.sin(np.radians(10))
    turn = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    found = extract_object(points @ turn.T)
    assert np.degrees(np.arccos(found.plane_normal @ turn[:, 2])) < 0.3
    assert len(set(found.index.tolist()) - set(box.tolist())) <= 0.002 * len(found.index)
    assert len(found.index) > 0.9 * len(box)


def test_clouds_without_a_table_or_an_object_are_refused():
    points, box, _ = _scene()
    with pytest.raises(InputError, match=r"most of it \(\d+ of \d+ points\) lies under the densest low layer"):
        extract_object(points[box])  # the box's own points: its densest layer is its top face
    with pytest.raises(InputError, match="nothing stands on the support plane"):
        extract_object(points[: box[0]])  # the table alone
    c, s = np.cos(np.radians(40)), np.sin(np.radians(40))
    with pytest.raises(
        InputError, match=r"40 deg from up\)\. If that is the table, set up = \[-0\.000, -0\.643, 0\.766\]"
    ):
        extract_object(points @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]]).T)


def test_plan_scene_plans_on_the_object_with_the_table_as_support(tmp_path, capsys):
    """`quickgrasp plan scene.ply --scene`: exit 0, the box's grasp (its contacts on the box, within its
    50 / 60 mm sides), the same JSON as planning the extracted points, and the same twice."""
    points, box, _ = _scene()
    scene = save_ply(tmp_path / "scene.ply", points)
    assert main(["plan", str(scene), "--scene", "--out", str(tmp_path / "a.json")]) == EXIT_OK
    out = capsys.readouterr().out
    assert "scene: a support plane of" in out and "2 object(s) on it; planning on the largest" in out
    plan = json.loads((tmp_path / "a.json").read_text())
    contacts = np.array(plan["grasps"][0]["contacts"])
    lo, hi = points[box].min(axis=0), points[box].max(axis=0)
    assert np.all(contacts >= lo - 0.003) and np.all(contacts <= hi + 0.003)
    assert plan["grasps"][0]["width"] == pytest.approx(0.050, abs=0.004) or plan["grasps"][0]["width"] == pytest.approx(
        0.060, abs=0.004
    )
    assert main(["plan", str(scene), "--scene", "--out", str(tmp_path / "b.json")]) == EXIT_OK
    again = json.loads((tmp_path / "b.json").read_text())
    plan.pop("timing_ms"), again.pop("timing_ms")
    assert plan == again
    import quickgrasp as qg
    from quickgrasp.config import PlannerConfig

    found = extract_object(points)
    n = found.plane_normal
    direct = qg.plan(points[found.index], config=PlannerConfig(up=(float(n[0]), float(n[1]), float(n[2]))))
    assert np.array_equal(direct.grasps.contacts[0], contacts)


def test_pick_without_scene_and_a_scene_without_a_table_exit_2(tmp_path, capsys):
    points, box, _ = _scene()
    scene = save_ply(tmp_path / "scene.ply", points)
    assert main(["plan", str(scene), "--pick", "0", "0", "0"]) == EXIT_BAD_INPUT
    assert "give --scene too" in capsys.readouterr().err
    only = save_ply(tmp_path / "box.ply", points[box])
    assert main(["plan", str(only), "--scene"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "an object's top face" in err and err.count("\n") == 1 and "Traceback" not in err


def test_non_finite_rows_are_skipped_and_the_index_is_the_inputs():
    points, box, _ = _scene()
    holed = points.copy()
    holed[[5, box[3]]] = np.nan
    a, b = extract_object(points), extract_object(holed)
    assert np.array_equal(b.index, a.index[a.index != box[3]])


def test_a_floor_under_the_table_is_passed_over():
    """20 000 floor points at z = 0 over 2 x 2 m (none under the table): the table at 0.70 m is the
    support, the box the object; with the table's legs seen (four 2 cm posts to the floor) too."""
    points, box, _ = _scene()
    rng = np.random.default_rng(3)
    floor = np.column_stack([rng.uniform(-1, 1, 30000), rng.uniform(-1, 1, 30000), np.zeros(30000)])
    floor = floor[~((np.abs(floor[:, 0] + 0.05) < 0.25) & (np.abs(floor[:, 1]) < 0.2))][:20000]
    legs = np.vstack(
        [
            np.column_stack([np.full(800, x) + rng.uniform(0, 0.02, 800), np.full(800, y), rng.uniform(0, 0.7, 800)])
            for x in (-0.29, 0.17)
            for y in (-0.19, 0.19)
        ]
    )
    for extra in (floor, np.vstack([floor, legs])):
        found = extract_object(np.vstack([points, extra]))
        assert abs(found.plane_offset - 0.70) < 5e-4
        assert len(set(found.index.tolist()) - set(box.tolist())) <= 0.002 * len(found.index)
        assert len(found.index) > 0.9 * len(box)


def test_what_floats_above_the_table_stands_on_nothing():
    """A robot's hand (an 8 x 12 x 6 cm box of 8000 points, larger than the box) 18 cm above the box: left
    out, the box kept."""
    points, box, _ = _scene()
    hand = shapes.box((0.08, 0.12, 0.06), n=8000, rng=np.random.default_rng(4)).points + [0.0, 0.0, 1.0]
    found = extract_object(np.vstack([points, hand]))
    assert len(set(found.index.tolist()) - set(box.tolist())) <= 0.002 * len(found.index)
    assert found.clusters == 2


def test_the_tables_edge_and_the_floor_beyond_it_are_no_object_top():
    """The table's 3 cm front face (900 points at x = 0.2, under its border) and floor points beyond the
    table (x > 0.25): the table is still the support."""
    points, box, _ = _scene()
    rng = np.random.default_rng(5)
    edge = np.column_stack([np.full(900, 0.2), rng.uniform(-0.2, 0.2, 900), rng.uniform(0.67, 0.70, 900)])
    floor = np.column_stack([rng.uniform(0.25, 0.8, 3000), rng.uniform(-0.2, 0.2, 3000), np.zeros(3000)])
    found = extract_object(np.vstack([points, edge, floor]))
    assert abs(found.plane_offset - 0.70) < 5e-4 and len(found.index) > 0.9 * len(box)


def test_a_flat_object_8_mm_tall_on_a_noisy_table_is_kept():
    """A 60 x 20 x 8 mm bar on a table with 2 mm of noise: the margin stops at 4 mm, most of the bar is kept."""
    rng = np.random.default_rng(6)
    bar = shapes.box((0.06, 0.02, 0.008), n=4000, rng=rng).points
    bar = bar - [0.0, 0.0, bar[:, 2].min() - 0.70]
    bar = bar[bar[:, 2] > 0.7005]
    table = np.column_stack([rng.uniform(-0.2, 0.2, 30000), rng.uniform(-0.2, 0.2, 30000), np.full(30000, 0.70)])
    table[:, 2] += rng.normal(0.0, 0.002, len(table))
    found = extract_object(np.vstack([table, bar]))
    assert found.margin == pytest.approx(0.004)
    kept_bar = np.sum(found.index >= len(table))
    assert kept_bar > 0.5 * len(bar) and kept_bar > 0.95 * len(found.index)


def test_a_pick_far_from_every_object_is_refused():
    points, _, _ = _scene()
    with pytest.raises(InputError, match="no object within 50 mm of --pick"):
        extract_object(points, pick=(2.0, 2.0, 2.0))
