"""Fill the generated blocks of README.md and docs/*.md from the results files.

    python tools/gen_docs.py                          # rewrite every generated block
    python tools/gen_docs.py --check                  # exit 1 if a file is out of date (writes nothing)
    python tools/gen_docs.py --import-demo demo_out   # first copy the claims of a `make demo` run
    python tools/gen_docs.py --import-foodtrucks DIR  # first copy DIR/comparison.md of `publicself foodtrucks`

A generated block is

    <!-- BEGIN generated:NAME -->
    ...
    <!-- END generated:NAME -->

and holds ``benchmarks/results/NAME.md`` (or, for the names in ``COMPUTED``, a line computed from
those files). Every measured number in the README and the docs lives in such a block; the results
files are what the benchmarks write (``benchmarks/_common.py: report``) or what the commands above
import. A results file starts with ``<!-- source: ...; date: YYYY-MM-DD -->``, shown under the
block as its provenance. ``tests/test_docs.py`` checks that the docs are in sync.
"""

from __future__ import annotations

import argparse
import datetime
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"

BLOCK = re.compile(r"(?P<begin><!-- BEGIN generated:(?P<name>[\w.-]+) -->\n)(?P<body>.*?)(?P<end><!-- END generated:(?P=name) -->)",
                   re.DOTALL)
SOURCE = re.compile(r"\A<!-- source: (?P<source>.*?); date: (?P<date>\d{4}-\d{2}-\d{2}) -->\n")


def targets(root: Path = ROOT) -> list[Path]:
    """The files whose generated blocks are filled: README.md and every Markdown page under docs/."""
    return [root / "README.md", *sorted((root / "docs").rglob("*.md"))]


def results_file(name: str, results: Path | None = None) -> tuple[str, str | None]:
    """The body of ``results/NAME.md`` and its provenance line (``None`` without one)."""
    path = (results or RESULTS) / f"{name}.md"
    if not path.is_file():
        shown = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
        raise FileNotFoundError(f"generated block {name!r}: no results file {shown}")
    text = path.read_text(encoding="utf-8")
    m = SOURCE.match(text)
    if not m:
        return text.strip("\n"), None
    return text[m.end():].strip("\n"), f"*Source: {m['source']}; {m['date']} (`benchmarks/results/{name}.md`).*"


def _demo_summary(results: Path | None) -> str:
    body, _ = results_file("demo", results)
    rep = re.search(r"\((\d+) of (\d+) reproduced results hold\)", body)
    obs = re.search(r"human observation \((\d+) of (\d+) hold\)", body)
    if not rep or not obs:
        raise ValueError("benchmarks/results/demo.md: no '(N of M reproduced results hold)' or observation heading")
    return (f"**{rep[1]} of {rep[2]} reproduced results hold**; the paper's human observation (its figure 7) "
            f"holds in {obs[1]} of {obs[2]}.")


def _readme_python(results: Path | None) -> str:
    """The README's Python quick start (its first ```python block), so the site shows the same code."""
    m = re.search(r"^```python\n.*?^```$", (ROOT / "README.md").read_text(encoding="utf-8"), re.DOTALL | re.MULTILINE)
    if not m:
        raise ValueError("README.md: no ```python block")
    return m[0]


def _study(results: Path | None) -> str:
    """The simulated-observer study's table from the shipped ``ppl_publicself/paper/study.csv``
    (what ``publicself study`` writes; formatted as ``paper.study.study_table_md`` does)."""
    import csv

    path = ROOT / "ppl_publicself" / "paper" / "study.csv"
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    lines = ["| belief | type | episodes | steps | Pearson r (PublicSelf vs BToM) | mean abs. difference | "
             "mean MC s.e. of the difference |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        det = r["belief"] == "deterministic"
        lines.append(f"| {r['belief']}{' (identity: equal cones)' if det else ''} | {r['type']} | {r['episodes']} | "
                     f"{r['steps']} | {float(r['pearson_r']):.3f} | {float(r['mean_abs_diff']):.4f} | "
                     f"{'exact' if det else format(float(r['mean_se_diff']), '.4f')} |")
    return ("\n".join(lines) + "\n\n*Source: `ppl_publicself/paper/study.csv`, written by "
            "`publicself study --per-type 200 --particles 2000`.*")


#: blocks computed (from the results files, the README or shipped results) instead of copied whole
COMPUTED = {"demo-summary": _demo_summary, "readme-python": _readme_python, "study": _study}


def render(name: str, results: Path | None = None) -> str:
    """The text between a block's BEGIN and END lines (blank lines around it, so tables end)."""
    if name in COMPUTED:
        return "\n" + COMPUTED[name](results) + "\n\n"
    body, source = results_file(name, results)
    return "\n" + body + "\n\n" + (source + "\n\n" if source else "")


def generate(text: str, results: Path | None = None) -> str:
    """``text`` with every generated block refilled."""
    return BLOCK.sub(lambda m: m["begin"] + render(m["name"], results) + m["end"], text)


def blocks(text: str) -> list[str]:
    """The names of the generated blocks in ``text``."""
    return [m["name"] for m in BLOCK.finditer(text)]


def _write(path: Path, text: str) -> None:
    path.write_text(text, encoding="utf-8")
    print(f"wrote {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}")


def import_demo(folder: Path) -> None:
    """Copy the claims sections of ``FOLDER/report.md`` (``publicself demo``) to results/demo.md."""
    report = folder / "report.md"
    text = report.read_text(encoding="utf-8")
    m = re.search(r"^## Claims.*?(?=^## Episodes)", text, re.DOTALL | re.MULTILINE)
    if not m:
        raise ValueError(f"{report}: no '## Claims' ... '## Episodes' sections")
    date = datetime.date.fromtimestamp(report.stat().st_mtime).isoformat()
    _write(RESULTS / "demo.md", f"<!-- source: publicself demo ({report.name}); date: {date} -->\n{m[0].strip()}\n")


def import_foodtrucks(folder: Path) -> None:
    """Copy the table of ``FOLDER/comparison.md`` (``publicself foodtrucks``) to results/foodtrucks.md."""
    path = folder / "comparison.md"
    lines = [l for l in path.read_text(encoding="utf-8").splitlines() if not l.startswith("# ")]
    date = datetime.date.fromtimestamp(path.stat().st_mtime).isoformat()
    _write(RESULTS / "foodtrucks.md", "<!-- source: publicself foodtrucks --data ../shared/data/baker2017 "
           f"(comparison.md); date: {date} -->\n" + "\n".join(lines).strip() + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 if a file is out of date")
    ap.add_argument("--import-demo", type=Path, metavar="DIR", help="copy DIR/report.md's claims first")
    ap.add_argument("--import-foodtrucks", type=Path, metavar="DIR", help="copy DIR/comparison.md first")
    args = ap.parse_args(argv)
    if args.import_demo:
        import_demo(args.import_demo)
    if args.import_foodtrucks:
        import_foodtrucks(args.import_foodtrucks)
    stale = []
    for path in targets():
        old = path.read_text(encoding="utf-8")
        new = generate(old)
        if new != old:
            stale.append(path)
            if not args.check:
                _write(path, new)
    if args.check and stale:
        print("out of date (run python tools/gen_docs.py):", ", ".join(str(p.relative_to(ROOT)) for p in stale),
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
