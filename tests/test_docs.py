"""The README and the manual (docs/, mkdocs.yml): generated blocks in sync, links that resolve.

Every measured number in README.md and docs/*.md sits in a ``<!-- BEGIN generated:NAME -->`` block
that ``tools/gen_docs.py`` fills from ``benchmarks/results/NAME.md``. These tests regenerate every
block in memory and compare; ``python tools/gen_docs.py`` (or ``make docs``) fixes a failure.
"""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
MAX_README_LINES = 250


def _load(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


gen_docs = _load("gen_docs", ROOT / "tools" / "gen_docs.py")


@pytest.mark.parametrize("path", gen_docs.targets(), ids=lambda p: str(p.relative_to(ROOT)))
def test_generated_blocks_in_sync(path):
    text = path.read_text(encoding="utf-8")
    assert gen_docs.generate(text) == text, f"{path.relative_to(ROOT)} is out of date: run python tools/gen_docs.py"


def test_every_block_has_its_source_and_the_readme_has_blocks():
    names = {n for p in gen_docs.targets() for n in gen_docs.blocks(p.read_text(encoding="utf-8"))}
    assert gen_docs.blocks(README.read_text(encoding="utf-8")), "README.md has no generated block"
    for name in names - set(gen_docs.COMPUTED):
        assert (gen_docs.RESULTS / f"{name}.md").is_file(), name


def test_unbalanced_markers_are_not_silently_ignored():
    """A BEGIN without its END (or with another name's END) would leave a stale block: none exist."""
    for path in gen_docs.targets():
        text = path.read_text(encoding="utf-8")
        begins = re.findall(r"<!-- BEGIN generated:([\w.-]+) -->", text)
        ends = re.findall(r"<!-- END generated:([\w.-]+) -->", text)
        assert begins == ends == gen_docs.blocks(text), path.relative_to(ROOT)


def test_generate_replaces_a_block_with_its_results_file(tmp_path):
    (tmp_path / "t.md").write_text("<!-- source: a script; date: 2026-01-02 -->\n| a |\n|---|\n| 1 |\n")
    text = "before\n<!-- BEGIN generated:t -->\nold 0.5\n<!-- END generated:t -->\nafter\n"
    out = gen_docs.generate(text, tmp_path)
    assert "old 0.5" not in out and "| 1 |" in out and "a script; 2026-01-02" in out
    assert out.startswith("before\n<!-- BEGIN generated:t -->\n") and out.endswith("<!-- END generated:t -->\nafter\n")
    assert gen_docs.generate(out, tmp_path) == out  # idempotent
    with pytest.raises(FileNotFoundError, match="missing"):
        gen_docs.generate("<!-- BEGIN generated:missing -->\n<!-- END generated:missing -->", tmp_path)


def test_benchmarks_write_what_the_generator_reads(tmp_path, monkeypatch, capsys):
    common = _load("_bench_common", ROOT / "benchmarks" / "_common.py")
    monkeypatch.setattr(common, "RESULTS", tmp_path)
    out = common.report("benchmarks/bench_x.py", "Title; machine", common.table([["a", "1"]], ["what", "n"]))
    assert out == tmp_path / "bench_x.md" and "| a    | 1 |" in capsys.readouterr().out
    body, source = gen_docs.results_file("bench_x", tmp_path)
    assert body.startswith("Title; machine\n\n| what | n |") and "benchmarks/bench_x.py" in source


def test_imports_of_command_outputs(tmp_path, monkeypatch):
    """``--import-demo`` and ``--import-foodtrucks`` read what ``publicself demo`` / ``foodtrucks`` write."""
    monkeypatch.setattr(gen_docs, "RESULTS", tmp_path)
    demo = tmp_path / "demo_out"
    demo.mkdir()
    (demo / "report.md").write_text("# Reproduction\n\nWall time 1 s.\n\n## Claims (2 of 3 reproduced results hold)\n\n"
                                    "| claim | holds |\n|---|---|\n| a | yes |\n\n### The paper's human observation "
                                    "(1 of 1 hold)\n\n| claim | holds |\n|---|---|\n| b | yes |\n\n## Episodes\n\n### x\n")
    gen_docs.import_demo(demo)
    body, source = gen_docs.results_file("demo", tmp_path)
    assert body.startswith("## Claims (2 of 3") and "## Episodes" not in body and "Wall time" not in body
    assert "publicself demo" in source
    assert gen_docs.render("demo-summary", tmp_path).strip() == (
        "**2 of 3 reproduced results hold**; the paper's human observation (its figure 7) holds in 1 of 1.")
    ft = tmp_path / "ft"
    ft.mkdir()
    (ft / "comparison.md").write_text("# Food trucks: models against people\n\n| model | r |\n|---|---|\n| btom | 0.9 |\n")
    gen_docs.import_foodtrucks(ft)
    body, _ = gen_docs.results_file("foodtrucks", tmp_path)
    assert body == "| model | r |\n|---|---|\n| btom | 0.9 |"


def test_readme_is_short():
    n = len(README.read_text(encoding="utf-8").splitlines())
    assert n <= MAX_README_LINES, f"README.md has {n} lines (at most {MAX_README_LINES}); move the detail to docs/"


def _links(text: str) -> list[str]:
    return re.findall(r"\]\(([^)\s]+)\)", text)


def test_readme_links_into_docs_resolve():
    links = [l for l in _links(README.read_text(encoding="utf-8")) if l.startswith("docs/")]
    assert links, "README.md links to no docs page"
    for link in links:
        assert (ROOT / link.split("#")[0]).is_file(), f"README.md links to {link}, which does not exist"


def test_docs_relative_links_and_nav_resolve():
    for page in (ROOT / "docs").rglob("*.md"):
        for link in _links(page.read_text(encoding="utf-8")):
            if re.match(r"[a-z]+:", link) or link.startswith("#"):
                continue
            assert (page.parent / link.split("#")[0]).is_file(), f"{page.relative_to(ROOT)} links to {link}"
    nav = re.findall(r"([\w./-]+\.md)\s*$", (ROOT / "mkdocs.yml").read_text(encoding="utf-8"), re.MULTILINE)
    assert "index.md" in nav
    for entry in nav:
        assert (ROOT / "docs" / entry).is_file(), f"mkdocs.yml nav names docs/{entry}, which does not exist"
    pages = {str(p.relative_to(ROOT / "docs")) for p in (ROOT / "docs").rglob("*.md")}
    assert pages <= set(nav), f"pages not in mkdocs.yml's nav: {sorted(pages - set(nav))}"
