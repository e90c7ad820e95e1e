"""The one writer of ``benchmarks/RESULTS.md``: each benchmark replaces only its own section."""

from __future__ import annotations

from pathlib import Path

from ttdp._io import atomic_write_text

RESULTS = Path(__file__).with_name("RESULTS.md")


def write_section(section: str, text: str, path: Path = RESULTS) -> None:
    """Replace the ``section`` heading's block of ``path`` with ``text`` (append it if absent).

    Args:
        section: the heading line, e.g. ``"## Solver"``; a block runs to the next ``## `` heading.
        text: the new block; it is prefixed with ``section`` unless it already starts with it.
        path: the results file (written atomically: temp file, then rename).
    """
    body = text.strip("\n")
    if not body.startswith(section + "\n") and body != section:
        body = f"{section}\n\n{body}"
    old = path.read_text() if path.exists() else "# Benchmark results\n"
    # The heading must be a whole line: "## Pushing" must not match "## Pushing: paper preset".
    at = old.find("\n" + section + "\n")
    start = 0 if old.startswith(section + "\n") else (at + 1 if at >= 0 else -1)
    if start < 0:
        new = old.rstrip("\n") + "\n\n" + body + "\n"
    else:
        nxt = old.find("\n## ", start + len(section))
        new = old[:start] + body + "\n" + ("" if nxt < 0 else "\n" + old[nxt + 1 :])
    atomic_write_text(new.rstrip("\n") + "\n", path)
