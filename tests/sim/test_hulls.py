"""Collision pieces: shipped hulls are read as they are; CoACD results are cached by (mesh hash, parameters)."""

from __future__ import annotations

import json
from pathlib import Path

import coacd
import numpy as np
import pytest
import trimesh

import sim.world.objects
from sim.errors import AssetError
from sim.world.hulls import CACHE_ENV, CoacdParams, cache_dir, cache_key, coacd_hulls, load_shipped_hulls
from sim.world.objects import ObjectSpec, make_object
from sim.world.ycb import ycb_dir

# Cheap settings: a 2-piece decomposition of a small L-shaped solid takes well under a second.
CHEAP = CoacdParams(
    threshold=0.2, max_convex_hull=4, preprocess_resolution=20, resolution=300,
    mcts_nodes=5, mcts_iterations=10, mcts_max_depth=1, max_ch_vertex=32,
)  # fmt: skip


def _l_shape() -> trimesh.Trimesh:
    """A non-convex L of two 4 cm boxes, 96 faces at most."""
    a = trimesh.creation.box(extents=(0.08, 0.04, 0.04))
    b = trimesh.creation.box(extents=(0.04, 0.04, 0.08))
    b.apply_translation((-0.02, 0.0, 0.04))
    return trimesh.boolean.union([a, b], engine="manifold")


def test_coacd_cache_hit_returns_identical_hulls_without_running_coacd(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The second call with the same mesh and parameters reads the cache; CoACD is never called again."""
    mesh = _l_shape()
    calls = []
    real = coacd.run_coacd

    def counting(*args, **kwargs):
        calls.append(kwargs)
        return real(*args, **kwargs)

    monkeypatch.setattr(coacd, "run_coacd", counting)
    first = coacd_hulls(mesh, CHEAP, cache=tmp_path)
    assert len(calls) == 1 and calls[0]["seed"] == 0
    assert len(first) >= 2 and all(h.is_convex for h in first)
    assert sum(h.volume for h in first) >= 0.95 * mesh.volume  # pieces cover the solid

    def forbidden(*args, **kwargs):
        raise AssertionError("CoACD must not run on a cache hit")

    monkeypatch.setattr(coacd, "run_coacd", forbidden)
    second = coacd_hulls(mesh.copy(), CHEAP, cache=tmp_path)
    assert len(second) == len(first)
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a.vertices, b.vertices)
        np.testing.assert_array_equal(a.faces, b.faces)
    assert [p.name for p in (tmp_path / "coacd").iterdir()] == [f"{cache_key(mesh, CHEAP)}.npz"]


def test_coacd_with_the_fixed_seed_is_repeatable(tmp_path: Path) -> None:
    """Two cold runs (separate caches) give bit-identical pieces: the cache never hides nondeterminism."""
    mesh = _l_shape()
    a = coacd_hulls(mesh, CHEAP, cache=tmp_path / "a")
    b = coacd_hulls(mesh, CHEAP, cache=tmp_path / "b")
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.vertices, y.vertices)
        np.testing.assert_array_equal(x.faces, y.faces)


def test_cache_key_changes_with_the_mesh_and_with_any_parameter() -> None:
    mesh = _l_shape()
    key = cache_key(mesh, CHEAP)
    assert cache_key(mesh.copy(), CHEAP) == key
    assert cache_key(mesh, CoacdParams(**{**CHEAP.__dict__, "seed": 1})) != key
    assert cache_key(mesh, CoacdParams(**{**CHEAP.__dict__, "threshold": 0.1})) != key
    moved = mesh.copy()
    moved.apply_translation((1e-6, 0.0, 0.0))
    assert cache_key(moved, CHEAP) != key


def test_cache_dir_honours_the_environment(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "c"))
    assert cache_dir() == tmp_path / "c"
    monkeypatch.delenv(CACHE_ENV)
    assert cache_dir().name == "quickgrasp"


def test_shipped_collision_pieces_are_loaded_in_name_order(tmp_path: Path) -> None:
    """collision_*.stl pieces are returned sorted by file name, whatever order the files were written in."""
    edges = {"collision_02.stl": 0.03, "collision_00.stl": 0.01, "collision_01.stl": 0.02}
    for name, edge in edges.items():  # written out of order
        trimesh.creation.box(extents=(edge, edge, edge)).export(tmp_path / name)
    (tmp_path / "notes_collision_99.stl").write_text("not a piece")  # the prefix must start the name
    hulls = load_shipped_hulls(tmp_path)
    assert [round(float(h.extents[0]), 6) for h in hulls] == [edges[n] for n in sorted(edges)]
    assert all(h.is_convex and h.is_watertight for h in hulls)


@pytest.mark.ycb
def test_shipped_ycb_collision_pieces_match_objects_json() -> None:
    """The pieces beside a YCB mesh are read as closed convex meshes, as many as objects.json lists."""
    folder = ycb_dir() / "006_mustard_bottle"
    meta = json.loads((ycb_dir() / "objects.json").read_text())["006_mustard_bottle"]["collision"]
    hulls = load_shipped_hulls(folder)
    assert len(hulls) == meta["n_pieces"]
    assert all(h.is_convex and h.is_watertight for h in hulls)
    assert np.isclose(sum(len(h.faces) for h in hulls), meta["faces"])


@pytest.mark.ycb
def test_ycb_object_without_shipped_pieces_is_decomposed_with_its_params(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """With no collision_*.stl beside the mesh, make_object hands the visual mesh and ObjectSpec.coacd to CoACD."""
    folder = tmp_path / "061_foam_brick"
    folder.mkdir()
    src = ycb_dir() / "061_foam_brick"
    for name in ("textured.obj", "textured.mtl", "texture_map.png"):
        (folder / name).symlink_to(src / name)
    seen = {}

    def fake(mesh, params, *, cache=None):
        seen.update(faces=len(mesh.faces), params=params, cache=cache)
        return (mesh.convex_hull,)

    monkeypatch.setattr(sim.world.objects, "coacd_hulls", fake)
    obj = make_object(ObjectSpec("ycb", ycb_id="061_foam_brick", coacd=CHEAP), ycb_dir=tmp_path, cache_dir=tmp_path)
    assert seen == {"faces": 16384, "params": CHEAP, "cache": tmp_path}
    assert len(obj.hulls) == 1


def test_unreadable_collision_piece_is_an_asset_error(tmp_path: Path) -> None:
    (tmp_path / "collision_00.stl").write_bytes(b"solid x\nendsolid x\n")
    with pytest.raises(AssetError, match="collision_00.stl"):
        load_shipped_hulls(tmp_path)


def test_bad_coacd_parameters_are_rejected() -> None:
    with pytest.raises(AssetError, match="threshold"):
        CoacdParams(threshold=0.0)
    with pytest.raises(AssetError, match="max_convex_hull"):
        CoacdParams(max_convex_hull=0)


def _decompose_in_child(cache: str, out: str, log_path: str, barrier) -> None:
    """Child process of the test below: wait for the sibling, then decompose the L shape into ``cache``."""
    import logging

    logging.basicConfig(filename=log_path, level=logging.INFO, format="%(message)s")
    mesh = _l_shape()
    barrier.wait()
    hulls = coacd_hulls(mesh, CHEAP, cache=Path(cache))
    np.savez(
        out, **{f"v{i}": h.vertices for i, h in enumerate(hulls)}, **{f"f{i}": h.faces for i, h in enumerate(hulls)}
    )


def test_two_processes_decomposing_the_same_mesh_at_once_share_one_valid_cache_entry(tmp_path: Path) -> None:
    """Started together, one process runs CoACD and the other waits for its entry: the same pieces in both,
    CoACD run once, and the cache folder holds exactly one finished entry (no temporary files)."""
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    barrier = ctx.Barrier(2)
    procs = [
        ctx.Process(
            target=_decompose_in_child,
            args=(str(tmp_path / "cache"), str(tmp_path / f"out{i}.npz"), str(tmp_path / f"log{i}"), barrier),
        )
        for i in range(2)
    ]
    for p in procs:
        p.start()
    for p in procs:
        p.join(timeout=120)
        assert p.exitcode == 0
    runs = sum((tmp_path / f"log{i}").read_text().count("Running CoACD") for i in range(2))
    assert runs == 1
    with np.load(tmp_path / "out0.npz") as a, np.load(tmp_path / "out1.npz") as b:
        assert sorted(a.files) == sorted(b.files) and len(a.files) >= 4
        for name in a.files:
            np.testing.assert_array_equal(a[name], b[name])
    assert [p.name for p in (tmp_path / "cache" / "coacd").iterdir()] == [f"{cache_key(_l_shape(), CHEAP)}.npz"]
