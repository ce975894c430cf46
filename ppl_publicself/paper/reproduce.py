"""``publicself reproduce``: the paper's six episodes under every model, figures in the paper's
form, and a report with a claims table (``report.md``, ``report.html``, ``claims.json``).

Each claim of the paper is measured, compared with its stated threshold and reported as holding
or not; nothing is hidden. Thresholds are fixed here, before looking at results:

* simple: P(true intention) ends >= 0.9 and rises by >= 0.3 within 5 steps at some point
  (counting from the prior 0.5 before the first action);
* misleading: P(wrong intention) exceeds 0.5 at some step, and later falls by >= 0.2;
* blind: PublicSelf stays within 0.05 of 0.5 at every step; PrivateSelf leaves that band;
* information asymmetry: in probabilistic mode, BToM and PublicSelf differ more (max |diff|)
  in episodes where the observer sees a fruit the actor never saw than in episodes where they
  share what is in the area, where they agree within 0.05;
* belief feedback: on the misleading episodes, probabilistic PublicSelf is less extreme than
  deterministic PublicSelf (smaller mean over steps of |P - 0.5|).
"""

from __future__ import annotations

import html
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from .. import inference, models
from ..world import render
from ..world.scenario import write_json_atomic
from .episodes import SHIPPED, shipped_episode

__all__ = ["run_models", "reproduce", "MODEL_RUNS"]

#: (label, perspective, belief) of the curves drawn for every episode
MODEL_RUNS = (
    ("PublicSelf (deterministic)", "publicself", "deterministic"),
    ("PublicSelf (probabilistic)", "publicself", "probabilistic"),
    ("BToM (deterministic)", "btom", "deterministic"),
    ("BToM (probabilistic)", "btom", "probabilistic"),
    ("PrivateSelf (deterministic)", "privateself", "deterministic"),
)
_COLORS = ("tab:red", "tab:orange", "tab:blue", "tab:cyan", "tab:gray")


def run_models(ep, likelihood, *, particles: int = 10000, seed: int = 0) -> dict[str, Any]:
    """Posteriors of every model in :data:`MODEL_RUNS` on ``ep`` (exact for deterministic, SIS otherwise)."""
    out = {}
    for label, persp, belief in MODEL_RUNS:
        spec = models.make(persp, belief=belief, likelihood=likelihood)
        engine = inference.Enumeration(draws=0) if belief == "deterministic" else \
            inference.SIS(particles=particles, seed=seed, draws=0)
        out[label] = inference.infer(ep, spec, engine)
    return out


def _p_true(post, ep) -> np.ndarray:
    return post.p_intention[:, 0 if ep.target == "apple" else 1]


def _frames_steps(ep, p_true: np.ndarray) -> list[int]:
    """Frames to show: the start, the middle, the end, and the step of the largest change in
    P(true intention) when that is not the first step."""
    T = len(ep.actions)
    steps = {0, T // 2, T}
    jump = int(np.argmax(np.abs(np.diff(np.r_[0.5, p_true])))) if T else 0
    if jump >= 2:
        steps.add(jump)
    return sorted(steps)


def episode_figure(name: str, ep, posts: dict, path: Path) -> None:
    """Frames from the observer's and the actor's view at chosen steps, and each model's curve."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p_pub = _p_true(posts["PublicSelf (deterministic)"], ep)
    steps = _frames_steps(ep, p_pub)
    poses = ep.poses
    fig = plt.figure(figsize=(11, 6.2))
    gs = fig.add_gridspec(3, len(steps), height_ratios=[1.0, 0.8, 1.5])
    for j, t in enumerate(steps):
        ax = fig.add_subplot(gs[0, j])
        ax.imshow(render.observer_view(ep.config, ep.scenario, poses[t]))
        ax.set_title(f"t = {t} (observer's view)", fontsize=8)
        ax.axis("off")
        ax = fig.add_subplot(gs[1, j])
        ax.imshow(render.actor_view(ep.config, ep.scenario, poses[t]))
        ax.set_title(f"t = {t} (actor's view)", fontsize=8)
        ax.axis("off")
    ax = fig.add_subplot(gs[2, :])
    for (label, post), c in zip(posts.items(), _COLORS):
        ax.plot(post.t, _p_true(post, ep), color=c, label=label, lw=1.6 if "Public" in label else 1.1,
                ls="-" if "deterministic" in label else "--")
    for t in np.flatnonzero(~posts["BToM (deterministic)"].action_observed.astype(bool)):
        ax.axvspan(t - 0.5, t + 0.5, color="0.92", lw=0)
    for t in steps:
        ax.axvline(t, color="0.6", lw=0.6, ls=":")
    ax.axhline(0.5, color="0.5", lw=0.5)
    ax.set(xlabel="step t (grey: the observer does not see the action)",
           ylabel=f"P(intention = {ep.target})", ylim=(-0.02, 1.02))
    ax.legend(fontsize=7, ncol=3, loc="lower right")
    fig.suptitle(f"{name}: {ep.meta.get('episode_type', '')} episode, actor {ep.policy}, target {ep.target}", fontsize=10)
    fig.tight_layout()
    render.save_figure(fig, path, dpi=110)


def _claims(eps: dict, results: dict) -> list[dict[str, Any]]:
    claims = []

    def add(claim, episode, measured, holds, why=""):
        claims.append({"claim": claim, "episode": episode, "measured": measured, "holds": bool(holds), "note": why})

    for name, ep in eps.items():
        kind = SHIPPED[name][0]
        posts = results[name]
        pt = _p_true(posts["PublicSelf (deterministic)"], ep)
        if kind == "simple":
            curve = np.r_[0.5, pt]  # from the prior, before the first action
            rise = float(max(curve[min(i + 5, len(curve) - 1)] - curve[i] for i in range(len(curve) - 1)))
            ok = pt[-1] >= 0.9 and rise >= 0.3
            add("simple: P(true intention) rises sharply and ends >= 0.9", name,
                f"final {pt[-1]:.3f}, largest 5-step rise {rise:.3f}", ok,
                "" if ok else "the rise is gradual or the final probability is below 0.9")
        elif kind == "misleading":
            wrong = 1.0 - pt
            t1 = int(np.argmax(wrong))
            later = float(wrong[t1:].min())
            ok = wrong[t1] > 0.5 and wrong[t1] - later >= 0.2
            add("misleading: P(wrong intention) first exceeds 0.5, then falls", name,
                f"max P(wrong) {wrong[t1]:.3f} at t={t1}, later min {later:.3f}", ok,
                "" if ok else "the model is never misled past even odds, or does not recover")
            det = posts["PublicSelf (deterministic)"].p_apple
            prob = posts["PublicSelf (probabilistic)"].p_apple
            e_det, e_prob = float(np.abs(det - 0.5).mean()), float(np.abs(prob - 0.5).mean())
            add("belief feedback: probabilistic PublicSelf is less extreme than deterministic", name,
                f"mean over steps of abs(P - 0.5): deterministic {e_det:.3f}, probabilistic {e_prob:.3f}", e_prob < e_det,
                "" if e_prob < e_det else "perception uncertainty did not soften this episode")
        else:
            pub = posts["PublicSelf (deterministic)"].p_apple
            priv = posts["PrivateSelf (deterministic)"].p_apple
            dp, dv = float(np.abs(pub - 0.5).max()), float(np.abs(priv - 0.5).max())
            ok = dp <= 0.05 and dv > 0.05
            add("blind: PublicSelf stays within 0.05 of even odds, PrivateSelf does not", name,
                f"max abs(P - 0.5): PublicSelf {dp:.3f}, PrivateSelf {dv:.3f}", ok,
                "" if ok else "the observer sees enough of the actor's behaviour to read its intention" if dp > 0.05
                else "the actor's own introspection is not confident either")
    # information asymmetry, over all six episodes
    diff_info, same_info = [], []
    for name, ep in eps.items():
        posts = results[name]
        gap = float(np.abs(posts["BToM (probabilistic)"].p_apple - posts["PublicSelf (probabilistic)"].p_apple).max())
        inside = ep.flags("observer_sees_fruit")[0]
        seen = ep.flags("memory")[-1]
        (diff_info if (inside & ~seen).any() else same_info).append((name, gap))
    if diff_info and same_info:
        g_d = max(g for _, g in diff_info)
        g_s = max(g for _, g in same_info)
        ok = g_d > g_s and g_s <= 0.05
        add("information asymmetry: BToM and PublicSelf differ where the observer sees a fruit the actor never saw, "
            "agree where they share the area", "all",
            f"max abs(BToM - PublicSelf) (probabilistic): differing information {g_d:.3f} "
            f"({', '.join(n for n, _ in diff_info)}); shared {g_s:.3f}", ok,
            "" if ok else "the gap is not larger where the information differs")
    else:
        add("information asymmetry: BToM and PublicSelf differ where information differs", "all",
            "not measurable: " + ("no episode where the observer sees a fruit the actor never saw" if not diff_info
                                  else "no episode with shared information"), False,
            "the six episodes do not contain both situations")
    det_same = max(float(np.abs(results[n]["BToM (deterministic)"].p_apple
                                - results[n]["PublicSelf (deterministic)"].p_apple).max()) for n in eps)
    add("deterministic mode: BToM and PublicSelf agree when the observer's assumed cone is the true cone", "all",
        f"max abs(BToM - PublicSelf) (deterministic) {det_same:.2e}", det_same < 1e-9,
        "with equal cones the attributed knowledge is the same function of what both can see")
    return claims


def _table_md(claims) -> str:
    lines = ["| claim | episode | measured | holds | note |", "|---|---|---|---|---|"]
    for c in claims:
        lines.append(f"| {c['claim']} | {c['episode']} | {c['measured']} | {'yes' if c['holds'] else '**no**'} | {c['note']} |")
    return "\n".join(lines)


def reproduce(out: str | os.PathLike = "reproduction", *, likelihood="pi_meta", particles: int = 10000,
              seed: int = 0, progress: bool = True, study_table: str | None = None) -> dict[str, Any]:
    """Run every model on the six shipped episodes; write figures, CSVs and the report to ``out``."""
    from tqdm.auto import tqdm

    from ..policies.likelihood import get_likelihood

    t0 = time.perf_counter()
    out = Path(out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    (out / "posteriors").mkdir(parents=True, exist_ok=True)
    lik = get_likelihood(likelihood)
    eps = {name: shipped_episode(name) for name in SHIPPED}
    results = {}
    for name, ep in tqdm(eps.items(), desc="reproduce", unit="episode", disable=not progress):
        posts = run_models(ep, lik, particles=particles, seed=seed)
        results[name] = posts
        for label, post in posts.items():
            post.to_csv(out / "posteriors" / f"{name}__{label.split()[0].lower()}_{post.belief}.csv")
        episode_figure(name, ep, posts, out / "figures" / f"{name}.png")
    claims = _claims(eps, results)
    wall = time.perf_counter() - t0
    write_json_atomic(out / "claims.json", claims)
    held = sum(c["holds"] for c in claims)
    md = ["# Reproduction of Fukuchi et al. (HAI 2018) with ppl-publicself",
          "",
          f"Six shipped episodes (found by `publicself episodes --search`, criteria in "
          f"`ppl_publicself/paper/episodes.py`), each under PublicSelf, BToM and PrivateSelf with the shipped "
          f"`pi_meta` likelihood ({lik!r}); SIS with {particles} particles (seed {seed}) for probabilistic beliefs, "
          f"exact enumeration for deterministic ones. Wall time {wall:.0f} s.",
          "",
          f"## Claims ({held} of {len(claims)} hold)",
          "",
          _table_md(claims),
          "",
          "## Episodes", ""]
    for name, ep in eps.items():
        md += [f"### {name}", "",
               f"{SHIPPED[name][0]} episode, actor `{ep.policy}` (target {ep.target}), scenario seed "
               f"{ep.seed}, {len(ep.actions)} steps.", "", f"![{name}](figures/{name}.png)", ""]
    if study_table:
        md += ["## Simulated-observer study", "", study_table, ""]
    text = "\n".join(md)
    _write(out / "report.md", text)
    _write(out / "report.html", _to_html(text))
    return {"out": str(out), "claims": claims, "wall_time_s": wall}


def _write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _to_html(md: str) -> str:
    """A small Markdown-to-HTML rendering (headings, tables, images, paragraphs) for the report."""
    body, table = [], []

    def flush_table():
        if not table:
            return
        rows = [r.strip("|").split("|") for r in table if not set(r.replace("|", "").strip()) <= set("-")]
        body.append("<table>")
        for i, r in enumerate(rows):
            tag = "th" if i == 0 else "td"
            body.append("<tr>" + "".join(f"<{tag}>{_inline(c.strip())}</{tag}>" for c in r) + "</tr>")
        body.append("</table>")
        table.clear()

    for line in md.splitlines():
        if line.startswith("|"):
            table.append(line)
            continue
        flush_table()
        if line.startswith("### "):
            body.append(f"<h3>{html.escape(line[4:])}</h3>")
        elif line.startswith("## "):
            body.append(f"<h2>{html.escape(line[3:])}</h2>")
        elif line.startswith("# "):
            body.append(f"<h1>{html.escape(line[2:])}</h1>")
        elif line.startswith("!["):
            alt, src = line[2:].split("](")
            body.append(f'<p><img src="{html.escape(src.rstrip(")"))}" alt="{html.escape(alt)}" style="max-width:100%"></p>')
        elif line.strip():
            body.append(f"<p>{_inline(line)}</p>")
    flush_table()
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
             "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:4px 8px;font-size:90%}")
    return f"<!doctype html><html><head><meta charset='utf-8'><title>Reproduction</title><style>{style}</style></head>" \
           f"<body>{''.join(body)}</body></html>"


def _inline(s: str) -> str:
    s = html.escape(s)
    import re

    s = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", s)
    s = re.sub(r"`(.+?)`", r"<code>\1</code>", s)
    return s
