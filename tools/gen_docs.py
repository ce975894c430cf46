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
    (what ``publicself study`` writes; formatted as ``paper.observer_study.study_table_md`` does)."""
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


def _table(name: str, results: Path | None) -> list[dict[str, str]]:
    """The rows of the first Markdown table in ``results/NAME.md``, as dicts keyed by its header."""
    body, _ = results_file(name, results)
    lines = [l.strip() for l in body.splitlines() if l.strip().startswith("|")]
    if len(lines) < 3:
        raise ValueError(f"benchmarks/results/{name}.md: no table")

    def cells(line: str) -> list[str]:
        return [c.strip() for c in line.strip("|").split("|")]

    header = cells(lines[0])
    return [dict(zip(header, cells(l))) for l in lines[2:]]


def _row(rows: list[dict[str, str]], name: str, pattern: str) -> dict[str, str]:
    """The one row whose first cell matches ``pattern`` (a regex), or a ValueError naming the file."""
    hits = [r for r in rows if re.search(pattern, next(iter(r.values())))]
    if len(hits) != 1:
        raise ValueError(f"benchmarks/results/{name}.md: {len(hits)} rows match {pattern!r} (want 1)")
    return hits[0]


def _num(text: str) -> float:
    return float(text.replace(",", "").rstrip("x"))


def _inference_cost(results: Path | None) -> str:
    """What the inference table says about how the cost grows, computed from bench_inference.md."""
    name = "bench_inference"
    rows = _table(name, results)
    ms = "ms per step"

    def step(model: str, rest: str) -> float:
        return _num(_row(rows, name, rf"^{model}, probabilistic, SIS, {rest}$")[ms])

    growth = [step(m, r"10,000 particles \(one population\)") / step(m, r"1,000 particles \(one population\)")
              for m in ("publicself", "btom")]
    small = [step(m, r"100 particles \(one population\)") for m in ("publicself", "btom")]
    one_k = r"1,000 particles \(one population\)"
    ps, bt = step("publicself", one_k), step("btom", one_k)
    first9 = step("publicself", r"1,000 particles, first 9 steps only")
    mis_all = _row(rows, name, r"misleading_pi_p, all (\d+) steps$")
    n_all = re.search(r"all (\d+) steps", next(iter(mis_all.values())))[1]
    mis_15 = _row(rows, name, r"misleading_pi_p, first (\d+) steps$")
    n_15 = re.search(r"first (\d+) steps", next(iter(mis_15.values())))[1]
    exact = _row(rows, name, r"^publicself, probabilistic, exact")
    states = re.search(r"\(([\d,]+) states", next(iter(exact.values())))
    met = "**met**" if max(ps, bt) <= 10 else "**not met**"
    lines = [
        f"- at 100 particles a step costs {min(small):.1f} to {max(small):.1f} ms, almost all of it the fixed "
        f"overhead; ten times the particles (1,000 to 10,000) costs {min(growth):.2f} to {max(growth):.2f} "
        "times as much;",
        f"- the aim of at most 10 ms per step at 1,000 particles is {met} on the benchmark episode: "
        f"PublicSelf {ps:.2f} ms, BToM {bt:.2f} ms, with defensive resampling;",
        f"- the first 9 steps of the benchmark episode, with every fruit still unknown, cost {first9:.2f} ms per "
        f"step against {ps:.2f} for the whole;",
        f"- on `misleading_pi_p` the first {n_15} steps cost {_num(mis_15[ms]):.0f} ms per step, the whole episode "
        f"({n_all} steps) {_num(mis_all[ms]):.0f} ms per step;",
        f"- exact enumeration ({states[1] + ' states at most' if states else 'small state space'}) costs "
        f"{_num(exact[ms]):.1f} ms per step, the same order as SIS.",
    ]
    return "\n".join(lines) + f"\n\n*Computed from `benchmarks/results/{name}.md`.*"


def _foodtrucks_cost(results: Path | None) -> str:
    """The food-truck sweep's per-(scenario, beta) cost and PublicSelf's extra, from bench_foodtrucks.md."""
    name = "bench_foodtrucks"
    rows = _table(name, results)
    sec = "seconds (median)"
    btom = _row(rows, name, r"^btom: ")
    pairs = re.search(r"(\d+) scenarios x (\d+) betas", next(iter(btom.values())))
    if not pairs:
        raise ValueError(f"benchmarks/results/{name}.md: no 'N scenarios x M betas' row")
    n = int(pairs[1]) * int(pairs[2])
    total = _num(btom[sec])
    solve = _num(_row(rows, name, r"^solve one map")[sec])
    one = _num(_row(rows, name, r"^BToM, one \(scenario, beta\)")[sec])
    ps = _num(_row(rows, name, r"^publicself: ")[sec])
    return (f"All {pairs[1]} scenarios over {pairs[2]} betas take {total:.0f} s for BToM, solves included: "
            f"{1000 * total / n:.0f} ms per (scenario, beta) on average. A sweep pays for the POMDP once per map "
            f"({solve:.1f} s each, three maps). The single (scenario, beta) row is scenario 3, a 31-step path, at "
            f"{1000 * one:.0f} ms, run by the shared exact engine (every state of the student's beliefs expanded "
            f"by its action and sight, then merged). PublicSelf runs BToM under every world the student cannot "
            f"rule out: its sweep takes {ps / total:.1f} times BToM's in this run."
            f"\n\n*Computed from `benchmarks/results/{name}.md`.*")


#: blocks computed (from the results files, the README or shipped results) instead of copied whole
COMPUTED = {"demo-summary": _demo_summary, "readme-python": _readme_python, "study": _study,
            "bench_inference-cost": _inference_cost, "bench_foodtrucks-cost": _foodtrucks_cost}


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
