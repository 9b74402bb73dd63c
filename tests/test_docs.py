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


def test_the_concepts_page_exists_and_the_readme_and_code_cite_it():
    assert (ROOT / "docs" / "concepts.md").is_file()
    assert "](docs/concepts.md)" in (ROOT / "README.md").read_text(encoding="utf-8")
    citing = [p for p in (ROOT / "icr_opt").rglob("*.py") if "docs/concepts.md" in p.read_text(encoding="utf-8")]
    assert len(citing) >= 5, citing


def test_concepts_page_states_the_torque_reference_point():
    text = (ROOT / "docs" / "concepts.md").read_text(encoding="utf-8")
    assert "joints[0]" in text and "area centroid" in text


def _markdown_pages():
    yield ROOT / "README.md"
    yield ROOT / "benchmarks" / "README.md"
    yield from sorted((ROOT / "docs").glob("*.md"))


def test_relative_links_of_the_markdown_pages_resolve():
    broken = []
    for page in _markdown_pages():
        for target in re.findall(r"\]\(([^)\s]+)\)", page.read_text(encoding="utf-8")):
            path = target.split("#", 1)[0]
            if not path or re.match(r"[a-z]+:", path):
                continue  # an anchor in the page, or a web address
            if not (page.parent / path).exists():
                broken.append(f"{page.relative_to(ROOT)}: {target}")
    assert not broken, broken


def test_the_readme_is_an_entry_point_of_at_most_20_kb():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(readme.encode("utf-8")) <= 20_000
    for page in ("docs/architecture.md", "docs/file_formats.md", "benchmarks/report.md", "benchmarks/README.md"):
        assert f"]({page})" in readme, page  # what moved out is linked


def test_a_benchmark_rerun_keeps_the_hand_written_reading():
    # run_all.py writes report.md and report.json only; the reading of the report (benchmarks/README.md) is by hand
    source = (ROOT / "benchmarks" / "run_all.py").read_text(encoding="utf-8")
    assert set(re.findall(r'write_atomic\(out / "([^"]+)"', source)) == {"report.md", "report.json"}
    assert "report.md" in (ROOT / "benchmarks" / "README.md").read_text(encoding="utf-8")


def test_mesh_install_hint_is_the_same_everywhere():
    readme = (ROOT / "README.md").read_text()
    three_d = (ROOT / "docs" / "three_d.md").read_text()
    mesh = (ROOT / "icr_opt" / "mesh.py").read_text()
    for text in (readme, three_d, mesh):
        assert 'icr_opt[mesh]' in text and '.[mesh]' in text
    assert "pip install 'icr_opt[mesh]'" not in mesh  # one quoting style, as in the README

