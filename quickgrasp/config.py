"""One frozen planner configuration; every field documents its unit and range."""

from __future__ import annotations

import difflib
import math
import numbers
import tomllib
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from quickgrasp.contact_models import GRIPPER_CONTACT_MODELS
from quickgrasp.errors import ConfigError, ConfigTypeError

__all__ = ["PlannerConfig", "COSTS", "CONTACT_MODELS", "load_config"]

COSTS = ("paper", "sum", "max")
CONTACT_MODELS = ("auto", *GRIPPER_CONTACT_MODELS)  # "auto": the gripper's own


@dataclass(frozen=True)
class PlannerConfig:
    """Planner parameters (lengths in metres, angles in degrees).

    Preprocessing:
        voxel_size: voxel edge for downsampling [m], > 0. Raised automatically
            when the cloud would keep more than ``max_points``.
        max_points: cap on points after downsampling, bounds the planning time.
        outlier_neighbors / outlier_std: statistical outlier removal: drop points
            whose mean distance to ``outlier_neighbors`` neighbours exceeds the
            mean by ``outlier_std`` standard deviations (0 disables).
        normal_neighbors: k of the k-NN local PCA for normals and curvature.
        min_points: fewest points left after cleaning for a plan to be tried.
    Soft region growing (paper §II-A):
        region_neighbors: k of the k-NN graph the regions grow over.
        angle_threshold: largest normal deviation between neighbours joining a region [deg].
        curvature_threshold: a point below it keeps growing the region (c_th).
        plane_tolerance: largest distance of a joining point to the region's running
            least-squares plane [m] (the "soft" part).
        min_patch_points: smaller regions are not grasp patches.
    Candidates:
        antiparallel_angle: largest deviation of two patch normals from anti-parallel [deg].
        min_overlap_area: smallest projected overlap of a patch pair [m^2].
        contacts_per_pair: grid size of contact samples inside one overlap region.
        normal_shooting: also offer each contact pair refined by following the contact
            normals across to the partner patch (twice each way): a double normal, the
            robust grasp on curved surfaces.
    Contacts and quality (paper §II-C, §II-D):
        friction: Coulomb coefficient mu.
        torsion: soft-finger torsional coefficient [m] (torque limit = torsion * f_n).
        cone_facets: edges of the linearised friction cone.
        contact_model: "auto" (the gripper's own), "point", "soft" or "pinch3".
        cost: "paper" (sum over octants of the product of residuals), "sum" or "max".
        cost_contacts: "point": the cost uses two hard point contacts whatever the
            gripper (the only model under which it discriminates: with soft fingers or the
            pinch every force-closure grasp costs 0); "gripper": the gripper's own model.
        force_magnitude: pseudo-force magnitude at the centre of mass [N].
        torque_length: length that scales torques to forces [m]; 0 -> object radius.
        confidence_weight: cost added per unit of missing confidence at the contacts: one minus
            the mean over the two contacts of the confidence around each (its nearest points on its
            own patch). The testbed's completions give observed points 1, guessed ones 0.5 and guessed
            ones the silhouette bounds 0.85, so at 1.0 a contact on a guessed far side, the other
            observed, costs 0.25 and one on a bounded side 0.075. 1.0 held 4 more of the camera
            batch's trials over three root seeds than 0.5 and lost none (docs/history.md).
        robustness_sigma: contact position error the ranking guards against [m] (0 disables).
        robustness_weight: cost added per unit of the predicted probability of losing force
            closure when each contact moves by N(0, robustness_sigma^2 I): from the surface
            around each contact (the share of nearby normals outside the friction cone) and
            from the tilt of the contact line (narrow grasps tilt most). The grasps returned
            are ranked again with the same weight on the loss from relief finer than a voxel,
            seen in the input points at half that error (on clouds no noisier than 0.3 mm
            and at least 8 times denser than the voxel cloud).
        alignment_weight: cost added for the squared ratio of the larger angle between a
            contact normal and the contact line to the cone half-angle ``atan(mu)``: a grasp
            at the edge of its friction cones loses force closure under the smallest error.
        gravity_weight: on a support plane (``support_plane = "auto"``), whose grasps lift
            the object against ``up``: cost added per unit of ``2 mu F - 1``, where F is the
            squeeze force per unit weight the fingers need to hold the weight and its torque
            (:func:`quickgrasp.quality.grip_load`; 0 for a closing line through the COM's
            vertical). Two pads hold torque about their closing line only by torsional
            friction, so a grasp beside the COM turns out of them as the object leaves the
            table (a hammer held at its handle's end); a pinch's fingers B and C add a couple
            (the 3F pinch's, 45 mm apart: 2.1 times the pads' torque for the same squeeze),
            not a firm hold. With it,
            the first search also takes the level pairs from points on no patch, spread from
            the COM (:func:`quickgrasp.candidates.fragment_candidates`: a handle's rounded
            sides). 0 disables both. 0.5: in the testbed's YCB batch (10 oracle poses per object)
            the drill is held on 9 of 10 poses instead of 4 at 0.1 (0.2 / 0.3: 5 / 7), the
            other objects as before; it costs Table I with a table, which measures force closure
            without gravity, the 2F-85's drill at 2 mm (0.95 -> 0.68). Below 0.5 a pad rubbing
            a scissors' handle ring (``quickgrasp.pose.PAD_SIDE_CLEARANCE``) hid the gain.
        opening_margin: a grasp within this much [m] of the widest the gripper takes
            (``max_opening - clearance``) costs ``opening_weight`` times
            ``((width - (widest - opening_margin)) / opening_margin)^2`` more (0 disables): it
            leaves the fingers no room for an error in the width, and a depth camera sees a thin
            rim short of its edges (the D455 loses the pixels along the silhouette). In the
            testbed's one-view YCB batch the 2F-85's squeezes across both of the scissors' handle
            rings, planned 79-80 mm wide, are 85-87 mm wide in truth, and its fingers landed on the
            rings (the scissors held on 4 of 10 poses, 6 with this term alone; the gelatin box's
            80 mm squeeze on one pose, dropped, became a held 78.7 mm one; the batch's other
            outcomes as before).
        opening_weight: see ``opening_margin``.
        rank_tolerance: scores within this band of the best remaining grasp that has a pose
            count as equal (their differences are at the level of the sampling noise); among
            them the squeeze line's midpoint nearer the COM wins, less half the square root of
            the patch-pair overlap (a bigger face forgives contact errors): quantities that vary
            smoothly with the sample. On a noisy cloud the band widens with the measured surface
            noise (:func:`quickgrasp.planner.rank_band`); the plan's ``stats`` report the band used.
        svd_threshold: the paper's force-closure rule: all singular values of G above it.
    Pose:
        up: world up in the cloud frame; approaches from above are preferred.
        approach_from: optional direction the gripper should preferably travel along when it
            approaches, in the cloud frame (e.g. from a robot's base toward the object): after
            "from above", approaches along it rank first, so a planner ignorant of the arm still
            offers grasps the arm can reach. None: no preference (ties go by angle).
        support_plane: "auto" (a plane under the lowest point along ``up``), "none".
        support_margin: fingers must stay this far above the support plane [m].
        approach_steps: approach directions tried around the closing axis.
        max_grasps: most grasps returned.
    """

    voxel_size: float = 0.003
    max_points: int = 2000
    outlier_neighbors: int = 16
    outlier_std: float = 3.0
    normal_neighbors: int = 16
    min_points: int = 50
    region_neighbors: int = 12
    angle_threshold: float = 12.0
    curvature_threshold: float = 0.02
    plane_tolerance: float = 0.002
    min_patch_points: int = 6
    antiparallel_angle: float = 15.0
    min_overlap_area: float = 2.0e-5
    contacts_per_pair: int = 9
    normal_shooting: bool = True
    friction: float = 0.5
    torsion: float = 0.005
    cone_facets: int = 8
    contact_model: str = "auto"
    cost: str = "sum"
    cost_contacts: str = "point"
    force_magnitude: float = 1.0
    torque_length: float = 0.0
    confidence_weight: float = 1.0
    alignment_weight: float = 0.5
    robustness_sigma: float = 0.004
    robustness_weight: float = 1.0
    gravity_weight: float = 0.5
    opening_margin: float = 0.003
    opening_weight: float = 1.0
    rank_tolerance: float = 0.02
    svd_threshold: float = 0.01
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    approach_from: tuple[float, float, float] | None = None
    support_plane: str = "auto"
    support_margin: float = 0.002
    approach_steps: int = 12
    max_grasps: int = 10

    def __post_init__(self) -> None:
        for name, (kind, low, high, open_low, open_high, why) in _RANGES.items():
            object.__setattr__(
                self, name, _checked(name, getattr(self, name), kind, low, high, open_low, open_high, why)
            )
        if self.min_points > self.max_points:
            raise ConfigError(
                f"PlannerConfig.min_points ({self.min_points}) must not exceed max_points ({self.max_points})"
            )
        for name, choices in _CHOICES.items():
            value = getattr(self, name)
            if not isinstance(value, str):
                raise ConfigTypeError(
                    f"PlannerConfig.{name} must be a string, one of {choices}; got {value!r} ({type(value).__name__})"
                )
            if value not in choices:
                raise ConfigError(f"PlannerConfig.{name} {value!r} is unknown; use one of {choices}")
        object.__setattr__(self, "up", _unit_up(self.up))
        if self.approach_from is not None:
            object.__setattr__(self, "approach_from", _unit_up(self.approach_from, "approach_from"))
        if not isinstance(self.normal_shooting, bool):
            raise ConfigTypeError(
                f"PlannerConfig.normal_shooting must be true or false; got "
                f"{self.normal_shooting!r} ({type(self.normal_shooting).__name__})"
            )

    def replace(self, **changes: Any) -> PlannerConfig:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)


#: Valid ranges: field -> (type, low, high, low excluded, high excluded, why the bound).
#: Upper bounds on counts cap the work a setting can cause (the plan stays well under a
#: second); upper bounds on lengths catch values in the wrong unit.
_RANGES: dict[str, tuple[type, float, float, bool, bool, str]] = {
    "voxel_size": (float, 0.0, 0.05, True, False, "lengths are metres (3 mm is 0.003)"),
    "max_points": (int, 100, 20000, False, False, "the plan time grows with it; 2000 keeps a plan near 50 ms"),
    "outlier_neighbors": (int, 0, 64, False, False, "0 disables outlier removal"),
    "outlier_std": (float, 0.0, 100.0, False, False, "0 disables outlier removal"),
    "normal_neighbors": (int, 5, 64, False, False, "k of the k-NN normal estimate"),
    "min_points": (int, 10, 20000, False, False, ""),
    "region_neighbors": (int, 3, 64, False, False, "k of the region-growing graph"),
    "angle_threshold": (float, 0.0, 90.0, True, True, "degrees"),
    "curvature_threshold": (float, 0.0, 1.0, True, False, "the surface variation lies in [0, 1/3]"),
    "plane_tolerance": (float, 0.0, 0.05, True, False, "lengths are metres"),
    "min_patch_points": (int, 3, 100000, False, False, "a plane needs 3 points; smaller patches are noise"),
    "antiparallel_angle": (float, 0.0, 90.0, True, True, "degrees"),
    "min_overlap_area": (float, 0.0, 1.0, False, False, "square metres"),
    "contacts_per_pair": (int, 1, 100, False, False, "more samples per patch pair only cost time"),
    "friction": (float, 0.0, 10.0, True, False, "a Coulomb coefficient"),
    "torsion": (float, 0.0, 1.0, False, False, "metres"),
    "cone_facets": (
        int,
        3,
        256,
        False,
        False,
        "256 facets are within 0.01 % of the circular cone; more only cost time and memory",
    ),
    "force_magnitude": (float, 0.0, 1e4, True, False, "newtons"),
    "torque_length": (float, 0.0, 10.0, False, False, "metres; 0 uses the object's radius"),
    "confidence_weight": (float, 0.0, 1e3, False, False, ""),
    "alignment_weight": (float, 0.0, 1e3, False, False, ""),
    "robustness_sigma": (
        float,
        0.0,
        0.02,
        False,
        False,
        "metres, 0 disables; the neighbourhood search grows with its cube",
    ),
    "robustness_weight": (float, 0.0, 1e3, False, False, ""),
    "gravity_weight": (float, 0.0, 1e3, False, False, "0 disables the lift term"),
    "opening_margin": (float, 0.0, 0.085, False, False, "metres, 0 disables"),
    "opening_weight": (float, 0.0, 1e3, False, False, ""),
    "rank_tolerance": (float, 0.0, 1.0, False, False, "a band of the ranking score, which lies in [0, ~3]"),
    "svd_threshold": (float, 0.0, 10.0, False, False, "a singular value of the grasp matrix G"),
    "support_margin": (float, 0.0, 0.1, False, False, "metres"),
    "approach_steps": (int, 1, 360, False, False, "360 is 1 degree apart; more only cost time"),
    "max_grasps": (int, 1, 1000, False, False, "the pose search grows with it"),
}
_CHOICES: dict[str, tuple[str, ...]] = {
    "contact_model": CONTACT_MODELS,
    "cost": COSTS,
    "cost_contacts": ("point", "gripper"),
    "support_plane": ("auto", "none"),
}


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, _np_bool_types()))


def _np_bool_types() -> tuple[type, ...]:
    """numpy's bool type if numpy is loaded (config stays importable without it)."""
    import sys

    np = sys.modules.get("numpy")
    return (np.bool_,) if np is not None else ()


def _checked(
    name: str, value: Any, kind: type, low: float, high: float, open_low: bool, open_high: bool, why: str
) -> int | float:
    """``value`` as ``kind`` if it is of the right type, finite and in range; else a ConfigError."""
    interval = f"{'(' if open_low else '['}{low:g}, {high:g}{')' if open_high else ']'}"
    note = f" ({why})" if why else ""
    if kind is int:
        if not isinstance(value, numbers.Integral) or isinstance(value, (bool, _np_bool_types())):
            raise ConfigTypeError(
                f"PlannerConfig.{name} must be an integer in {interval}{note}; got {value!r} ({type(value).__name__})"
            )
        value = int(value)
    else:
        if not _is_number(value):
            raise ConfigTypeError(
                f"PlannerConfig.{name} must be a number in {interval}{note}; got {value!r} ({type(value).__name__})"
            )
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"PlannerConfig.{name} must be a finite number in {interval}{note}; got {value!r}")
    below = value <= low if open_low else value < low
    above = value >= high if open_high else value > high
    if below or above:
        raise ConfigError(f"PlannerConfig.{name} must lie in {interval}{note}; got {value!r}")
    return value


def _unit_up(up: Any, name: str = "up") -> tuple[float, float, float]:
    """``up`` (or another direction field ``name``) as a unit 3-vector; a ConfigError naming it otherwise."""
    if isinstance(up, (str, bytes)) or not isinstance(up, (tuple, list)) and not hasattr(up, "__len__"):
        raise ConfigTypeError(f"PlannerConfig.{name} must be a 3-vector of numbers (e.g. [0, 0, 1]); got {up!r}")
    values = list(up)
    if len(values) != 3 or not all(_is_number(u) for u in values):
        raise ConfigTypeError(f"PlannerConfig.{name} must be a 3-vector of numbers (e.g. [0, 0, 1]); got {up!r}")
    vec = [float(u) for u in values]
    if not all(math.isfinite(u) for u in vec):
        raise ConfigError(f"PlannerConfig.{name} must be finite; got {up!r}")
    scale = max(abs(u) for u in vec)
    if not scale > 0:
        raise ConfigError(f"PlannerConfig.{name} must be a non-zero 3-vector; got {up!r}")
    vec = [u / scale for u in vec]  # no overflow in the norm of a huge vector
    norm = math.sqrt(sum(u * u for u in vec))
    return (vec[0] / norm, vec[1] / norm, vec[2] / norm)


#: A config is a few lines; a larger file is not one.
MAX_CONFIG_BYTES = 1 << 20


def read_toml_fields(path: str | Path, *, what: str, table: str, allowed: set[str], kind: str) -> dict[str, Any]:
    """The keys of a small TOML file of ``kind`` ("PlannerConfig") fields, at its top level or in a
    ``[table]`` table: a ``what`` ("config file") of at most ``MAX_CONFIG_BYTES``, UTF-8, whose keys are
    all in ``allowed``.

    Raises:
        ConfigError: the file is missing, unreadable, too large, not UTF-8, not TOML, holds keys
            outside ``[table]`` beside it, or an unknown key (named, with the closest allowed one).
    """
    from quickgrasp.errors import InputError
    from quickgrasp.fileio import check_input_path

    try:
        path = check_input_path(path, what=what)
        size = path.stat().st_size
        if size > MAX_CONFIG_BYTES:
            raise ConfigError(f"{what} {path} is {size} bytes; it should be a few lines of TOML")
        raw = path.read_bytes()
    except InputError as exc:
        raise ConfigError(str(exc)) from None
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{what} {path} is not UTF-8 text (byte {exc.start}); save it as UTF-8 TOML") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} {path} is not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{what} {path} is not valid TOML: nested too deeply") from None
    if table in data:
        inner = data[table]
        if not isinstance(inner, dict):
            raise ConfigError(
                f"{what} {path}: '{table}' must be a table ([{table}]) of {kind} fields; got {table} = {inner!r}"
            )
        others = sorted(set(data) - {table})
        tables = [k for k in others if isinstance(data[k], dict)]
        if tables:
            raise ConfigError(
                f"{what} {path}: [{tables[0]}] does not belong in a {what}, which holds {kind} fields under "
                f"[{table}] only; give each its own file"
            )
        if others:
            raise ConfigError(
                f"{what} {path}: key(s) {', '.join(others)} outside the [{table}] table would be "
                f"ignored; move them under [{table}]"
            )
        data = inner
    unknown = sorted(set(data) - allowed)
    if unknown:
        hints = [
            f"{k} (did you mean {close[0]}?)" if (close := difflib.get_close_matches(k, allowed, 1)) else k
            for k in unknown
        ]
        raise ConfigError(f"{what} {path}: unknown key(s) {', '.join(hints)}; allowed: {', '.join(sorted(allowed))}")
    return data


def load_config(path: str | Path) -> PlannerConfig:
    """Read a TOML file of ``PlannerConfig`` fields (top level or a ``[planner]`` table).

    Unknown keys are errors (with the closest field name); with a ``[planner]`` table,
    keys outside it are errors too (they would be ignored).

    Raises:
        ConfigError: the file is missing, unreadable, not UTF-8, not TOML, or holds an
            unknown key or a bad value; the message names the file and the key.
    """
    data = read_toml_fields(
        path, what="config file", table="planner", allowed={f.name for f in fields(PlannerConfig)}, kind="PlannerConfig"
    )
    if isinstance(data.get("up"), list):
        data["up"] = tuple(data["up"])
    try:
        return PlannerConfig(**data)
    except ConfigError as exc:
        raise type(exc)(f"config file {path}: {exc}") from None
