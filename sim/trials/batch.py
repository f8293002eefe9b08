"""Batch files: a TOML of objects x poses x planners x parameter grid, expanded into trial units.

A batch TOML has the keys below; everything else is an error naming the key::

    name = "trio_batch"              # str, defaults to the file's stem
    description = "..."
    seed = 7                         # int >= 0, required: the root seed of every unit
    poses = 20                       # int >= 1: seeded poses (trial indices 0..poses-1) per object
    planners = ["quickgrasp", "sampler"]
    timeout_s = 300.0                # per-trial wall-time limit [s] (the CLI's --timeout overrides it)

    [defaults]                       # scenario tables for every object: scene, pose, camera, completion, rollout
    completion = { method = "mirror" }

    [[objects]]                      # one table per object: either a scenario file ...
    scenario = "box.toml"            #   (relative to the batch file; its object, scene, pose, camera, completion)
    [[objects]]                      # ... or an ObjectSpec inline (kind, size, ycb_id, mass, density, friction, coacd)
    name = "mustard"                 #   optional label (default: the scenario's or the object's name)
    kind = "ycb"
    ycb_id = "006_mustard_bottle"
    completion = { method = "oracle" }   # per-object scenario tables override the defaults

    [grid]                           # optional: dotted Scenario paths -> the values to sweep
    "object.friction" = [0.5, 1.0]
    "completion.method" = ["oracle", "mirror"]

Expansion (``expand``) is a pure function of the batch: one ``TrialUnit`` per (object, grid
point, pose, planner), in that nesting order. Each unit's ``Scenario`` is resolved once per
(object, grid point) with ``dataclasses.replace``; its ``seed`` is derived from the batch's root
seed and the object's label only (``object_seed``), and its trial index is the pose index, so
every planner and every grid point of an object sees the same poses (paired comparisons), and
adding or reordering objects changes no other object's trials.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import math
import tomllib
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sim.config_parse import _coerce, allowed_keys
from sim.errors import ScenarioError, SimError
from sim.scenario import Scenario, parse_scenario, scenario_digest

__all__ = [
    "PLANNERS",
    "ObjectEntry",
    "Batch",
    "TrialUnit",
    "load_batch",
    "parse_batch",
    "expand",
    "object_seed",
    "batch_digest",
    "DEFAULT_TIMEOUT_S",
]

# Planners a trial can run (``sim.trials.trial.run_trial(..., planner=)``).
PLANNERS: tuple[str, ...] = ("quickgrasp", "sampler")
# A trial of this testbed takes seconds; ten minutes means it hangs.
DEFAULT_TIMEOUT_S = 600.0
#: Most trials one batch file may expand into (each is a TrialUnit in memory and a line of trials.jsonl;
#: at the trio batch's 1.7 trials/s on two workers, 100 000 take 16 hours).
MAX_TRIALS = 100_000

_TOP_KEYS = ("name", "description", "seed", "poses", "planners", "timeout_s", "defaults", "objects", "grid")
_SCENARIO_TABLES = ("scene", "pose", "camera", "completion", "rollout")
_OBJECT_ENTRY_KEYS = ("name", "scenario", *_SCENARIO_TABLES)


@dataclass(frozen=True)
class ObjectEntry:
    """One object of a batch: its label and its scenario (root seed not yet applied)."""

    label: str
    scenario: Scenario


@dataclass(frozen=True)
class Batch:
    """A validated batch file. See the module docstring.

    Attributes:
        name, description: from the file. seed: root seed. poses: poses per object.
        planners: planner names, in file order. timeout_s: per-trial limit [s].
        objects: the objects, in file order (labels unique).
        grid: (dotted path, values) pairs, in file order; empty: one grid point.
        source: the batch file's text (kept for provenance), or "".
    """

    name: str
    seed: int
    objects: tuple[ObjectEntry, ...]
    poses: int = 1
    planners: tuple[str, ...] = ("quickgrasp",)
    timeout_s: float = DEFAULT_TIMEOUT_S
    description: str = ""
    grid: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    source: str = field(default="", compare=False, repr=False)

    @property
    def n_trials(self) -> int:
        """How many units ``expand`` yields."""
        points = math.prod(len(v) for _, v in self.grid) if self.grid else 1
        return len(self.objects) * points * self.poses * len(self.planners)


@dataclass(frozen=True)
class TrialUnit:
    """One trial of a batch: run ``run_trial(scenario, trial, planner=planner)``.

    Attributes:
        index: position in the expansion (0-based); selects which trials get a video.
        label: the object's label; grid: the grid point, ((path, value), ...).
        pose: the pose index, which is also ``trial``.
        planner: the planner name.
        scenario: the resolved scenario (root-derived seed, grid values applied).
        digest: ``scenario_digest(scenario)``.
    """

    index: int
    label: str
    grid: tuple[tuple[str, Any], ...]
    pose: int
    planner: str
    scenario: Scenario
    digest: str

    @property
    def trial(self) -> int:
        return self.pose

    @property
    def key(self) -> tuple[str, str, int, int]:
        """Same as ``TrialResult.key``: (scenario digest, planner, seed, trial)."""
        return (self.digest, self.planner, self.scenario.seed, self.pose)

    @property
    def grid_label(self) -> str:
        """``object.friction=0.5, completion.method=oracle``, or "" without a grid."""
        return ", ".join(f"{k}={v}" for k, v in self.grid)

    def batch_info(self) -> dict[str, Any]:
        """What the runner records in ``TrialResult.extra["batch"]``."""
        return {"unit": self.index, "object": self.label, "pose": self.pose, "grid": dict(self.grid)}


def object_seed(root_seed: int, label: str) -> int:
    """The scenario seed of object ``label`` in a batch with root seed ``root_seed``, in [0, 2**63).

    ``SeedSequence(root_seed, spawn_key=(crc of the label,))``: independent streams per object that
    depend on nothing else (not the object's position in the file).
    """
    import numpy as np

    tag = int.from_bytes(hashlib.sha256(label.encode("utf-8")).digest()[:4], "little")
    state = np.random.SeedSequence(root_seed, spawn_key=(tag,)).generate_state(2, dtype=np.uint32)
    return int((int(state[0]) << 32 | int(state[1])) >> 1)


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """Deep merge of two TOML tables (``over`` wins; sub-tables merge key by key)."""
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _object_entry(
    i: int, entry: Any, defaults: dict[str, Any], root: Path | None, root_seed: int, label_of: str
) -> ObjectEntry:
    where = f"objects[{i}]"
    if not isinstance(entry, dict):
        raise ScenarioError(f'{where} must be a table ({{ kind = ..., ... }} or {{ scenario = "box.toml" }})')
    from sim.world.objects import ObjectSpec

    object_keys = allowed_keys(ObjectSpec)
    for key in entry:
        if key not in _OBJECT_ENTRY_KEYS and key not in object_keys:
            raise ScenarioError(f"unknown key {where}.{key}; allowed: {', '.join(_OBJECT_ENTRY_KEYS + object_keys)}")
    data = copy.deepcopy(defaults)
    name = ""
    if "scenario" in entry:
        ref = entry["scenario"]
        if not isinstance(ref, str):
            raise ScenarioError(f'{where}.scenario = {ref!r} is not a string (a scenario file, e.g. "box.toml")')
        path = Path(ref) if root is None or Path(ref).is_absolute() else root / ref
        if not path.is_file():
            raise ScenarioError(f"{where}.scenario: file {path} not found (relative paths start at the batch file)")
        try:
            ref_data = tomllib.loads(path.read_text(encoding="utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ScenarioError(f"{where}.scenario: {path.name} is not valid TOML: {exc}") from None
        name = str(ref_data.get("name") or path.stem)
        data = _merge(data, {k: v for k, v in ref_data.items() if k not in ("seed", "name", "description")})
        if any(k in entry for k in object_keys):
            raise ScenarioError(
                f"{where} has both scenario and object keys; put object overrides in the grid "
                f"or copy the scenario's [object] inline"
            )
    obj = {k: v for k, v in entry.items() if k in object_keys}
    if obj:
        data["object"] = obj
    elif "object" not in data:
        raise ScenarioError(f"{where} needs kind (an inline object) or scenario (a scenario file)")
    data = _merge(data, {k: v for k, v in entry.items() if k in _SCENARIO_TABLES})
    label = entry.get("name", name)
    if not isinstance(label, str):
        raise ScenarioError(f"{where}.name = {label!r} is not a string")
    data["seed"] = 0  # replaced below by the seed derived from the label
    try:
        scenario = parse_scenario(data, label=label or f"{label_of}:{where}")
    except ScenarioError as exc:
        raise ScenarioError(f"{where}: {str(exc).split(': ', 1)[1]}") from None
    _check_object(scenario, where)
    if not label:
        label = scenario.object.name
    return ObjectEntry(label, dataclasses.replace(scenario, name=label, seed=object_seed(root_seed, label)))


def _check_object(scenario: Scenario, where: str) -> None:
    """What a trial would find only when it builds the scene, found when the batch is read (a
    scenario run alone finds it at once, before any trial): a procedural size that makes no shape,
    a YCB id without a mesh, an object whose footprint exceeds the table at every yaw."""
    from sim.world.shapes import full_size
    from sim.world.ycb import ycb_entry

    spec = scenario.object
    try:
        if spec.kind == "ycb":
            ycb_entry(str(spec.ycb_id))
            return
        size = full_size(spec.kind, spec.size)
    except SimError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    # The object stands as modelled, turned about the vertical only (its [pose].yaw_deg): the
    # footprint at each yaw (a box's edges, an ellipse's axes; a round one is the same at all).
    lo, hi = np.radians(scenario.pose.yaw_deg)
    yaw = np.linspace(lo, hi, 721)
    c, s = np.abs(np.cos(yaw)), np.abs(np.sin(yaw))
    if spec.kind == "box":  # its edges x, y
        a, b = size[0], size[1]
        foot = np.stack([a * c + b * s, a * s + b * c], axis=1)
    elif spec.kind == "ellipsoid":  # its semi-axes x, y
        a, b = size[0], size[1]
        foot = 2.0 * np.stack([np.hypot(a * c, b * s), np.hypot(a * s, b * c)], axis=1)
    else:  # cylinder, bottle, mug: (radius, height, ...), upright
        foot = np.full((len(yaw), 2), 2.0 * size[0])
    table = np.asarray(scenario.scene.table_size, dtype=float)
    if not np.any(np.all(foot <= table, axis=1)):
        best = foot[int(np.argmin(np.max(foot / table, axis=1)))]
        raise ScenarioError(
            f"{where}: the {spec.name} ({best[0]:.3g} x {best[1]:.3g} m from above at its best yaw) is larger "
            f"than the table ({' x '.join(f'{v:g}' for v in scenario.scene.table_size)} m) at every yaw"
        )


def _grid_paths() -> dict[str, Any]:
    """Every dotted path a grid may sweep (leaf fields of the Scenario tables) -> its type."""
    out: dict[str, Any] = {}

    def walk(cls: type, prefix: str) -> None:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            tp = hints[f.name]
            if dataclasses.is_dataclass(tp):
                walk(typing.cast(type, tp), f"{prefix}{f.name}.")
            else:
                out[f"{prefix}{f.name}"] = tp

    hints = typing.get_type_hints(Scenario)
    for name in ("object", *_SCENARIO_TABLES):
        walk(hints[name], f"{name}.")
    return out


def _replace_path(obj: Any, path: tuple[str, ...], value: Any) -> Any:
    """``obj`` with the field at dotted ``path`` set to ``value`` (nested ``dataclasses.replace``)."""
    head, *rest = path
    if not rest:
        return dataclasses.replace(obj, **{head: value})
    return dataclasses.replace(obj, **{head: _replace_path(getattr(obj, head), tuple(rest), value)})


def _grid(table: Any) -> tuple[tuple[str, tuple[Any, ...]], ...]:
    if not isinstance(table, dict):
        raise ScenarioError('grid must be a table of "dotted.path" = [values, ...]')
    paths = _grid_paths()
    out = []
    for key, values in table.items():
        where = f'grid."{key}"'
        if isinstance(values, dict):
            raise ScenarioError(f'{where}: write grid keys quoted, e.g. "object.friction" = [0.5, 1.0]')
        if key not in paths:
            raise ScenarioError(f"unknown key {where}; allowed: {', '.join(paths)}")
        if key.endswith(".seed") or key == "object.kind":
            raise ScenarioError(f"{where} cannot be swept (seeds come from the root seed; objects are [[objects]])")
        if not isinstance(values, list) or not values:
            raise ScenarioError(f"{where} = {values!r} must be a non-empty array of values")
        coerced = tuple(_coerce(v, paths[key], f'"{key}"', "grid.") for v in values)
        if len(set(map(repr, coerced))) != len(coerced):
            raise ScenarioError(f"{where} repeats a value")
        out.append((key, coerced))
    return tuple(out)


def parse_batch(data: dict[str, Any], *, label: str = "<string>", root: Path | None = None, source: str = "") -> Batch:
    """A ``Batch`` from a parsed TOML document.

    Args:
        data: the TOML document. label: names the source in messages. root: folder that relative
            ``scenario =`` paths start from (None: the current folder). source: the file text.

    Raises:
        ScenarioError: one line ``batch LABEL: ...`` naming the bad key and what is allowed.
    """
    try:
        return _parse_batch(data, label, root, source)
    except ScenarioError as exc:
        raise ScenarioError(f"batch {label}: {exc}") from None


def _parse_batch(data: dict[str, Any], label: str, root: Path | None, source: str) -> Batch:
    if isinstance(data.get("object"), dict) and "objects" not in data:
        # [object] is a scenario's table (sim.scenario): the wrong kind of file, not a typo.
        raise ScenarioError(
            "this is a scenario file ([object]), not a batch: run it with `quickgrasp-sim run FILE --out DIR`, "
            'or list it under [[objects]] as scenario = "FILE" in a batch (see scenarios/*_batch.toml)'
        )
    for key, value in data.items():
        if key not in _TOP_KEYS:
            shown = f"[{key}]" if isinstance(value, dict) else key
            raise ScenarioError(f"unknown key {shown}; allowed: {', '.join(_TOP_KEYS)}")
    if "seed" not in data:
        raise ScenarioError("missing key seed (required: an integer >= 0, the root of every trial's seed)")
    seed = data["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
        raise ScenarioError(f"seed = {seed!r} must be an integer in [0, 2**63)")
    poses = data.get("poses", 1)
    if isinstance(poses, bool) or not isinstance(poses, int) or not 1 <= poses <= MAX_TRIALS:
        raise ScenarioError(f"poses = {poses!r} must be an integer in [1, {MAX_TRIALS}]")
    planners = data.get("planners", ["quickgrasp"])
    if not isinstance(planners, list) or not planners or not all(isinstance(p, str) for p in planners):
        raise ScenarioError(f"planners = {planners!r} must be a non-empty array of: {', '.join(PLANNERS)}")
    for p in planners:
        if p not in PLANNERS:
            raise ScenarioError(f"planners: {p!r} is unknown; allowed: {', '.join(PLANNERS)}")
    if len(set(planners)) != len(planners):
        raise ScenarioError("planners lists a planner twice")
    timeout = data.get("timeout_s", DEFAULT_TIMEOUT_S)
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not 0 < timeout < math.inf:
        raise ScenarioError(f"timeout_s = {timeout!r} must be a positive number of seconds")
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise ScenarioError(f"{key} = {data[key]!r} is not a string")
    defaults = data.get("defaults", {})
    if not isinstance(defaults, dict):
        raise ScenarioError("defaults must be a table of scenario tables (scene, pose, camera, completion)")
    for key in defaults:
        if key not in _SCENARIO_TABLES:
            raise ScenarioError(f"unknown key [defaults.{key}]; allowed: {', '.join(_SCENARIO_TABLES)}")
    try:  # every value checked, also where each object's scenario file sets its own (which wins)
        parse_scenario({"seed": 0, "object": {"kind": "box", "size": [0.05, 0.05, 0.05]}, **defaults})
    except ScenarioError as exc:
        raise ScenarioError(f"[defaults]: {str(exc).split(': ', 1)[1]}") from None
    objects = data.get("objects")
    if not isinstance(objects, list) or not objects:
        raise ScenarioError("missing key objects (required: [[objects]] tables, one per object)")
    name = data.get("name") or Path(label).stem
    entries = [_object_entry(i, entry, defaults, root, seed, name) for i, entry in enumerate(objects)]
    labels = [e.label for e in entries]
    dupes = sorted({x for x in labels if labels.count(x) > 1})
    if dupes:
        raise ScenarioError(f"objects: label {dupes[0]!r} is used twice; give one a different name = ...")
    grid = _grid(data.get("grid", {}))
    total = len(entries) * poses * len(planners) * math.prod(len(v) for _, v in grid)
    if total > MAX_TRIALS:
        raise ScenarioError(
            f"{total} trials (objects x grid points x poses x planners) is more than {MAX_TRIALS}; "
            "split the batch into several files"
        )
    batch = Batch(
        name=name,
        seed=seed,
        objects=tuple(entries),
        poses=poses,
        planners=tuple(planners),
        timeout_s=float(timeout),
        description=data.get("description", ""),
        grid=grid,
        source=source,
    )
    for e in entries:  # every grid point must resolve for every object: fail now, not mid-batch
        for point in _points(batch):
            scenario = _resolve(e, point)
            if point:  # a grid may sweep the object's size, the table's or the yaw
                where = ", ".join(f'grid."{k}" = {v!r}' for k, v in point)
                _check_object(scenario, f"object {e.label!r} at {where}")
    return batch


def _points(batch: Batch) -> list[tuple[tuple[str, Any], ...]]:
    if not batch.grid:
        return [()]
    keys = [k for k, _ in batch.grid]
    return [tuple(zip(keys, combo)) for combo in itertools.product(*(v for _, v in batch.grid))]


def _resolve(entry: ObjectEntry, point: tuple[tuple[str, Any], ...]) -> Scenario:
    scenario = entry.scenario
    for key, value in point:
        try:
            scenario = _replace_path(scenario, tuple(key.split(".")), value)
        except (SimError, ValueError, TypeError) as exc:
            raise ScenarioError(f'grid."{key}" = {value!r} is not valid for object {entry.label!r}: {exc}') from None
    if point:
        scenario = dataclasses.replace(scenario, name=f"{entry.label}[" + ",".join(f"{k}={v}" for k, v in point) + "]")
    return scenario


def expand(batch: Batch) -> list[TrialUnit]:
    """Every trial of ``batch``: objects x grid points x poses x planners, in that nesting order."""
    units: list[TrialUnit] = []
    for entry in batch.objects:
        for point in _points(batch):
            scenario = _resolve(entry, point)
            digest = scenario_digest(scenario)
            for pose in range(batch.poses):
                for planner in batch.planners:
                    units.append(TrialUnit(len(units), entry.label, point, pose, planner, scenario, digest))
    return units


def batch_digest(batch: Batch) -> str:
    """sha256 (16 hex) of what the batch's results depend on: root seed, poses, planners, scenarios."""
    units = expand(batch)
    text = json.dumps(
        {"seed": batch.seed, "keys": sorted(map(list, {u.key for u in units}))}, sort_keys=True, separators=(",", ":")
    )
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def load_batch(path: str | Path) -> Batch:
    """Read and validate a batch TOML file (relative ``scenario =`` paths start at its folder).

    Raises:
        ScenarioError: the file is missing or not TOML, or a key or value is bad (one line).
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"batch file {path} not found (see scenarios/*_batch.toml for examples)")
    text = path.read_text(encoding="utf-8")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"batch {path.name}: not valid TOML: {exc}") from None
    return parse_batch(data, label=path.name, root=path.parent, source=text)
