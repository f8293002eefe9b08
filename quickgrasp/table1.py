"""The paper's Table I on YCB: robust force closure of QuickGrasp vs the GPD-style sampler."""

from __future__ import annotations

import functools
import logging
import math
import time
import zlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from quickgrasp.baselines import GPDSamplerConfig, sample_grasps
from quickgrasp.config import PlannerConfig
from quickgrasp.contact import pinch3_contacts
from quickgrasp.errors import ConfigError, InputError, QuickGraspError
from quickgrasp.evaluation import (
    CEILING_MAX_DRAWS,
    ClosureTest,
    ReferenceSurface,
    best_achievable,
    reference_surface,
    robust_force_closure,
)
from quickgrasp.gripper import GripperSpec, get_gripper
from quickgrasp.mesh import TriangleMesh, load_mesh, sample_surface, ycb_mesh_path
from quickgrasp.planner import plan
from quickgrasp.result import GraspPlan
from quickgrasp.symmetry import SYMMETRY_TOLERANCE, Symmetry, find_symmetry, symmetric_distance
from quickgrasp.table1_result import (
    BestAchievable,
    CeilingGrasp,
    CeilingSummary,
    ObjectRow,
    PaperRow,
    PlannerEntry,
    ResampleCount,
    Resampling,
    SamplerEntry,
    Scores,
    SupportPlanes,
    Table1Result,
    Table1Setup,
    TestSummary,
    VariantInfo,
    tables_from_json,
    tables_to_json,
)
from quickgrasp.ycb import PAPER_OBJECTS, ycb_metadata, ycb_objects, ycb_root

__all__ = [
    "PAPER_TABLE1",
    "SIGMAS_MM",
    "SIGMAS_REL",
    "Variant",
    "Table1Config",
    "run_table1",
    "reuse_mismatch",
    "table1_markdown",
    "summarize",
    "default_closure",
    "gripper_contacts",
    "contact_spread",
    "midpoint_spread",
    "squeeze_midpoint",
    "resampled_clouds",
    "has_best_achievable",
    "CeilingCell",
    "ceiling_cells",
    "ceiling_summary",
    "Table1Result",
    "tables_to_json",
    "tables_from_json",
]

log = logging.getLogger(__name__)

#: The paper's Table I (σ printed as 0.02 / 0.05 / 0.1, no unit): (ours, GPD) per σ.
#: ``None``: the paper found no grasp ("-").
PAPER_TABLE1: dict[str, PaperRow] = {
    "061_foam_brick": PaperRow(name="Foam Brick", ours=(1.0, 1.0, 0.99), gpd=(0.996, 0.996, 0.986)),
    "009_gelatin_box": PaperRow(name="Gelatin Box", ours=(1.0, 1.0, 0.97), gpd=(0.99, 0.996, 0.976)),
    "016_pear": PaperRow(name="Pear", ours=(1.0, 1.0, 1.0), gpd=(0.996, 1.0, 0.998)),
    "001_chips_can": PaperRow(name="Chips Can", ours=(0.98, 1.0, 0.99), gpd=(0.996, 1.0, 0.988)),
    "035_power_drill": PaperRow(name="Power Drill", ours=(1.0, 1.0, 1.0), gpd=(0.918, 0.910, 0.890)),
    "056_tennis_ball": PaperRow(name="Tennis Ball", ours=(1.0, 1.0, 0.99), gpd=(0.996, 0.998, 0.998)),
    "006_mustard_bottle": PaperRow(name="Mustard Bottle", ours=(1.0, 1.0, 1.0), gpd=(0.998, 0.996, 1.0)),
    "002_master_chef_can": PaperRow(name="Master Chef Can", ours=(1.0, 1.0, 1.0), gpd=(1.0, 1.0, 0.996)),
    "005_tomato_soup_can": PaperRow(name="Tomato Soup Can", ours=(1.0, 1.0, 1.0), gpd=(0.994, 0.998, 0.992)),
    "003_cracker_box": PaperRow(name="Cracker Box", ours=(0.98, 0.98, 0.99), gpd=(0.998, 0.998, 0.99)),
    "011_banana": PaperRow(name="Banana", ours=(1.0, 0.98, 0.99), gpd=(1.0, 0.996, 0.986)),
    "048_hammer": PaperRow(name="Hammer", ours=(0.89, 0.79, 0.85), gpd=(0.578, 0.848, 0.928)),
    "010_potted_meat_can": PaperRow(name="Potted Meat Can", ours=(1.0, 1.0, 1.0), gpd=(0.998, 0.998, 0.998)),
    "037_scissors": PaperRow(name="Scissors", ours=(0.94, 0.78, 0.77), gpd=(0.708, 0.718, 0.812)),
    "012_strawberry": PaperRow(name="Strawberry", ours=(0.18, 0.19, 0.17), gpd=(0.376, 0.318, 0.254)),
    "050_medium_clamp": PaperRow(name="Medium Clamp", ours=None, gpd=(0.676, 0.896, 0.896)),
}

#: Main table: σ per axis in millimetres (our reading of the paper's 0.02/0.05/0.1; README, Evaluation).
SIGMAS_MM = (2.0, 5.0, 10.0)
#: Stress table: σ as a fraction of the object's bounding-box diagonal.
SIGMAS_REL = (0.02, 0.05, 0.1)
#: Gaussian noise along the surface normal of the noisy resamples [m]: the testbed's D455 depth
#: model (sim/perception/depth_noise.py, 848 px stream) gives 0.92 mm at 0.7 m, 1.2 mm at 0.8 m.
RESAMPLE_NOISE_M = 0.001
#: The issue's stability bound on the top grasp's midpoint spread [m].
RESAMPLE_SPREAD_M = 0.010
#: The resampling table's settings: floating clouds, on a table, on a table with depth noise.
RESAMPLE_SETTINGS = ("floating", "table", "noisy")


@dataclass(frozen=True)
class Variant:
    """One configuration of our planner (a column family of the table)."""

    name: str
    config: PlannerConfig = field(default_factory=PlannerConfig)


def default_closure(gripper: GripperSpec, friction: float = 0.5) -> ClosureTest:
    """The force-closure test for a gripper: the convex-hull test with three hard point
    contacts for the pinch, two soft-finger contacts for a parallel jaw (two hard point
    contacts can never be force-closure: nothing resists spin about the contact line)."""
    model = "point" if gripper.contact_model == "pinch3" else "soft"
    return ClosureTest(test="hull", model=model, friction=friction)


@dataclass(frozen=True)
class Table1Config:
    """What to run.

    Attributes:
        ycb: YCB folder (None: ``QUICKGRASP_YCB`` or ``../shared/ycb``).
        objects: object ids (None: every object of the paper's table found under ``ycb``).
        gripper: preset name; the paper used the 3-finger pinch ("3f-pinch").
        variants: our planner's configurations; the first is the headline column.
        closure: the test deciding each trial (None: :func:`default_closure`).
        extra_tests: more tests scored on the same perturbations, e.g. ("svd",) for the
            paper's singular-value rule.
        sigmas_mm / sigmas_rel: perturbation levels (main / stress table).
        ceiling: also estimate the best robust force closure any grasp within the opening
            reaches (:func:`quickgrasp.evaluation.best_achievable`) at every σ in mm.
        ceiling_samples: surface samples per draw of the ceiling's antipodal candidates.
        ceiling_min_candidates: the ceiling draws ``ceiling_samples`` at a time until this many
            candidates pass (at most ``quickgrasp.evaluation.CEILING_MAX_DRAWS`` draws).
        ceiling_trials: perturbations for the comparison with the best achievable: the best's
            finalists are re-scored and its winner reported on this many, and ours' top grasp is
            scored on this many of its own (the main table keeps ``trials``, the paper's 100). A
            fraction of 100 trials has a standard error of up to 0.05, enough to put a grasp as
            good as the best under 0.9 x best by chance; of 1000, up to 0.016.
        resamples: fresh surface samples (other seeds, same size) the headline variant also
            plans on, floating, with a table under the object, and with a table and
            ``RESAMPLE_NOISE_M`` of depth-camera-like noise along the normals: grasp found k / n
            and the spread of the top grasp's squeeze-line midpoint.
        trials: perturbations per grasp (the paper: 100).
        runs: repeated runs per planner (ours: identical calls; baseline: seeds).
        cloud_points: points sampled from each mesh as the planners' complete cloud.
        reference_points: reference-surface samples.
        seed: root seed; every object's streams derive from it and the object id.
        baseline: the sampler's parameters.
        reuse: an earlier run of the same gripper and setup (:func:`reuse_mismatch`): each object it
            holds keeps that run's sampler results and best-achievable estimates, which do not depend
            on our planner, and only our planner's columns and the resamples are computed again, in a
            fraction of the time (the tables are the same as a full run's, bit for bit, but the wall
            time); objects it lacks are computed in full.
    """

    ycb: Path | None = None
    objects: tuple[str, ...] | None = None
    gripper: str = "3f-pinch"
    variants: tuple[Variant, ...] = (Variant("default"),)
    closure: ClosureTest | None = None
    extra_tests: tuple[str, ...] = ("svd",)
    sigmas_mm: tuple[float, ...] = SIGMAS_MM
    sigmas_rel: tuple[float, ...] = SIGMAS_REL
    trials: int = 100
    runs: int = 5
    cloud_points: int = 30_000
    reference_points: int = 200_000
    seed: int = 0
    baseline: GPDSamplerConfig = field(default_factory=GPDSamplerConfig)
    ceiling: bool = True
    ceiling_samples: int = 1000
    ceiling_min_candidates: int = 200
    ceiling_trials: int = 1000
    resamples: int = 6
    reuse: Table1Result | None = None

    def __post_init__(self) -> None:
        get_gripper(self.gripper)
        if not self.variants:
            raise ConfigError("Table1Config.variants needs at least one planner configuration")
        if len({v.name for v in self.variants}) != len(self.variants):
            raise ConfigError("Table1Config.variants need distinct names")
        for name in (
            "trials",
            "runs",
            "cloud_points",
            "reference_points",
            "ceiling_samples",
            "ceiling_min_candidates",
            "ceiling_trials",
        ):
            if not isinstance(getattr(self, name), int) or getattr(self, name) < 1:
                raise ConfigError(f"Table1Config.{name} must be a positive integer")
        if not isinstance(self.resamples, int) or self.resamples < 0:
            raise ConfigError("Table1Config.resamples must be an integer >= 0")
        if any(not s >= 0 for s in self.sigmas_mm + self.sigmas_rel):
            raise ConfigError("Table1Config sigmas must be >= 0")


def gripper_contacts(
    contacts: np.ndarray, normals: np.ndarray, poses: np.ndarray, gripper: GripperSpec
) -> tuple[np.ndarray, np.ndarray]:
    """The contacts the gripper really makes: a pinch gripper given two contacts puts
    fingers B and C side by side along the TCP y axis at the second one.

    Args:
        contacts, normals: (M, k, 3); poses: (M, 4, 4) ``T_cloud_tcp``.

    Returns:
        (M, k', 3) contacts and inward normals (k' = 3 for a pinch gripper).
    """
    if gripper.contact_model == "pinch3" and contacts.shape[-2] == 2:
        return pinch3_contacts(contacts, normals, poses[..., :3, 1], gripper.pinch_spacing)
    return contacts, normals


def contact_spread(tops: Sequence[np.ndarray]) -> float:
    """Spread of the top grasp over repeated runs [m]: the largest distance between a
    run's contacts and run 0's (two-finger grasps matched by the better finger order).

    Args:
        tops: R arrays (k, 3) of contacts.
    """
    if len(tops) < 2:
        return 0.0
    ref = tops[0]
    worst = 0.0
    for c in tops[1:]:
        if c.shape != ref.shape:
            return float("nan")
        d = np.linalg.norm(c - ref, axis=1).max()
        if c.shape[0] == 2:
            d = min(d, np.linalg.norm(c[::-1] - ref, axis=1).max())
        worst = max(worst, float(d))
    return worst


def squeeze_midpoint(contacts: np.ndarray) -> np.ndarray:
    """The squeeze line's midpoint of (k, 3) contacts: finger 1 / A and the centre of the others."""
    return 0.5 * (contacts[0] + contacts[1:].mean(axis=0))


def has_best_achievable(row: ObjectRow) -> bool:
    """Whether the row holds a best-achievable estimate (the cells :func:`ceiling_cells` gives)."""
    return row.best_achievable is not None and bool(row.best_achievable.mm)


def midpoint_spread(tops: Sequence[np.ndarray], symmetry: Symmetry | None = None) -> float:
    """Largest distance between the squeeze-line midpoints of top grasps [m] (for a pinch,
    the midpoint of finger A and the centre of B and C), up to the object's ``symmetry``
    when given (a can's grasps around its axis are one grasp).

    Args:
        tops: R arrays (k, 3) of contacts.
    """
    sym = Symmetry.none() if symmetry is None else symmetry
    mids = [squeeze_midpoint(t) for t in tops]
    return max((symmetric_distance(sym, a, b) for a in mids for b in mids), default=0.0)


def _object_seeds(seed: int, object_id: str) -> list[np.random.SeedSequence]:
    """Independent streams per object: cloud, reference surface, trials, baseline, ceiling,
    resampled clouds, and ours' trials for the comparison with the ceiling (spawning more
    children leaves the first ones unchanged)."""
    root = np.random.SeedSequence(entropy=seed, spawn_key=(zlib.crc32(object_id.encode()),))
    return root.spawn(7)


def _score(
    contacts: np.ndarray,
    surface: ReferenceSurface,
    sigmas: Sequence[float],
    trial_seqs: Sequence[np.random.SeedSequence],
    tests: dict[str, ClosureTest],
    trials: int,
    com: np.ndarray,
) -> dict[str, list[float]]:
    """Robust FC per test and σ; the noise of σ_i comes from ``trial_seqs[i]`` afresh, so every
    planner and test at one σ sees the same perturbation directions."""
    out: dict[str, list[float]] = {name: [] for name in tests}
    for sigma, seq in zip(sigmas, trial_seqs):
        for name, test in tests.items():
            rng = np.random.Generator(np.random.PCG64(seq))
            out[name].append(
                robust_force_closure(
                    contacts, surface, sigma=sigma, rng=rng, trials=trials, closure=test, com=com
                ).fraction
            )
    return out


def _scores(values: dict[str, list[float]], part: slice) -> Scores:
    return {k: tuple(v[part]) for k, v in values.items()}


def _no_scores(tests: dict[str, ClosureTest]) -> Scores:
    return {k: None for k in tests}


def _ours(
    variant: Variant,
    cloud: np.ndarray,
    com: np.ndarray,
    cfg: Table1Config,
    spec: GripperSpec,
    object_id: str,
    score: Callable[[np.ndarray], dict[str, list[float]]],
    tests: dict[str, ClosureTest],
    n_mm: int,
    versus: Callable[[np.ndarray], tuple[float, ...]] | None = None,
) -> PlannerEntry:
    """One variant of our planner on one object: ``cfg.runs`` identical calls, the top grasp scored
    once (and by ``versus``, for the comparison with the best achievable, when given)."""
    tops: list[np.ndarray] = []
    times: list[float] = []
    plan0: GraspPlan | None = None
    try:
        for _ in range(cfg.runs):
            p = plan(cloud, config=variant.config, gripper=spec, com=com)
            times.append(p.timing_ms["total"])
            plan0 = plan0 or p
            if p.ok:
                c, _ = gripper_contacts(p.grasps.contacts[:1], p.grasps.normals[:1], p.grasps.poses[:1], spec)
                tops.append(c[0])
    except QuickGraspError as exc:  # recorded, not fatal: the table shows which object and why
        log.warning("%s: planner error: %s", object_id, exc)
        return PlannerEntry(
            plan_ms=None,
            status="error",
            reason=str(exc),
            contact_model=None,
            cost=variant.config.cost,
            repeatable=None,
            spread_m=None,
            contacts=None,
            mm=_no_scores(tests),
            rel=_no_scores(tests),
        )
    assert plan0 is not None  # cfg.runs >= 1
    planned = PlannerEntry(
        plan_ms=float(np.median(times)),
        plan_ms_runs=tuple(times),
        status=plan0.status.value,
        reason=plan0.reason,
        contact_model=plan0.stats.get("contact_model"),
        cost=variant.config.cost,
        repeatable=None,
        spread_m=None,
        contacts=None,
        mm=_no_scores(tests),
        rel=_no_scores(tests),
    )
    if not plan0.ok:
        return replace(planned, rejections={k: int(v) for k, v in plan0.rejections.items()})
    scores = score(tops[0])
    return replace(
        planned,
        repeatable=len(tops) == cfg.runs and all(np.array_equal(t, tops[0]) for t in tops),
        spread_m=contact_spread(tops),
        contacts=_rows(tops[0]),
        width_m=float(plan0.grasps.widths[0]),
        mm=_scores(scores, slice(None, n_mm)),
        rel=_scores(scores, slice(n_mm, None)),
        ceiling_mm=None if versus is None else versus(tops[0]),
    )


def _rows(a: np.ndarray) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(row) for row in a.tolist())


def reuse_mismatch(earlier: Table1Setup, config: Table1Config) -> str | None:
    """Why ``earlier`` (a table's setup) cannot lend its sampler results and best-achievable
    estimates to a run of ``config``: the first setting they differ in, as a sentence; None when
    every setting those numbers depend on is the same (gripper, test, σ, trials, runs, samples,
    seed, the sampler's support plane; the ceiling's samples, candidates and trials where both
    estimate it, a file that does not say whether it did counting as one that did)."""
    spec = get_gripper(config.gripper)
    closure = config.closure or default_closure(spec)
    ours: dict[str, Any] = {
        "gripper": spec.name,
        "closure": closure.label,
        "extra_tests": tuple(config.extra_tests),
        "friction": closure.friction,
        "sigmas_mm": tuple(config.sigmas_mm),
        "sigmas_rel": tuple(config.sigmas_rel),
        "trials": config.trials,
        "runs": config.runs,
        "cloud_points": config.cloud_points,
        "reference_points": config.reference_points,
        "seed": config.seed,
        "baseline_samples": config.baseline.num_samples,
    }
    for name, value in ours.items():
        theirs = getattr(earlier, name)
        if theirs != value:
            return f"its {name} is {theirs}, this run's {value}"
    plane = config.baseline.preprocess.support_plane
    if earlier.support_plane is None or earlier.support_plane.baseline != plane:
        theirs = None if earlier.support_plane is None else earlier.support_plane.baseline
        return f"its sampler's support plane is {theirs}, this run's {plane}"
    if config.ceiling and earlier.ceiling is not False:
        if earlier.ceiling_samples != config.ceiling_samples:
            return f"its ceiling_samples is {earlier.ceiling_samples}, this run's {config.ceiling_samples}"
        if earlier.ceiling_min_candidates is None:
            # Tables before it: one draw, and a pinch scored from its fingers' positions beside the surface.
            return (
                "its best-achievable estimates follow an earlier rule (no ceiling_min_candidates; "
                "--no-ceiling reuses its sampler results)"
            )
        if earlier.ceiling_min_candidates != config.ceiling_min_candidates:
            return (
                f"its ceiling_min_candidates is {earlier.ceiling_min_candidates}, "
                f"this run's {config.ceiling_min_candidates}"
            )
        # Before ceiling_trials, the best's finalists were re-scored on `trials`.
        theirs = earlier.ceiling_trials if earlier.ceiling_trials is not None else earlier.trials
        if theirs != config.ceiling_trials:
            return f"its ceiling_trials is {theirs}, this run's {config.ceiling_trials}"

    return None


#: Relative difference [1] up to which an earlier run's COM and σ count as this run's. The relative σ
#: scale the reference surface's bounding-box diagonal, whose norm was NumPy's, through BLAS, until
#: 2026-12-24: OpenBLAS's kernels for different CPU types (``OPENBLAS_CORETYPE``) rounded it 1 ulp apart
#: on some meshes, so files written before then hold σ 1 ulp from this run's in another shell (the
#: diagonal is summed in Python now, the same bits under every kernel). Another mesh or objects.json
#: moves them by far more.
SAME_OBJECT_RTOL = 1e-9


def _same_object(row: ObjectRow, com: np.ndarray, sigmas: Sequence[float]) -> bool:
    """Whether an earlier run's row was computed for this object: the same COM and σ, to
    ``SAME_OBJECT_RTOL`` (of the COM's distance from the origin, and of each σ)."""
    if len(row.sigmas_m) != len(sigmas) or len(row.com) != len(com):
        return False
    scale = max(float(np.linalg.norm(com)), 1e-3)
    if not np.all(np.abs(np.asarray(row.com) - com) <= SAME_OBJECT_RTOL * scale):
        return False
    earlier, now = np.asarray(row.sigmas_m), np.asarray(sigmas)
    return bool(np.all(np.abs(earlier - now) <= SAME_OBJECT_RTOL * np.maximum(np.abs(now), 1e-12)))


def resampled_clouds(
    mesh: TriangleMesh, cfg: Table1Config, seq_resample: np.random.SeedSequence
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The stability table's ``cfg.resamples`` fresh ``cfg.cloud_points``-point samples of ``mesh``
    (streams spawned from ``seq_resample``, the object's sixth seed of :func:`_object_seeds`), and the
    same samples moved along their normals by ``N(0, RESAMPLE_NOISE_M^2)``, from streams spawned after
    the clean ones'."""
    samples = [
        sample_surface(mesh, cfg.cloud_points, np.random.Generator(np.random.PCG64(q)))[:2]
        for q in seq_resample.spawn(cfg.resamples)
    ]
    noisy = [
        pts + nrm * np.random.Generator(np.random.PCG64(q)).normal(0.0, RESAMPLE_NOISE_M, (len(pts), 1))
        for (pts, nrm), q in zip(samples, seq_resample.spawn(cfg.resamples))
    ]
    return [pts for pts, _ in samples], noisy


def _evaluate_object(
    object_id: str, cfg: Table1Config, spec: GripperSpec, root: Path, meta: dict[str, Any], reused: ObjectRow | None
) -> ObjectRow:
    seq_cloud, seq_ref, seq_trials, seq_base, seq_ceiling, seq_resample, seq_versus = _object_seeds(cfg.seed, object_id)
    mesh = load_mesh(ycb_mesh_path(object_id, root))
    cloud, _, _ = sample_surface(mesh, cfg.cloud_points, np.random.Generator(np.random.PCG64(seq_cloud)))
    surface = reference_surface(mesh, rng=np.random.Generator(np.random.PCG64(seq_ref)), n=cfg.reference_points)
    info = meta.get(object_id, {})
    com_given = info.get("center_mass_m")
    com = np.asarray(com_given if com_given is not None else cloud.mean(axis=0), dtype=float)
    diag = surface.bbox_diagonal
    sigmas = [s / 1000.0 for s in cfg.sigmas_mm] + [r * diag for r in cfg.sigmas_rel]
    trial_seqs = seq_trials.spawn(len(sigmas))
    versus_seqs = seq_versus.spawn(len(cfg.sigmas_mm))
    closure = cfg.closure or default_closure(spec)
    tests = {"robust_fc": closure}
    for name in cfg.extra_tests:
        tests[f"robust_fc_{name}"] = ClosureTest(
            test=name,
            model=closure.model,
            friction=closure.friction,
            torsion=closure.torsion,
            facets=closure.facets,
            svd_threshold=closure.svd_threshold,
        )
    n_mm = len(cfg.sigmas_mm)

    def headline_fc(top: np.ndarray, seqs: Sequence[np.random.SeedSequence], trials: int) -> tuple[float, ...]:
        """``top``'s robust force closure under the headline test at each σ in mm, one stream of ``seqs`` each."""
        return tuple(_score(top, surface, sigmas[:n_mm], seqs, {"c": closure}, trials, com)["c"])

    if reused is not None and not _same_object(reused, com, sigmas):
        raise InputError(
            f"{object_id}: the earlier run's COM or σ differ from this run's (another mesh or objects.json?); "
            "run without reusing it"
        )

    ours: dict[str, PlannerEntry] = {}
    for number, variant in enumerate(cfg.variants):
        # The stress σ (relative) only for the headline variant: the variant table is in mm.
        v_sigmas = sigmas if number == 0 else sigmas[:n_mm]

        def score(top: np.ndarray, v_sigmas: list[float] = v_sigmas) -> dict[str, list[float]]:
            return _score(top, surface, v_sigmas, trial_seqs, tests, cfg.trials, com)

        # The headline variant against the best achievable: its own cfg.ceiling_trials trials per σ.
        versus = (
            functools.partial(headline_fc, seqs=versus_seqs, trials=cfg.ceiling_trials)
            if number == 0 and cfg.ceiling
            else None
        )
        ours[variant.name] = _ours(variant, cloud, com, cfg, spec, object_id, score, tests, n_mm, versus)

    if reused is not None:
        baseline = reused.baseline
    else:
        baseline = _sampler_entry(
            object_id,
            cloud,
            cfg,
            spec,
            seq_base,
            lambda top: _score(top, surface, sigmas, trial_seqs, tests, cfg.trials, com),
            tests,
            n_mm,
        )
    best = None
    if cfg.ceiling and reused is not None and reused.best_achievable is not None:
        best = reused.best_achievable
    elif cfg.ceiling:
        best = _best_achievable_entry(surface, sigmas[:n_mm], seq_ceiling, spec, closure, cfg, com)
    if best is not None and any(g.across is None for g in best.detail):
        # Each σ's best grasp at every σ, on ours' trials of the comparison (so against ours on the same
        # noise): whether one grasp is near the best everywhere, as one plan must be. A reused file
        # written before this gets it here.
        best = replace(
            best,
            detail=tuple(
                replace(g, across=headline_fc(np.array(g.contacts), versus_seqs, cfg.ceiling_trials))
                if len(g.contacts)
                else replace(g, across=tuple(0.0 for _ in range(n_mm)))
                for g in best.detail
            ),
        )
    resampled = None
    if cfg.resamples:
        main_cfg = cfg.variants[0].config
        counts: dict[str, ResampleCount] = {}
        clouds, noisy = resampled_clouds(mesh, cfg, seq_resample)
        # Symmetry from every 10th reference point (a uniform 20 000-point sample of the surface).
        symmetry = find_symmetry(surface.points[::10])
        for label, support, inputs in (
            ("floating", "none", clouds),
            ("table", "auto", clouds),
            ("noisy", "auto", noisy),
        ):
            each: list[np.ndarray | None] = []
            for pts in inputs:
                try:
                    p = plan(pts, config=main_cfg.replace(support_plane=support), gripper=spec, com=com)
                except QuickGraspError:
                    each.append(None)
                    continue
                if p.ok:
                    c, _ = gripper_contacts(p.grasps.contacts[:1], p.grasps.normals[:1], p.grasps.poses[:1], spec)
                    each.append(c[0])
                else:
                    each.append(None)
            tops = [t for t in each if t is not None]
            # Each top grasp on the mesh, as the main table scores ours (its trials, the headline test).
            held = tuple(None if t is None else headline_fc(t, trial_seqs, cfg.trials) for t in each)
            counts[label] = ResampleCount(
                found=len(tops),
                runs=cfg.resamples,
                spread_m=midpoint_spread(tops) if tops else None,
                symmetric_spread_m=midpoint_spread(tops, symmetry) if tops else None,
                tops=tuple(None if t is None else _rows(t) for t in each),
                robust_fc=held,
            )
        resampled = Resampling(
            floating=counts["floating"], table=counts["table"], noisy=counts["noisy"], symmetry=symmetry.kind
        )
    paper = PAPER_TABLE1.get(object_id)
    return ObjectRow(
        object_id=object_id,
        name=paper.name if paper is not None else object_id,
        com=tuple(com.tolist()),
        com_source="objects.json center_mass_m" if com_given is not None else "cloud centroid",
        bbox_diagonal_m=diag,
        sigmas_m=tuple(sigmas),
        ours=ours,
        baseline=baseline,
        best_achievable=best,
        resampled=resampled,
    )


def _sampler_entry(
    object_id: str,
    cloud: np.ndarray,
    cfg: Table1Config,
    spec: GripperSpec,
    seq_base: np.random.SeedSequence,
    score: Callable[[np.ndarray], dict[str, list[float]]],
    tests: dict[str, ClosureTest],
    n_mm: int,
) -> SamplerEntry:
    """The GPD-style sampler on ``cloud``, ``cfg.runs`` seeds from ``seq_base``: each run's top grasp
    scored by ``score`` (robust FC per test and σ), the mean over the runs that found one."""
    base_tops, base_times, base_scores = [], [], []
    for s in seq_base.spawn(cfg.runs):
        try:
            b = sample_grasps(cloud, rng=np.random.Generator(np.random.PCG64(s)), gripper=spec, config=cfg.baseline)
        except QuickGraspError as exc:
            log.warning("%s: sampler error: %s", object_id, exc)
            continue
        base_times.append(b.timing_ms["total"])
        if b.ok:
            top = b.grasps.contacts[0]
            base_tops.append(top)
            base_scores.append(score(top))
    plan_ms = float(np.median(base_times)) if base_times else None
    if not base_tops:
        return SamplerEntry(
            plan_ms=plan_ms,
            plan_ms_runs=tuple(base_times),
            found=0,
            runs=cfg.runs,
            repeatable=None,
            spread_m=None,
            mm=_no_scores(tests),
            rel=_no_scores(tests),
        )
    per_run = {k: np.array([s[k] for s in base_scores]) for k in tests}
    mean = {k: v.mean(axis=0).tolist() for k, v in per_run.items()}
    return SamplerEntry(
        plan_ms=plan_ms,
        plan_ms_runs=tuple(base_times),
        found=len(base_tops),
        runs=cfg.runs,
        repeatable=len(base_tops) == cfg.runs and all(np.array_equal(t, base_tops[0]) for t in base_tops),
        spread_m=contact_spread(base_tops),
        mm=_scores(mean, slice(None, n_mm)),
        rel=_scores(mean, slice(n_mm, None)),
        per_seed={k: _rows(v) for k, v in per_run.items()},
    )


def _best_achievable_entry(
    surface: ReferenceSurface,
    sigmas: Sequence[float],
    seq_ceiling: np.random.SeedSequence,
    spec: GripperSpec,
    closure: ClosureTest,
    cfg: Table1Config,
    com: np.ndarray,
) -> BestAchievable:
    """:func:`quickgrasp.evaluation.best_achievable` at each of ``sigmas`` [m], one stream of
    ``seq_ceiling`` each."""
    ceilings: list[CeilingGrasp] = []
    for sigma, seq in zip(sigmas, seq_ceiling.spawn(len(sigmas))):
        ceiling = best_achievable(
            surface,
            sigma=sigma,
            rng=np.random.Generator(np.random.PCG64(seq)),
            max_width=spec.max_opening - spec.clearance,
            closure=closure,
            pinch_spacing=spec.pinch_spacing if spec.contact_model == "pinch3" else 0.0,
            samples=cfg.ceiling_samples,
            min_candidates=cfg.ceiling_min_candidates,
            trials=cfg.ceiling_trials,
            com=com,
        )
        ceilings.append(
            CeilingGrasp(fraction=ceiling.fraction, contacts=_rows(ceiling.contacts), candidates=ceiling.candidates)
        )
    return BestAchievable(mm=tuple(b.fraction for b in ceilings), detail=tuple(ceilings))


def run_table1(
    config: Table1Config = Table1Config(), *, progress: Callable[[Iterable[str]], Iterable[str]] | None = None
) -> Table1Result:
    """Run Table I: for every object, plan with our planner (each variant, ``runs`` identical
    calls) and the GPD-style sampler (``runs`` seeds), then score each top grasp's robust
    force closure at every σ.

    Args:
        config: what to run.
        progress: wraps the object iterable (e.g. ``tqdm.tqdm``) for a progress bar.

    Returns:
        The table: ``setup`` (gripper, test, σ, seeds, paper numbers), ``objects`` (per object:
        COM, σ in metres, ``ours`` per variant and ``baseline`` with ``plan_ms``, ``repeatable``,
        ``spread_m`` and ``mm``/``rel`` robust-FC per test), ``summary`` per test and the
        ``ceiling`` summary; ``to_json()`` is one gripper's entry of ``table1.json``.
    """
    root = Path(config.ycb) if config.ycb is not None else ycb_root()
    available = ycb_objects(root)
    if not available:
        raise InputError(f"no YCB meshes under {root}; pass --ycb or set QUICKGRASP_YCB")
    objects = list(config.objects) if config.objects else [o for o in PAPER_OBJECTS if o in available]
    missing = [o for o in objects if o not in available]
    if missing:
        raise InputError(f"YCB object(s) {', '.join(missing)} not under {root}; known: {', '.join(available)}")
    spec = get_gripper(config.gripper)
    closure = config.closure or default_closure(spec)
    meta = ycb_metadata(root)
    earlier: dict[str, ObjectRow] = {}
    if config.reuse is not None:
        why = reuse_mismatch(config.reuse.setup, config)
        if why is not None:
            raise ConfigError(f"the earlier table cannot be reused: {why}; run with its settings or without it")
        earlier = {r.object_id: r for r in config.reuse.objects}
    t0 = time.perf_counter()
    iterator: Iterable[str] = progress(objects) if progress else objects
    rows = tuple(_evaluate_object(o, config, spec, root, meta, earlier.get(o)) for o in iterator)
    setup = Table1Setup(
        gripper=spec.name,
        max_opening_m=spec.max_opening,
        contact_model_eval=closure.model,
        closure_test=closure.test,
        closure=closure.label,
        extra_tests=tuple(config.extra_tests),
        friction=closure.friction,
        sigmas_mm=tuple(config.sigmas_mm),
        sigmas_rel=tuple(config.sigmas_rel),
        trials=config.trials,
        runs=config.runs,
        cloud_points=config.cloud_points,
        reference_points=config.reference_points,
        seed=config.seed,
        variants={
            v.name: VariantInfo(cost=v.config.cost, contact_model=v.config.contact_model) for v in config.variants
        },
        baseline="GPD-style geometric sampler (GPD candidate generation + antipodal score, no CNN)",
        baseline_samples=config.baseline.num_samples,
        support_plane=SupportPlanes(
            ours=config.variants[0].config.support_plane, baseline=config.baseline.preprocess.support_plane
        ),
        paper=PAPER_TABLE1,
        wall_s=time.perf_counter() - t0,
        ceiling=config.ceiling,
        ceiling_samples=config.ceiling_samples,
        ceiling_min_candidates=config.ceiling_min_candidates,
        ceiling_trials=config.ceiling_trials if config.ceiling else None,
        resamples=config.resamples,
        reused=tuple(o for o in objects if o in earlier) or None,
    )
    result = Table1Result(setup=setup, objects=rows)
    tests = ["robust_fc"] + [f"robust_fc_{e}" for e in config.extra_tests]
    return replace(
        result,
        summary={t: summarize(result, test=t) for t in tests},
        ceiling=ceiling_summary(result) if config.ceiling else None,
    )


@dataclass(frozen=True)
class CeilingCell:
    """One cell of the main table (object x σ in mm) against the best achievable.

    Attributes:
        object_id, name: the object. sigma_mm: the cell's σ [mm].
        ours: ours' robust FC (None: no grasp); best: the best achievable's; sampler: the
            sampler's mean over its seeds (None: it found nothing).
        counted: best >= the summary's floor; short: counted and ours (no grasp: 0) < target x best.
    """

    object_id: str
    name: str
    sigma_mm: float
    ours: float | None
    best: float
    sampler: float | None
    counted: bool
    short: bool


def ceiling_cells(
    result: Table1Result, *, variant: str | None = None, floor: float = 0.3, target: float = 0.9
) -> list[CeilingCell]:
    """The main table's cells of every object with a best-achievable estimate, object after object,
    σ after σ: what :func:`ceiling_summary` counts and the Table I picture draws. Ours is its score
    on the comparison's own trials (``PlannerEntry.ceiling_mm``) where the table has it, else the
    main table's."""
    variant = variant or result.setup.headline
    cells = []
    for r in result.objects:
        if not has_best_achievable(r):
            continue
        assert r.best_achievable is not None
        ours = versus_scores(r.ours[variant])
        sampler = r.baseline.mm["robust_fc"]
        for i, b in enumerate(r.best_achievable.mm):
            o = None if ours is None else ours[i]
            cells.append(
                CeilingCell(
                    object_id=r.object_id,
                    name=r.name,
                    sigma_mm=result.setup.sigmas_mm[i],
                    ours=o,
                    best=b,
                    sampler=None if sampler is None else sampler[i],
                    counted=b >= floor,
                    short=b >= floor and (0.0 if o is None else o) < target * b,
                )
            )
    return cells


def lowest_ratios(
    row: ObjectRow, ours: Sequence[float] | None, floor: float = 0.3
) -> tuple[float, float | None] | None:
    """Over an object's σ in mm where the best achievable is at least ``floor``: the lowest of ours'
    ratios to the best (no grasp: 0), and the highest over the best grasps (each σ's, scored at every
    σ: ``CeilingGrasp.across``) of each one's lowest ratio, the most one grasp reaches everywhere
    (None when a best grasp was not scored at every σ). Ratios are capped at 1. None: no counted σ."""
    if row.best_achievable is None:
        return None
    best = row.best_achievable.mm
    counted = [i for i, b in enumerate(best) if b >= floor]
    if not counted:
        return None
    ours_low = min(min((0.0 if ours is None else ours[i]) / best[i], 1.0) for i in counted)
    detail = row.best_achievable.detail
    if any(g.across is None for g in detail):
        return ours_low, None
    one = max(min(min(g.across[i] / best[i], 1.0) for i in counted) for g in detail if g.across is not None)
    return ours_low, one


def ceiling_summary(
    result: Table1Result, *, variant: str | None = None, floor: float = 0.3, target: float = 0.9
) -> CeilingSummary:
    """Ours against the best achievable, over the cells (object x σ in mm) where the best is
    at least ``floor``: how many reach ``target`` x best, and the mean ratio (no grasp = 0); and per
    object, whether ours, and whether one of the best grasps (:func:`lowest_ratios`), reaches the
    target at every such σ."""
    cells = [c for c in ceiling_cells(result, variant=variant, floor=floor, target=target) if c.counted]
    # Per object: its counted σ, whether ours is short at any, whether one best grasp is near the best at all.
    objects = sorted({c.object_id for c in cells}, key=[r.object_id for r in result.objects].index)
    short_objects = {c.object_id for c in cells if c.short}
    rows = {r.object_id: r for r in result.objects}
    one_grasp: int | None = 0
    for o in objects:
        best = rows[o].best_achievable
        assert best is not None  # it has counted cells
        if one_grasp is None or any(g.across is None for g in best.detail):
            one_grasp = None
            continue
        counted = [i for i, b in enumerate(best.mm) if b >= floor]
        one_grasp += any(
            all(g.across[i] >= target * best.mm[i] for i in counted) for g in best.detail if g.across is not None
        )
    best_trials = versus_trials(result.setup)
    trials = ours_versus_trials(result, variant)
    ratios = [min((0.0 if c.ours is None else c.ours) / c.best, 1.0) for c in cells]
    return CeilingSummary(
        cells=len(ratios),
        at_target=sum(not c.short for c in cells),
        mean_ratio=float(np.mean(ratios)) if ratios else None,
        short=tuple(f"{c.object_id}@{c.sigma_mm:g}mm" for c in cells if c.short),
        floor=floor,
        target=target,
        within_noise=tuple(
            f"{c.object_id}@{c.sigma_mm:g}mm"
            for c in cells
            if c.short and c.ours is not None and shortfall_in_se(c.ours, c.best, target, trials, best_trials) < 2.0
        ),
        objects=len(objects),
        objects_at_target=len(objects) - len(short_objects),
        one_grasp_at_target=one_grasp,
    )


def versus_scores(entry: PlannerEntry) -> tuple[float, ...] | None:
    """Ours' fractions in the comparison with the best achievable, per σ in mm: its own on
    ``ceiling_trials`` (``ceiling_mm``) where scored, else the main table's (None: no grasp)."""
    return entry.ceiling_mm if entry.ceiling_mm is not None else entry.mm["robust_fc"]


def ours_on_own_trials(result: Table1Result, variant: str | None = None) -> bool:
    """Whether the comparison with the best achievable takes ``variant``'s (default: the headline's)
    own score on ``ceiling_trials`` (``PlannerEntry.ceiling_mm``) rather than the main table's."""
    variant = variant or result.setup.headline
    return any(r.ours[variant].ceiling_mm is not None for r in result.objects)


def ours_versus_trials(result: Table1Result, variant: str | None = None) -> int:
    """The trials behind each of ``variant``'s (default: the headline's) fractions in the comparison
    with the best achievable: ``ceiling_trials`` where it was scored on its own, else the main table's."""
    return versus_trials(result.setup) if ours_on_own_trials(result, variant) else result.setup.trials


def versus_trials(setup: Table1Setup) -> int:
    """The trials behind each fraction of the comparison with the best achievable (``ceiling_trials``;
    files written before it: the main table's ``trials``)."""
    return setup.ceiling_trials if setup.ceiling_trials is not None else setup.trials


def shortfall_in_se(ours: float, best: float, target: float, trials: int, best_trials: int | None = None) -> float:
    """How far ``ours`` falls short of ``target`` x ``best`` in standard errors of the difference,
    fractions of ``trials`` and ``best_trials`` (None: ``trials``) independent trials (binomial:
    ``p (1 - p) / n`` each)."""
    n_best = trials if best_trials is None else best_trials
    var = ours * (1.0 - ours) / trials + target * target * best * (1.0 - best) / n_best
    gap = target * best - ours
    return gap / math.sqrt(var) if var > 0 else math.copysign(math.inf, gap)


def summarize(result: Table1Result, *, variant: str | None = None, test: str = "robust_fc") -> TestSummary:
    """Headline numbers over the main table's cells (objects x σ in mm) for one test (see TestSummary):
    ours (over cells where ours found a grasp), cells where ours >= the paper's "Ours" (a paper "-"
    counts as beaten when ours has a grasp), the sampler on the same cells, and the objects where
    ours found no grasp."""
    rows = result.objects
    variant = variant or result.setup.headline
    ours_vals, base_vals, ge_paper, ge_base, no_grasp = [], [], 0, 0, []
    n_sigma = len(result.setup.sigmas_mm)
    for r in rows:
        ours = r.ours[variant].mm[test]
        base = r.baseline.mm[test]
        row = PAPER_TABLE1.get(r.object_id)
        paper = row.ours if row is not None else None
        if ours is None:
            no_grasp.append(r.object_id)
            continue
        for i, o in enumerate(ours):
            ours_vals.append(o)
            ge_paper += int(paper is None or i >= len(paper) or o >= paper[i])
            if base is not None:
                base_vals.append(base[i])
                ge_base += int(o >= base[i])
    return TestSummary(
        test=test,
        variant=variant,
        cells=len(rows) * n_sigma,
        ours_cells=len(ours_vals),
        ours_mean=float(np.mean(ours_vals)) if ours_vals else None,
        ours_ge_paper=ge_paper,
        sampler_mean=float(np.mean(base_vals)) if base_vals else None,
        ours_ge_sampler=ge_base,
        no_grasp=tuple(no_grasp),
    )


def _held_any(resampled: Resampling) -> bool:
    """Whether some setting of the resampling holds scored top grasps (files before: none)."""
    return any(
        e is not None and e.robust_fc is not None and any(h is not None for h in e.robust_fc)
        for e in (resampled.floating, resampled.table, resampled.noisy)
    )


def _held_range(e: ResampleCount | None, n_sigma: int) -> str:
    """``lo–hi / lo–hi / ...`` over the samples with a grasp, per σ ("–": none scored)."""
    scored = [h for h in (e.robust_fc or ()) if h is not None] if e is not None else []
    if not scored:
        return "–"
    parts = []
    for i in range(n_sigma):
        lo, hi = f"{min(h[i] for h in scored):.2f}", f"{max(h[i] for h in scored):.2f}"
        parts.append(lo if lo == hi else f"{lo}–{hi}")
    return " / ".join(parts)


def _spreads(e: ResampleCount) -> str:
    """``plain / symmetric`` spread [mm] (the plain one alone in files without the symmetric)."""
    if e.spread_m is None:
        return "–"
    plain = f"{e.spread_m * 1000:.1f}"
    return plain if e.symmetric_spread_m is None else f"{plain} / {e.symmetric_spread_m * 1000:.1f}"


def resample_within(rows: Sequence[ObjectRow], label: str) -> tuple[int, int, int]:
    """Of the objects with a grasp on some resample in setting ``label`` ("floating", "table" or
    "noisy"): how many (``entries``), how many with a grasp on every sample (``every``) and how
    many of those with the top grasps within 10 mm up to symmetry (``within``), in that order."""
    entries = [getattr(r.resampled, label) for r in rows if r.resampled is not None]
    entries = [e for e in entries if e is not None and e.found]
    every = [e for e in entries if e.found == e.runs]
    within = sum(1 for e in every if (x := resample_spread(e)) is not None and x <= RESAMPLE_SPREAD_M)
    return len(entries), len(every), within


def resample_spread(entry: ResampleCount) -> float | None:
    """The spread a resampling is judged by [m]: up to the object's symmetry where measured."""
    return entry.symmetric_spread_m if entry.symmetric_spread_m is not None else entry.spread_m


def _noise_sentence(cs: CeilingSummary, trials: int) -> str:
    """What of the ceiling summary's shortfall the trials' own noise can explain (table1.md)."""
    if not cs.short or cs.within_noise is None:
        return ""
    if not cs.within_noise:
        return f" Every short cell falls short by two standard errors of its {trials} trials or more."
    return (
        f" Short by less than two standard errors of the {trials} trials each (ours' and the best's "
        f"binomial noise), so possibly by chance: {', '.join(cs.within_noise)}."
    )


def _one_grasp_sentence(cs: CeilingSummary, trials: int) -> str:
    """What one grasp can reach at every σ, against ours (table1.md)."""
    if cs.one_grasp_at_target is None or cs.objects is None or cs.objects_at_target is None:
        return ""
    return (
        f" One grasp for every σ: ours is one grasp, and the best is another grasp at each σ. Scored at every "
        f"σ on ours' {trials} trials, one of those best grasps is within {cs.target:g} × best at every σ with "
        f"best ≥ {cs.floor:g} on {cs.one_grasp_at_target} of the {cs.objects} objects; ours is on "
        f"{cs.objects_at_target}. The last column: the lowest ratio to the best over those σ, ours and that "
        "of the best grasp that does best everywhere."
    )


def _within_sentence(rows: Sequence[ObjectRow]) -> str:
    """How many objects get a grasp on every resample with the top grasps within 10 mm (up to
    symmetry), per setting."""
    parts = []
    for label in RESAMPLE_SETTINGS:
        entries, every, within = resample_within(rows, label)
        if entries:
            parts.append(f"{label} {every}/{entries} with a grasp on every sample, {within} of them within 10 mm")
    return ("Of the objects with a grasp on some sample: " + "; ".join(parts) + ".") if parts else ""


def _fmt(x: float | None, digits: int = 2) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def _or_unknown(x: int | None) -> str:
    """A count a file may predate ("?")."""
    return "?" if x is None else str(x)


def _support_sentence(support: SupportPlanes | None) -> str:
    if support is None:
        return ""
    if support.ours == support.baseline == "none":
        return "Clouds float free (no support plane), as in the paper's simulation: grasps from any side are allowed."
    return (
        f"Support plane under the object: ours `{support.ours}`, sampler `{support.baseline}` "
        "(grasps that would put a finger below the object's resting plane are excluded)."
    )


def table1_markdown(result: Table1Result, *, title: str = "Table I") -> str:
    """The paper's layout: object x σ (mm), ours / the sampler / the paper's numbers; then the
    stress table (σ relative to the bounding-box diagonal), timing and repeatability."""
    setup, rows = result.setup, result.objects
    variants = list(setup.variants)
    main = variants[0]
    lines = [
        f"## {title}: robust force closure, gripper `{setup.gripper}` ({setup.max_opening_m * 1000:.0f} mm opening)",
        "",
    ]
    contacts = (
        "three hard point contacts: fingers A, B, C"
        if setup.contact_model_eval == "point"
        else "two soft-finger contacts"
    )
    lines.append(
        f"Fraction of {setup.trials} perturbed trials that are force-closure. Test: "
        f"**{setup.closure}** ({contacts}); "
        f"contacts perturbed by N(0, σ²I) and snapped to {setup.reference_points} mesh samples "
        "with their face normals. "
        f"Ours: variant `{main}` (cost `{setup.variants[main].cost}`, contact model "
        f"`{setup.variants[main].contact_model}`), deterministic, scored once. Sampler: "
        f"{setup.baseline}, {setup.baseline_samples} samples, mean over {setup.runs} seeds. "
        f"Paper: the published Table I (its σ has no unit; it used the paper's SVD rule). "
        + _support_sentence(setup.support_plane)
    )
    if setup.gripper == "3f-pinch":
        lines.append("")
        lines.append(
            "Gripper: the paper's Robotiq 3-finger gripper in pinch mode (finger A against B and C "
            "side by side); the 2F-85's 85 mm cannot span the 102 mm master chef can."
        )
    lines.append("")
    sig = setup.sigmas_mm
    head = "| Object | " + " | ".join(f"σ={s:g} mm ours | sampler | paper ours | paper GPD" for s in sig) + " |"
    lines += [head, "|---|" + "---|" * (4 * len(sig))]
    for r in rows:
        ours = r.ours[main].mm["robust_fc"]
        base = r.baseline.mm["robust_fc"]
        paper = PAPER_TABLE1.get(r.object_id)
        paper_ours, paper_gpd = (paper.ours, paper.gpd) if paper is not None else (None, None)
        parts = []
        for i in range(len(sig)):
            o = None if ours is None else ours[i]
            b = None if base is None else base[i]
            po = paper_ours[i] if paper_ours and i < 3 else None
            pg = paper_gpd[i] if paper_gpd and i < 3 else None
            parts.append(f"{_fmt(o)} | {_fmt(b, 3)} | {_fmt(po)} | {_fmt(pg, 3)}")
        lines.append(f"| {r.name} | " + " | ".join(parts) + " |")
    lines += [
        "",
        "| test | ours mean | ours cells with a grasp | ours >= paper 'Ours' | sampler mean (same cells) "
        "| ours >= sampler | ours: no grasp |",
        "|---|---|---|---|---|---|---|",
    ]
    extra = [f"robust_fc_{t}" for t in setup.extra_tests]
    for key in ["robust_fc"] + extra:
        sm = summarize(result, variant=main, test=key)
        label = (
            setup.closure
            if key == "robust_fc"
            else f"{key.removeprefix('robust_fc_')} (the paper's rule)"
            if key == "robust_fc_svd"
            else key.removeprefix("robust_fc_")
        )
        lines.append(
            f"| {label} | {_fmt(sm.ours_mean, 3)} | {sm.ours_cells} / {sm.cells} | "
            f"{sm.ours_ge_paper} / {sm.cells} | {_fmt(sm.sampler_mean, 3)} | "
            f"{sm.ours_ge_sampler} / {sm.ours_cells} | {', '.join(sm.no_grasp) or 'none'} |"
        )
    for key in extra:
        lines += [
            "",
            f"Same trials scored with `{key.removeprefix('robust_fc_')}` (ours / sampler):",
            "",
            "| Object | " + " | ".join(f"σ={s:g} mm" for s in sig) + " |",
            "|---|" + "---|" * len(sig),
        ]
        for r in rows:
            ov = r.ours[main].mm.get(key)
            bv = r.baseline.mm.get(key)
            lines.append(
                f"| {r.name} | "
                + " | ".join(
                    f"{_fmt(None if ov is None else ov[i])} / {_fmt(None if bv is None else bv[i], 3)}"
                    for i in range(len(sig))
                )
                + " |"
            )
    if any(r.best_achievable is not None for r in rows):
        cs = ceiling_summary(result, variant=main)
        n_versus = versus_trials(setup)
        own = ours_on_own_trials(result, main)
        lines += [
            "",
            "### Ours against the best achievable grasp (ours / best, σ in mm)",
            "",
            "Best: `quickgrasp.evaluation.best_achievable`, the best robust force closure found among "
            + (
                f"antipodal contact pairs sampled on the mesh, {_or_unknown(setup.ceiling_samples)} at a time "
                f"until {setup.ceiling_min_candidates} pass, at most {CEILING_MAX_DRAWS} times ("
                if setup.ceiling_min_candidates is not None
                else f"{_or_unknown(setup.ceiling_samples)} antipodal contact pairs sampled on the mesh ("
            )
            + "axis uniform in "
            "the friction cone, the far contact where closing jaws meet the surface, width within the "
            "opening minus clearance"
            + (
                "; a pinch's fingers B and C on the surface points nearest them"
                if setup.ceiling_min_candidates is not None and setup.gripper == "3f-pinch"
                else ""
            )
            + f"), the top 10 re-scored on {n_versus} fresh trials and the winner reported on "
            f"{n_versus} independent ones, with the same test; collisions ignored, so an upper bound for any planner. "
            + (f"Ours: its top grasp on {n_versus} trials of its own, not the main table's. " if own else "")
            + (
                f"(A fraction of {setup.trials} trials has a standard error of up to "
                f"{0.5 / math.sqrt(setup.trials):.3f}, of {n_versus} up to {0.5 / math.sqrt(n_versus):.3f}.) "
                if own and n_versus != setup.trials
                else ""
            )
            + f"Cells with best ≥ {cs.floor:g}: ours ≥ {cs.target:g} × best in {cs.at_target} of "
            f"{cs.cells}, mean ratio {_fmt(cs.mean_ratio, 2)} (no grasp counts 0)"
            + (f"; short: {', '.join(cs.short)}." if cs.short else ".")
            + _noise_sentence(cs, ours_versus_trials(result, main))
            + _one_grasp_sentence(cs, n_versus),
            "",
            "| Object | "
            + " | ".join(f"σ={s:g} mm ours / best" for s in sig)
            + (f" | lowest ratio (best ≥ {cs.floor:g}): ours / one grasp" if cs.one_grasp_at_target is not None else "")
            + " |",
            "|---|" + "---|" * (len(sig) + (cs.one_grasp_at_target is not None)),
        ]
        digits = 3 if own and n_versus > 100 else 2
        for r in rows:
            ours = versus_scores(r.ours[main])
            best: Sequence[float | None] = (r.best_achievable.mm if r.best_achievable else ()) or [None] * len(sig)
            low = lowest_ratios(r, ours, cs.floor) if cs.one_grasp_at_target is not None else None
            lows = (
                ""
                if cs.one_grasp_at_target is None
                else (" | –" if low is None else f" | {low[0]:.3f} / {_fmt(low[1], 3)}")
            )
            lines.append(
                f"| {r.name} | "
                + " | ".join(
                    f"{_fmt(None if ours is None else ours[i], digits)} / {_fmt(best[i], digits)}"
                    for i in range(len(sig))
                )
                + lows
                + " |"
            )
    if any(r.resampled is not None for r in rows):
        lines += [
            "",
            "### Stability under resampling",
            "",
            f"The headline variant on {_or_unknown(setup.resamples)} fresh {setup.cloud_points}-point "
            "samples of each mesh (other seeds): grasps found, and the largest distance between the top "
            "grasps' squeeze-line midpoints [mm], plain / up to the object's symmetry (a can's grasps "
            "around its axis, a box's at either end, are one grasp). Symmetry "
            "(`quickgrasp.symmetry.find_symmetry`): the principal mirror planes and round axes that map "
            f"the surface onto itself within {SYMMETRY_TOLERANCE * 1000:.1f} mm on average.",
            "",
            f'"Noisy": the same samples with a table under them and {RESAMPLE_NOISE_M * 1000:g} mm of Gaussian '
            "noise along the surface normal (the testbed's D455 depth noise at about 0.7 m). " + _within_sentence(rows),
            "",
            "| Object | symmetry | floating: found | floating: spread | table: found | table: spread "
            "| noisy: found | noisy: spread |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in rows:
            cells = [r.resampled.symmetry or "–" if r.resampled else "–"]
            for e in (r.resampled.floating, r.resampled.table, r.resampled.noisy) if r.resampled else (None,) * 3:
                if e is None:
                    cells += ["–", "–"]
                else:
                    cells += [f"{e.found}/{e.runs}", _spreads(e)]
            lines.append(f"| {r.name} | " + " | ".join(cells) + " |")
        held = [r for r in rows if r.resampled is not None and _held_any(r.resampled)]
        if held:
            lines += [
                "",
                "How well the resampled top grasps hold on the mesh: robust force closure ("
                f"{setup.closure}, {setup.trials} trials, as the main table scores ours), the lowest – highest "
                "over the samples with a grasp, at σ = " + " / ".join(f"{s:g}" for s in sig) + " mm. "
                "Where the spread is large and these ranges are narrow, the samples chose between grasps that "
                "hold about equally well.",
                "",
                "| Object | floating | table | noisy |",
                "|---|---|---|---|",
            ]
            for r in held:
                assert r.resampled is not None
                parts = [_held_range(e, len(sig)) for e in (r.resampled.floating, r.resampled.table, r.resampled.noisy)]
                lines.append(f"| {r.name} | " + " | ".join(parts) + " |")
    rel = setup.sigmas_rel
    if rel:
        lines += [
            "",
            "### Stress: σ relative to the bounding-box diagonal (ours / sampler)",
            "",
            "| Object | diag [mm] | " + " | ".join(f"σ={s:g}·diag" for s in rel) + " |",
            "|---|---|" + "---|" * len(rel),
        ]
        for r in rows:
            ov = r.ours[main].rel["robust_fc"]
            bv = r.baseline.rel["robust_fc"]
            lines.append(
                f"| {r.name} | {r.bbox_diagonal_m * 1000:.0f} | "
                + " | ".join(
                    f"{_fmt(None if ov is None else ov[i])} / {_fmt(None if bv is None else bv[i], 3)}"
                    for i in range(len(rel))
                )
                + " |"
            )
    if len(variants) > 1:
        lines += [
            "",
            "### Our planner's variants (robust FC at " + ", ".join(f"{s:g}" for s in sig) + " mm)",
            "",
            "| Object | " + " | ".join(f"`{v}`" for v in variants) + " |",
            "|---|" + "---|" * len(variants),
        ]
        means: dict[str, list[float]] = {v: [] for v in variants}
        for r in rows:
            parts = []
            for v in variants:
                vals = r.ours[v].mm["robust_fc"]
                if vals is None:
                    parts.append("no grasp")
                else:
                    means[v] += vals
                    parts.append(" / ".join(_fmt(x) for x in vals))
            lines.append(f"| {r.name} | " + " | ".join(parts) + " |")
        lines.append(
            "| **mean (cells with a grasp)** | "
            + " | ".join(f"{np.mean(means[v]):.3f} ({len(means[v])} cells)" if means[v] else "–" for v in variants)
            + " |"
        )
    lines += [
        "",
        "### Timing and repeatability",
        "",
        "| Object | ours plan [ms] | ours repeatable | ours spread [mm] | sampler plan [ms] | sampler repeatable "
        "| sampler spread [mm] | ours status |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        oe, be = r.ours[main], r.baseline

        def spread(x: float | None) -> str:
            return "–" if x is None else f"{x * 1000:.1f}"

        status = "ok" if oe.status == "ok" else f"{oe.status.replace('_', ' ')}: {oe.reason}"
        lines.append(
            f"| {r.name} | {_fmt(oe.plan_ms, 0)} | {oe.repeatable} | {spread(oe.spread_m)} | "
            f"{_fmt(be.plan_ms, 0)} | {be.repeatable} | {spread(be.spread_m)} | {status} |"
        )
    lines += [
        "",
        f"Wall time: {setup.wall_s:.0f} s. Seed {setup.seed}; cloud {setup.cloud_points} mesh "
        f"samples per object; COM from objects.json where given, else the cloud centroid."
        + (
            f" The sampler's results and the best-achievable estimates of {len(setup.reused)} of the "
            f"{len(result.objects)} objects were taken from an earlier run of the same setup (`--reuse-from`), "
            "not computed: the wall time is this run's."
            if setup.reused
            else ""
        ),
    ]
    return "\n".join(lines) + "\n"
