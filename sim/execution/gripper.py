"""The planner <-> gripper contract, defined once: planner TCP frame -> 2F-85 pinch site, and width -> ctrl.

Planner TCP frame (``quickgrasp.GripperSpec``): origin midway between the pad centres, x along the
closing axis (finger 1 at -x, finger 2 at +x), z the approach (palm -> object), y = z x x.

Menagerie 2F-85 ``pinch`` site: z out of the gripper (the approach), the pads on +y (right pad) and
-y (left pad). So the planner frame is the pinch frame turned -90 deg about z (x_tcp = -y_pinch:
finger 1 is the right pad) and moved back along the approach to the pads' centre. The linkage swings
the pads forward as they close (14.2 mm behind the pinch site fully open, 1 mm at 0-10 mm), so the
offset depends on the opening: ``T_pinch_tcp(width)``.

``PAD_TABLE`` was measured on the compiled scene by ``calibrate`` (ctrl held until the fingers rest,
no object); a test re-measures it on the compiled model and checks it to 0.3 mm.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from sim import constants as C
from sim.errors import SimError

__all__ = [
    "PAD_TABLE",
    "R_PINCH_TCP",
    "GripperCalibration",
    "calibrate",
    "ctrl_for_width",
    "pad_gap",
    "pad_offset",
    "T_pinch_tcp",
    "pinch_target",
    "MAX_OPENING",
]

# ctrl [0..255], inner-face gap between the pads [m], pad-centre position along the pinch z axis [m].
# Measured with ``calibrate`` on the Menagerie 2F-85 (commit feadf76d) in our scene.
PAD_TABLE = np.array([
    [0.0, 0.08516, -0.01422],
    [20.0, 0.07938, -0.01202],
    [40.0, 0.07333, -0.00999],
    [60.0, 0.06704, -0.00816],
    [80.0, 0.06052, -0.00651],
    [100.0, 0.05381, -0.00507],
    [120.0, 0.04693, -0.00384],
    [140.0, 0.03989, -0.00282],
    [160.0, 0.03274, -0.00201],
    [180.0, 0.02549, -0.00143],
    [200.0, 0.01817, -0.00108],
    [220.0, 0.01080, -0.00095],
    [240.0, 0.00342, -0.00105],
])  # fmt: skip
MAX_OPENING = float(PAD_TABLE[0, 1])

# Rotation of the planner TCP frame in the pinch frame: columns are TCP x, y, z in pinch coordinates.
R_PINCH_TCP = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def _check_width(width: float) -> float:
    w = float(width)
    if not np.isfinite(w) or w < 0:
        raise SimError(f"gripper width must be a finite, non-negative number of metres, got {width!r}")
    return w


def pad_gap(ctrl: float) -> float:
    """Inner-face gap [m] the fingers settle at for actuator ``ctrl`` with nothing between them."""
    c = float(np.clip(ctrl, PAD_TABLE[0, 0], PAD_TABLE[-1, 0]))
    return float(np.interp(c, PAD_TABLE[:, 0], PAD_TABLE[:, 1]))


def ctrl_for_width(width: float) -> float:
    """Actuator ctrl at which the pads' inner faces stand ``width`` [m] apart (clipped to the stroke)."""
    w = _check_width(width)
    gaps, ctrls = PAD_TABLE[::-1, 1], PAD_TABLE[::-1, 0]  # increasing gap
    return float(np.interp(min(w, MAX_OPENING), gaps, ctrls))


def pad_offset(width: float) -> float:
    """Pad-centre position along the pinch z axis [m] (negative: behind the site) at opening ``width``."""
    w = _check_width(width)
    gaps, offsets = PAD_TABLE[::-1, 1], PAD_TABLE[::-1, 2]
    return float(np.interp(min(w, MAX_OPENING), gaps, offsets))


def T_pinch_tcp(width: float) -> np.ndarray:
    """(4, 4) pose of the planner TCP frame in the pinch-site frame when the pads are ``width`` apart."""
    T = np.eye(4)
    T[:3, :3] = R_PINCH_TCP
    T[2, 3] = pad_offset(width)
    return T


def pinch_target(T_world_tcp: np.ndarray, width: float) -> np.ndarray:
    """(4, 4) world pose the pinch site must reach so the planner TCP lands on ``T_world_tcp`` at ``width``."""
    T = np.asarray(T_world_tcp, dtype=np.float64).reshape(4, 4)
    tcp_in_pinch = T_pinch_tcp(width)
    pinch_in_tcp = np.eye(4)
    pinch_in_tcp[:3, :3] = tcp_in_pinch[:3, :3].T
    pinch_in_tcp[:3, 3] = -tcp_in_pinch[:3, :3].T @ tcp_in_pinch[:3, 3]
    return T @ pinch_in_tcp


@dataclass(frozen=True)
class GripperCalibration:
    """What ``calibrate`` measured: ``table`` rows (ctrl, gap [m], pad offset [m]) and the pad box size [m]."""

    table: np.ndarray
    pad_width: float
    pad_height: float
    pad_lateral: np.ndarray  # (rows,) pad-centre offset along the pinch x axis [m] (0: centred)


def _pad_ids(model: mujoco.MjModel) -> list[int]:
    return [model.geom(name).id for name in C.GRIPPER_PAD_GEOMS]


def pad_frames(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """(2, 3) centres of the right and left pad (each the mean of its two boxes), world [m], and (2, 3) the
    inward normal of each pad's contact face (toward the other pad), world."""
    ids = _pad_ids(model)
    centres = np.array([0.5 * (data.geom_xpos[ids[0]] + data.geom_xpos[ids[1]]),
                        0.5 * (data.geom_xpos[ids[2]] + data.geom_xpos[ids[3]])])  # fmt: skip
    across = centres[1] - centres[0]
    across /= max(np.linalg.norm(across), 1e-12)
    return centres, np.array([across, -across])


def calibrate(
    model: mujoco.MjModel, data: mujoco.MjData, ctrls: np.ndarray | None = None, settle_s: float = 2.0
) -> GripperCalibration:
    """Measure gap and pad offset for each ctrl by holding it until the fingers rest (no object in reach).

    ``data`` is stepped (use a scratch copy); the arm is held by its servos at its current ctrl.
    """
    ctrls = PAD_TABLE[:, 0] if ctrls is None else np.asarray(ctrls, dtype=np.float64)
    act = model.actuator(C.GRIPPER_ACTUATOR).id
    ids = _pad_ids(model)
    site = model.site(C.PINCH_SITE).id
    half = model.geom_size[ids[0]]
    rows, lateral = [], []
    for ctrl in ctrls:
        data.ctrl[act] = ctrl
        for _ in range(int(settle_s / model.opt.timestep)):
            mujoco.mj_step(model, data)
        R, p = data.site_xmat[site].reshape(3, 3), data.site_xpos[site]
        local = (data.geom_xpos[ids] - p) @ R
        right, left = local[:2].mean(axis=0), local[2:].mean(axis=0)
        gap = (right[1] - left[1]) - 2 * half[1]
        rows.append((float(ctrl), float(gap), float(0.5 * (right[2] + left[2]))))
        lateral.append(float(0.5 * (right[0] + left[0])))
    return GripperCalibration(np.array(rows), float(2 * half[0]), float(4 * half[2]), np.array(lateral))
