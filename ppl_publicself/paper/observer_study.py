"""A simulated-observer study (the paper's human judgments are not public).

The paper compared PublicSelf's estimate ``iota2`` with people's frame-by-frame judgments
(figure 8). In deterministic mode with the observer's assumed cone equal to the true one,
PublicSelf and BToM agree by construction (an identity, not a finding); the probabilistic rows
are the comparison, reported with the mean Monte Carlo standard error of the difference. Here the "people" are an ideal Bayesian observer, BToM (``iota1``), which sees
exactly what the observer sees. Random episodes of ``pi_a`` and ``pi_p`` on seeded scenarios are
classified by the criteria of :mod:`ppl_publicself.paper.episodes`; for each type and belief mode
we pool every (episode, step) pair of P(apple) under PublicSelf and under BToM and report the
Pearson correlation and the mean absolute difference.

    publicself study --per-type 200 --out study/
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from .. import inference, models
from ..reporting import pyplot
from ..stats import pearson
from ..world.render import save_figure
from .episodes import EPISODE_TYPES, classify, rollout_seed

__all__ = ["collect_episodes", "run_study", "study_table_md", "STUDY_FILES", "MAX_PER_TYPE"]

#: what a study folder holds; an earlier one with only these entries may be replaced whole
STUDY_FILES = ("study.csv", "study_pairs.csv", "study.png")
#: most episodes per type: the seed search looks at 20,000 seeds, which yield far fewer of the rarest type
MAX_PER_TYPE = 10_000


def collect_episodes(per_type: int, *, start: int = 10_000, limit: int = 20_000, progress: bool = True,
                     client=None, chunk: int = 50):
    """Seeded random episodes (``pi_a`` on odd seeds, ``pi_p`` on even ones, from ``start``),
    classified, until every type has ``per_type`` of them: the first ``per_type`` of each type in
    seed order. With a Dask ``client`` the seeds are rolled out in chunks of ``chunk`` on its
    workers, a wave at a time; the episodes found are the same."""
    from tqdm.auto import tqdm

    from ..parallel import map_tasks

    found = {k: [] for k in EPISODE_TYPES}
    bar = tqdm(total=per_type * len(EPISODE_TYPES), desc="collect episodes", disable=not progress)
    # a wave gives every worker two chunks (here: one chunk), so the search stops soon after the last type is full
    n_workers = 0 if client is None else len(client.scheduler_info(n_workers=-1).get("workers", {}))
    wave = chunk * max(1, 2 * n_workers)
    seed, end = start, start + limit
    while seed < end and not all(len(v) >= per_type for v in found.values()):
        hi = min(seed + wave, end)
        chunks = [(a, min(a + chunk, hi)) for a in range(seed, hi, chunk)]
        for part in map_tasks(_roll_out, chunks, star=True, client=client, desc="roll out", progress=False):
            for kind, ep in part:
                if kind is not None and len(found[kind]) < per_type:
                    found[kind].append(ep)
                    bar.update(1)
        seed = hi
    bar.close()
    return found


def _roll_out(lo: int, hi: int) -> list:
    """``(type, episode)`` for the scenario seeds ``lo..hi-1`` (``(None, None)`` for an episode of no type)."""
    out = []
    for seed in range(lo, hi):
        ep = rollout_seed("pi_a" if seed % 2 else "pi_p", seed)
        kind = classify(ep)
        out.append((kind, ep if kind is not None else None))
    return out


def run_study(per_type: int = 200, *, particles: int = 2000, seed: int = 0, likelihood="pi_meta",
              out: str | os.PathLike | None = None, progress: bool = True, workers: int | None = None,
              scheduler: str | None = None, client=None) -> dict[str, Any]:
    """Run the study; returns the table rows and, if ``out`` is given, writes ``study.csv``,
    ``study_pairs.csv`` and ``study.png`` there (a folder written aside and swapped in whole, so
    an interrupted run leaves an earlier study as it was; ``out`` is checked before the work).

    ``workers`` (a local Dask cluster of that many processes), ``scheduler`` (an existing one) or
    ``client`` spread the rollouts and the inference over processes (:mod:`ppl_publicself.parallel`);
    every episode's SIS seed is ``seed + i`` whatever runs it, so the files are the same bytes."""
    from ..errors import InputError
    from ..output import check_folder_writable
    from ..parallel import check_cluster, client_for, map_tasks

    if not isinstance(per_type, (int, np.integer)) or isinstance(per_type, bool) or not 1 <= per_type <= MAX_PER_TYPE:
        raise InputError("per_type", per_type, f"a whole number of episodes per type from 1 to {MAX_PER_TYPE}")
    workers, scheduler = check_cluster(workers, scheduler)
    if out is not None:
        check_folder_writable(out, "out", known=STUDY_FILES)  # before the work, not after
    from ..policies.likelihood import get_likelihood

    get_likelihood(likelihood)  # an unknown one fails here, before the work (a callable must pickle to reach workers)
    with client_for(workers, scheduler, client, quiet=not progress) as client:
        eps = collect_episodes(per_type, progress=progress, client=client)
        tasks = [(belief, kind, ep, particles, seed + i, likelihood)
                 for belief in ("deterministic", "probabilistic") for kind in EPISODE_TYPES
                 for i, ep in enumerate(eps[kind])]
        # the probabilistic, long episodes first: on a cluster no long task is left to run alone at the end
        cost = [(t[0] == "probabilistic") * 10_000 + len(t[2].actions) for t in tasks]
        done = map_tasks(_study_task, tasks, star=True, client=client, desc="study", progress=progress, cost=cost)
    rows, pairs, retried = [], [], []
    for belief in ("deterministic", "probabilistic"):
        for kind in EPISODE_TYPES:
            xs, ys, ses = [], [], []
            for task, (res, notes) in zip(tasks, done):
                if task[0] != belief or task[1] != kind:
                    continue
                retried += notes
                if res is None:
                    continue
                pub, bt, se_pub, se_bt = res
                xs.append(pub)
                ys.append(bt)
                ses.append(np.sqrt(np.nan_to_num(se_pub) ** 2 + np.nan_to_num(se_bt) ** 2))
                pairs += [(belief, kind, task[2].seed, t, float(a), float(b)) for t, (a, b) in enumerate(zip(pub, bt))]
            x, y = np.concatenate(xs), np.concatenate(ys)
            r = pearson(x, y)
            rows.append({"belief": belief, "type": kind, "episodes": len(xs), "steps": int(len(x)),
                         "pearson_r": r, "mean_abs_diff": float(np.abs(x - y).mean()),
                         "mean_se_diff": float(np.concatenate(ses).mean())})
    result = {"rows": rows, "pairs": pairs, "particles": particles, "per_type": per_type, "retried": retried}
    if out is not None:
        import pandas as pd

        from ..output import output_folder, write_text

        with output_folder(out, "out", known=STUDY_FILES) as stage:
            write_text(stage / "study.csv", pd.DataFrame(rows).to_csv(index=False, float_format="%.4f"))
            pairs_df = pd.DataFrame(pairs, columns=["belief", "type", "seed", "t", "publicself_p_apple", "btom_p_apple"])
            write_text(stage / "study_pairs.csv", pairs_df.to_csv(index=False, float_format="%.5f"))
            scatter(pairs, stage / "study.png")
    return result


def _study_task(belief: str, kind: str, ep, particles: int, seed: int, likelihood: str):
    """One episode of the study: PublicSelf's and BToM's P(apple) and errors (``None`` where an
    engine gave up), and the notes of any rerun."""
    from ..policies.likelihood import get_likelihood

    lik, notes = get_likelihood(likelihood), []
    p_pub = _infer(ep, models.make("publicself", belief=belief, likelihood=lik), particles, seed, notes)
    p_bt = _infer(ep, models.make("btom", belief=belief, likelihood=lik), particles, seed, notes)
    if p_pub is None or p_bt is None:
        return None, notes
    return (p_pub.p_apple, p_bt.p_apple, p_pub.mc_se, p_bt.mc_se), notes


def _infer(ep, spec, particles: int, seed: int, retried: list):
    """Exact for deterministic beliefs; SIS for probabilistic ones. When SIS lost every hypothesis
    that explains some step, it is rerun with 4 times the particles, then exact enumeration is
    tried; if both fail the episode is skipped (``None``). Every such case is recorded in ``retried``."""
    if spec.belief == "deterministic":
        return inference.infer(ep, spec, inference.Enumeration(draws=0))
    try:
        return inference.infer(ep, spec, inference.SIS(particles=particles, seed=seed, draws=0,
                                                                  max_particles=particles))
    except inference.InferenceError as e:
        if "SIS lost" not in str(e):
            raise
    for how, engine in ((f"SIS, {4 * particles} particles", inference.SIS(particles=4 * particles, seed=seed, draws=0,
                                                                                     max_particles=4 * particles)),
                        ("exact", inference.Enumeration(draws=0, max_states=500_000))):
        try:
            post = inference.infer(ep, spec, engine)
            retried.append({"seed": ep.seed, "perspective": spec.perspective, "rerun": how})
            return post
        except inference.InferenceError:
            continue
    retried.append({"seed": ep.seed, "perspective": spec.perspective, "rerun": "skipped"})
    return None


def scatter(pairs, path: Path) -> None:
    """PublicSelf against BToM, one panel per (belief mode, episode type), like the paper's figure 8."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(10, 6.4), sharex=True, sharey=True)
    for i, belief in enumerate(("deterministic", "probabilistic")):
        for j, kind in enumerate(EPISODE_TYPES):
            ax = axes[i, j]
            pts = np.array([(p[4], p[5]) for p in pairs if p[0] == belief and p[1] == kind])
            if len(pts):
                ax.scatter(pts[:, 1], pts[:, 0], s=3, alpha=0.25, color="tab:red")
            ax.plot([0, 1], [0, 1], color="0.5", lw=0.6)
            ax.set_title(f"{kind}, {belief}", fontsize=9)
            if i == 1:
                ax.set_xlabel("BToM: P(apple) (simulated observer)")
            if j == 0:
                ax.set_ylabel("PublicSelf: P(apple)")
    fig.suptitle("Simulated-observer study (not human data)", fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=100)


def study_table_md(rows) -> str:
    """The study's table in Markdown."""
    lines = ["| belief | type | episodes | steps | Pearson r (PublicSelf vs BToM) | mean abs. difference | "
             "mean MC s.e. of the difference |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        se = r.get("mean_se_diff", float("nan"))
        se_txt = "exact" if r["belief"] == "deterministic" else f"{float(se):.4f}"
        ident = " (identity: equal cones)" if r["belief"] == "deterministic" else ""
        lines.append(f"| {r['belief']}{ident} | {r['type']} | {r['episodes']} | {r['steps']} | {float(r['pearson_r']):.3f} | "
                     f"{float(r['mean_abs_diff']):.4f} | {se_txt} |")
    return "\n".join(lines)
