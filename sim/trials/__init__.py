"""Trials: one grasp trial end to end (the only sim code that calls a planner), results, videos, benchmarks."""
