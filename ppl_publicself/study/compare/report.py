"""Writing a comparison folder: its tables, figures and report."""

from __future__ import annotations

from pathlib import Path

from ...reporting import markdown_to_html
from . import figures as _figures
from .tables import fmt
from .variants import LABELS, Variant

__all__ = ["write_comparison", "report_markdown"]


def write_comparison(out: Path, res, df, eps, cache, variants, settings, figures: bool) -> None:
    """Write the files of the comparison result ``res`` into the folder ``out`` (figures too, with
    ``figures``): the tables, ``report.md`` and ``report.html``."""
    import pandas as pd

    from ...output import write_json, write_text

    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "summary.json", res["summary"])
    rank = pd.DataFrame(res["ranking"])
    rank["identical_to"] = rank["identical_to"].map("; ".join)
    rank.insert(0, "data", res["data"]["data"])
    write_text(out / "ranking.csv", rank.to_csv(index=False, float_format="%.6g"))
    write_text(out / "aligned.csv", res["aligned"].to_csv(index=False, float_format="%.6g"))
    write_text(out / "exclusions.csv", res["exclusions"].to_csv(index=False, float_format="%.6g"))
    write_text(out / "participants.csv", res["per_participant"].assign(data=res["data"]["data"]).to_csv(
        index=False, float_format="%.6g"))
    write_json(out / "reliability.json", {"data": res["data"]["data"], **res["reliability"]})
    if res["fit"] is not None:
        write_json(out / "fit.json", {"data": res["data"]["data"], **res["fit"]})
    figs = []
    if figures:
        (out / "figures").mkdir(exist_ok=True)
        tag = " (SYNTHETIC participants, not human data)" if res["data"]["data"] == "synthetic" else \
            "" if res["data"]["data"] == "experiment" else f" (data: {res['data']['data']})"
        _figures.scatter(df, res["aligned"], variants, out / "figures" / "scatter.png", tag)
        figs.append(("Model against answers, each dot one participant-step (the paper's figure 8; default settings)",
                     "figures/scatter.png"))
        for name in sorted(set(df["episode"])):
            _figures.steps_figure(name, eps[name], df, cache, variants, settings, out / "figures" / f"steps_{name}.png", tag)
            figs.append((f"{name}: mean and SD of the answers per step against the model curves (default settings)",
                         f"figures/steps_{name}.png"))
        _figures.ranking_figure(res, out / "figures" / "ranking.png", tag)
        figs.append(("Ranking", "figures/ranking.png"))
    text = report_markdown(res, df, figs)
    write_text(out / "report.md", text)
    title = "Model comparison" + (" (SYNTHETIC participants)" if res["data"]["data"] == "synthetic" else "")
    write_text(out / "report.html", markdown_to_html(text, title=title))


def _grid_text(grid) -> str:
    return ", ".join(k + " in {" + ", ".join(f"{x:g}" for x in v) + "}" for k, v in grid.items())


def report_markdown(res, df, figs) -> str:
    """The report (``report.md``) of the comparison result ``res`` (:func:`~.run.compare_into`) on
    the analysed judgments ``df``; ``figs`` are (caption, path) of the figures written."""
    md = _head_md(res, df) + _ranking_md(res) + _reliability_md(res)
    md += ["", "## Pearson r per episode type and per episode (default settings)", ""] + _groups_md(res, "default", "r")
    md += ["", "r is n/a where the model's curve is constant over the group (e.g. even odds throughout a blind "
               "episode): a correlation is undefined there. Where a curve barely moves (an episode whose P(apple) "
               "stays near 0 or 1 throughout) r is small whatever the fit, for want of variance to correlate; the mean "
               "squared error of the ranking, and the pooled r, do not have that weakness."]
    if res["fit"] is not None:
        md += _fit_md(res)
    md += _participants_md(res) + _exclusions_md(res)
    if res["notes"]:
        md += ["", "## Notes", ""] + [f"* {n}" for n in res["notes"]]
    if figs:
        md += ["", "## Figures", ""]
        for cap, path in figs:
            md += [f"### {cap}", "", f"![{cap}]({path})", ""]
    return "\n".join(md)


def _head_md(res, df) -> list[str]:
    """The title, where the data came from and the settings of the run."""
    lab = res["data"]
    syn = lab["data"] == "synthetic"
    s = res["settings"]
    title = "# Model comparison" + (" on SYNTHETIC participants (not human data)" if syn else "")
    md = [title, ""]
    if syn:
        md += ["**These judgments are synthetic**: every row of the input is labelled `source = synthetic` (drawn "
               "from a model by `ppl_publicself.study.synthetic`). Nothing here is evidence about people.", ""]
    elif lab["data"] == "mixed":
        md += [f"**Mixed sources**: {lab['text']}.", ""]
    md += [f"Data: {lab['text']}; {len(set(df['participant']))} participants analysed, {len(df)} answers on "
           f"{len(set(df['episode']))} episodes.",
           "",
           f"Models at rationality {s.rationality:g}, prior P(apple) {s.prior_apple:g}, p_detect {s.p_detect:g}, "
           f"q_away {s.q_away:g} (likelihood {res['likelihood']}); deterministic beliefs exact, probabilistic ones by "
           f"SIS with {res['particles']} particles (seed {res['seed']}). Pearson r over participant-steps, 95% "
           f"percentile bootstrap intervals over participants ({res['bootstrap']} resamples, seed {res['seed']}). "
           f"Wall time {res['wall_time_s']:.0f} s.", ""]
    return md


def _ranking_md(res) -> list[str]:
    """The ranking at the default settings."""
    md = ["## Ranking (default settings)", "",
          "By pooled r over every participant-step. `r (mean curve)` is r with the people's mean answer per "
          "episode-step, to be read against the split-half reliability below (its noise ceiling). Variants with "
          "identical curves share a rank.", "",
          "| rank | model | r | 95% CI | n | mean sq. error | r (mean curve) | max MC s.e. | identical curve |",
          "|---|---|---|---|---|---|---|---|---|"]
    for r in res["ranking"]:
        md.append(f"| {r['rank']} | {r['label']} | {fmt(r['r'])} | {fmt(r['ci_low'])} .. {fmt(r['ci_high'])} | {r['n']} | "
                  f"{fmt(r['mse'], 4)} | {fmt(r['r_mean_curve'])} | {fmt(r['max_mc_se'], 4)} | "
                  f"{', '.join(r['identical_to']) or '-'} |")
    if any(r["identical_to"] for r in res["ranking"]):
        md += ["", "Identical curves are an identity of the models, not a finding: with the observer's assumed cone "
                   "equal to the true one, deterministic PublicSelf and BToM attribute the same knowledge."]
    return md


def _reliability_md(res) -> list[str]:
    """The people's split-half reliability (the noise ceiling)."""
    md = ["", "## Reliability of the people (noise ceiling)", "",
          f"Split-half reliability of the mean curve: random halves of the participants ({res['splits']} splits, "
          "seed as above), r between the halves' mean answers per episode-step, Spearman-Brown corrected.", "",
          "| episodes | reliability | 2.5% .. 97.5% over splits | uncorrected half r | participants |", "|---|---|---|---|---|"]
    for k, v in res["reliability"].items():
        md.append(f"| {k} | {fmt(v['reliability'])} | {fmt(v['low'])} .. {fmt(v['high'])} | {fmt(v['r_half'])} | "
                  f"{v['participants']} |")
    return md


def _groups_md(res, settings: str, r_name: str) -> list[str]:
    """r per episode type and per episode of the summary rows at ``settings`` (a table)."""
    md = [f"| model | type | episode | {r_name} | 95% CI | n |", "|---|---|---|---|---|---|"]
    for r in res["summary"]:
        if r["settings"] == settings and r["type"] != "all":
            md.append(f"| {LABELS.get(r['model'], r['model'])} ({r['belief']}) | {r['type']} | {r['episode'] or '(all)'} | "
                      f"{fmt(r['r'])} | {fmt(r['ci_low'])} .. {fmt(r['ci_high'])} | {r['n']} |")
    return md


def _fit_md(res) -> list[str]:
    """The held-out fit: its ranking, the settings chosen per fold, and r per group."""
    fr = res["fit"]
    md = ["", "## Fitted settings, held out (leave one episode out)", "",
          f"Grid: {_grid_text(fr['grid'])}; "
          f"score: {'mean squared error' if fr['score'] == 'mse' else 'pooled r'} on the other episodes. Every "
          "figure below is for episodes the settings were not chosen on.", "",
          "| rank | model | held-out r | 95% CI | held-out mean sq. error | settings chosen per held-out episode |",
          "|---|---|---|---|---|---|"]
    for r in fr["ranking"]:
        v = fr["variants"][f"{r['model']}/{r['belief']}"]
        texts = [", ".join(f"{k} {f['settings'][k]:g}" for k in fr["grid"] if k in f["settings"]) for f in v["folds"]]
        chosen = f"every fold: {texts[0]}" if len(set(texts)) == 1 else \
            "; ".join(f"{f['held_out']}: {t}" for f, t in zip(v["folds"], texts))
        md.append(f"| {r['rank']} | {r['label']} | {fmt(r['r'])} | {fmt(r['ci_low'])} .. {fmt(r['ci_high'])} | "
                  f"{fmt(r['mse'], 4)} | {chosen} |")
    return md + [""] + _groups_md(res, "held-out fit", "held-out r")


def _participants_md(res) -> list[str]:
    """r of each participant against each variant (nothing without participants)."""
    pp = res["per_participant"]
    if not len(pp):
        return []
    labels = {(v.split("/")[0], v.split("/")[1]): Variant(*v.split("/")).label for v in res["variants"]}
    md = ["", "## Each participant (default settings)", "",
          "Pearson r of each analysed participant's answers (all episodes pooled) against each variant.", "",
          "| participant | " + " | ".join(labels.values()) + " |", "|---|" + "---|" * len(labels)]
    table = pp.pivot(index="participant", columns=["model", "belief"], values="r")
    for pid, row in table.iterrows():
        md.append(f"| {pid} | " + " | ".join(fmt(row[k]) for k in labels) + " |")
    return md


def _exclusions_md(res) -> list[str]:
    """The exclusion rule, the pre-action steps and every participant's verdict."""
    md = ["", "## Exclusions", "",
          (f"The exclusion rule is **on**: a participant whose mean |p - 0.5| over the answers given before the "
           f"observer sees any action exceeds {res['exclude_threshold']:g} is excluded (the ideal answer there is "
           "0.5; the paper excluded two participants who read the intention from the spawn point). "
           if res["exclude"] else "The exclusion rule is **off** (`--no-exclude`); what it would have done is shown. ")
          + "Pre-action steps per episode: " + ", ".join(f"{k} 0..{v - 1}" if v else f"{k} none"
                                                         for k, v in res["pre_action_steps"].items()) + ".",
          "", f"Excluded: {', '.join(res['excluded']) or 'nobody'}.", "",
          "Every rule: before any action (above), speeding (a median reaction time below "
          f"{res.get('min_rt_ms', 0):g} ms; 0 is off), and from the session events (`--sessions`) a failed "
          "comprehension check or attention check. Participants each rule fires for: "
          + ", ".join(f"{k} {v}" for k, v in res.get("excluded_by_rule", {}).items()) + ".", "",
          "| participant | answers | pre-action answers | mean abs(p - 0.5) there | median rt (ms) | comprehension | "
          "attention checks | verdict |", "|---|---|---|---|---|---|---|---|"]
    for _, r in res["exclusions"].iterrows():
        md.append(f"| {r['participant']} | {r['answers']} | {r['pre_action_answers']} | {fmt(r['mean_abs_dev'])} | "
                  f"{fmt(r['median_rt_ms'], 0)} | {r['comprehension']} | {r['catch']} | {r['reason']} |")
    return md
