"""The testbed's stages import in one direction only, and only the trial layer calls a planner."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

SIM = Path(__file__).resolve().parents[2] / "sim"

# Which sim stages each stage may import (besides the shared top-level modules).
ALLOWED = {
    "world": {"world"},
    "perception": {"world", "perception"},
    "execution": {"world", "execution"},
    "trials": {"world", "perception", "execution", "trials"},
}
# quickgrasp modules that are data or paths, not the planner: any stage may use them.
QUICKGRASP_OK = {
    "quickgrasp.mesh",
    "quickgrasp.gripper",
    "quickgrasp.errors",
    "quickgrasp.exitcodes",
    "quickgrasp.fileio",
    "quickgrasp.voxel",
    "quickgrasp.ycb",
}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def _stage_modules(stage: str) -> list[Path]:
    return sorted((SIM / stage).glob("*.py"))


@pytest.mark.parametrize("stage", sorted(ALLOWED))
def test_stages_import_only_the_stages_below_them(stage: str) -> None:
    for path in _stage_modules(stage):
        for name in _imports(path):
            parts = name.split(".")
            if parts[0] == "sim" and len(parts) > 1 and parts[1] in ALLOWED:
                assert parts[1] in ALLOWED[stage], f"{path.relative_to(SIM.parent)} imports {name}"


@pytest.mark.parametrize("stage", ["world", "perception", "execution"])
def test_only_the_trial_layer_calls_the_planner(stage: str) -> None:
    for path in _stage_modules(stage):
        for name in _imports(path):
            if name == "quickgrasp" or name.startswith("quickgrasp."):
                root = ".".join(name.split(".")[:2])
                assert root in QUICKGRASP_OK, f"{path.relative_to(SIM.parent)} imports {name}"


def test_execution_never_renders() -> None:
    for path in _stage_modules("execution"):
        text = path.read_text(encoding="utf-8")
        assert "Renderer" not in text and "imageio" not in text, f"{path.name} renders"


def test_the_shared_modules_import_no_stage() -> None:
    """errors, constants and transforms sit below every stage."""
    for name in ("errors.py", "constants.py", "transforms.py"):
        for imported in _imports(SIM / name):
            assert not imported.startswith(("sim.world", "sim.perception", "sim.execution", "sim.trials")), (
                f"sim/{name} imports {imported}"
            )


def test_importing_sim_selects_a_headless_backend_before_mujoco() -> None:
    """With MUJOCO_GL unset, `import sim` picks OSMesa and has not imported mujoco yet; rendering then works."""
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY")}
    code = (
        "import sys, os\n"
        "import sim\n"
        "assert 'mujoco' not in sys.modules, 'sim imported mujoco eagerly'\n"
        "assert os.environ['MUJOCO_GL'] == 'osmesa', os.environ['MUJOCO_GL']\n"
        "import mujoco\n"
        "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\"1\"/></worldbody></mujoco>')\n"
        "with mujoco.Renderer(m, 8, 8) as r:\n"
        "    r.update_scene(mujoco.MjData(m)); img = r.render()\n"
        "print(img.shape)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "(8, 8, 3)"


def test_sim_lazy_exports_match_the_type_checking_imports_and_resolve() -> None:
    """sim's lazy map (built by quickgrasp._lazy, as quickgrasp's) and its TYPE_CHECKING imports name the same
    objects from the same modules; dir() lists them; an unknown name is an AttributeError."""
    import importlib

    import sim

    names: dict[str, str] = {}
    for node in ast.parse((SIM / "__init__.py").read_text()).body:
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            for imp in node.body:
                assert isinstance(imp, ast.ImportFrom) and imp.module
                names.update({a.name: imp.module for a in imp.names if a.asname == a.name})
    assert names == sim._PUBLIC and sim.__all__ == sorted(sim._PUBLIC)
    assert set(sim._PUBLIC) <= set(dir(sim))
    for name, module in sim._PUBLIC.items():
        assert getattr(sim, name) is getattr(importlib.import_module(module), name)
    with pytest.raises(AttributeError, match="module 'sim' has no attribute 'Scen'"):
        sim.Scen  # noqa: B018
