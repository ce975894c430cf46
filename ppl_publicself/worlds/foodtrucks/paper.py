"""The food-truck models against people: Baker et al.'s (2017) experiment 1.

For every model (BToM, TrueBelief, NoCost, PublicSelf) and rationality ``beta`` in 0.5:0.5:10
this computes the final desire (expected rating 1 to 7 of K, L, M) and initial belief (L, M,
nothing) for the 78 scenarios, and compares them with the mean human judgments:

* **original protocol**: scenarios 11, 12, 22, 71 and 72 left out; ``beta`` chosen by
  r(belief) + r(desire) over the other 73 (3 x 73 values each), r reported at that ``beta``. The
  choice of ``beta`` uses the same scenarios it is scored on (as in the original);
* **cross-validated**: over ``splits`` seeded random halves of the 73 scenarios, ``beta`` is chosen
  on one half and r reported on the other; the mean and standard deviation over splits.

Baker's own shipped predictions (from the same data folder) go through the same two protocols.

    publicself foodtrucks --data path/to/BToM --out foodtrucks/
"""

from __future__ import annotations

import csv
import io
import os
import time
from pathlib import Path

import numpy as np

from ...errors import InputError
from .infer import sweep
from .model import make_foodtrucks
from ...output import output_folder, write_json, write_text
from ...reporting import pyplot
from ...stats import pearson
from .campus import FAR_OPTIONS, TRUCKS
from .data import BETAS, EXCLUDED, MODEL_FILES, load
from ...world.render import save_figure

__all__ = ["MODELS", "FILES", "predict_all", "protocol", "cross_validate", "run_foodtrucks", "table_md"]

MODELS = ("btom", "truebelief", "nocost", "publicself")
FILES = ("predictions.csv", "comparison.json", "comparison.md", "scatter.png", "baker_agreement.csv")


def predict_all(data, models=MODELS, betas=BETAS, *, scenarios=None, progress: bool = True, client=None) -> dict:
    """``{model: {"desire", "belief": (n_beta, n_scen, 3), "betas"}}`` for the package's models;
    with a Dask ``client``, one task per (model, scenario) on its workers (the same numbers)."""
    sc = data.scenarios if scenarios is None else scenarios
    if client is None:
        return {m: sweep(make_foodtrucks(m), sc, betas, progress=progress) for m in models}
    from ...parallel import map_tasks

    parts = map_tasks(sweep, [(make_foodtrucks(m), [s], betas) for m in models for s in sc], star=True, client=client,
                      desc="food trucks", progress=progress)
    out = {}
    for k, m in enumerate(models):
        mine = parts[k * len(sc):(k + 1) * len(sc)]
        out[m] = {"desire": np.concatenate([p["desire"] for p in mine], axis=1),
                  "belief": np.concatenate([p["belief"] for p in mine], axis=1), "betas": mine[0]["betas"]}
    return out


def protocol(pred: dict, human: dict, include: np.ndarray) -> dict:
    """The original analysis on scenarios ``include`` (0-based): the ``beta`` maximising
    r(belief) + r(desire), and both r at it."""
    rd = np.array([pearson(pred["desire"][i, include], human["desire"][include]) for i in range(len(pred["betas"]))])
    rb = np.array([pearson(pred["belief"][i, include], human["belief"][include]) for i in range(len(pred["betas"]))])
    score = np.nan_to_num(rd, nan=-2) + np.nan_to_num(rb, nan=-2)
    k = int(np.argmax(score))
    return {"beta": float(pred["betas"][k]), "index": k, "r_desire": float(rd[k]), "r_belief": float(rb[k]),
            "r_desire_by_beta": rd.tolist(), "r_belief_by_beta": rb.tolist()}


def cross_validate(pred: dict, human: dict, include: np.ndarray, *, splits: int = 200, seed: int = 0) -> dict:
    """``beta`` chosen on a random half of ``include``, r on the other half, over seeded splits."""
    rng = np.random.default_rng(seed)
    out = {"beta": [], "r_desire": [], "r_belief": []}
    for _ in range(splits):
        perm = rng.permutation(include)
        train, test = np.sort(perm[: len(perm) // 2]), np.sort(perm[len(perm) // 2:])
        k = protocol(pred, human, train)["index"]
        out["beta"].append(float(pred["betas"][k]))
        out["r_desire"].append(pearson(pred["desire"][k, test], human["desire"][test]))
        out["r_belief"].append(pearson(pred["belief"][k, test], human["belief"][test]))
    summary = {f"{k}_{s}": float(f(v)) for k, v in out.items() for s, f in (("mean", np.mean), ("sd", np.std))}
    summary.update({"splits": splits, "seed": seed})
    return summary


def _predictions_csv(preds: dict, numbers) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["model", "scenario", "quantity", "option", "beta", "value"])
    for m, p in preds.items():
        for i, b in enumerate(p["betas"]):
            for j, n in enumerate(numbers):
                for q, opts in (("desire", TRUCKS), ("belief", FAR_OPTIONS)):
                    for k, o in enumerate(opts):
                        w.writerow([m, n, q, o, f"{b:g}", f"{p[q][i, j, k]:.10g}"])
    return buf.getvalue()


def _agreement(preds: dict, baker: dict) -> tuple[list[dict], str]:
    """The package's predictions against Baker's shipped ones at every beta."""
    rows = []
    for m in preds:
        if m not in baker:
            continue
        for i, b in enumerate(preds[m]["betas"]):
            j = int(np.argmin(np.abs(baker[m]["betas"] - b)))
            if not np.isclose(baker[m]["betas"][j], b):
                continue
            for q in ("desire", "belief"):
                mine, theirs = preds[m][q][i], baker[m][q][j]
                rows.append({"model": m, "beta": float(b), "quantity": q, "r": pearson(mine, theirs),
                             "max_abs_diff": float(np.max(np.abs(mine - theirs)))})
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=["model", "beta", "quantity", "r", "max_abs_diff"], lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({**r, "r": f"{r['r']:.12f}", "max_abs_diff": f"{r['max_abs_diff']:.3g}"})
    return rows, buf.getvalue()


def table_md(res: dict) -> str:
    """The comparison as a markdown table."""
    lines = ["| model | source | beta (original) | r desire | r belief | CV r desire | CV r belief | CV beta |",
             "|---|---|---|---|---|---|---|---|"]
    for row in res["models"]:
        o, c = row["original"], row["cv"]
        beta = "–" if not np.isfinite(o["beta"]) else f"{o['beta']:g}"  # the motion heuristic has no beta
        cv_beta = "–" if not np.isfinite(c["beta_mean"]) else f"{c['beta_mean']:.2f} ± {c['beta_sd']:.2f}"
        lines.append(f"| {row['model']} | {row['source']} | {beta} | {o['r_desire']:.3f} | {o['r_belief']:.3f} | "
                     f"{c['r_desire_mean']:.3f} ± {c['r_desire_sd']:.3f} | {c['r_belief_mean']:.3f} ± {c['r_belief_sd']:.3f} | "
                     f"{cv_beta} |")
    return "\n".join(lines) + "\n"


def _scatter(preds: dict, human: dict, chosen: dict, include: np.ndarray, path: Path) -> None:
    plt = pyplot()
    names = list(preds)
    fig, axes = plt.subplots(2, len(names), figsize=(3.1 * len(names), 6.0), squeeze=False)
    colors = ("#c0392b", "#2e86c1", "#27ae60")
    for j, m in enumerate(names):
        k = chosen[m]["index"]
        for i, (q, opts) in enumerate((("desire", TRUCKS), ("belief", FAR_OPTIONS))):
            ax = axes[i, j]
            for o in range(3):
                ax.scatter(preds[m][q][k, include, o], human[q][include, o], s=10, color=colors[o], label=opts[o], alpha=0.8)
            r = chosen[m][f"r_{q}"]
            ax.set_title(f"{m} {q}: r = {r:.2f} (beta {preds[m]['betas'][k]:g})", fontsize=8)
            ax.set_xlabel("model", fontsize=8)
            ax.set_ylabel("people (mean)", fontsize=8)
            ax.tick_params(labelsize=7)
            if j == 0:
                ax.legend(fontsize=6, loc="upper left")
    fig.suptitle("Baker et al. (2017) experiment 1: models against the mean of 16 people (73 scenarios)", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def run_foodtrucks(data_path, out: str | os.PathLike | None = None, *, models=MODELS, betas=BETAS,
                   splits: int = 200, seed: int = 0, progress: bool = True, workers: int | None = None,
                   scheduler: str | None = None) -> dict:
    """Predictions of every model for the 78 scenarios over ``betas``, both comparisons with
    people, the agreement with Baker's shipped predictions and, if ``out`` is given, the files
    :data:`FILES` there (a folder written aside and swapped in whole). ``workers`` or
    ``scheduler``: the sweep on a Dask cluster (:mod:`ppl_publicself.parallel`), the same files."""
    from ...parallel import check_cluster, client_for

    workers, scheduler = check_cluster(workers, scheduler)
    data = load(data_path)
    human = data.human()
    numbers = [s.number for s in data.scenarios]
    include = np.array([i for i, n in enumerate(numbers) if n not in EXCLUDED])
    baker = {}
    for m in MODEL_FILES:  # read (and checked) before the long sweep
        try:
            baker[m] = data.baker_predictions(m)
        except InputError as e:  # a folder without Baker's predictions still gets the package's figures
            if "holds no" not in str(e):
                raise  # a damaged file is reported, not skipped
            continue
    t0 = time.perf_counter()
    with client_for(workers, scheduler, quiet=not progress) as client:
        preds = predict_all(data, models, betas, progress=progress, client=client)
    seconds = time.perf_counter() - t0
    res = {"models": [], "timing": {"seconds": seconds, "scenarios": len(numbers), "betas": len(betas),
                                    "models": list(models)}}
    chosen = {}
    for m, p in preds.items():
        chosen[m] = protocol(p, human, include)
        res["models"].append({"model": m, "source": "this package", "original": chosen[m],
                              "cv": cross_validate(p, human, include, splits=splits, seed=seed)})
    for m, p in baker.items():
        p = {**p, "betas": p["betas"] if np.all(np.isfinite(p["betas"])) else np.array([np.nan])}
        res["models"].append({"model": m, "source": "Baker's shipped predictions",
                              "original": protocol(p, human, include),
                              "cv": cross_validate(p, human, include, splits=splits, seed=seed)})
    agree, agree_csv = _agreement(preds, baker)
    res["agreement"] = agree
    if out is not None:
        with output_folder(out, "--out", known=FILES) as stage:
            write_text(stage / "predictions.csv", _predictions_csv(preds, numbers))
            write_text(stage / "baker_agreement.csv", agree_csv)
            write_json(stage / "comparison.json", res)
            write_text(stage / "comparison.md", "# Food trucks: models against people\n\n" + table_md(res))
            _scatter(preds, human, chosen, include, stage / "scatter.png")
    res["predictions"] = preds
    return res
