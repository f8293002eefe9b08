"""One frozen planner configuration; every field documents its unit and range."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from quickgrasp.errors import ConfigError

__all__ = ["PlannerConfig", "COSTS", "CONTACT_MODELS", "load_config"]

COSTS = ("paper", "sum", "max")
CONTACT_MODELS = ("auto", "point", "soft", "pinch3")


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
        confidence_weight: cost added per unit of missing confidence at the contacts.
        robustness_sigma: contact position error the ranking guards against [m] (0 disables).
        robustness_weight: cost added per unit of the predicted probability of losing force
            closure when each contact moves by N(0, robustness_sigma^2 I): from the surface
            around each contact (the share of nearby normals outside the friction cone) and
            from the tilt of the contact line (narrow grasps tilt most).
        alignment_weight: cost added for the squared ratio of the larger angle between a
            contact normal and the contact line to the cone half-angle ``atan(mu)``: a grasp
            at the edge of its friction cones loses force closure under the smallest error.
        rank_tolerance: scores within this band of the best remaining one count as equal
            (their differences are at the level of the sampling noise); among them the
            larger patch-pair overlap wins, then the squeeze line's midpoint nearer the COM.
        svd_threshold: the paper's force-closure rule: all singular values of G above it.
    Pose:
        up: world up in the cloud frame; approaches from above are preferred.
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
    confidence_weight: float = 0.5
    alignment_weight: float = 0.5
    robustness_sigma: float = 0.004
    robustness_weight: float = 1.0
    rank_tolerance: float = 0.02
    svd_threshold: float = 0.01
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    support_plane: str = "auto"
    support_margin: float = 0.002
    approach_steps: int = 12
    max_grasps: int = 10

    def __post_init__(self) -> None:
        positive = ("voxel_size", "plane_tolerance", "friction", "force_magnitude",
                    "angle_threshold", "antiparallel_angle", "curvature_threshold")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ConfigError(f"PlannerConfig.{name} must be > 0, got {getattr(self, name)!r}")
        if self.voxel_size > 0.05:
            raise ConfigError(
                f"PlannerConfig.voxel_size {self.voxel_size} m is too coarse for grasping; "
                "lengths are metres (3 mm is 0.003)")
        ints = {"max_points": 100, "normal_neighbors": 5, "region_neighbors": 3, "min_points": 10,
                "min_patch_points": 1, "contacts_per_pair": 1, "cone_facets": 3,
                "approach_steps": 1, "max_grasps": 1}
        for name, low in ints.items():
            value = getattr(self, name)
            if not isinstance(value, int) or value < low:
                raise ConfigError(f"PlannerConfig.{name} must be an integer >= {low}, got {value!r}")
        if self.outlier_neighbors < 0 or self.outlier_std < 0:
            raise ConfigError("PlannerConfig.outlier_neighbors and outlier_std must be >= 0")
        if not 0 < self.antiparallel_angle < 90 or not 0 < self.angle_threshold < 90:
            raise ConfigError("PlannerConfig angles must lie in (0, 90) degrees")
        if self.cost not in COSTS:
            raise ConfigError(f"PlannerConfig.cost {self.cost!r} is unknown; use one of {COSTS}")
        if self.contact_model not in CONTACT_MODELS:
            raise ConfigError(
                f"PlannerConfig.contact_model {self.contact_model!r} is unknown; use one of {CONTACT_MODELS}")
        if self.cost_contacts not in ("point", "gripper"):
            raise ConfigError("PlannerConfig.cost_contacts must be 'point' or 'gripper'")
        if self.support_plane not in ("auto", "none"):
            raise ConfigError("PlannerConfig.support_plane must be 'auto' or 'none'")
        if min(self.torsion, self.torque_length, self.confidence_weight, self.alignment_weight,
               self.robustness_sigma, self.robustness_weight, self.rank_tolerance) < 0:
            raise ConfigError(
                "PlannerConfig.torsion, torque_length, confidence_weight, alignment_weight, "
                "robustness_sigma, robustness_weight and rank_tolerance must be >= 0")
        up = tuple(float(u) for u in self.up)
        norm = math.sqrt(sum(u * u for u in up))
        if len(up) != 3 or not norm > 0:
            raise ConfigError(f"PlannerConfig.up must be a non-zero 3-vector, got {self.up!r}")
        object.__setattr__(self, "up", tuple(u / norm for u in up))

    def replace(self, **changes: Any) -> "PlannerConfig":
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)


def load_config(path: str | Path) -> PlannerConfig:
    """Read a TOML file of ``PlannerConfig`` fields (top level or a ``[planner]`` table)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"config file {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {path} is not valid TOML: {exc}") from None
    data = data.get("planner", data)
    allowed = {f.name for f in fields(PlannerConfig)}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ConfigError(
            f"config file {path}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(allowed))}")
    if "up" in data:
        data["up"] = tuple(data["up"])
    try:
        return PlannerConfig(**data)
    except TypeError as exc:
        raise ConfigError(f"config file {path}: {exc}") from None
