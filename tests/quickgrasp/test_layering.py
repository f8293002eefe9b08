"""The planner never imports the testbed's dependencies."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest


def test_quickgrasp_imports_and_plans_with_mujoco_blocked():
    """With mujoco, mink, trimesh and sim made unimportable, quickgrasp still plans."""
    code = (
        "import sys\n"
        "for name in ('mujoco', 'mink', 'trimesh', 'sim', 'coacd'):\n"
        "    sys.modules[name] = None\n"
        "import quickgrasp, quickgrasp.shapes as s\n"
        "p = quickgrasp.plan(s.box(n=5000).points)\n"
        "assert p.ok\n"
        "import pkgutil, importlib\n"
        "for m in pkgutil.walk_packages(quickgrasp.__path__, 'quickgrasp.'):\n"
        "    importlib.import_module(m.name)\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith("ok")


def test_cli_version_and_help_load_neither_numpy_nor_scipy():
    """`quickgrasp --version` / `--help` start fast: they import no NumPy, SciPy, Open3D or Matplotlib."""
    heavy = ("numpy", "scipy", "open3d", "matplotlib")
    code = (
        "import contextlib, io, sys\n"
        "from quickgrasp.cli import main\n"
        "for argv in (['--version'], ['--help'], ['plan', '--help']):\n"
        "    with contextlib.redirect_stdout(io.StringIO()):\n"
        "        assert main(argv) == 0, argv\n"
        f"print(sorted(m for m in sys.modules if m.split('.')[0] in {heavy!r}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_the_planner_runs_without_matplotlib_and_a_picture_asks_for_the_viz_extra(tmp_path):
    """Matplotlib is not core: `plan` works without it; `--png` is refused before any work, in one line, exit 2."""
    from quickgrasp.io import save_ply
    from quickgrasp.shapes import box

    cloud = save_ply(tmp_path / "box.ply", box(n=4000).points)
    code = (
        "import sys\n"
        "sys.modules['matplotlib'] = None\n"
        "from quickgrasp.cli import main\n"
        f"assert main(['plan', {str(cloud)!r}, '--out', {str(tmp_path / 'p.json')!r}]) == 0\n"
        f"sys.exit(main(['plan', {str(cloud)!r}, '--png', {str(tmp_path / 'p.png')!r}]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "quickgrasp[viz]" in lines[0] and lines[0].startswith("quickgrasp: error:")
    assert not (tmp_path / "p.png").exists()


def _type_checking_imports(init: Path) -> dict[str, str]:
    """name -> module of the `if TYPE_CHECKING:` imports of a package's __init__.py (each `import X as X`)."""
    names: dict[str, str] = {}
    for node in ast.parse(init.read_text()).body:
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            for imp in node.body:
                assert isinstance(imp, ast.ImportFrom) and imp.module, ast.dump(imp)
                for alias in imp.names:
                    assert alias.asname == alias.name, f"{alias.name}: re-export as `{alias.name} as {alias.name}`"
                    names[alias.name] = imp.module
    return names


def test_lazy_exports_match_the_type_checking_imports_and_resolve():
    """quickgrasp's lazy map and its TYPE_CHECKING imports name the same objects from the same modules;
    each name resolves (and then sits in the module), dir() lists them all, an unknown name is an AttributeError."""
    import importlib

    import quickgrasp

    assert _type_checking_imports(Path(quickgrasp.__file__)) == quickgrasp._PUBLIC
    assert quickgrasp.__all__ == sorted(quickgrasp._PUBLIC)
    assert set(quickgrasp._PUBLIC) <= set(dir(quickgrasp))
    for name, module in quickgrasp._PUBLIC.items():
        assert getattr(quickgrasp, name) is getattr(importlib.import_module(module), name)
        assert name in vars(quickgrasp)
    with pytest.raises(AttributeError, match="module 'quickgrasp' has no attribute 'plam'"):
        quickgrasp.plam  # noqa: B018


def test_the_lazy_helper_and_the_package_import_only_the_standard_library():
    """`import quickgrasp` (which loads quickgrasp._lazy) adds no third-party module, NumPy least of all."""
    code = (
        "import sys\n"
        "before = set(sys.modules)\n"
        "import quickgrasp, quickgrasp._lazy\n"
        "new = sorted(m for m in set(sys.modules) - before if m.split('.')[0] not in sys.stdlib_module_names)\n"
        "print(new)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "['quickgrasp', 'quickgrasp._lazy']"
