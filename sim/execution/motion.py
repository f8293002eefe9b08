"""Smooth, time-parameterised joint paths for the arm's position servos.

A path is a polyline of joint configurations (IK waypoints along a Cartesian segment, or just two
ends). It is traversed with a minimum-jerk time law s(t) = 10 tau^3 - 15 tau^4 + 6 tau^5 over the
polyline's joint-space arc length: zero velocity and acceleration at both ends, continuous jerk-limited
motion in between. The duration is the shortest that keeps every joint within its speed and
acceleration bound (peak speed of the law: 1.875 L / T; peak acceleration: 5.774 L / T^2, for a
joint that travels L).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim.errors import ConfigError, SimError

__all__ = ["MotionLimits", "JointPath", "min_jerk"]

_PEAK_SPEED = 1.875  # max of ds/dtau
_PEAK_ACCEL = 10.0 / math.sqrt(3.0)  # max of d2s/dtau2 (5.7735)


@dataclass(frozen=True)
class MotionLimits:
    """Joint speed [rad/s] and acceleration [rad/s^2] bounds of a path, and its shortest duration [s].

    The UR5e allows 180 deg/s; we move at a fraction of that so the position servos track closely.
    """

    max_speed: float = 1.5
    max_accel: float = 4.0
    min_duration: float = 0.3

    def __post_init__(self) -> None:
        for name in ("max_speed", "max_accel"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"MotionLimits.{name} must be positive, got {value!r}")
        if not (math.isfinite(self.min_duration) and self.min_duration >= 0):
            raise ConfigError(f"MotionLimits.min_duration must be >= 0 s, got {self.min_duration!r}")


def min_jerk(tau: np.ndarray | float) -> np.ndarray:
    """Minimum-jerk progress s(tau) for tau in [0, 1] (clipped outside)."""
    t = np.clip(np.asarray(tau, dtype=np.float64), 0.0, 1.0)
    return t**3 * (10.0 - 15.0 * t + 6.0 * t * t)


@dataclass(frozen=True)
class JointPath:
    """Waypoints (K, n) traversed in ``duration`` seconds with the minimum-jerk law."""

    waypoints: np.ndarray
    duration: float
    _arc_cache: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_arc_cache", self._arc())

    @classmethod
    def through(
        cls, waypoints: np.ndarray, limits: MotionLimits = MotionLimits(), max_duration: float | None = None
    ) -> JointPath:
        """The fastest path through ``waypoints`` that respects ``limits`` (optionally no shorter than needed
        to keep a Cartesian speed: pass ``max_duration`` as a lower bound from the caller)."""
        w = np.asarray(waypoints, dtype=np.float64)
        if w.ndim != 2 or len(w) < 1 or not np.all(np.isfinite(w)):
            raise SimError(f"JointPath needs (K, n) finite waypoints, got shape {w.shape}")
        travel = float(np.abs(np.diff(w, axis=0)).sum(axis=0).max()) if len(w) > 1 else 0.0
        duration = max(
            limits.min_duration,
            _PEAK_SPEED * travel / limits.max_speed,
            math.sqrt(_PEAK_ACCEL * travel / limits.max_accel),
        )
        if max_duration is not None:
            duration = max(duration, float(max_duration))
        return cls(w, float(duration))

    def _arc(self) -> np.ndarray:
        seg = np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1)
        arc = np.concatenate([[0.0], np.cumsum(seg)])
        return arc / arc[-1] if arc[-1] > 0 else np.linspace(0.0, 1.0, len(arc))

    def at(self, t: float) -> np.ndarray:
        """(n,) joint targets at time ``t`` [s] from the start (held at the ends outside [0, duration])."""
        w = self.waypoints
        if len(w) == 1:
            return w[0].copy()
        s = float(min_jerk(t / self.duration if self.duration > 0 else 1.0))
        arc = self._arc_cache
        i = int(np.clip(np.searchsorted(arc, s, side="right") - 1, 0, len(w) - 2))
        span = arc[i + 1] - arc[i]
        u = 0.0 if span <= 0 else (s - arc[i]) / span
        return (1.0 - u) * w[i] + u * w[i + 1]

    def sample(self, dt: float) -> np.ndarray:
        """(S, n) targets every ``dt`` seconds from 0 to ``duration`` inclusive."""
        n = int(math.ceil(self.duration / dt)) + 1
        return np.array([self.at(min(k * dt, self.duration)) for k in range(n)])
