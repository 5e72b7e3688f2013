"""Rooms of a size you can live in: a source file over 400 lines states why at its top."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LIMIT = 400
REASON = "# Over 400 lines: "


def test_every_long_source_file_says_why_at_its_top() -> None:
    sources = [path for folder in ("src/acorn", "ros_ws/src/acorn_ros/acorn_ros", "tools")
               for path in sorted((ROOT / folder).rglob("*.py"))]
    assert len(sources) > 100
    unexplained = [f"{path.relative_to(ROOT)} ({len(lines)} lines)" for path in sources
                   if len(lines := path.read_text().splitlines()) > LIMIT and not lines[0].startswith(REASON)]
    assert unexplained == [], f"split them, or state the reason on line 1 ({REASON!r})"
