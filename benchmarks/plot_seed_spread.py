"""Draw the seed spread saved by ``seed_spread.py --save``: for every episode and model, each
SIS seed's P(apple) curve, the band of three reported standard errors around their mean, and
the exact answer where it could be computed.

    python benchmarks/plot_seed_spread.py spread.npz --out docs/seed_spread.png
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("npz")
    ap.add_argument("--out", default="seed_spread.png")
    ap.add_argument("--title", default="")
    args = ap.parse_args()
    data = np.load(args.npz)
    keys = sorted({k.rsplit("/", 1)[0] for k in data.files}, key=lambda k: list(data.files).index(k + "/p"))
    episodes = list(dict.fromkeys(k.split("/")[0] for k in keys))
    models = list(dict.fromkeys(k.split("/")[1] for k in keys))
    fig, axes = plt.subplots(len(episodes), len(models), figsize=(4.2 * len(models), 2.1 * len(episodes)),
                             squeeze=False, sharey=True)
    for i, ep in enumerate(episodes):
        for j, model in enumerate(models):
            ax = axes[i, j]
            k = f"{ep}/{model}"
            if k + "/p" not in data.files:
                ax.set_visible(False)
                continue
            p, se = data[k + "/p"], data[k + "/se"]
            t = np.arange(p.shape[1])
            mid = p.mean(0)
            band = 3 * se.max(0)
            ax.fill_between(t, np.clip(mid - band, 0, 1), np.clip(mid + band, 0, 1), color="tab:blue", alpha=0.2,
                            lw=0, label="mean ± 3 s.e. (largest over seeds)")
            for row in p:
                ax.plot(t, row, color="tab:blue", lw=0.7, alpha=0.6)
            if k + "/exact" in data.files:
                ax.plot(t, data[k + "/exact"], "k--", lw=1.2, label="exact")
            spread = float((p.max(0) - p.min(0)).max())
            ax.set_title(f"{ep}, {model}: spread {spread:.3f}", fontsize=9)
            ax.set_ylim(-0.03, 1.03)
            ax.axhline(0.5, color="0.7", lw=0.5)
            if j == 0:
                ax.set_ylabel("P(apple)")
            if i == len(episodes) - 1:
                ax.set_xlabel("step t")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    seeds = data[keys[0] + "/p"].shape[0]
    fig.legend(handles + [plt.Line2D([], [], color="tab:blue", lw=0.7)], labels + [f"SIS seeds 0..{seeds - 1}"],
               loc="lower center", ncol=3, fontsize=8, frameon=False)
    if args.title:
        fig.suptitle(args.title, fontsize=10)
    fig.tight_layout(rect=(0, 0.04, 1, 0.97 if args.title else 1))
    fig.savefig(args.out, dpi=110)
    print("wrote", args.out)


if __name__ == "__main__":
    main()
