"""Comparison planners for the paper's experiments (not part of the QuickGrasp method)."""

from quickgrasp.baselines.gpd_sampler import BaselinePlan, GPDSamplerConfig, SampledGrasps, finger_layout, sample_grasps

__all__ = ["BaselinePlan", "GPDSamplerConfig", "SampledGrasps", "finger_layout", "sample_grasps"]
