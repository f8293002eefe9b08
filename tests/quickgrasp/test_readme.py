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


REPO = README.parent
#: A markdown link or picture: [text](target) / ![alt](target), the target up to a space or ")".
_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)[^)]*\)")


def _documents() -> list[Path]:
    """The README and every markdown file under docs/ (the batch folders' reports included)."""
    return [README, *sorted((REPO / "docs").rglob("*.md"))]


@pytest.mark.parametrize("document", _documents(), ids=lambda p: str(p.relative_to(REPO)))
def test_every_relative_link_and_picture_points_at_a_file(document: Path) -> None:
    """Each relative link or picture in the README and docs/ names a file or folder of the
    repository (what a reader clicks must be there; a moved document breaks this, not the reader)."""
    text = document.read_text(encoding="utf-8")
    # Code blocks and inline code are commands and examples, not links.
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    text = re.sub(r"`[^`\n]*`", "", text)
    missing = []
    for target in _LINK.findall(text):
        if re.match(r"[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):  # a URL, mailto:, or an anchor
            continue
        path = (document.parent / target.split("#", 1)[0]).resolve()
        if not path.exists():
            missing.append(target)
    assert not missing, f"{document.relative_to(REPO)} links to files that do not exist: {missing}"
