"""The documentation stands alone: it cites the paper and docs/PAPER.md, never the development notes
(a spec file, work sessions or issues) that a reader of the repository does not have."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PLACES = ("README.md", "docs", "conf", "qdrl_torchrl", "sweeps")
SUFFIXES = {".md", ".py", ".yaml", ".yml", ".urdf", ".txt", ".sh", ""}
DEV_NOTES = re.compile(r"spec\.md|\bsessions?[ -]?\d|\bthe issues?\b|\(issues?\)|\bissue's\b", re.IGNORECASE)
SPEC = re.compile(r"\bSPEC\b")


def _files():
    for place in PLACES:
        path = REPO / place
        for f in [path] if path.is_file() else sorted(path.rglob("*")):
            if f.is_file() and f.suffix in SUFFIXES and "__pycache__" not in f.parts:
                yield f


def test_no_reference_to_development_notes():
    hits = [f"{f.relative_to(REPO)}:{n}: {line.strip()}"
            for f in _files() for n, line in enumerate(f.read_text(errors="replace").splitlines(), 1)
            if DEV_NOTES.search(line) or SPEC.search(line)]
    assert not hits, "\n".join(hits)


def test_paper_page_exists_and_is_cited():
    paper = (REPO / "docs" / "PAPER.md").read_text()
    for label in ("Table `hyper`", "Table `res3`", "Table `dyn_stats`", "`conf_pqc`", "Sec. IV-A"):
        assert label in paper
    assert "docs/PAPER.md" in (REPO / "README.md").read_text()
