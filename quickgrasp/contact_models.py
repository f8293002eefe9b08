"""Contact-model names, the one list of both packages (no NumPy, so the CLI's parser can read it cheaply)."""

from __future__ import annotations

__all__ = ["GRIPPER_CONTACT_MODELS", "PER_CONTACT_MODELS"]

#: Models of one contact (the paper's §II-C): a hard point contact with Coulomb friction, or a soft
#: finger (adds torsion about the normal).
PER_CONTACT_MODELS: tuple[str, ...] = ("point", "soft")
#: What a gripper realises: one per-contact model at every finger, or "pinch3" (three point contacts:
#: finger A against B and C side by side).
GRIPPER_CONTACT_MODELS: tuple[str, ...] = (*PER_CONTACT_MODELS, "pinch3")
