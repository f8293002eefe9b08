"""The planner never imports the testbed's dependencies."""

import subprocess
import sys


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
