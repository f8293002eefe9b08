"""Reproduce the paper's Table I (robust force closure on YCB, QuickGrasp vs a GPD-style sampler).

Usage:
    python scripts/reproduce_table1.py --ycb ../shared/ycb --out results/table1
    python scripts/reproduce_table1.py --objects 061_foam_brick 016_pear --out /tmp/t1 --grippers 3f-pinch
    python scripts/reproduce_table1.py --out results/table1 --sweep        # costs x contact models
    python scripts/reproduce_table1.py --out results/table1 --from-json results/table1/table1.json
    python scripts/reproduce_table1.py --out /tmp/t1 --reuse-from docs/table1/table1.json  # a planner change, ~1 min

Writes DIR/table1.md (the paper's layout, the paper's numbers beside ours, the stress table,
timing and repeatability; one section per gripper), DIR/table1.json (every number) and, with
Matplotlib (the `viz` extra), the pictures the markdown shows: DIR/table1.png (ours against the
best achievable grasp per object and σ), DIR/table1_stability.png (the top grasp's spread
under resampling), DIR/table1_grasps_GRIPPER.png (where the grasps are on each object) and
DIR/table1_resampled_GRIPPER.png (each resample's top grasp, on a table).
"""

from __future__ import annotations

import functools
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quickgrasp.baselines import GPDSamplerConfig
from quickgrasp.config import CONTACT_MODELS, COSTS, PlannerConfig
from quickgrasp.errors import InputError, QuickGraspError
from quickgrasp.exitcodes import EXIT_BAD_INPUT, EXIT_OK
from quickgrasp.mesh import load_mesh, sample_surface, ycb_mesh_path
from quickgrasp.table1 import (
    PAPER_TABLE1,
    SIGMAS_MM,
    SIGMAS_REL,
    Table1Config,
    Table1Result,
    Variant,
    run_table1,
    table1_markdown,
    tables_from_json,
    tables_to_json,
)
from quickgrasp.usage import OneLineParser
from quickgrasp.ycb import ycb_objects, ycb_root

#: Surface samples each grasp tile draws.
GRASP_TILE_POINTS = 6000


@dataclass(frozen=True)
class Args:
    ycb: Path | None
    out: Path
    objects: tuple[str, ...] | None
    grippers: tuple[str, ...]
    sweep: bool
    costs: tuple[str, ...]
    models: tuple[str, ...]
    trials: int
    runs: int
    seed: int
    progress: bool
    from_json: Path | None
    reuse_from: Path | None
    sigmas_mm: tuple[float, ...]
    sigmas_rel: tuple[float, ...]
    support_plane: str
    ceiling: bool
    ceiling_samples: int
    ceiling_trials: int
    resamples: int


def parse_args(argv: list[str] | None = None) -> Args:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ycb", type=Path, default=None, help="YCB folder (default: QUICKGRASP_YCB or ../shared/ycb)")
    parser.add_argument(
        "--out", type=Path, required=True, help="output folder for table1.md, table1.json and the pictures"
    )
    parser.add_argument(
        "--objects", nargs="+", default=None, help=f"YCB ids (default: the paper's {len(PAPER_TABLE1)} objects)"
    )
    parser.add_argument(
        "--grippers",
        nargs="+",
        default=["3f-pinch", "2f85"],
        help="grippers, one table each; the first is the paper's (default: 3f-pinch 2f85)",
    )
    parser.add_argument("--sweep", action="store_true", help="also run our planner for every cost x contact model")
    parser.add_argument("--costs", nargs="+", default=list(COSTS), choices=COSTS, help="costs for --sweep")
    parser.add_argument(
        "--models",
        nargs="+",
        default=["auto", "soft", "point"],
        choices=list(CONTACT_MODELS),
        help="planner contact models for --sweep",
    )
    parser.add_argument("--trials", type=int, default=100, help="perturbations per grasp (default 100)")
    parser.add_argument("--runs", type=int, default=5, help="repeated runs / sampler seeds (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="root seed (default 0)")
    parser.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")
    parser.add_argument(
        "--sigmas-mm",
        nargs="*",
        type=float,
        default=list(SIGMAS_MM),
        help="main-table σ per axis [mm] (default 2 5 10)",
    )
    parser.add_argument(
        "--sigmas-rel",
        nargs="*",
        type=float,
        default=list(SIGMAS_REL),
        help="stress σ as fractions of the bounding-box diagonal (default 0.02 0.05 0.1; none: skip)",
    )
    parser.add_argument(
        "--support-plane",
        choices=("none", "auto"),
        default="none",
        help="'none' (default): floating complete clouds, the paper's simulation protocol; "
        "'auto': both planners keep the gripper above a plane under the object",
    )
    parser.add_argument(
        "--no-ceiling",
        dest="ceiling",
        action="store_false",
        help="skip the best-achievable estimate (ours / best columns)",
    )
    parser.add_argument(
        "--ceiling-samples",
        type=int,
        default=1000,
        help="surface samples per draw of the best-achievable estimate's antipodal candidates, per object "
        "and σ, drawn until 200 pass (default 1000)",
    )
    parser.add_argument(
        "--ceiling-trials",
        type=int,
        default=1000,
        help="perturbations for ours / best: the best's finalists and ours' top grasp are scored on this many "
        "(default 1000; the main table keeps --trials)",
    )
    parser.add_argument(
        "--resamples", type=int, default=6, help="fresh surface samples for the stability table (default 6; 0: skip)"
    )
    parser.add_argument(
        "--from-json", type=Path, default=None, help="only re-render table1.md and the pictures from a table1.json"
    )
    parser.add_argument(
        "--reuse-from",
        type=Path,
        default=None,
        help="take the sampler's results and the best-achievable estimates from a table1.json of the same "
        "settings (they do not depend on our planner): only our planner is run again, in a fraction of the time",
    )
    a = parser.parse_args(argv)
    return Args(
        ycb=a.ycb,
        out=a.out,
        objects=tuple(a.objects) if a.objects else None,
        grippers=tuple(a.grippers),
        sweep=a.sweep,
        costs=tuple(a.costs),
        models=tuple(a.models),
        trials=a.trials,
        runs=a.runs,
        seed=a.seed,
        progress=a.progress,
        from_json=a.from_json,
        reuse_from=a.reuse_from,
        sigmas_mm=tuple(a.sigmas_mm),
        sigmas_rel=tuple(a.sigmas_rel),
        support_plane=a.support_plane,
        ceiling=a.ceiling,
        ceiling_samples=a.ceiling_samples,
        ceiling_trials=a.ceiling_trials,
        resamples=a.resamples,
    )


def _variants(args: Args, gripper: str) -> tuple[Variant, ...]:
    base = PlannerConfig(support_plane=args.support_plane)
    variants = [Variant(f"default ({base.cost}/{base.contact_model})", base)]
    if args.sweep:
        for cost in args.costs:
            for model in args.models:
                if model == "pinch3" and gripper != "3f-pinch":
                    continue
                cfg = base.replace(cost=cost, contact_model=model)
                if cfg != base:
                    variants.append(Variant(f"{cost}/{model}", cfg))
    return tuple(variants)


def _progress(label: str, enabled: bool):
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # tqdm comes with the `sim` extra; without it, no bar
        return None
    return lambda items: tqdm(items, desc=label, unit="object")


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    sections: list[str] = []
    results: dict[str, Table1Result] = {}
    try:
        if args.from_json is not None:
            results = _read_tables(args.from_json, "--from-json")
            try:
                sections = [
                    table1_markdown(r, title="Table I" if i == 0 else f"Table I, {g} variant")
                    for i, (g, r) in enumerate(results.items())
                ]
            except (ValueError, KeyError, TypeError, AttributeError) as exc:  # a value the tables cannot show
                raise InputError(
                    f"--from-json {args.from_json} is not a table1.json written by this script "
                    f"({type(exc).__name__}: {exc})"
                ) from exc
        earlier: dict[str, Table1Result] = {}
        if args.reuse_from is not None and args.from_json is None:
            earlier = _read_tables(args.reuse_from, "--reuse-from")
            lacking = [g for g in args.grippers if g not in earlier]
            if lacking:
                has = ", ".join(earlier) or "none"
                raise InputError(
                    f"--reuse-from {args.reuse_from} has no table for {', '.join(lacking)} (it has {has}): "
                    f"pass --grippers {' '.join(earlier) or '...'} or drop --reuse-from"
                )
    except QuickGraspError as exc:
        print(f"reproduce_table1: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        for gripper in args.grippers if args.from_json is None else ():
            cfg = Table1Config(
                ycb=args.ycb,
                objects=args.objects,
                gripper=gripper,
                variants=_variants(args, gripper),
                trials=args.trials,
                runs=args.runs,
                seed=args.seed,
                sigmas_mm=args.sigmas_mm,
                sigmas_rel=args.sigmas_rel,
                ceiling=args.ceiling,
                ceiling_samples=args.ceiling_samples,
                ceiling_trials=args.ceiling_trials,
                resamples=args.resamples,
                baseline=GPDSamplerConfig(preprocess=PlannerConfig(support_plane=args.support_plane)),
                reuse=earlier.get(gripper),
            )
            result = run_table1(cfg, progress=_progress(f"Table I, {gripper}", args.progress))
            title = "Table I" if gripper == args.grippers[0] else f"Table I, {gripper} variant"
            sections.append(table1_markdown(result, title=title))
            results[gripper] = result
    except QuickGraspError as exc:
        print(f"reproduce_table1: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    args.out.mkdir(parents=True, exist_ok=True)
    # The numbers first: a picture that fails loses no run.
    (args.out / "table1.json").write_text(json.dumps(tables_to_json(results), indent=1))
    (args.out / "table1.md").write_text(_markdown(sections, []))
    pictures = write_pictures(results, args.out, args.ycb)
    md = _markdown(sections, pictures)
    (args.out / "table1.md").write_text(md)
    print(md)
    written = ["table1.md", "table1.json"] + [name for name, _ in pictures]
    print("wrote " + ", ".join(str(args.out / name) for name in written))
    return EXIT_OK


def _read_tables(path: Path, flag: str) -> dict[str, Table1Result]:
    """The tables of a table1.json given as ``flag``; InputError naming the file when it cannot be read."""
    try:
        return tables_from_json(json.loads(path.read_text()))
    except OSError as exc:
        raise InputError(f"cannot read {flag} {path}: {exc.strerror or exc}") from exc
    except (ValueError, KeyError, TypeError, AttributeError) as exc:  # InputError: a key or value the tables lack
        raise InputError(
            f"{flag} {path} is not a table1.json written by this script ({type(exc).__name__}: {exc})"
        ) from exc


def _markdown(sections: list[str], pictures: list[tuple[str, str]]) -> str:
    """table1.md: the summary pictures first, then each gripper's tables, then where the grasps are
    (Table I's, and each resample's on a table)."""
    tiles = [p for p in pictures if p[0].startswith(("table1_grasps_", "table1_resampled_"))]
    head = "".join(f"![{alt}]({name})\n\n" for name, alt in pictures if (name, alt) not in tiles)
    md = "# Table I reproduction\n\n" + head + "\n".join(sections)
    if tiles:
        md += "\n## Where the grasps are\n\n" + "\n\n".join(f"![{alt}]({name})" for name, alt in tiles) + "\n"
    return md


#: The pictures' file names: the script removes its own old ones before drawing new ones.
PICTURES = ("table1.png", "table1_stability.png", "table1_grasps_*.png", "table1_resampled_*.png")


def write_pictures(results: dict[str, Table1Result], out: Path, ycb: Path | None) -> list[tuple[str, str]]:
    """The pictures of ``results`` in ``out``: (file name, alt text) of each written, after the old
    ones are removed. [] without Matplotlib or without results; no tiles where the YCB meshes are not
    found; a picture that fails is left out. Each is said on stderr."""
    for pattern in PICTURES:
        for old in out.glob(pattern):
            old.unlink()
    if not results:
        return []
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        print(
            "reproduce_table1: note: Matplotlib is not installed, so no pictures; pip install 'quickgrasp[viz]'",
            file=sys.stderr,
        )
        return []
    from quickgrasp.table1_plot import plot_grasps, plot_resampled, plot_scores, plot_stability

    jobs: list[tuple[str, str, Callable[[Path], object]]] = [
        (
            "table1.png",
            "Ours against the best achievable grasp per object and σ",
            functools.partial(plot_scores, results),
        )
    ]
    if any(r.resampled is not None for table in results.values() for r in table.objects):
        jobs.append(
            (
                "table1_stability.png",
                "The top grasp's spread under resampling",
                functools.partial(plot_stability, results),
            )
        )
    root = ycb if ycb is not None else ycb_root()
    ids = {r.object_id for table in results.values() for r in table.objects}
    missing = sorted(ids - set(ycb_objects(root)))
    if missing:
        print(
            f"reproduce_table1: note: no grasp tiles: {', '.join(missing)} not found under {root} (give --ycb)",
            file=sys.stderr,
        )
    else:
        # What the tiles draw on: GRASP_TILE_POINTS seeded surface samples of each mesh.
        clouds = {
            oid: sample_surface(load_mesh(ycb_mesh_path(oid, root)), GRASP_TILE_POINTS, np.random.default_rng(0))[0]
            for oid in sorted(ids)
        }
        for gripper, table in results.items():
            jobs.append(
                (
                    f"table1_grasps_{gripper}.png",
                    f"Where the grasps are: {gripper}",
                    functools.partial(plot_grasps, table, clouds),
                )
            )
        for gripper, table in results.items():
            if any(r.resampled is not None and r.resampled.table and r.resampled.table.tops for r in table.objects):
                jobs.append(
                    (
                        f"table1_resampled_{gripper}.png",
                        f"The top grasp of each resample on a table: {gripper}",
                        functools.partial(plot_resampled, table, clouds, setting="table"),
                    )
                )
    pictures = []
    for name, alt, draw in jobs:
        try:
            draw(out / name)
        except (QuickGraspError, ValueError, OSError) as exc:  # the tables stand without it
            print(f"reproduce_table1: note: {name} not drawn: {exc}", file=sys.stderr)
            continue
        pictures.append((name, alt))
    return pictures


if __name__ == "__main__":
    sys.exit(main())
