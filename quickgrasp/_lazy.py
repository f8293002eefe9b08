"""Lazy exports, one owner for both packages: a package's public names imported from their modules on
first use, so importing the package (``quickgrasp --version``, ``import sim`` before MuJoCo) stays cheap.

Imports nothing beyond ``importlib`` (loaded at interpreter start-up anyway).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping

__all__ = ["lazy_exports"]


def lazy_exports(
    package: str, exports: Mapping[str, str], namespace: dict[str, object]
) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """The module-level ``__getattr__`` and ``__dir__`` of a package whose public names load lazily.

    Args:
        package: the package's name, for the AttributeError of an unknown name.
        exports: public name -> the module that defines it.
        namespace: the package's ``globals()``; a name, once imported, is stored there, so later
            lookups do not come back to ``__getattr__``.

    Use, in the package's ``__init__.py``::

        __getattr__, __dir__ = lazy_exports(__name__, _PUBLIC, globals())
    """

    def __getattr__(name: str) -> object:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(exports))

    return __getattr__, __dir__
