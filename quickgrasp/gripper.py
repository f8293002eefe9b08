"""Gripper geometry as a parameter: finger pads, opening and a box model for collisions."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import MISSING, dataclass, fields
from pathlib import Path
from typing import Any

from quickgrasp.contact_models import GRIPPER_CONTACT_MODELS
from quickgrasp.errors import ConfigError, ConfigTypeError

__all__ = [
    "GripperSpec",
    "ROBOTIQ_2F85",
    "ROBOTIQ_3F_PINCH",
    "GRIPPERS",
    "PRESHAPE_CLEARANCE",
    "PRESHAPE_PER_DOUBT",
    "contact_doubt",
    "get_gripper",
    "load_gripper",
]


#: The 2F-85 approaches pre-closed to the grasp width plus this [m]: a short last stroke, and less
#: room needed beside the object than fully open. The testbed's rollout drives it the same way, to the
#: opening the plan states (``Grasps.openings``, ``sim.execution.rollout.GraspTarget.preshape``).
PRESHAPE_CLEARANCE = 0.012
#: ... and wider by this per unit of reconstruction confidence missing at the contacts, summed over
#: the two [m]: where a contact lies on surface the camera did not see (a completion's guess, confidence
#: 0.5) the true surface may lie farther out than guessed, so the fingers approach 12 mm wider for it.
#: Measured in the testbed's camera batch (``scenarios/ycb_camera_batch.toml``'s QuickGrasp trials,
#: seeds 2025-2027): the rollout alone pre-shaping 24 mm wider on every grasp held 438 of 450 instead
#: of 426 (fewer pads landing on a back the completion had guessed too close); the planner checking
#: 24 mm on every grasp cost complete clouds their grasps on a table (Table I's scissors: 1 of 6
#: resamples), so only doubted contacts pay for it. Held on those seeds, per unit of doubt: 0 -> 426,
#: 0.012 -> 434, 0.024 -> 438, 0.048 -> 434 (2 poses each of 2025 and 2027 left without a grasp).
PRESHAPE_PER_DOUBT = 0.024


#: GripperSpec's lengths [m], each finite and at most MAX_LENGTH; those of _POSITIVE also > 0.
_LENGTHS = (
    "max_opening",
    "min_opening",
    "pad_width",
    "pad_height",
    "finger_thickness",
    "finger_length",
    "palm_width",
    "palm_depth",
    "palm_height",
    "clearance",
    "pinch_spacing",
    "preshape_clearance",
    "preshape_per_doubt",
)
_POSITIVE = _LENGTHS[:1] + _LENGTHS[2:9]
#: No length of a hand is a metre: a larger value is a length in millimetres.
MAX_LENGTH = 0.5


@dataclass(frozen=True)
class GripperSpec:
    """Geometry of a parallel-jaw (or pinch-mode) gripper, all lengths in metres.

    The TCP frame: origin midway between the pad centres, x along the closing
    axis (finger 1 at -x, finger 2 at +x), z the approach direction (from the
    palm toward the object), y = z x x.

    Attributes:
        name: preset name.
        max_opening: largest pad-to-pad distance [m].
        min_opening: smallest pad-to-pad distance [m].
        pad_width: pad extent along y (across the approach) [m].
        pad_height: pad extent along z (along the approach) [m].
        finger_thickness: finger box extent along x, behind each pad [m].
        finger_length: finger box extent along z, from the pad centre back toward the palm [m].
        palm_width: palm box extent along x [m].
        palm_depth: palm box extent along y [m].
        palm_height: palm box extent along z [m].
        contact_model: contact model the gripper realises: "point", "soft" or "pinch3".
        clearance: smallest extra opening beyond the object width [m]: a grasp must be at
            most ``max_opening - clearance`` wide.
        preshape_clearance: the fingers approach pre-closed to the grasp width plus this [m]
            (half on each side; capped at ``max_opening``), wider where the contacts are doubted
            (``preshape_per_doubt``), as the testbed's rollout drives them; None: they approach
            fully open.
        preshape_per_doubt: ... and wider by this per unit of confidence missing at the contacts,
            summed over them [m] (:meth:`approach_opening`); ignored when ``preshape_clearance``
            is None.
        pinch_spacing: distance between the centres of fingers B and C in a pinch [m]
            (only for ``contact_model="pinch3"``).
    """

    name: str
    max_opening: float
    min_opening: float
    pad_width: float
    pad_height: float
    finger_thickness: float
    finger_length: float
    palm_width: float
    palm_depth: float
    palm_height: float
    contact_model: str = "point"
    clearance: float = 0.005
    pinch_spacing: float = 0.0
    preshape_clearance: float | None = PRESHAPE_CLEARANCE
    preshape_per_doubt: float = PRESHAPE_PER_DOUBT

    def __post_init__(self) -> None:
        for field in _LENGTHS:
            value = getattr(self, field)
            if value is None and field == "preshape_clearance":
                continue
            if not math.isfinite(value):
                raise ConfigError(f"GripperSpec.{field} must be a finite length in metres, got {value!r}")
            if abs(value) > MAX_LENGTH:
                raise ConfigError(
                    f"GripperSpec.{field} {value} m is implausible for a gripper; lengths are metres (85 mm: 0.085)"
                )
        for field in _POSITIVE:
            value = getattr(self, field)
            if not value > 0:
                raise ConfigError(f"GripperSpec.{field} must be > 0 metres, got {value!r}")
        if not 0 <= self.min_opening < self.max_opening:
            raise ConfigError(
                f"GripperSpec needs 0 <= min_opening < max_opening, got {self.min_opening!r} and {self.max_opening!r}"
            )
        if self.contact_model not in GRIPPER_CONTACT_MODELS:
            raise ConfigError(
                f"GripperSpec.contact_model {self.contact_model!r} is unknown; "
                f"use one of {', '.join(GRIPPER_CONTACT_MODELS)}"
            )
        if not 0 <= self.clearance < self.max_opening - self.min_opening:
            raise ConfigError(
                f"GripperSpec.clearance must be in [0, max_opening - min_opening) metres (the room a grasp "
                f"leaves the fingers), got {self.clearance!r}"
            )
        if self.pinch_spacing < 0:
            raise ConfigError(f"GripperSpec.pinch_spacing must be >= 0 metres, got {self.pinch_spacing!r}")
        if self.contact_model == "pinch3" and not self.pinch_spacing > 0:
            raise ConfigError("a pinch3 gripper needs pinch_spacing > 0 (distance between fingers B and C)")
        if self.preshape_clearance is not None and not 0 <= self.preshape_clearance <= self.max_opening:
            raise ConfigError(
                f"GripperSpec.preshape_clearance must be None (approach fully open) or in "
                f"[0, max_opening] metres, got {self.preshape_clearance!r}"
            )
        if not 0 <= self.preshape_per_doubt <= self.max_opening:
            raise ConfigError(
                f"GripperSpec.preshape_per_doubt must be in [0, max_opening] metres, got {self.preshape_per_doubt!r}"
            )

    def approach_opening(self, width: float, doubt: float = 0.0) -> float:
        """Pad-to-pad opening [m] the fingers approach with for contacts ``width`` apart [m]:
        ``width + preshape_clearance + preshape_per_doubt * doubt``, at most ``max_opening``
        (``max_opening`` when ``preshape_clearance`` is None), at least ``width + clearance``: the
        fingers of the pose search's boxes. ``doubt``: the confidence missing at the contacts,
        summed over them (``2 * (1 - mean confidence)``; 0 on observed surface)."""
        return _opening(self, float(width), float(doubt))

    def planned_model(self, requested: str) -> str:
        """The contact model a plan uses: ``requested`` (``PlannerConfig.contact_model``), or the
        gripper's own for "auto"."""
        return self.contact_model if requested == "auto" else requested


def contact_doubt(confidence):
    """The confidence missing at a pair's two contacts, summed, from their mean ``confidence`` (a float or
    an array): ``2 * (1 - confidence)``, 0 on observed surface; the ``doubt`` of
    :meth:`GripperSpec.approach_opening`."""
    return 2.0 * (1.0 - confidence)


def _opening(gripper: GripperSpec, width: Any, doubt: Any = 0.0) -> Any:
    """:meth:`GripperSpec.approach_opening` for a Python float (floats: the pose search asks once per
    candidate it tries, where NumPy on scalars costs ten times more) or an array of widths and doubts
    (arrays): the same IEEE operations, so the same bits, for the opening a plan states and the pose
    search's finger boxes (``quickgrasp.pose``)."""
    least: Callable[[Any, Any], Any]
    most: Callable[[Any, Any], Any]
    if isinstance(width, float):
        least, most = min, max
    else:
        import numpy as np  # not at import: the CLI's --help loads no NumPy

        width, doubt = np.asarray(width, dtype=float), np.asarray(doubt, dtype=float)
        least, most = np.minimum, np.maximum
    opening = gripper.max_opening
    if gripper.preshape_clearance is not None:
        opening = least(opening, width + (gripper.preshape_clearance + gripper.preshape_per_doubt * doubt))
    return most(opening, width + gripper.clearance)


# Robotiq 2F-85 datasheet: 85 mm stroke, pads 22 mm wide x 37.5 mm tall (silicone
# fingertip pads). Finger and palm boxes are a conservative envelope of the
# Menagerie model (base ~ 75 mm across).
ROBOTIQ_2F85 = GripperSpec(
    name="2f85",
    max_opening=0.085,
    min_opening=0.0,
    pad_width=0.022,
    pad_height=0.0375,
    finger_thickness=0.012,
    # Measured on the Menagerie model (sim/execution/gripper.py test): the spring links reach inward of
    # the pad faces 34-39 mm behind the pad centre, the base 41-52 mm; an object must stop short of them.
    finger_length=0.032,
    palm_width=0.109,  # the 85 mm opening and two 12 mm fingers
    palm_depth=0.075,
    palm_height=0.09,
    # Silicone pads 22 x 37.5 mm resist spin about the contact line: a soft finger.
    contact_model="soft",
)

# Robotiq 3-Finger Adaptive Gripper in pinch mode (the paper's gripper). Robotiq's
# specification: 155 mm maximum opening (it spans the 102 mm master chef can, the
# 2F-85 cannot). In pinch mode finger A opposes fingers B and C, which the scissor
# axis brings side by side; we model their fingertips as 40 mm wide pads whose
# centres are 45 mm apart (fingertip width + gap; an envelope, measure on hardware).
ROBOTIQ_3F_PINCH = GripperSpec(
    name="3f-pinch",
    max_opening=0.155,
    min_opening=0.0,
    pad_width=0.040,
    pad_height=0.040,
    finger_thickness=0.020,
    finger_length=0.100,
    palm_width=0.195,  # the 155 mm opening and two 20 mm fingers
    palm_depth=0.150,
    palm_height=0.110,
    contact_model="pinch3",
    pinch_spacing=0.045,
    # Not executed in the testbed: the conservative envelope, fully open while approaching (pre-closing
    # it let through a medium-clamp pinch on a thin jaw: Table I 0.84 -> 0.16 at 2 mm).
    preshape_clearance=None,
)

GRIPPERS: dict[str, GripperSpec] = {g.name: g for g in (ROBOTIQ_2F85, ROBOTIQ_3F_PINCH)}


def get_gripper(name: str | GripperSpec) -> GripperSpec:
    """Return a preset by name (``"2f85"`` or ``"3f-pinch"``), or pass a spec through."""
    if isinstance(name, GripperSpec):
        return name
    if not isinstance(name, str):
        raise ConfigTypeError(
            f"gripper must be a preset name ({', '.join(sorted(GRIPPERS))}) or a GripperSpec, got {type(name).__name__}"
        )
    try:
        return GRIPPERS[name]
    except KeyError:
        raise ConfigError(f"unknown gripper {name!r}; available presets: {', '.join(sorted(GRIPPERS))}") from None


#: ``preshape_clearance`` in a gripper file for "approach fully open" (None; TOML has no null).
FULLY_OPEN = "open"


def load_gripper(path: str | Path) -> GripperSpec:
    """Read a gripper from a TOML file of :class:`GripperSpec` fields, lengths in metres, at its top level
    or in a ``[gripper]`` table; ``name`` defaults to the file's stem, ``preshape_clearance = "open"``
    makes the fingers approach fully open. The presets as files, to copy and edit, are
    ``assets/grippers/2f85.toml`` and ``assets/grippers/3f-pinch.toml`` in the repository.

    Raises:
        ConfigError: the file cannot be read as TOML, holds an unknown key (named, with the closest
            field), lacks a required field, or a value of the wrong type or out of range.
    """
    from quickgrasp.config import read_toml_fields

    spec_fields = {f.name: f for f in fields(GripperSpec)}
    what = "gripper file"
    data = dict(read_toml_fields(path, what=what, table="gripper", allowed=set(spec_fields), kind="GripperSpec"))
    data.setdefault("name", Path(path).stem)
    required = [
        name
        for name, f in spec_fields.items()
        if f.default is MISSING and f.default_factory is MISSING and name not in data
    ]
    if required:
        raise ConfigError(f"{what} {path}: missing {', '.join(required)} (lengths in metres)")
    for key, value in data.items():
        if key in ("name", "contact_model"):
            if not isinstance(value, str) or not value:
                raise ConfigTypeError(f"{what} {path}: {key} must be a non-empty string, got {value!r}")
        elif key == "preshape_clearance" and isinstance(value, str):
            if value != FULLY_OPEN:
                raise ConfigError(
                    f"{what} {path}: preshape_clearance is a length in metres, or {FULLY_OPEN!r} for fingers "
                    f"that approach fully open; got {value!r}"
                )
            data[key] = None
        elif isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigTypeError(f"{what} {path}: {key} must be a number (metres), got {value!r}")
        else:  # finite and in range: GripperSpec checks it, the message names the file
            data[key] = float(value)
    try:
        return GripperSpec(**data)
    except ConfigError as exc:
        raise type(exc)(f"{what} {path}: {exc}") from None
