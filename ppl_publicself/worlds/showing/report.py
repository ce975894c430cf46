"""The report and the figure of ``publicself showing`` (:mod:`.study`), from its summary."""

from __future__ import annotations

import numpy as np

from .fit import MODELS, OBSERVERS

__all__ = ["FILE_COLOUR", "report_md", "save_figure", "verdicts"]

#: the learner files' name of each colour
FILE_COLOUR = {"orange": "orange", "purple": "purple", "cyan": "blue"}


def _f(x, nd: int = 3) -> str:
    return "–" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{x:.{nd}f}"


def _word(soph, naive) -> str:
    if soph is None or naive is None or not (np.isfinite(soph) and np.isfinite(naive)):
        return "cannot be compared with"
    return "beats" if soph > naive + 1e-12 else "ties with" if abs(soph - naive) <= 1e-12 else "does not beat"


def verdicts(summary: dict) -> list[str]:
    """Plain sentences: where the sophisticated observer beats the naive one, and where not."""
    ob = summary["observers"]
    out = []
    for cell, e in ob["accuracy"].items():
        if e["naive"] is None:
            continue
        word = _word(e["sophisticated"], e["naive"])
        out.append(f"accuracy, teacher/learner {cell}: the sophisticated observer {word} the naive one "
                   f"({_f(e['sophisticated'])} vs {_f(e['naive'])}; people {_f(e['people'])})")
    for li, e in ob["item_r"].items():
        word = _word(e["sophisticated"], e["naive"])
        out.append(f"per-item r with learners told {li}: the sophisticated observer {word} the naive one "
                   f"({_f(e['sophisticated'])} vs {_f(e['naive'])})")
    for li, e in ob["bernoulli_loglik"].items():
        word = _word(e["sophisticated"], e["naive"])
        out.append(f"Bernoulli log-likelihood of the answers of learners told {li} ({e['n_judgments']}): the "
                   f"sophisticated observer {word} the naive one ({_f(e['sophisticated'], 1)} vs "
                   f"{_f(e['naive'], 1)}; base rate {_f(e['base_rate'], 1)})")
    return out


def _nll_table(nll: dict) -> list[str]:
    """The NLL per demonstration of each model by condition, beside the original's."""
    lines = ["| model | do-demos: NLL ± s.e. | original | show-demos: NLL ± s.e. | original |",
             "|---|---|---|---|---|"]
    for m in MODELS:
        e = nll[m]
        lines.append(f"| {m} | {_f(e['do']['mean'], 2)} ± {_f(e['do']['se'], 2)} | {e['do']['original']:.2f} | "
                     f"{_f(e['show']['mean'], 2)} ± {_f(e['show']['se'], 2)} | {e['show']['original']:.2f} |")
    return lines


def _demonstrator_md(dm: dict) -> list[str]:
    lines = _nll_table(dm["nll_per_demonstration"])
    sh = dm["better_fit_by_own_model"]
    lines += ["", f"Share of show-condition participants better fit by showing (held-out, summed over their "
              f"demonstrations): {_f(sh['show']['share'])} of {sh['show']['n']}; do-condition participants better "
              f"fit by doing: {_f(sh['do']['share'])} of {sh['do']['n']}.",
              f"AUC of the per-demonstration log-likelihood ratio (showing - doing) for telling show- from "
              f"do-demonstrations: {_f(dm['auc_llr_show_vs_do'])}.",
              "Held-out settings chosen (beta over 2^-5..2^5 in half powers; showing's lambda over "
              f"{', '.join(f'{x:g}' for x in dm['lam_grid'])}): doing beta "
              f"{', '.join(_f(b, 3) for _, b in dm['held_out_lam_beta']['doing'])}; showing (lambda, beta) "
              f"{', '.join(f'({lam:g}, {_f(b, 3)})' for lam, b in dm['held_out_lam_beta']['showing'])}."]
    ctl = dm.get("discount_control")
    if ctl is not None:
        n, r = ctl["nll_per_demonstration"], ctl["mean_llr_showing_minus_control"]
        lines += ["", f"Control: the doing model planning with the showing actor's discount ({ctl['discount']:g}; the "
                  f"showing actor without its belief term), held out the same way: NLL {_f(n['do']['mean'], 2)} ± "
                  f"{_f(n['do']['se'], 2)} on do-demos and {_f(n['show']['mean'], 2)} ± {_f(n['show']['se'], 2)} on "
                  f"show-demos. The belief term alone (showing - control) changes the log-likelihood per demonstration "
                  f"by {_f(r['do'], 2)} on do-demos and {_f(r['show'], 2)} on show-demos; the AUC of that ratio for "
                  f"telling show- from do-demonstrations is {_f(ctl['auc_llr_show_vs_do'])}."]
    orig = dm.get("at_original_settings")
    if orig is not None:
        st, sh = orig["settings"], orig["better_fit_by_own_model"]
        lines += ["", f"At the original's fixed settings (nothing fitted: doing beta {st['doing']['beta']:g}; showing "
                  f"lambda {st['showing']['lam']:g}, beta {st['showing']['beta']:g}):", "",
                  *_nll_table(orig["nll_per_demonstration"])]
        lines += ["", f"There, show-condition participants better fit by showing: {_f(sh['show']['share'])} of "
                  f"{sh['show']['n']}; do-condition participants better fit by doing: {_f(sh['do']['share'])} of "
                  f"{sh['do']['n']}; AUC of the log-likelihood ratio for telling show- from do-demonstrations: "
                  f"{_f(orig['auc_llr_show_vs_do'])}."]
    return lines


_STAT_NAMES = {"steps": "steps", "prop_safe": "prop. on safe tiles", "dangerous_entries": "dangerous entries",
               "revisits": "revisits", "any_revisit": "P(any revisit)", "safe_touched": "safe colours touched / n_safe"}


def _simulated_md(sim: dict) -> list[str]:
    stats = sim["stats"]
    header = ["| teachers | " + " | ".join(_STAT_NAMES[k] for k in stats) + " |", "|---" * (len(stats) + 1) + "|"]
    cells = lambda t: " | ".join(f"{_f(t[k][0], 2)} [{_f(t[k][1], 2)}, {_f(t[k][2], 2)}]" for k in stats)  # noqa: E731

    def actors(block):
        st = block["settings"]
        return [f"| doing actor (beta {_f(st['doing']['beta'])}) | {cells(block['models']['doing'])} |",
                f"| showing actor (lambda {st['showing']['lam']:g}, beta {_f(st['showing']['beta'])}) | "
                f"{cells(block['models']['showing'])} |"]

    def directions(block):
        d = block["directions"]
        same = [k for k in d if d[k]["same"]]
        return ("Show minus do, people against models: " + "; ".join(
            f"{_STAT_NAMES[k]} {d[k]['people']:+.2f} vs {d[k]['models']:+.2f}"
            f" ({'same direction' if d[k]['same'] else 'not the same direction'})" for k in d)
            + f". The models reproduce {len(same)} of the {len(d)} directions.")

    lines = [*header, f"| people, do | {cells(sim['people']['do'])} |", f"| people, show | {cells(sim['people']['show'])} |",
             *actors(sim)]
    lines += ["", f"{sim['n_simulated_per_model']} simulated teachers per model, each demonstrating every rf once, at the "
              f"settings fitted on people; means within teacher, then across teachers, 95% bootstrap intervals "
              f"over teachers (people: the demonstrations used). Demonstrations stopped before the goal: "
              f"{', '.join(f'{m} {n}' for m, n in sim['not_reached'].items())}.", directions(sim)]
    orig = sim.get("at_original_settings")
    if orig is not None:
        lines += ["", "At the original's fixed simulation settings (the data README's Model_Simulations; nothing "
                  "fitted or chosen here), the same number of teachers:", "", *header, *actors(orig), "",
                  "Demonstrations stopped before the goal: "
                  f"{', '.join(f'{m} {n}' for m, n in orig['not_reached'].items())}. " + directions(orig)]
    return lines


def _observer_md(ob: dict) -> list[str]:
    lines = [f"Naive observer: a doing teacher at beta {_f(ob['naive']['beta'])} (the doing model's fit on the "
             f"do-demonstrations); sophisticated: a showing teacher at lambda {ob['sophisticated']['lam']:g}, beta "
             f"{_f(ob['sophisticated']['beta'])} (the showing model's fit on the show-demonstrations). "
             "Accuracy = share of judgments where the model's final P(safe) is on the correct side of .5 "
             "(a model's is the same for both learner instructions: each demonstration was judged under both).",
             "",
             "| teacher / learner | people | people (README) | naive | sophisticated | naive P(correct) | "
             "sophisticated P(correct) |", "|---|---|---|---|---|---|---|"]
    for cell, e in ob["accuracy"].items():
        lines.append(f"| {cell} | {_f(e['people'])} | {e['people_readme']:.3f} | {_f(e['naive'])} | "
                     f"{_f(e['sophisticated'])} | {_f(e['naive_p_correct'])} | {_f(e['sophisticated_p_correct'])} |")
    lines += ["", "| learners told | items | r naive | r sophisticated | loglik naive | loglik sophisticated | "
              "loglik base rate |", "|---|---|---|---|---|---|---|"]
    for li in ("doing", "showing"):
        r, ll = ob["item_r"][li], ob["bernoulli_loglik"][li]
        lines.append(f"| {li} | {r['n_items']} | {_f(r['naive'])} | {_f(r['sophisticated'])} | "
                     f"{_f(ll['naive'], 1)} | {_f(ll['sophisticated'], 1)} | {_f(ll['base_rate'], 1)} |")
    return lines


def report_md(summary: dict) -> str:
    """The Markdown report of a run."""
    st = summary["showing_settings"]
    lines = [f"# Showing vs doing (Ho et al. 2016, 2018): {summary['n_demonstrations']} demonstrations of "
             f"{summary['n_participants']} teachers", "",
             f"Showing actor: lambda in {', '.join(f'{x:g}' for x in st['lam'])}, observer's doing beta "
             f"{_f(st['observer_beta'])}, discount {st['discount']}, exact search {st['horizon']} moves deep "
             f"(|Q_H - Q| <= {', '.join(_f(b, 2) for b in summary['search_error_bound'])} by lambda; beyond the "
             "horizon the task value alone); its lambda and beta and the doing model's beta fitted by "
             "leave-one-participant-out cross-validation.", "", "## Demonstrators (held-out NLL per demonstration)",
             "", *_demonstrator_md(summary["demonstrators"]), "",
             *(["## Simulated demonstrations (the data README's table a)", "", *_simulated_md(summary["simulated"]), ""]
               if summary.get("simulated") else []),
             "## Observers", "",
             *_observer_md(summary["observers"]), "", "## Sophisticated vs naive observer", "",
             *[f"- {v}" for v in verdicts(summary)], "",
             f"Run time {summary['timing_s']['total']:.0f} s (showing actor "
             f"{summary['timing_s']['showing_actor']:.0f} s)."]
    return "\n".join(lines) + "\n"


def save_figure(summary: dict, rows: list[dict], jrows: list[dict], judgments, path) -> None:
    """Panels: held-out NLL per demonstration (model x condition, the original's as dots); the same
    at the original's fixed settings, where the original's numbers are like for like (when the
    summary has them); and per item P(safe) of each observer against the share of learners
    answering safe."""
    from ...reporting import pyplot
    from ...world.render import save_figure as save

    plt = pyplot()
    orig = summary["demonstrators"].get("at_original_settings")
    fig, axes = plt.subplots(1, 3 if orig else 2, figsize=(15 if orig else 10, 4))
    a2 = axes[-1]

    def bars(ax, nll, ylabel):
        for k, m in enumerate(MODELS):
            x = np.arange(2) + (k - 0.5) * 0.38
            ax.bar(x, [nll[m][c]["mean"] or 0 for c in ("do", "show")], 0.36, label=m,
                   yerr=[nll[m][c]["se"] or 0 for c in ("do", "show")])
            ax.plot(x, [nll[m][c]["original"] for c in ("do", "show")], "ko", ms=5,
                    label="original" if k == 0 else None)
        ax.set_xticks([0, 1], ["do-demonstrations", "show-demonstrations"])
        ax.set_ylabel(ylabel)
        ax.legend()

    bars(axes[0], summary["demonstrators"]["nll_per_demonstration"], "held-out NLL per demonstration")
    axes[0].set_title("temperatures fitted by leave-one-participant-out cross-validation", fontsize=9)
    if orig:
        st = orig["settings"]
        bars(axes[1], orig["nll_per_demonstration"], "NLL per demonstration, nothing fitted")
        axes[1].set_title(f"the original's settings (doing beta {st['doing']['beta']:g}; showing lambda "
                          f"{st['showing']['lam']:g}, beta {st['showing']['beta']:g})", fontsize=9)
    share: dict = {}
    for j in judgments:
        share.setdefault(("s_" + j.teacher[1:], j.rf, FILE_COLOUR[j.colour]), []).append(j.safe)
    for o in OBSERVERS:
        pts = [(r["p_safe"], np.mean(share[(r["teacher_id"], r["rf"], r["color"])])) for r in jrows
               if r["model"] == o and (r["teacher_id"], r["rf"], r["color"]) in share]
        if pts:
            p, h = np.array(pts).T
            a2.scatter(p, h + np.random.default_rng(0).uniform(-0.02, 0.02, len(h)), s=6, alpha=0.4, label=o)
    a2.set_xlabel("observer's P(colour safe)")
    a2.set_ylabel("share of learners answering safe (jittered)")
    a2.legend()
    fig.tight_layout()
    save(fig, path)
