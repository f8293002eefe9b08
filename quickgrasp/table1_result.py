"""Table I results as typed, frozen records, and their JSON form (``table1.json``).

:func:`quickgrasp.table1.run_table1` returns a :class:`Table1Result`; ``to_json()`` gives the dict
``table1.json`` holds per gripper, byte for byte as before these records existed, and
``Table1Result.from_json`` reads such a dict back (older files too: what later versions added,
the support plane, the best-achievable estimate, the resampling table and the summary, may be absent).

Score tables (``mm``, ``rel``, ``per_seed``) stay mappings: their keys are test names
(``robust_fc``, ``robust_fc_svd``, ...), as many as the run's ``extra_tests``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from quickgrasp.errors import InputError
from quickgrasp.jsonrecord import JsonReader, JsonRecord, array_of, mapping_of, optional, record, renamed

__all__ = [
    "Scores",
    "PaperRow",
    "VariantInfo",
    "SupportPlanes",
    "Table1Setup",
    "PlannerEntry",
    "SamplerEntry",
    "CeilingGrasp",
    "BestAchievable",
    "ResampleCount",
    "Resampling",
    "ObjectRow",
    "TestSummary",
    "CeilingSummary",
    "Table1Result",
    "tables_to_json",
    "tables_from_json",
]

#: Robust force closure per test name: one fraction per σ, or None where the planner found no grasp.
Scores = dict[str, tuple[float, ...] | None]
#: (k, 3) contact positions [m] as nested tuples.
Contacts = tuple[tuple[float, ...], ...]


@dataclass(frozen=True, slots=True, kw_only=True)
class PaperRow(JsonRecord):
    """One object of the paper's Table I: its name, and "Ours" and GPD at the three σ (None: "-")."""

    name: str
    ours: tuple[float, ...] | None
    gpd: tuple[float, ...] | None


@dataclass(frozen=True, slots=True, kw_only=True)
class VariantInfo(JsonRecord):
    """A variant of our planner as the setup records it."""

    cost: str
    contact_model: str


@dataclass(frozen=True, slots=True, kw_only=True)
class SupportPlanes(JsonRecord):
    """``support_plane`` of our headline variant and of the sampler ("none" or "auto")."""

    ours: str
    baseline: str


@dataclass(frozen=True, slots=True, kw_only=True)
class Table1Setup(JsonRecord):
    """What one table was run with (``setup`` in the JSON).

    ``variants`` maps each variant's name to its cost and contact model, the headline variant first.
    ``support_plane``, ``ceiling``, ``ceiling_samples``, ``ceiling_min_candidates``, ``ceiling_trials``
    and ``resamples`` are None in files written before they were recorded (``ceiling_trials``: the
    comparison with the best achievable was scored on ``trials``). ``reused`` names the objects whose sampler
    results and best-achievable estimates were taken from an earlier run of the same setup
    (``Table1Config.reuse``) instead of computed; None or empty: all computed.
    """

    gripper: str
    max_opening_m: float
    contact_model_eval: str
    closure_test: str
    closure: str
    extra_tests: tuple[str, ...]
    friction: float
    sigmas_mm: tuple[float, ...]
    sigmas_rel: tuple[float, ...]
    trials: int
    runs: int
    cloud_points: int
    reference_points: int
    seed: int
    variants: dict[str, VariantInfo]
    baseline: str
    baseline_samples: int
    support_plane: SupportPlanes | None = optional()
    paper: dict[str, PaperRow]
    wall_s: float
    ceiling: bool | None = optional()
    ceiling_samples: int | None = optional()
    ceiling_min_candidates: int | None = optional()
    ceiling_trials: int | None = optional()
    resamples: int | None = optional()
    reused: tuple[str, ...] | None = optional()

    @property
    def headline(self) -> str:
        """The headline variant's name (the first)."""
        return next(iter(self.variants))

    @classmethod
    def from_reader(cls, r: JsonReader) -> Table1Setup:
        """Every field by its annotation (see JsonRecord), and at least one variant."""
        setup = super(Table1Setup, cls).from_reader(r)  # zero-argument super() fails in a slots dataclass
        if not setup.variants:
            raise InputError(f"{r.path('variants')} is empty; a table has at least one variant of our planner")
        return setup


@dataclass(frozen=True, slots=True, kw_only=True)
class PlannerEntry(JsonRecord):
    """One variant of our planner on one object.

    Attributes:
        plan_ms: median plan() time over the runs [ms] (None: the planner raised).
        plan_ms_runs: every run's time (None: the planner raised).
        status, reason: the plan's status value ("ok", "no_grasp", ..., or "error") and sentence.
        contact_model: the model the plan used (None: the planner raised).
        cost: the variant's cost.
        repeatable: every run gave the same top grasp (None: no grasp).
        spread_m: largest distance between runs' top contacts [m] (None: no grasp).
        contacts: the top grasp's contacts (k, 3) [m] (None: no grasp).
        rejections: per cause, candidates rejected (only when the plan found no grasp).
        width_m: the top grasp's width [m] (only with a grasp).
        mm, rel: robust force closure per test at the σ in mm and relative to the diagonal.
        ceiling_mm: the headline variant's top grasp against the best achievable: its robust force
            closure (the headline test) at the σ in mm on ``ceiling_trials`` trials of its own (None:
            no grasp, another variant, no ceiling estimate, or a file written before it was scored).
    """

    plan_ms: float | None
    plan_ms_runs: tuple[float, ...] | None = optional()
    status: str
    reason: str
    contact_model: str | None
    cost: str
    repeatable: bool | None
    spread_m: float | None
    contacts: Contacts | None
    rejections: dict[str, int] | None = optional()
    width_m: float | None = optional()
    mm: Scores
    rel: Scores
    ceiling_mm: tuple[float, ...] | None = optional()


@dataclass(frozen=True, slots=True, kw_only=True)
class SamplerEntry(JsonRecord):
    """The GPD-style sampler on one object over ``runs`` seeds.

    Attributes:
        plan_ms: median time [ms] (None: every seed raised); plan_ms_runs: each seed's that did not.
        found: seeds with a grasp, of ``runs``.
        repeatable, spread_m: as for :class:`PlannerEntry` (None: no seed found a grasp).
        mm, rel: robust force closure per test, the mean over the seeds with a grasp.
        per_seed: per test, each seed's fractions at every σ (mm then rel); None without a grasp.
    """

    plan_ms: float | None
    plan_ms_runs: tuple[float, ...]
    found: int
    runs: int
    repeatable: bool | None
    spread_m: float | None
    mm: Scores
    rel: Scores
    per_seed: dict[str, tuple[tuple[float, ...], ...]] | None = optional()


@dataclass(frozen=True, slots=True, kw_only=True)
class CeilingGrasp(JsonRecord):
    """The best grasp the ceiling estimate found at one σ: its robust FC, contacts, candidates screened,
    and its robust FC at every σ in mm (``across``: on the comparison's trials, the same trials for the
    best grasp of every σ; None in files written before it was measured), which says whether one grasp
    is near the best at every σ, as one plan has to be."""

    fraction: float
    contacts: Contacts
    candidates: int
    across: tuple[float, ...] | None = optional()


@dataclass(frozen=True, slots=True, kw_only=True)
class BestAchievable(JsonRecord):
    """The ceiling estimate per σ in mm: ``mm`` the fractions, ``detail`` the grasps behind them."""

    mm: tuple[float, ...]
    detail: tuple[CeilingGrasp, ...]


@dataclass(frozen=True, slots=True, kw_only=True)
class ResampleCount(JsonRecord):
    """The headline variant on ``runs`` resampled clouds: grasps ``found`` and their midpoint
    spread [m], plain and up to the object's symmetry (``symmetric_spread_m``; None in files
    written before it was measured), and each sample's top grasp (``tops``: its contacts where the
    gripper's pads meet the object, (k, 3) [m], None where the sample got no grasp; None in files
    written before they were kept), and each top grasp's robust force closure on the mesh
    (``robust_fc``: per sample, the headline test at each σ in mm on the main table's trials, None
    where the sample got no grasp; None in files written before it was scored)."""

    found: int
    runs: int
    spread_m: float | None
    symmetric_spread_m: float | None = optional()
    tops: tuple[Contacts | None, ...] | None = optional()
    robust_fc: tuple[tuple[float, ...] | None, ...] | None = optional()


@dataclass(frozen=True, slots=True, kw_only=True)
class Resampling(JsonRecord):
    """Stability under resampling, floating, with a table under the object and with a table and
    depth-camera-like noise (``noisy``; None in files written before it was measured), and the
    object's symmetry (:attr:`quickgrasp.symmetry.Symmetry.kind`) the symmetric spread is taken up to."""

    floating: ResampleCount | None = optional()
    table: ResampleCount | None = optional()
    noisy: ResampleCount | None = optional()
    symmetry: str | None = optional()


@dataclass(frozen=True, slots=True, kw_only=True)
class ObjectRow(JsonRecord):
    """One object of the table (``objects[i]`` in the JSON).

    Attributes:
        object_id: YCB id (JSON ``object``); name: the paper's name for it.
        com: centre of mass used [m]; com_source: where it came from.
        bbox_diagonal_m: the reference surface's bounding-box diagonal [m].
        sigmas_m: every σ [m], the mm ones then the relative ones.
        ours: per variant name, our planner's entry (the headline variant first).
        baseline: the sampler's entry.
        best_achievable, resampled: None when the run skipped them (or the file predates them).
    """

    object_id: str = renamed("object")
    name: str
    com: tuple[float, ...]
    com_source: str
    bbox_diagonal_m: float
    sigmas_m: tuple[float, ...]
    ours: dict[str, PlannerEntry]
    baseline: SamplerEntry
    best_achievable: BestAchievable | None = optional()
    resampled: Resampling | None = optional()


@dataclass(frozen=True, slots=True, kw_only=True)
class TestSummary(JsonRecord):
    """Headline numbers of one test over the main table's cells (objects x σ in mm).

    Attributes:
        ours_mean: over the cells where ours found a grasp (None: none); ours_cells: how many.
        ours_ge_paper: cells where ours >= the paper's "Ours" (a paper "-" counts as beaten).
        sampler_mean, ours_ge_sampler: the sampler on the same cells, and cells where ours >= it.
        no_grasp: objects where ours found no grasp.
    """

    __test__ = False  # not a pytest test class, despite the name

    test: str
    variant: str
    cells: int
    ours_cells: int
    ours_mean: float | None
    ours_ge_paper: int
    sampler_mean: float | None
    ours_ge_sampler: int
    no_grasp: tuple[str, ...]


@dataclass(frozen=True, slots=True, kw_only=True)
class CeilingSummary(JsonRecord):
    """Ours against the best achievable over the cells where the best is at least ``floor``: cells
    where ours reaches ``target`` x best (``at_target``), the mean ratio, and the cells short of it;
    ``within_noise``: the short cells whose shortfall is less than two standard errors of the
    trials (None: a file written before it was reported). Per object (``objects``: those with a
    counted cell): in how many ours reaches the target in every counted cell (``objects_at_target``),
    and in how many one of the best grasps does, each scored at every σ (``one_grasp_at_target``: what
    one plan can reach; None where a best grasp was not scored at every σ)."""

    cells: int
    at_target: int
    mean_ratio: float | None
    short: tuple[str, ...]
    floor: float
    target: float
    within_noise: tuple[str, ...] | None = optional()
    objects: int | None = optional()
    objects_at_target: int | None = optional()
    one_grasp_at_target: int | None = optional()


@dataclass(frozen=True, slots=True, kw_only=True)
class Table1Result(JsonRecord):
    """One gripper's Table I.

    Attributes:
        setup: what was run.
        objects: one row per object, in the run's order.
        summary: per test name, the headline numbers (None: a file written before summaries).
        ceiling: ours against the best achievable (None: no ceiling estimate).

    The JSON form nests ``ceiling`` inside ``summary``: ``{"setup", "objects", "summary": {test...,
    "ceiling"}}``.
    """

    setup: Table1Setup
    objects: tuple[ObjectRow, ...]
    summary: dict[str, TestSummary] | None = None
    ceiling: CeilingSummary | None = None

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"setup": self.setup.to_json(), "objects": [o.to_json() for o in self.objects]}
        if self.summary is not None or self.ceiling is not None:
            summary: dict[str, Any] = {k: v.to_json() for k, v in (self.summary or {}).items()}
            if self.ceiling is not None:
                summary["ceiling"] = self.ceiling.to_json()
            out["summary"] = summary
        return out

    @classmethod
    def from_json(cls, data: object, where: str = "table") -> Table1Result:
        """Read the dict ``to_json()`` wrote (or an older version's).

        Raises:
            InputError: a key missing or a value of the wrong type, naming its path.
        """
        return cls.from_reader(JsonReader(data, where))

    @classmethod
    def from_reader(cls, r: JsonReader) -> Table1Result:
        """Hand-written: ``ceiling`` is read from inside ``summary``, and both may be absent."""
        summary: dict[str, TestSummary] | None = None
        ceiling = None
        if "summary" in r.data:
            s = JsonReader(r.data["summary"], r.path("summary"))
            ceiling = s.maybe("ceiling", record(CeilingSummary.from_reader), missing=True)
            summary = {
                k: TestSummary.from_reader(JsonReader(v, s.path(k))) for k, v in s.data.items() if k != "ceiling"
            }
        return cls(
            setup=r.get("setup", record(Table1Setup.from_reader)),
            objects=r.get("objects", array_of(record(ObjectRow.from_reader))),
            summary=summary,
            ceiling=ceiling,
        )


def tables_to_json(tables: dict[str, Table1Result]) -> dict[str, Any]:
    """``table1.json``: per gripper name, its table's ``to_json()``, in the run's order."""
    return {gripper: table.to_json() for gripper, table in tables.items()}


def tables_from_json(data: object) -> dict[str, Table1Result]:
    """Read ``table1.json`` (parsed): per gripper name, its :class:`Table1Result`.

    Raises:
        InputError: not an object of tables, or a table with a key missing or a value of the wrong type.
    """
    return mapping_of(record(Table1Result.from_reader))(data, "table1.json")
