"""The README and the manual (docs/, mkdocs.yml): generated blocks in sync, links that resolve.

Every measured number in README.md and docs/*.md sits in a ``<!-- BEGIN generated:NAME -->`` block
that ``tools/gen_docs.py`` fills from ``benchmarks/results/NAME.md``. These tests regenerate every
block in memory and compare; ``python tools/gen_docs.py`` (or ``make docs``) fixes a failure. A
further check finds measured-looking numbers (times, memory, shares, test counts, speed-ups) left in
the prose of README.md and docs/*.md outside the blocks and code.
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



def test_computed_cost_sentences_follow_their_results_files(tmp_path):
    """The "How the cost grows" lines are computed from bench_inference.md: a new table changes them,
    and a table without the rows they read is an error, not a silent stale sentence."""
    body = (gen_docs.RESULTS / "bench_inference.md").read_text(encoding="utf-8")
    (tmp_path / "bench_inference.md").write_text(body.replace("| 8.24 ", "| 12.50 "), encoding="utf-8")
    out = gen_docs.render("bench_inference-cost", tmp_path)
    assert "**not met**" in out and "PublicSelf 12.50 ms" in out
    (tmp_path / "bench_inference.md").write_text("<!-- source: x; date: 2026-01-01 -->\n| a |\n|---|\n| 1 |\n")
    with pytest.raises(ValueError, match="bench_inference.md"):
        gen_docs.render("bench_inference-cost", tmp_path)
    body = (gen_docs.RESULTS / "bench_foodtrucks.md").read_text(encoding="utf-8")
    row = re.search(r"(\| btom: 78 scenarios x 20 betas \(solves included\)\s*\| )([\d.]+)", body)
    assert row, "bench_foodtrucks.md has no BToM sweep row"
    body = body[:row.start(2)] + "4321.0000" + body[row.end(2):]
    (tmp_path / "bench_foodtrucks.md").write_text(body, encoding="utf-8")
    assert "take 4321 s for BToM" in gen_docs.render("bench_foodtrucks-cost", tmp_path)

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


# --- no measured number outside a generated block -------------------------------------------------

#: what a measured figure looks like in prose: a number followed by a unit of time, memory, a share, a
#: test count or a speed-up ("14.9 min", "510 MB", "11.8%", "693 passed", "4.9x", "1.6 times as much")
MEASURED = re.compile(
    r"(?<![\w.])\d[\d,]*(?:\.\d+)?(?:x(?= |$|[,;.)])|\s?"
    r"(?:ms|s(?!\.e\.)|sec|seconds?|min|minutes?|h|hours?|[kMG]B|%|times\b(?! their)"
    r"|(?:tests? )?pass(?:ed|es)?|failed)(?![\w]))",
    re.MULTILINE)

#: the pages whose prose holds no hand-typed measurement: README.md and every manual page (docs/api/ is
#: generated from the docstrings)
CLEAN_PAGES = [README, *sorted((ROOT / "docs").glob("*.md"))]

#: (page, the exact match) -> why it is a definition, not a measurement
ALLOWED = {
    ("inference.md", "99.73%"): "the coverage three jackknife errors are scaled to: a definition",
    ("inference.md", "3 times"): "the band a test requires the error estimates to lie in (0.4 to 3 times)",
    ("human-study.md", "1 MB"): "the lab server's request body limit: a setting",
    ("human-study.md", "30 s"): "the lab server's request timeout (REQUEST_TIMEOUT_S): a setting",
    ("human-study.md", "300 ms"): "the speeding rule's default threshold (SPEED_RT_MS): a setting",
    ("human-study.md", "95%"): "the level of the bootstrap intervals compare reports: a setting",
    ("simulated-study.md", "4 times"): "how many more particles the study's fallback rerun uses: a rule",
}


def prose(text: str) -> str:
    """``text`` without generated blocks, fenced or indented code blocks, inline code and HTML comments
    (a removed part is replaced by blank lines, so line numbers stay)."""
    blank = lambda m: "\n" * m[0].count("\n")  # noqa: E731
    text = gen_docs.BLOCK.sub(blank, text)
    text = re.sub(r"^```.*?^```[^\n]*$", blank, text, flags=re.DOTALL | re.MULTILINE)
    text = re.sub(r"(?:(?<=\n\n)|\A)(?: {4}.*\n)+", blank, text)  # an indented code block after a blank line
    text = re.sub(r"<!--.*?-->", blank, text, flags=re.DOTALL)
    return re.sub(r"`[^`\n]*`", "", text)


def measured_numbers(text: str, page: str = "") -> list[tuple[int, str]]:
    """(line, match) for each measured-looking number in the prose of ``text`` not in ``ALLOWED``."""
    out = []
    for n, line in enumerate(prose(text).splitlines(), 1):
        out += [(n, m[0]) for m in MEASURED.finditer(line) if (page, m[0]) not in ALLOWED]
    return out


def test_the_measured_number_check_finds_what_it_should():
    text = ("The tests took 14.9 min and 693 passed; the demo 510 MB and 2 min 20 s, 4.9x the baseline,\n"
            "11.8% of cells, 1.6 times as much.\n\n<!-- BEGIN generated:x -->\n8.2 ms\n<!-- END generated:x -->\n"
            "```bash\nsleep 5s\n```\n\n    indented 3 s code\n\nA `--timeout 10s` flag; 3 s.e.; 4 x 64 rays; "
            "0.5 on a grid; 4.5 times their s.e. is a ratio of errors.\n")
    found = [m for _, m in measured_numbers(text)]
    assert found == ["14.9 min", "693 passed", "510 MB", "2 min", "20 s", "4.9x", "11.8%", "1.6 times"], found


@pytest.mark.parametrize("path", CLEAN_PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_measured_number_outside_generated_blocks(path):
    """Every measurement on these pages comes from benchmarks/results/ through a generated block."""
    hits = measured_numbers(path.read_text(encoding="utf-8"), path.name)
    assert not hits, (f"{path.relative_to(ROOT)}: measured-looking numbers outside generated blocks "
                      f"(move them to benchmarks/results/ and a block, or add a reason to ALLOWED): {hits}")


def test_the_allow_list_is_used():
    """An allow-list entry that no longer matches anything is stale: remove it."""
    for page, match in ALLOWED:
        text = prose((ROOT / "docs" / page).read_text(encoding="utf-8"))
        assert match in text, f"ALLOWED names {match!r} on docs/{page}, which no longer has it"
