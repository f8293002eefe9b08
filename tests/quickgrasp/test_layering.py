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
