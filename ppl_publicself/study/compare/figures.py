"""The comparison's figures: model against answers, the curves per episode, the ranking."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...reporting import MODEL_COLORS, STEP_XLABEL, even_odds_line, pyplot, shade_unobserved
from ...world.render import save_figure
from .episodes import episode_type
from .statistics import pearson
from .tables import IDENTICAL, fmt
from .variants import Settings, Variant

__all__ = ["scatter", "steps_figure", "ranking_figure"]


def scatter(df, aligned, variants, path: Path, tag: str) -> None:
    plt = pyplot()
    types = sorted(set(df["type"]))
    fig, axes = plt.subplots(len(variants), len(types), figsize=(3.0 * len(types), 2.6 * len(variants)),
                             squeeze=False, sharex=True, sharey=True)
    y = df["p_apple"].to_numpy()
    for i, v in enumerate(variants):
        x = aligned[f"{v.key}:p_apple"].to_numpy()
        for j, t in enumerate(types):
            ax = axes[i, j]
            m = df["type"].to_numpy() == t
            ax.scatter(x[m], y[m], s=6, alpha=0.3, color=MODEL_COLORS.get(v.key, "k"), lw=0)
            ax.plot([0, 1], [0, 1], color="0.6", lw=0.6)
            r = pearson(x[m], y[m])
            ax.set_title(f"{v.label}, {t}: r = {fmt(r, 2)}", fontsize=8)
            if i == len(variants) - 1:
                ax.set_xlabel("model P(apple)", fontsize=8)
            if j == 0:
                ax.set_ylabel("answer P(apple)", fontsize=8)
    fig.suptitle("Model against answers, one dot per participant-step" + tag, fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=90)


def steps_figure(name, ep, df, cache, variants, settings, path: Path, tag: str) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4))
    d = df[df["episode"] == name]
    g = d.groupby("step")["p_apple"]
    mean, sd, n = g.mean(), g.std(ddof=1).fillna(0.0), g.size()
    ax.errorbar(mean.index, mean.to_numpy(), yerr=sd.to_numpy(), fmt="o", color="k", ms=4, capsize=2, lw=0.8,
                label=f"answers: mean +/- SD ({n.max()} participants)")
    drawn = {}
    for v in variants:
        post = cache.get(v, settings, name)
        p = post.p_apple
        se = np.nan_to_num(np.asarray(post.mc_se, dtype=float), nan=0.0)
        c = MODEL_COLORS.get(v.key, None)
        twin = [w.label for w in drawn if np.array_equal(drawn[w], p) or float(np.abs(drawn[w] - p).max()) < IDENTICAL]
        drawn[v] = p
        ax.plot(post.t, p, color=c, lw=1.5 if v.belief == "deterministic" else 1.1,
                ls="-" if v.belief == "deterministic" else "--",
                label=v.label + (f" (= {twin[0]}, drawn under it)" if twin else ""), zorder=2 if twin else 3)
        if (se > 0).any():
            ax.fill_between(post.t, np.clip(p - 3 * se, 0, 1), np.clip(p + 3 * se, 0, 1), color=c, alpha=0.15, lw=0)
    shade_unobserved(ax, cache.get(Variant("btom", "deterministic"), Settings(), name).action_observed)
    even_odds_line(ax)
    ax.set(xlabel=STEP_XLABEL, ylabel="P(apple)", ylim=(-0.03, 1.03))
    ax.set_title(f"{name} ({episode_type(ep)}, actor {ep.policy}, target {ep.target}){tag}", fontsize=9)
    ax.legend(fontsize=7, ncol=2, loc="best")
    fig.tight_layout()
    save_figure(fig, path, dpi=100)


def ranking_figure(res, path: Path, tag: str) -> None:
    plt = pyplot()
    rows = res["ranking"]
    fig, ax = plt.subplots(figsize=(7, 0.5 * len(rows) + 1.5))
    ys = np.arange(len(rows))[::-1]
    for y, r in zip(ys, rows):
        c = MODEL_COLORS.get(f"{r['model']}/{r['belief']}", "k")
        if r["r"] is not None:
            ax.plot([r["r"]], [y], "o", color=c)
            if r["ci_low"] is not None:
                ax.plot([r["ci_low"], r["ci_high"]], [y, y], color=c, lw=2)
        if r["r_mean_curve"] is not None:
            ax.plot([r["r_mean_curve"]], [y], "x", color=c)
    rel = res["reliability"]["all"]["reliability"]
    if math.isfinite(rel):
        ax.axvline(rel, color="k", ls=":", lw=1)
        ax.text(rel, ys[0] + 0.35, f" split-half reliability {rel:.3f}\n (ceiling of the x marks)", fontsize=7,
                ha="right" if rel > 0.5 else "left", va="bottom")
        ax.set_ylim(-0.6, ys[0] + 1.2)
    ax.set_yticks(ys, [f"{r['rank']}. {r['label']}" for r in rows], fontsize=8)
    ax.set_xlabel("Pearson r: o participant-steps (95% CI), x the mean curve")
    ax.set_title("Model variants ranked by pooled r" + tag, fontsize=9)
    fig.tight_layout()
    save_figure(fig, path, dpi=100)
