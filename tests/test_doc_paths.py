"""Product text cites files by repository paths that exist, and nothing outside the repository."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PRODUCT = [REPO / "README.md", *sorted((REPO / "docs").rglob("*.md")),
           *sorted((REPO / "ttdp").rglob("*.py"))]
# a repo-relative path as the docs write it: docs/..., ttdp/..., tests/..., benchmarks/...
CITED = re.compile(r"(?<![\w/.])((?:docs|ttdp|tests|benchmarks|examples)/[\w./-]+\.(?:md|py))")


def _cited() -> list[tuple[Path, str]]:
    return [(f, m) for f in PRODUCT for m in CITED.findall(f.read_text())]


def test_cited_repository_files_exist():
    assert any(m == "docs/pusher_slider.md" for _, m in _cited())
    missing = sorted({f"{f.relative_to(REPO)}: {m}" for f, m in _cited()
                      if not (REPO / m).is_file()})
    assert not missing, "cited files that do not exist:\n" + "\n".join(missing)


# Machine paths and the upstream spec's name, assembled so this file does not match itself.
_OUTSIDE = re.compile("(?<![\\w.])(" + "|".join(["/" + "work/", "/" + "home/",
                                                   "design/" + r"pusher_slider\.md"]) + ")")


def test_no_citation_outside_the_repository():
    bad = []
    for f in PRODUCT:
        for line in f.read_text().splitlines():
            if _OUTSIDE.search(line):
                bad.append(f"{f.relative_to(REPO)}: {line.strip()}")
    assert not bad, "\n".join(bad)
