"""The planner's compiled kernels, if this build has them.

``quickgrasp/_native.c`` (the grid search of :mod:`quickgrasp.spatial`, the NNLS of
:mod:`quickgrasp.nnls`, the spanning forest of :mod:`quickgrasp.graph`, the local PCA of
:mod:`quickgrasp.cloud`, the region growing of :mod:`quickgrasp.segment`, the hole filling of
:mod:`quickgrasp.voxel`, the predicted loss's sums of :mod:`quickgrasp.planner` and the candidate
points and collision test of :mod:`quickgrasp.pose`) is an optional C
extension: a machine without a C compiler still installs the package, and those modules
run their twins instead (see each for how their answers compare). :data:`NATIVE` is the
extension module, or None.
"""

from __future__ import annotations

from types import ModuleType

__all__ = ["NATIVE"]


def _load() -> ModuleType | None:
    try:
        from quickgrasp import _native
    except ImportError:  # pragma: no cover - a build without a C compiler
        return None
    return _native


NATIVE = _load()
