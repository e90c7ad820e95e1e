"""The RESULTS.md section writer shared by the benchmark scripts (benchmarks/_results.py)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from _results import write_section  # noqa: E402

DOC = """# Benchmark results

## TTGO

ttgo table

## Pushing

pushing table

## Pushing: paper preset

paper table
"""


def test_replaces_only_its_own_section(tmp_path):
    f = tmp_path / "R.md"
    f.write_text(DOC)
    write_section("## Pushing", "new pushing table", f)
    out = f.read_text()
    assert "## Pushing\n\nnew pushing table\n\n## Pushing: paper preset\n\npaper table\n" in out
    assert "pushing table\n\n## Pushing:" in out and out.count("## Pushing\n") == 1
    assert out.startswith("# Benchmark results\n\n## TTGO\n\nttgo table\n\n## Pushing\n")


def test_rewriting_a_section_with_itself_changes_nothing(tmp_path):
    f = tmp_path / "R.md"
    f.write_text(DOC)
    for head, body in [("## TTGO", "ttgo table"), ("## Pushing: paper preset", "paper table")]:
        write_section(head, f"{head}\n\n{body}\n", f)
    assert f.read_text() == DOC


def test_appends_a_new_section_and_creates_the_file(tmp_path):
    f = tmp_path / "R.md"
    write_section("## Solver", "## Solver\n\nrows", f)
    assert f.read_text() == "# Benchmark results\n\n## Solver\n\nrows\n"
    write_section("## Solver", "rows 2", f)
    assert f.read_text() == "# Benchmark results\n\n## Solver\n\nrows 2\n"
    assert [p.name for p in tmp_path.iterdir()] == ["R.md"]  # no temp file left behind
