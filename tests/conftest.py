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


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if config.getoption("--runslow"):
        return
    skip = pytest.mark.skip(reason="slow: run with --runslow")
    for item in items:
        if "slow" in item.keywords and "ci" not in item.keywords:
            item.add_marker(skip)
