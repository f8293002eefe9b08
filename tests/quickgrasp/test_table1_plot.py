"""Table I's pictures: the cells they colour are the summary's, the marks are where the numbers put
them, the bytes repeat, and the grasp tiles show each squeeze line at its full length."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_table1_result import _table  # the records' fixture: a foam brick and a clamp without a grasp

from quickgrasp.table1 import ceiling_cells, ceiling_summary, lowest_ratios, shortfall_in_se, table1_markdown
from quickgrasp.table1_plot import MET, SHORT, _view, plot_grasps, plot_scores, plot_stability

pytest.importorskip("matplotlib")

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _read_png(path):
    import matplotlib.image as mpimg

    assert path.read_bytes()[:8] == PNG_SIGNATURE
    return mpimg.imread(path)


def _pixels(image, hex_colour, tol=0.03):
    rgb = np.array([int(hex_colour[i : i + 2], 16) for i in (1, 3, 5)]) / 255.0
    return int(np.all(np.abs(image[..., :3] - rgb) < tol, axis=-1).sum())


def _short_brick():
    """The fixture with the brick's σ = 10 mm cell short of 0.9 x best (0.30 against 0.5)."""
    table = _table()
    brick = table.objects[0]
    entry = brick.ours["default (sum/auto)"]
    ours = dataclasses.replace(entry, mm={**entry.mm, "robust_fc": (1.0, 0.30)})
    objects = (dataclasses.replace(brick, ours={"default (sum/auto)": ours}), *table.objects[1:])
    return dataclasses.replace(table, objects=objects)


def test_cells_are_what_the_summary_counts() -> None:
    """Per object and σ: ours, the best, the sampler; the clamp (best 0) counts nowhere; the brick's
    cells count, and the short one is the summary's."""
    cells = ceiling_cells(_short_brick())
    got = [(c.object_id, c.sigma_mm, c.ours, c.best, c.sampler, c.counted, c.short) for c in cells]
    assert got == [
        ("061_foam_brick", 2.0, 1.0, 1.0, 1.0, True, False),
        ("061_foam_brick", 10.0, 0.30, 0.5, 0.41, True, True),
        ("050_medium_clamp", 2.0, None, 0.0, None, False, False),
        ("050_medium_clamp", 10.0, None, 0.0, None, False, False),
    ]
    summary = ceiling_summary(_short_brick())
    assert summary.short == ("061_foam_brick@10mm",)
    assert (summary.cells, summary.at_target) == (2, 1)
    assert summary.mean_ratio == pytest.approx((1.0 + 0.6) / 2)


def test_a_shortfall_the_trials_noise_explains_is_named() -> None:
    """The brick's 0.30 against 0.9 x 0.5 is 0.15 short; each fraction's binomial variance over its
    trials, p (1 - p) / n: 2.3 standard errors at 100 trials, 1.6 at the fixture's 50 (named), and
    a cell that meets the target or has no grasp is never within the noise."""
    se100 = np.sqrt((0.30 * 0.70 + 0.81 * 0.25) / 100)
    assert shortfall_in_se(0.30, 0.5, 0.9, 100) == pytest.approx(0.15 / se100)
    assert shortfall_in_se(0.30, 0.5, 0.9, 50) == pytest.approx(0.15 / (se100 * np.sqrt(2)))
    assert shortfall_in_se(1.0, 1.0, 0.9, 100) == -np.inf  # certain both ways: never short
    assert ceiling_summary(_short_brick()).within_noise == ("061_foam_brick@10mm",)
    hundred = _short_brick()
    hundred = dataclasses.replace(hundred, setup=dataclasses.replace(hundred.setup, trials=100))
    assert ceiling_summary(hundred).within_noise == ()
    assert ceiling_summary(_table()).within_noise == ()


def _versus(ceiling_mm, ceiling_trials=1000):
    """The short-brick fixture with the comparison's own trials: ours' brick scored ``ceiling_mm`` on
    ``ceiling_trials`` (the main table keeps its 0.30 of 50)."""
    table = _short_brick()
    brick = table.objects[0]
    entry = dataclasses.replace(brick.ours["default (sum/auto)"], ceiling_mm=ceiling_mm)
    objects = (dataclasses.replace(brick, ours={"default (sum/auto)": entry}), *table.objects[1:])
    setup = dataclasses.replace(table.setup, ceiling_trials=ceiling_trials)
    return dataclasses.replace(table, setup=setup, objects=objects)


def test_the_comparison_takes_ours_on_its_own_trials() -> None:
    """With ceiling_mm, the cells are ours' score on the comparison's trials, not the main table's: the
    brick's 10 mm cell at 0.46 meets 0.9 x 0.5, and 0.44 misses it by 0.01, which 1000 trials put at
    0.47 standard errors (within the noise) and 0.30 at 7.4 (outside it, where the main table's 50 trials
    left it at 1.6)."""
    met = _versus((1.0, 0.46))
    assert [c.ours for c in ceiling_cells(met)][:2] == [1.0, 0.46]
    assert ceiling_summary(met).short == () and ceiling_summary(met).at_target == 2
    near = ceiling_summary(_versus((1.0, 0.44)))
    assert near.short == near.within_noise == ("061_foam_brick@10mm",)
    assert shortfall_in_se(0.44, 0.5, 0.9, 1000) == pytest.approx(0.01 / np.sqrt((0.44 * 0.56 + 0.81 * 0.25) / 1000))
    far = ceiling_summary(_versus((1.0, 0.30)))
    assert far.short == ("061_foam_brick@10mm",) and far.within_noise == ()
    assert shortfall_in_se(0.30, 0.5, 0.9, 1000) == pytest.approx(7.38, abs=0.01)
    # Without ours' own score the cells are the main table's 0.30 of 50 trials against a best of 1000:
    # 0.15 short over sqrt(0.21 / 50 + 0.2025 / 1000) = 2.3 standard errors, outside the noise.
    mixed = ceiling_summary(_versus(None))
    assert mixed.short == ("061_foam_brick@10mm",) and mixed.within_noise == ()
    assert shortfall_in_se(0.30, 0.5, 0.9, 50, 1000) == pytest.approx(0.15 / np.sqrt(0.21 / 50 + 0.2025 / 1000))


def _across(table, *across):
    """``table`` with the brick's best grasps (σ = 2 and 10 mm) scored ``across[g]`` at both σ."""
    brick = table.objects[0]
    assert brick.best_achievable is not None
    detail = tuple(dataclasses.replace(g, across=a) for g, a in zip(brick.best_achievable.detail, across))
    best = dataclasses.replace(brick.best_achievable, detail=detail)
    return dataclasses.replace(table, objects=(dataclasses.replace(brick, best_achievable=best), *table.objects[1:]))


def test_one_grasp_for_every_sigma_is_counted_per_object() -> None:
    """The brick (best 1.0 / 0.5; the clamp's best is 0 and counts nowhere): ours at 1.0 / 0.30 is short at
    10 mm, its lowest ratio 0.6. The 2 mm best grasp scored 1.0 / 0.40 at both σ (lowest 0.8), the 10 mm
    one 0.95 / 0.5 (lowest 0.95): one grasp is within 0.9 x best at both, so the target is reachable by
    one plan; at 0.85 / 0.5 and 1.0 / 0.40 none is. Without the scores at every σ the count is unknown."""
    reachable = _across(_short_brick(), (1.0, 0.40), (0.95, 0.5))
    summary = ceiling_summary(reachable)
    assert (summary.objects, summary.objects_at_target, summary.one_grasp_at_target) == (1, 0, 1)
    assert lowest_ratios(reachable.objects[0], (1.0, 0.30)) == pytest.approx((0.6, 0.95))
    assert lowest_ratios(reachable.objects[1], None) is None  # the clamp: no counted σ
    assert ceiling_summary(_across(_short_brick(), (1.0, 0.40), (0.85, 0.5))).one_grasp_at_target == 0
    assert ceiling_summary(_across(_table(), (1.0, 0.40), (0.95, 0.5))).objects_at_target == 1
    unknown = ceiling_summary(_short_brick())
    assert (unknown.objects, unknown.objects_at_target, unknown.one_grasp_at_target) == (1, 0, None)
    text = table1_markdown(reachable)
    assert "on 1 of the 1 objects; ours is on 0" in text
    assert "| Foam Brick | 1.00 / 1.00 | 0.30 / 0.50 | 0.600 / 0.950 |" in text
    assert "lowest ratio" not in table1_markdown(_short_brick())


def test_a_short_cell_is_drawn_red_and_the_bytes_repeat(tmp_path) -> None:
    """The same table with the brick's 10 mm cell short: more red ink (its dot), less green; both
    pictures repeat byte for byte."""
    met = plot_scores({"2f85": _table()}, tmp_path / "met.png")
    short = plot_scores({"2f85": _short_brick()}, tmp_path / "short.png")
    a, b = _read_png(met), _read_png(short)
    assert a.shape == b.shape
    assert _pixels(b, SHORT) > _pixels(a, SHORT) + 20
    assert _pixels(b, MET) < _pixels(a, MET) - 20
    assert plot_scores({"2f85": _short_brick()}, tmp_path / "again.png").read_bytes() == short.read_bytes()


def test_stability_picture_needs_a_resampling(tmp_path) -> None:
    table = _table()
    path = plot_stability({"2f85": table}, tmp_path / "stab.png")
    assert _read_png(path)[..., :3].mean(axis=-1).std() > 0.05
    bare = dataclasses.replace(table, objects=tuple(dataclasses.replace(r, resampled=None) for r in table.objects))
    with pytest.raises(ValueError, match="no table holds a resampling"):
        plot_stability({"2f85": bare}, tmp_path / "none.png")


@pytest.mark.parametrize(
    "squeeze",
    [(1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.6, 0.8), (0.3, -0.2, 0.93)],
)
def test_the_view_shows_the_squeeze_line_at_its_full_length(squeeze) -> None:
    """On a flat box (120 x 60 x 10 mm) the tile looks along its thin axis unless the squeeze runs
    along it, and then from the side: the screen axes are orthonormal and right-handed, and the
    squeeze line lies in the screen's plane (its drawn length is its length)."""
    rng = np.random.default_rng(0)
    rel = rng.uniform(-0.5, 0.5, (4000, 3)) * np.array([0.12, 0.06, 0.01])
    a = np.zeros(3)
    contacts = np.stack([a, a + 0.05 * np.asarray(squeeze) / np.linalg.norm(squeeze)])
    basis = _view(rel, contacts)
    np.testing.assert_allclose(basis.T @ basis, np.eye(3), atol=1e-12)
    assert np.linalg.det(basis) == pytest.approx(1.0)
    drawn = (contacts[1] - contacts[0]) @ basis[:, :2]
    assert np.linalg.norm(drawn) == pytest.approx(0.05)
    toward = abs(basis[2, 2])  # how much the tile looks along the thin axis
    if abs(squeeze[2]) / np.linalg.norm(squeeze) < np.cos(np.radians(30)):
        assert toward > 0.5  # face-on, turned across the squeeze line
    else:
        assert toward < 0.5  # the squeeze runs along the thin axis: from the side


def test_grasp_tiles_draw_every_object_with_a_cloud(tmp_path) -> None:
    """One tile per object with a cloud, ours and the best drawn in the finger colours; none raises."""
    rng = np.random.default_rng(1)
    box = rng.uniform(-0.5, 0.5, (3000, 3)) * np.array([0.05, 0.075, 0.05]) + np.array([0.0, 0.015, 0.025])
    clouds = {"061_foam_brick": box, "050_medium_clamp": box[:, [1, 0, 2]]}
    path = plot_grasps(_table(), clouds, tmp_path / "tiles.png")
    image = _read_png(path)
    assert _pixels(image, "#d62728") > 20 and _pixels(image, "#1f77b4") > 20
    assert plot_grasps(_table(), clouds, tmp_path / "again.png").read_bytes() == path.read_bytes()
    with pytest.raises(ValueError, match="no object of the table has a cloud"):
        plot_grasps(_table(), {}, tmp_path / "none.png")


def test_resample_tiles_draw_each_sample_in_its_colour(tmp_path) -> None:
    """The brick's two floating samples' top grasps, in the first two sample colours; a setting whose
    samples got no grasp still gets its tile; an unknown setting or no kept grasps is refused."""
    from quickgrasp.table1_plot import SAMPLE_COLORS, plot_resampled

    rng = np.random.default_rng(2)
    clouds = {"061_foam_brick": rng.uniform(-0.5, 0.5, (3000, 3)) * np.array([0.05, 0.075, 0.05])}
    image = _read_png(plot_resampled(_table(), clouds, tmp_path / "floating.png", setting="floating"))
    assert _pixels(image, SAMPLE_COLORS[0]) > 20 and _pixels(image, SAMPLE_COLORS[1]) > 20
    assert _pixels(image, SAMPLE_COLORS[2]) == 0  # two samples, two colours
    plot_resampled(_table(), clouds, tmp_path / "table.png", setting="table")  # (None, None): no grasp to draw
    with pytest.raises(ValueError, match="unknown resampling setting"):
        plot_resampled(_table(), clouds, tmp_path / "x.png", setting="wet")
    with pytest.raises(ValueError, match="no object of the table has a cloud and the top grasps of its noisy"):
        plot_resampled(_table(), clouds, tmp_path / "x.png", setting="noisy")  # noisy kept no tops


def _cell(sigma, ours, best, short):
    from quickgrasp.table1 import CeilingCell

    return CeilingCell(
        object_id="o", name="O", sigma_mm=sigma, ours=ours, best=best, sampler=None, counted=best >= 0.3, short=short
    )


def test_the_tile_shows_a_short_cell_first_then_the_lowest_ratio() -> None:
    """A short cell wins over a lower-ratio-looking met one (ratios capped at 1); among met cells the
    lowest ratio; a cell that does not count never; no grasp counts as 0."""
    from quickgrasp.table1_plot import worst_cell

    met_low, short = _cell(2, 0.91, 1.0, False), _cell(5, 0.5, 0.6, True)
    assert worst_cell([met_low, short]) is short
    above, below = _cell(2, 1.0, 0.9, False), _cell(10, 0.5, 0.52, False)
    assert worst_cell([above, below]) is below
    assert worst_cell([_cell(10, 0.04, 0.06, False)]) is None  # best < 0.3: not counted
    none = _cell(5, None, 0.8, True)
    assert worst_cell([_cell(2, 0.7, 0.8, True), none]) is none


def test_without_a_ceiling_no_best_is_drawn(tmp_path) -> None:
    """--no-ceiling: no best-achievable bar anywhere and ours in the plain colour."""
    from quickgrasp.table1_plot import BEST, PLAIN

    table = _table()
    bare = dataclasses.replace(
        table, objects=tuple(dataclasses.replace(r, best_achievable=None) for r in table.objects), ceiling=None
    )
    with_best = _read_png(plot_scores({"2f85": table}, tmp_path / "best.png"))
    without = _read_png(plot_scores({"2f85": bare}, tmp_path / "bare.png"))
    # The bars fill thousands of pixels; without them only the text's antialiased edges come near their grey.
    assert _pixels(with_best, BEST, tol=0.003) > 3000
    assert _pixels(without, BEST, tol=0.003) < 100
    assert _pixels(without, PLAIN) > 20 and _pixels(without, MET) == 0


def test_the_within_count_takes_the_symmetric_spread() -> None:
    """The brick: floating 3.8 mm on both samples (within), noisy 12.5 plain but 12.1 up to symmetry
    (not within either way), table none found; the clamp found nothing floating (not an entry)."""
    from quickgrasp.table1 import resample_spread, resample_within

    rows = _table().objects
    assert resample_within(rows, "floating") == (1, 1, 1)
    assert resample_within(rows, "table") == (0, 0, 0)
    assert resample_within(rows, "noisy") == (1, 1, 0)
    noisy = rows[0].resampled.noisy
    assert resample_spread(noisy) == noisy.symmetric_spread_m == 0.0121


@pytest.mark.parametrize("name", ["table1", "table1_with_table_plane"])
def test_the_published_summaries_are_what_the_cells_give(name) -> None:
    """docs/: the ceiling summary each table1.json holds is what ceiling_summary computes from its cells."""
    import json
    from pathlib import Path

    from quickgrasp.table1 import tables_from_json

    path = Path(__file__).resolve().parents[2] / "docs" / name / "table1.json"
    for table in tables_from_json(json.loads(path.read_text())).values():
        assert ceiling_summary(table) == table.ceiling
