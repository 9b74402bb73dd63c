"""The documentation ships with the project: no references outside the repository, links that resolve."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _shipped_files():
    yield ROOT / "README.md"
    for folder in ("icr_opt", "docs", "notebooks"):
        for path in sorted((ROOT / folder).rglob("*")):
            if path.is_file() and path.suffix in (".py", ".md", ".ipynb", ".json", ".txt"):
                yield path


def test_nothing_refers_to_paths_outside_the_repository():
    offenders = []
    for path in _shipped_files():
        text = path.read_text(encoding="utf-8")
        for needle in ("shared/", "DESIGN.md", "../"):
            if needle in text:
                offenders.append(f"{path.relative_to(ROOT)}: {needle}")
    assert not offenders, offenders


def test_docs_pages_cited_in_the_code_and_readme_exist():
    cited = set()
    for path in _shipped_files():
        cited.update(re.findall(r"docs/[\w\-]+\.md", path.read_text(encoding="utf-8")))
    assert "docs/concepts.md" in cited
    missing = sorted(c for c in cited if not (ROOT / c).is_file())
    assert not missing, missing


def test_concepts_page_states_the_torque_reference_point():
    text = (ROOT / "docs" / "concepts.md").read_text(encoding="utf-8")
    assert "joints[0]" in text and "area centroid" in text
