"""Perception: the D455 camera model and renderer, depth noise, and completion of the object cloud for the planner."""
