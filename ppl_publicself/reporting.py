"""What the package's reports share: Markdown to HTML, matplotlib set-up, and the look of a
posterior curve over the steps of an episode.

Used by ``publicself reproduce`` (:mod:`ppl_publicself.paper.reproduce`) and ``publicself
compare`` (:mod:`ppl_publicself.study.compare`); both write a ``report.md`` and render it with
:func:`markdown_to_html` as ``report.html``.
"""

from __future__ import annotations

import html
import re

import numpy as np

__all__ = ["markdown_to_html", "inline_html", "pyplot", "MODEL_COLORS", "STEP_XLABEL", "shade_unobserved",
           "even_odds_line"]

#: the colour of each model variant's curve, by ``"perspective/belief"``
MODEL_COLORS = {"publicself/deterministic": "tab:red", "publicself/probabilistic": "tab:orange",
                "btom/deterministic": "tab:blue", "btom/probabilistic": "tab:cyan",
                "privateself/deterministic": "tab:gray", "privateself/probabilistic": "tab:olive"}
#: the x label of a curve over an episode's steps (with the shading of :func:`shade_unobserved`)
STEP_XLABEL = "step t (grey: the observer does not see the action)"

_STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
          "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:4px 8px;font-size:90%}")


def markdown_to_html(md: str, title: str = "Reproduction") -> str:
    """A standalone HTML page of the Markdown the reports write, titled ``title``.

    Only what the reports use is understood: headings ``#`` to ``###``, pipe tables (the first row
    is the header; the ``|---|`` line is dropped), a line that is one image ``![alt](src)``, and
    paragraphs of one line each, with ``**bold**`` and ```code``` inside (:func:`inline_html`).
    Everything else is escaped text."""
    body, table = [], []
    for line in md.splitlines():
        if line.startswith("|"):
            table.append(line)
            continue
        body += _table_html(table)
        table = []
        body += _line_html(line)
    body += _table_html(table)
    return f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>" \
           f"<style>{_STYLE}</style></head><body>{''.join(body)}</body></html>"


def _table_html(table: list[str]) -> list[str]:
    """The pipe-table lines ``table`` as HTML (nothing for none)."""
    if not table:
        return []
    rows = [r.strip("|").split("|") for r in table if not set(r.replace("|", "").strip()) <= set("-")]
    out = ["<table>"]
    for i, r in enumerate(rows):
        tag = "th" if i == 0 else "td"
        out.append("<tr>" + "".join(f"<{tag}>{inline_html(c.strip())}</{tag}>" for c in r) + "</tr>")
    out.append("</table>")
    return out


def _line_html(line: str) -> list[str]:
    """One line that is not part of a table, as HTML (nothing for a blank one)."""
    if line.startswith("### "):
        return [f"<h3>{html.escape(line[4:])}</h3>"]
    if line.startswith("## "):
        return [f"<h2>{html.escape(line[3:])}</h2>"]
    if line.startswith("# "):
        return [f"<h1>{html.escape(line[2:])}</h1>"]
    if line.startswith("!["):
        alt, src = line[2:].split("](")
        return [f'<p><img src="{html.escape(src.rstrip(")"))}" alt="{html.escape(alt)}" style="max-width:100%"></p>']
    if line.strip():
        return [f"<p>{inline_html(line)}</p>"]
    return []


def inline_html(s: str) -> str:
    """``s`` escaped for HTML, with ``**bold**`` as ``<b>`` and ```code``` as ``<code>``."""
    s = html.escape(s)
    s = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", s)
    s = re.sub(r"`(.+?)`", r"<code>\1</code>", s)
    return s


def pyplot():
    """``matplotlib.pyplot`` on the non-interactive Agg backend (figures are written to files,
    never shown; no display is needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def shade_unobserved(ax, action_observed) -> None:
    """Shade light grey the steps ``t`` whose action the observer does not see
    (``action_observed[t]`` false), behind everything else on ``ax``."""
    for t in np.flatnonzero(~np.asarray(action_observed).astype(bool)):
        ax.axvspan(t - 0.5, t + 0.5, color="0.92", lw=0, zorder=0)


def even_odds_line(ax) -> None:
    """A thin grey line at P = 0.5 (even odds) on ``ax``."""
    ax.axhline(0.5, color="0.5", lw=0.5)
