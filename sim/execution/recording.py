"""What a rollout records for its metrics and, afterwards, its video: sampled states and phase boundaries.

Physics never waits on rendering: the rollout appends ``qpos`` samples (and the gripper's ctrl) at a
fixed rate while it steps, and a video is rendered later from these states (``sim.trials.video``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Recording", "RECORD_RATE_HZ"]

# Samples per simulated second: enough for a 30 fps video and for the metrics' phase curves.
RECORD_RATE_HZ = 100.0


@dataclass
class Recording:
    """States sampled during a rollout.

    Attributes:
        rate_hz: samples per simulated second.
        times: (T,) simulated time of each sample [s], increasing.
        qpos: (T, nq) the model's generalised positions at each sample.
        phases: ordered (name, start time [s]) of each phase ("approach", "descend", "close", "lift",
            "hold", "disturb", ...); a phase ends where the next one starts.
    """

    rate_hz: float = RECORD_RATE_HZ
    times: list[float] = field(default_factory=list)
    qpos: list[np.ndarray] = field(default_factory=list)
    phases: list[tuple[str, float]] = field(default_factory=list)

    def add(self, time: float, qpos: np.ndarray) -> None:
        """Append one sample (copied)."""
        self.times.append(float(time))
        self.qpos.append(np.array(qpos, dtype=np.float64))

    def mark(self, phase: str, time: float) -> None:
        """Record that ``phase`` starts at ``time``."""
        self.phases.append((phase, float(time)))

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(times (T,), qpos (T, nq)) as arrays."""
        if not self.times:
            return np.zeros(0), np.zeros((0, 0))
        return np.asarray(self.times), np.vstack(self.qpos)

    def phase_at(self, time: float) -> str:
        """The phase running at ``time`` ("" before the first)."""
        name = ""
        for phase, start in self.phases:
            if start <= time + 1e-12:
                name = phase
        return name

    def resample(self, fps: float) -> tuple[np.ndarray, np.ndarray]:
        """(times, qpos) at ``fps`` frames per simulated second: the latest sample at or before each frame time."""
        times, qpos = self.arrays()
        if len(times) == 0:
            return times, qpos
        frame_times = np.arange(times[0], times[-1] + 1e-9, 1.0 / fps)
        idx = np.clip(np.searchsorted(times, frame_times + 1e-9, side="right") - 1, 0, len(times) - 1)
        return frame_times, qpos[idx]
