"""Shared pytest options: slow tests run with --runslow, except those also marked ``ci``."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--runslow", action="store_true", help="run every test marked slow")


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "ci: a slow test that still runs in CI")
    config.addinivalue_line("markers", "ycb: needs the YCB meshes ($QUICKGRASP_YCB or ../shared/ycb)")


def _ycb_available() -> bool:
    from quickgrasp.ycb import ycb_objects

    return bool(ycb_objects())


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if not _ycb_available():
        no_ycb = pytest.mark.skip(reason="no YCB meshes: set QUICKGRASP_YCB or run scripts/fetch_ycb.py")
        for item in items:
            if "ycb" in item.keywords:
                item.add_marker(no_ycb)
    if config.getoption("--runslow"):
        return
    skip = pytest.mark.skip(reason="slow: run with --runslow")
    for item in items:
        if "slow" in item.keywords and "ci" not in item.keywords:
            item.add_marker(skip)
