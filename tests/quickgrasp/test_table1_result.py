"""Table I results as typed records: the JSON form round-trips byte for byte, older files (without the
fields later versions added) read and write back unchanged, and a malformed file names the bad value."""

from __future__ import annotations

import copy
import importlib.util
import json
import sys
from pathlib import Path

import pytest

from quickgrasp.errors import InputError
from quickgrasp.table1 import (
    PAPER_TABLE1,
    Table1Result,
    ceiling_summary,
    summarize,
    table1_markdown,
    tables_from_json,
    tables_to_json,
)
from quickgrasp.table1_result import (
    BestAchievable,
    CeilingGrasp,
    ObjectRow,
    PlannerEntry,
    ResampleCount,
    Resampling,
    SamplerEntry,
    SupportPlanes,
    Table1Setup,
    VariantInfo,
)
from quickgrasp.ycb import ycb_objects

REPO = Path(__file__).resolve().parents[2]
TESTS = ("robust_fc", "robust_fc_svd")


def _ok(mm: tuple[float, ...], rel: tuple[float, ...]) -> PlannerEntry:
    return PlannerEntry(
        plan_ms=41.5,
        plan_ms_runs=(52.25, 41.5),
        status="ok",
        reason="best of 78 force-closure contact pairs",
        contact_model="soft",
        cost="sum",
        repeatable=True,
        spread_m=0.0,
        contacts=((0.007, 0.015, 0.024), (-0.043, 0.015, 0.025)),
        width_m=0.0505,
        mm={"robust_fc": mm, "robust_fc_svd": (1.0, 1.0)},
        rel={"robust_fc": rel, "robust_fc_svd": (1.0, 1.0)},
    )


def _table() -> Table1Result:
    """Two objects: one where both planners grasp, one where ours finds none and the sampler raised
    on every seed; an int where a float is usual (friction 1) must stay an int."""
    setup = Table1Setup(
        gripper="2f85",
        max_opening_m=0.085,
        contact_model_eval="soft",
        closure_test="hull",
        closure="hull/soft, mu=1",
        extra_tests=("svd",),
        friction=1,
        sigmas_mm=(2.0, 10.0),
        sigmas_rel=(0.1,),
        trials=50,
        runs=2,
        cloud_points=3000,
        reference_points=20000,
        seed=0,
        variants={"default (sum/auto)": VariantInfo(cost="sum", contact_model="auto")},
        baseline="GPD-style geometric sampler",
        baseline_samples=100,
        support_plane=SupportPlanes(ours="none", baseline="none"),
        paper={k: PAPER_TABLE1[k] for k in ("061_foam_brick", "050_medium_clamp")},
        wall_s=12.25,
        ceiling=True,
        ceiling_samples=300,
        resamples=2,
    )
    brick = ObjectRow(
        object_id="061_foam_brick",
        name="Foam Brick",
        com=(-0.01863, 0.01695, 0.02464),
        com_source="objects.json center_mass_m",
        bbox_diagonal_m=0.107,
        sigmas_m=(0.002, 0.01, 0.0107),
        ours={"default (sum/auto)": _ok((1.0, 0.54), (0.46,))},
        baseline=SamplerEntry(
            plan_ms=450.5,
            plan_ms_runs=(432.25, 450.5),
            found=2,
            runs=2,
            repeatable=False,
            spread_m=0.049,
            mm={"robust_fc": (1.0, 0.41), "robust_fc_svd": (1.0, 0.998)},
            rel={"robust_fc": (0.384,), "robust_fc_svd": (0.99,)},
            per_seed={"robust_fc": ((1.0, 0.5, 0.4), (1.0, 0.32, 0.368))},
        ),
        best_achievable=BestAchievable(
            mm=(1.0, 0.5),
            detail=(
                CeilingGrasp(fraction=1.0, contacts=((0.0, 0.0, 0.0), (0.05, 0.0, 0.0)), candidates=300),
                CeilingGrasp(fraction=0.5, contacts=((0.0, 0.01, 0.0), (0.05, 0.01, 0.0)), candidates=300),
            ),
        ),
        resampled=Resampling(
            floating=ResampleCount(
                found=2,
                runs=2,
                spread_m=0.0038,
                tops=(((0.0, 0.0, 0.0), (0.05, 0.0, 0.0)), ((0.0, 0.0038, 0.0), (0.05, 0.0038, 0.0))),
            ),
            table=ResampleCount(found=0, runs=2, spread_m=None, tops=(None, None)),
            noisy=ResampleCount(found=2, runs=2, spread_m=0.0125, symmetric_spread_m=0.0121),
            symmetry="mirror x1",
        ),
    )
    clamp = ObjectRow(
        object_id="050_medium_clamp",
        name="Medium Clamp",
        com=(0.0, 0.0, 0.01),
        com_source="cloud centroid",
        bbox_diagonal_m=0.2,
        sigmas_m=(0.002, 0.01, 0.02),
        ours={
            "default (sum/auto)": PlannerEntry(
                plan_ms=30.5,
                plan_ms_runs=(32.5, 30.5),
                status="no_grasp",
                reason="the object is wider than the 2f85 opening everywhere",
                contact_model="soft",
                cost="sum",
                repeatable=None,
                spread_m=None,
                contacts=None,
                rejections={"not_antiparallel": 97, "too_wide": 8},
                mm={t: None for t in TESTS},
                rel={t: None for t in TESTS},
            )
        },
        baseline=SamplerEntry(
            plan_ms=None,
            plan_ms_runs=(),
            found=0,
            runs=2,
            repeatable=None,
            spread_m=None,
            mm={t: None for t in TESTS},
            rel={t: None for t in TESTS},
        ),
        best_achievable=BestAchievable(mm=(0.0, 0.0), detail=()),
        resampled=Resampling(floating=ResampleCount(found=0, runs=2, spread_m=None)),
    )
    table = Table1Result(setup=setup, objects=(brick, clamp))
    return Table1Result(
        setup=setup,
        objects=table.objects,
        summary={t: summarize(table, test=t) for t in TESTS},
        ceiling=ceiling_summary(table),
    )


def _dumps(tables: dict[str, Table1Result]) -> str:
    return json.dumps(tables_to_json(tables), indent=1)


def test_json_round_trip_is_exact() -> None:
    """to_json -> JSON text -> from_json gives an equal record and the same bytes again; field order,
    optional fields left out while None, ints kept ints."""
    table = _table()
    text = _dumps({"2f85": table})
    back = tables_from_json(json.loads(text))
    assert back == {"2f85": table}
    assert _dumps(back) == text
    data = json.loads(text)["2f85"]
    assert list(data) == ["setup", "objects", "summary"]
    assert list(data["summary"]) == ["robust_fc", "robust_fc_svd", "ceiling"]
    assert data["setup"]["friction"] == 1 and isinstance(data["setup"]["friction"], int)
    ok, none = data["objects"][0]["ours"]["default (sum/auto)"], data["objects"][1]["ours"]["default (sum/auto)"]
    # The plan found a grasp: width, no rejections; it found none: rejections, no width.
    assert "rejections" not in ok and list(ok).index("width_m") == list(ok).index("contacts") + 1
    assert "width_m" not in none and list(none).index("rejections") == list(none).index("contacts") + 1
    assert data["objects"][0]["object"] == "061_foam_brick" and "object_id" not in data["objects"][0]
    assert "per_seed" not in data["objects"][1]["baseline"] and "table" not in data["objects"][1]["resampled"]


def test_the_comparisons_own_trials_round_trip() -> None:
    """ceiling_trials in the setup and ours' ceiling_mm come back from the JSON as written; a file
    without them (the fixture) has neither key."""
    import dataclasses

    table = _table()
    brick = table.objects[0]
    entry = dataclasses.replace(brick.ours["default (sum/auto)"], ceiling_mm=(0.999, 0.512))
    table = dataclasses.replace(
        table,
        setup=dataclasses.replace(table.setup, ceiling_trials=1000),
        objects=(dataclasses.replace(brick, ours={"default (sum/auto)": entry}), *table.objects[1:]),
    )
    text = _dumps({"2f85": table})
    assert tables_from_json(json.loads(text)) == {"2f85": table}
    data = json.loads(text)["2f85"]
    assert data["setup"]["ceiling_trials"] == 1000
    assert data["objects"][0]["ours"]["default (sum/auto)"]["ceiling_mm"] == [0.999, 0.512]
    assert "ceiling_mm" not in data["objects"][1]["ours"]["default (sum/auto)"]
    plain = json.loads(_dumps({"2f85": _table()}))["2f85"]
    assert "ceiling_trials" not in plain["setup"]


def test_the_resampled_tops_robust_fc_round_trips_and_is_tabled_as_ranges() -> None:
    """ResampleCount.robust_fc comes back from the JSON as written, and the markdown tables it per
    setting as the lowest-highest over the samples with a grasp, per σ (one value where they agree);
    a table whose resamplings hold none (the fixture) has no such table."""
    import dataclasses

    table = _table()
    brick = table.objects[0]
    assert brick.resampled is not None
    floating = dataclasses.replace(brick.resampled.floating, robust_fc=((1.0, 0.52), (0.998, 0.61)))
    table_ = dataclasses.replace(brick.resampled.table, robust_fc=(None, None))
    resampled = dataclasses.replace(brick.resampled, floating=floating, table=table_)
    table = dataclasses.replace(table, objects=(dataclasses.replace(brick, resampled=resampled), *table.objects[1:]))
    text = _dumps({"2f85": table})
    assert tables_from_json(json.loads(text)) == {"2f85": table}
    assert json.loads(text)["2f85"]["objects"][0]["resampled"]["table"]["robust_fc"] == [None, None]
    md = table1_markdown(table)
    assert "| Foam Brick | 1.00 / 0.52–0.61 | – | – |" in md  # 0.998 and 1.0 both print 1.00
    assert "How well the resampled top grasps hold" not in table1_markdown(_table())


def test_summaries_count_the_cells() -> None:
    """Summaries against hand counts: ours grasps 2 of 4 cells (mean 0.77), the paper's 1.0 / 1.0 at
    σ 0, 1 beats 0.54, the sampler 1.0 / 0.41; the ceiling cells are those with best >= 0.3."""
    table = _table()
    assert table.summary is not None and table.ceiling is not None
    s = table.summary["robust_fc"]
    assert (s.cells, s.ours_cells, s.no_grasp) == (4, 2, ("050_medium_clamp",))
    assert s.ours_mean == pytest.approx(0.77)
    assert s.ours_ge_paper == 1 and s.ours_ge_sampler == 2
    assert s.sampler_mean == pytest.approx(0.705)
    c = table.ceiling
    assert (c.cells, c.at_target, c.short) == (2, 2, ())
    assert c.mean_ratio == 1.0


def test_the_resampling_table_counts_the_objects_within_10_mm() -> None:
    """The brick: a grasp on both floating samples 3.8 mm apart, none on the table, both noisy ones
    12.1 mm apart up to its mirror; the clamp: nothing floating. The sentence counts them."""
    md = table1_markdown(_table())
    assert "| Foam Brick | mirror x1 | 2/2 | 3.8 | 0/2 | – | 2/2 | 12.5 / 12.1 |" in md
    assert (
        "Of the objects with a grasp on some sample: floating 1/1 with a grasp on every sample, 1 of them "
        "within 10 mm; noisy 1/1 with a grasp on every sample, 0 of them within 10 mm." in md
    )


def test_a_file_without_the_later_fields_reads_and_writes_back_unchanged() -> None:
    """A file as older versions wrote it (no support plane, ceiling settings, summary, best-achievable or
    resampling): it reads, writes back byte-identical, and the markdown leaves those sections out."""
    data = tables_to_json({"2f85": _table()})
    old = copy.deepcopy(data)
    for key in ("support_plane", "ceiling", "ceiling_samples", "resamples"):
        del old["2f85"]["setup"][key]
    del old["2f85"]["summary"]
    for row in old["2f85"]["objects"]:
        del row["best_achievable"], row["resampled"]
    tables = tables_from_json(json.loads(json.dumps(old)))
    assert json.dumps(tables_to_json(tables), indent=1) == json.dumps(old, indent=1)
    table = tables["2f85"]
    assert table.setup.support_plane is None and table.summary is None and table.ceiling is None
    md = table1_markdown(table)
    full = table1_markdown(_table())
    for section in ("best achievable", "Stability under resampling", "Clouds float free"):
        assert section in full and section not in md


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.pop("setup"), "table1.json['2f85'] lacks 'setup'"),
        (lambda d: d["setup"].update(trials="50"), "table1.json['2f85'].setup.trials must be an integer, got str"),
        (lambda d: d["setup"].update(variants={}), "setup.variants is empty"),
        (
            lambda d: d["objects"][1]["ours"]["default (sum/auto)"]["mm"].update(robust_fc=[0.5, "x"]),
            "table1.json['2f85'].objects[1].ours['default (sum/auto)'].mm['robust_fc'][1] must be a number, got str",
        ),
        (lambda d: d["objects"][0]["baseline"].update(repeatable=1), "baseline.repeatable must be true or false"),
        (lambda d: d.update(objects={}), "table1.json['2f85'].objects must be an array, got dict"),
    ],
)
def test_a_malformed_file_names_the_bad_value(edit, message) -> None:
    data = tables_to_json({"2f85": _table()})
    edit(data["2f85"])
    with pytest.raises(InputError) as err:
        tables_from_json(json.loads(json.dumps(data)))
    assert message in str(err.value)


def _script():
    spec = importlib.util.spec_from_file_location("reproduce_table1", REPO / "scripts" / "reproduce_table1.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_from_json_rerenders_a_written_file_byte_identically(tmp_path, capsys) -> None:
    """reproduce_table1.py --from-json on a table1.json: table1.json written again is the same bytes,
    and table1.md is the markdown of the records below the pictures it links, which exist; without
    the meshes (a --ycb that holds none) no grasp tiles, and a note says why."""
    pytest.importorskip("matplotlib")
    src = tmp_path / "in.json"
    src.write_text(_dumps({"2f85": _table()}))
    out = tmp_path / "out"
    assert _script().main(["--from-json", str(src), "--out", str(out), "--ycb", str(tmp_path / "no_ycb")]) == 0
    assert (out / "table1.json").read_bytes() == src.read_bytes()
    md = (out / "table1.md").read_text()
    links = (
        "![Ours against the best achievable grasp per object and σ](table1.png)\n\n"
        "![The top grasp's spread under resampling](table1_stability.png)\n\n"
    )
    assert md == "# Table I reproduction\n\n" + links + table1_markdown(_table(), title="Table I")
    assert (out / "table1.png").read_bytes()[:4] == b"\x89PNG" and (out / "table1_stability.png").is_file()
    assert not list(out.glob("table1_grasps_*"))
    assert "no grasp tiles: 050_medium_clamp, 061_foam_brick not found under" in capsys.readouterr().err


def test_without_matplotlib_the_tables_come_without_pictures(tmp_path, monkeypatch, capsys) -> None:
    """No Matplotlib: table1.md and table1.json as ever, no picture and no link to one, and a note
    that names the extra."""
    src = tmp_path / "in.json"
    src.write_text(_dumps({"2f85": _table()}))
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib raises ImportError
    assert _script().main(["--from-json", str(src), "--out", str(tmp_path / "out")]) == 0
    md = (tmp_path / "out" / "table1.md").read_text()
    assert md == "# Table I reproduction\n\n" + table1_markdown(_table(), title="Table I")
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["table1.json", "table1.md"]
    assert "pip install 'quickgrasp[viz]'" in capsys.readouterr().err


@pytest.mark.skipif(
    not {"061_foam_brick", "050_medium_clamp"} <= set(ycb_objects()), reason="YCB meshes not found (set QUICKGRASP_YCB)"
)
def test_grasp_tiles_come_with_the_meshes(tmp_path) -> None:
    """With the meshes, per gripper a picture of Table I's grasps and one of the resamples' top grasps
    on a table, linked at the end of table1.md."""
    pytest.importorskip("matplotlib")
    src = tmp_path / "in.json"
    src.write_text(_dumps({"2f85": _table(), "3f-pinch": _table()}))
    assert _script().main(["--from-json", str(src), "--out", str(tmp_path / "out")]) == 0
    md = (tmp_path / "out" / "table1.md").read_text()
    for gripper in ("2f85", "3f-pinch"):
        assert (tmp_path / "out" / f"table1_grasps_{gripper}.png").is_file()
        assert f"![Where the grasps are: {gripper}](table1_grasps_{gripper}.png)" in md
        assert (tmp_path / "out" / f"table1_resampled_{gripper}.png").is_file()
        assert f"(table1_resampled_{gripper}.png)" in md
    assert md.index("## Where the grasps are") > md.index("## Table I")


def test_a_picture_that_fails_loses_no_table(tmp_path, monkeypatch, capsys) -> None:
    """A picture that raises: table1.md and table1.json are written all the same, the picture is left
    out (and unlinked) with a note, and an old copy of it is not left behind."""
    pytest.importorskip("matplotlib")
    import quickgrasp.table1_plot as table1_plot

    def broken(*args, **kwargs):
        raise ValueError("no room on the canvas")

    src = tmp_path / "in.json"
    src.write_text(_dumps({"2f85": _table()}))
    out = tmp_path / "out"
    out.mkdir()
    (out / "table1.png").write_bytes(b"old")
    monkeypatch.setattr(table1_plot, "plot_scores", broken)
    assert _script().main(["--from-json", str(src), "--out", str(out), "--ycb", str(tmp_path / "no_ycb")]) == 0
    assert (out / "table1.json").read_bytes() == src.read_bytes()
    md = (out / "table1.md").read_text()
    assert "table1.png" not in md and "(table1_stability.png)" in md
    assert not (out / "table1.png").exists()
    assert "table1.png not drawn: no room on the canvas" in capsys.readouterr().err


def test_the_ceiling_sentence_says_how_its_candidates_were_drawn() -> None:
    """A table of the earlier rule drew its ceiling's candidates once; one that records
    ceiling_min_candidates drew until that many passed, and a pinch's says where B and C are."""
    import dataclasses

    table = _table()
    assert "among 300 antipodal contact pairs sampled on the mesh (axis" in table1_markdown(table)
    now = dataclasses.replace(table, setup=dataclasses.replace(table.setup, ceiling_min_candidates=200))
    md = table1_markdown(now)
    assert "sampled on the mesh, 300 at a time until 200 pass, at most 8 times (axis" in md
    assert "fingers B and C" not in md
    pinch = dataclasses.replace(now, setup=dataclasses.replace(now.setup, gripper="3f-pinch"))
    assert "; a pinch's fingers B and C on the surface points nearest them)" in table1_markdown(pinch)
