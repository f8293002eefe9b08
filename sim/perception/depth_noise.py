"""Stereo depth-noise model of the Intel RealSense D455 (its datasheet): Gaussian range noise and invalid pixels."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from sim.errors import ConfigError, SimError, check_generator

__all__ = ["DepthNoise", "D455_NOISE", "depth_sigma", "invalid_mask", "stereo_shadow", "apply_depth_noise"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DepthNoise:
    """Parameters of the active-stereo depth model.

    The range noise follows from a disparity error of ``subpixel`` pixels:
    ``sigma_z = z**2 * subpixel / (f_px * baseline)`` (Intel's depth-RMS formula for
    RealSense stereo, in the D400-series datasheet).

    Attributes:
        enabled: False turns the whole model off (ideal depth, only background invalid).
        subpixel: RMS disparity error [px]; the D455 datasheet's ~0.08.
        baseline: stereo baseline B [m]; D455: 95 mm.
        min_range: minimum depth [m] at the ``reference_width`` resolution; D455: ~0.34 m at
            848 px. The disparity search range is fixed in pixels, so min-Z = f_px * B / d_max
            grows with the focal length in pixels: 0.34 m * 1280 / 848 = 0.51 m at 1280x720,
            the datasheet's ~0.52 m.
        reference_width: image width [px] at which ``min_range`` holds.
        max_range: depth [m] beyond which pixels are invalid (the D455's ideal range ~6 m).
        edge_threshold: a pixel whose depth differs from a 4-neighbour by more than
            ``edge_threshold * z`` lies on a depth discontinuity and is invalid (stereo matching
            fails at occlusion boundaries and at grazing surfaces) [-, relative].
        edge_width: the discontinuity mask is dilated by this many pixels [px], 0 keeps it 1 px.
        stereo_shadow: invalidate pixels the right imager cannot see. Depth is referenced to the
            left imager; the right one sits ``baseline`` to its right, so surfaces just left of a
            nearer object are hidden from it: a band f*B*(1/z_near - 1/z_far) px wide, the
            "shadow" every RealSense shows on the left of objects.
    """

    enabled: bool = True
    subpixel: float = 0.08
    baseline: float = 0.095
    min_range: float = 0.34
    reference_width: int = 848
    max_range: float = 6.0
    edge_threshold: float = 0.03
    edge_width: int = 1
    stereo_shadow: bool = True

    def __post_init__(self) -> None:
        for name in ("subpixel", "edge_threshold"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ConfigError(f"DepthNoise.{name} must be >= 0, got {value!r}")
        for name in ("baseline", "min_range", "max_range"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(f"DepthNoise.{name} must be > 0 metres, got {value!r}")
        if self.baseline > 1.0:
            raise ConfigError(
                f"DepthNoise.baseline {self.baseline} m is implausible; lengths are metres (the D455 has 0.095)"
            )
        if not self.min_range < self.max_range:
            raise ConfigError(f"DepthNoise needs min_range < max_range, got {self.min_range} and {self.max_range}")
        if int(self.reference_width) != self.reference_width or self.reference_width < 1:
            raise ConfigError(
                f"DepthNoise.reference_width must be a positive integer [px], got {self.reference_width!r}"
            )
        if int(self.edge_width) != self.edge_width or self.edge_width < 0:
            raise ConfigError(f"DepthNoise.edge_width must be an integer >= 0 [px], got {self.edge_width!r}")

    def min_range_for(self, width: int) -> float:
        """Minimum valid depth [m] for an image ``width`` pixels wide (same field of view)."""
        return self.min_range * width / self.reference_width


D455_NOISE = DepthNoise()


def depth_sigma(z: np.ndarray | float, f_px: float, noise: DepthNoise = D455_NOISE) -> np.ndarray:
    """Standard deviation of the depth noise [m] at depth ``z`` [m] for focal length ``f_px`` [px]."""
    z = np.asarray(z, dtype=np.float64)
    return z * z * noise.subpixel / (f_px * noise.baseline)


def stereo_shadow(depth: np.ndarray, f_px: float, baseline: float) -> np.ndarray:
    """(H, W) bool: pixels of the left imager's depth image that the right imager does not see.

    A left pixel u with disparity d = f B / z appears at u - d in the right image. Two pixels
    u < u' whose right-image positions cross (u' - d' <= u - d) cannot both be seen: the one
    with the larger disparity (nearer) hides the other. Scanning each row from the right, the
    running minimum of u - d tells whether something to the right already covers a pixel.
    """
    z = np.asarray(depth, dtype=np.float64)
    h, w = z.shape
    with np.errstate(divide="ignore"):
        disparity = np.where(z > 0, f_px * baseline / np.where(z > 0, z, 1.0), 0.0)
    u_right = np.arange(w, dtype=np.float64)[None, :] - disparity
    # Minimum of u_right over the pixels strictly to the right of each pixel.
    right_min = np.minimum.accumulate(u_right[:, ::-1], axis=1)[:, ::-1]
    covered = np.full((h, w), np.inf)
    covered[:, :-1] = right_min[:, 1:]
    # Half a pixel of slack: neighbours on one smooth surface never count as hiding each other.
    return u_right > covered + 0.5


def invalid_mask(
    depth: np.ndarray, width: int, noise: DepthNoise = D455_NOISE, f_px: float | None = None
) -> np.ndarray:
    """Pixels a D455 reports as 0: out of range, on a depth discontinuity, or in the stereo shadow.

    Args:
        depth: (H, W) ideal depth along the optical axis [m]; background may hold any value
            >= max_range (the far plane).
        width: image width [px] (selects the minimum range).
        noise: model parameters.
        f_px: focal length [px], needed for the stereo shadow (skipped when None).

    Returns:
        (H, W) bool, True where the sensor returns no depth.
    """
    z = np.asarray(depth, dtype=np.float64)
    bad = (z < noise.min_range_for(width)) | (z > noise.max_range) | ~np.isfinite(z)
    jump = np.zeros_like(z)
    dz_v = np.abs(np.diff(z, axis=0))
    dz_h = np.abs(np.diff(z, axis=1))
    # Each pixel gets the largest jump to any of its 4-neighbours.
    jump[1:, :] = np.maximum(jump[1:, :], dz_v)
    jump[:-1, :] = np.maximum(jump[:-1, :], dz_v)
    jump[:, 1:] = np.maximum(jump[:, 1:], dz_h)
    jump[:, :-1] = np.maximum(jump[:, :-1], dz_h)
    with np.errstate(invalid="ignore", divide="ignore"):
        edge = jump > noise.edge_threshold * np.minimum(z, noise.max_range)
    if noise.edge_width > 0 and edge.any():
        edge = ndimage.binary_dilation(edge, iterations=int(noise.edge_width))
    bad |= edge
    if noise.stereo_shadow and f_px is not None:
        bad |= stereo_shadow(np.minimum(z, noise.max_range * 10), f_px, noise.baseline)
    return bad


def apply_depth_noise(
    depth: np.ndarray, f_px: float, rng: np.random.Generator, noise: DepthNoise = D455_NOISE
) -> np.ndarray:
    """A noisy D455 depth image from an ideal one.

    Draws exactly H*W standard normals from ``rng`` (whatever the scene), so the camera
    stream advances identically on every frame of the same size.

    Args:
        depth: (H, W) ideal depth along the optical axis [m].
        f_px: focal length [px] used for the disparity (fx of the depth imager).
        rng: the camera-noise stream.
        noise: model parameters; ``enabled=False`` returns a copy with only the far plane zeroed.

    Returns:
        (H, W) float32 depth [m], 0 where invalid.
    """
    check_generator(rng, "apply_depth_noise")
    z = np.asarray(depth, dtype=np.float64)
    if z.ndim != 2:
        raise SimError(f"depth must be an (H, W) image, got shape {z.shape}")
    if not noise.enabled:
        out = np.where(z > noise.max_range, 0.0, z)
        return out.astype(np.float32)
    gauss = rng.standard_normal(z.shape)
    noisy = z + depth_sigma(z, f_px, noise) * gauss
    noisy[invalid_mask(z, z.shape[1], noise, f_px)] = 0.0
    noisy[noisy < 0] = 0.0
    return noisy.astype(np.float32)
