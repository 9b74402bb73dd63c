"""The documentation ships with the project: no references outside the repository, links that resolve."""

from __future__ import annotations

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


def test_the_concepts_page_exists_and_the_readme_and_code_cite_it():
    assert (ROOT / "docs" / "concepts.md").is_file()
    assert "](docs/concepts.md)" in (ROOT / "README.md").read_text(encoding="utf-8")
    citing = [p for p in (ROOT / "icr_opt").rglob("*.py") if "docs/concepts.md" in p.read_text(encoding="utf-8")]
    assert len(citing) >= 5, citing


def test_concepts_page_states_the_torque_reference_point():
    text = (ROOT / "docs" / "concepts.md").read_text(encoding="utf-8")
    assert "joints[0]" in text and "area centroid" in text
