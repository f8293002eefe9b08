"""The README's Python example prints what the README says it prints."""

import contextlib
import io
import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[2] / "README.md"


def _example() -> tuple[str, list[str]]:
    """The code block of the README's "## Python" section and the lines of the block after "prints"."""
    text = README.read_text(encoding="utf-8")
    section = text[text.index("\n## Python\n") :]
    match = re.search(r"```python\n(.*?)```\s*\n\s*prints[^\n]*:\s*\n\s*```\n(.*?)```", section, re.S)
    assert match, "README: the Python section has no code block followed by the output it prints"
    return match.group(1), match.group(2).strip().splitlines()


def test_the_readme_python_example_prints_what_the_readme_says():
    """Run as written (the planner is deterministic): the status line exactly, then the width to round-off
    (the NumPy twins of the compiled kernels agree to round-off) and the force-closure flags exactly."""
    code, expected = _example()
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, str(README), "exec"), {})
    got = out.getvalue().strip().splitlines()
    assert len(got) == len(expected) == 2
    assert got[0] == expected[0]
    width_got, flags_got = got[1].split(" ", 1)
    width_expected, flags_expected = expected[1].split(" ", 1)
    assert float(width_got) == pytest.approx(float(width_expected), abs=1e-12)
    assert flags_got == flags_expected
