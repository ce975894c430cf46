"""``publicself showing``: the doing and showing models against Ho et al.'s people, end to end.

    publicself showing --data path/to/ho2016 --out showing/

:func:`run_showing` scores the demonstration phase (:mod:`.fit`), writes

* ``demonstrations.csv``: per demonstration and model (``doing``, ``showing``), the held-out
  log-likelihood (leave-one-participant-out ``beta``) and the number of actions;
* ``judgments.csv``: per demonstration, colour and observer (``naive``, ``sophisticated``),
  P(colour safe) after the demonstration (ids and colour names as in ``learning_responses.csv``);
* ``summary.json`` (strict JSON), ``report.md`` and ``showing.png`` (:mod:`.report`).

The observers' settings are fitted on the demonstrations, never on the judgments: the naive
observer assumes a doing teacher at the doing model's ``beta`` fitted on the do-condition
demonstrations, the sophisticated one a showing teacher at the showing model's ``lam`` and
``beta`` fitted on the show-condition ones.
"""

from __future__ import annotations

import copy
import csv
import io
import time

import numpy as np

from ...output import output_folder, write_json, write_text
from ...stats import pearson
from .fit import BETAS, LAMS, MODELS, OBSERVERS, discount_control, full_fits, held_out, observer_p_safe, score_demos
from .grid import COLOURS, rf_safe
from .planning import TEMP_008_BETA
from .report import FILE_COLOUR, report_md, save_figure
from .showing import ShowingSettings

__all__ = ["FILES", "ANCHORS", "ORIGINAL_SETTINGS", "PEOPLE_ACCURACY", "run_showing", "select_demos",
           "demonstrator_summary", "original_settings_summary", "observer_summary", "simulated_summary"]

FILES = ("demonstrations.csv", "judgments.csv", "summary.json", "report.md", "showing.png")
#: the original's mean NLL per demonstration (doing: the authors' code re-run; showing: as reported)
ANCHORS = {"doing": {"do": 21.11, "show": 43.00}, "showing": {"do": 28.08, "show": 26.93}}
#: the original's fixed model settings (the data README: Model_Simulations' doing softmax temperature 0.08,
#: i.e. beta 12.5, at the task's discount 0.99; showing: belief reward 50 x the change in P(true rf), action
#: temperature 1, the observer's doing temperature 3 and discount 0.9, as :class:`ShowingSettings`' defaults)
ORIGINAL_SETTINGS = {"doing": {"lam": None, "beta": TEMP_008_BETA}, "showing": {"lam": 50.0, "beta": 1.0}}
#: people's accuracy by teacher x learner instruction (the data README's table b)
PEOPLE_ACCURACY = {"doing/doing": 0.708, "doing/showing": 0.723, "showing/doing": 0.765, "showing/showing": 0.791}
CLIP = 1e-3


def select_demos(data, participants: int | None = None) -> list:
    """The demonstration-phase episodes, of the first ``participants`` teachers of each
    condition (by id number) when given, else of all."""
    demos = [d for d in data.demonstrations if d.phase == "demonstration"]
    if participants is None:
        return demos
    keep = set()
    for cond in ("do", "show"):
        ids = sorted({d.participant for d in demos if d.cond == cond}, key=lambda p: int(p[1:]))
        keep |= set(ids[:participants])
    return [d for d in demos if d.participant in keep]


def _csv(rows: list[dict], cols) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(cols), extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def _auc(pos: np.ndarray, neg: np.ndarray) -> float:
    """P(a positive's score > a negative's), ties half (the Mann-Whitney AUC)."""
    if not len(pos) or not len(neg):
        return float("nan")
    d = pos[:, None] - neg[None, :]
    return float((d > 0).mean() + 0.5 * (d == 0).mean())


def _nll(rows: list[dict]) -> dict:
    """Mean negative log-likelihood of ``rows`` (held-out demonstrations), their count and standard error."""
    v = np.array([-r["loglik"] for r in rows])
    return {"mean": float(v.mean()) if len(v) else None, "n": int(len(v)),
            "se": float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else None}


def demonstrator_summary(rows: list[dict], fits: dict) -> dict:
    """Mean held-out NLL per demonstration (model x condition) beside the original's, the share of
    each condition's participants better fit by its own model, and the AUC of the per-demo
    log-likelihood ratio (showing - doing) for telling show- from do-demonstrations."""
    nll = {}
    for m in MODELS:
        nll[m] = {}
        for c in ("do", "show"):
            nll[m][c] = {**_nll([r for r in rows if r["model"] == m and r["cond"] == c]), "original": ANCHORS[m][c]}
    ll = {(r["participant"], r["rf"], r["model"]): r for r in rows}
    demos = sorted({(r["participant"], r["rf"], r["cond"]) for r in rows})
    llr = {c: np.array([ll[(p, rf, "showing")]["loglik"] - ll[(p, rf, "doing")]["loglik"]
                        for p, rf, cc in demos if cc == c]) for c in ("do", "show")}
    share = {}
    for c, own in (("show", "showing"), ("do", "doing")):
        parts = sorted({p for p, _, cc in demos if cc == c})
        tot = {p: {m: sum(r["loglik"] for r in rows if r["participant"] == p and r["model"] == m) for m in MODELS}
               for p in parts}
        other = "doing" if own == "showing" else "showing"
        share[c] = {"own_model": own, "n": len(parts),
                    "share": float(np.mean([tot[p][own] > tot[p][other] for p in parts])) if parts else None}
    betas = {m: sorted({(r["lam"] or 0.0, r["beta"]) for r in rows if r["model"] == m}) for m in MODELS}
    return {"nll_per_demonstration": nll, "better_fit_by_own_model": share,
            "auc_llr_show_vs_do": _auc(llr["show"], llr["do"]),
            "beta_grid": list(BETAS), "lam_grid": list(LAMS),
            "held_out_lam_beta": betas, "fitted_on_all": fits}


def original_settings_summary(scores) -> dict | None:
    """Both models at the original's fixed settings (:data:`ORIGINAL_SETTINGS`, nothing fitted):
    mean NLL per demonstration by condition beside the original's (the doing model's are the
    authors' code re-run, so the doing row checks the pipeline against it), the share of each
    condition's participants better fit by its own model, and the AUC of the per-demonstration
    log-likelihood ratio. ``None`` when the scores lack the original's belief weight."""
    from .fit import loglik

    lam = ORIGINAL_SETTINGS["showing"]["lam"]
    if not scores or lam not in scores[0].showing_q:
        return None
    rows = []
    for sc in scores:
        d = sc.demo
        for m in MODELS:
            q = sc.doing_q if m == "doing" else sc.showing_q[lam]
            rows.append({"participant": d.participant, "cond": d.cond, "rf": d.rf, "model": m,
                         "loglik": loglik(q[:, sc.r, :], sc.actions, ORIGINAL_SETTINGS[m]["beta"]),
                         **ORIGINAL_SETTINGS[m]})
    out = demonstrator_summary(rows, {})
    return {"settings": copy.deepcopy(ORIGINAL_SETTINGS), "nll_per_demonstration": out["nll_per_demonstration"],
            "better_fit_by_own_model": out["better_fit_by_own_model"], "auc_llr_show_vs_do": out["auc_llr_show_vs_do"]}


def control_summary(rows: list[dict], control: list[dict], discount: float) -> dict:
    """The doing model at the showing actor's discount (held out the same way): its NLL per
    demonstration by condition, and the showing model against it (mean log-likelihood ratio by
    condition, the AUC of that ratio for telling show- from do-demonstrations), so that what the
    belief term adds is apart from what the shorter horizon of a 0.9 discount adds."""
    show = {(r["participant"], r["rf"]): r for r in rows if r["model"] == "showing"}
    out = {"discount": discount, "nll_per_demonstration": {}, "mean_llr_showing_minus_control": {}}
    llr = {}
    for c in ("do", "show"):
        sel = [r for r in control if r["cond"] == c]
        out["nll_per_demonstration"][c] = _nll(sel)
        llr[c] = np.array([show[(r["participant"], r["rf"])]["loglik"] - r["loglik"] for r in sel])
        out["mean_llr_showing_minus_control"][c] = float(llr[c].mean()) if len(sel) else None
    out["auc_llr_show_vs_do"] = _auc(llr["show"], llr["do"])
    return out


def _judgment_rows(scores, p_safe: dict) -> tuple[list[dict], dict]:
    """The rows of ``judgments.csv`` and ``{(teacher, rf, colour): {observer: p}}``."""
    rows, lookup = [], {}
    for i, sc in enumerate(scores):
        d = sc.demo
        for j, colour in enumerate(COLOURS):
            lookup[(d.participant, d.rf, colour)] = {o: float(p_safe[o][i, j]) for o in OBSERVERS}
            for o in OBSERVERS:
                rows.append({"teacher_id": "s_" + d.participant[1:], "rf": d.rf, "color": FILE_COLOUR[colour],
                             "model": o, "p_safe": float(p_safe[o][i, j])})
    return rows, lookup


def _correct(p: float, truth: bool) -> float:
    return 0.5 if p == 0.5 else float((p > 0.5) == truth)


def _cells(js, lookup) -> dict:
    """Accuracy (model's side of .5; people's answers) and the models' mean P(correct), by cell."""
    acc = {}
    for ti in ("doing", "showing"):
        for li in ("doing", "showing"):
            cell = [j for j in js if j.teacher_inst == ti and j.learner_inst == li]
            truth = [rf_safe(j.rf)[COLOURS.index(j.colour)] for j in cell]
            entry = {"n_judgments": len(cell), "people": float(np.mean([j.safe == t for j, t in zip(cell, truth)]))
                     if cell else None, "people_readme": PEOPLE_ACCURACY[f"{ti}/{li}"]}
            for o in OBSERVERS:
                ps = [lookup[(j.teacher, j.rf, j.colour)][o] for j in cell]
                entry[o] = float(np.mean([_correct(p, t) for p, t in zip(ps, truth)])) if cell else None
                entry[f"{o}_p_correct"] = float(np.mean([p if t else 1 - p for p, t in zip(ps, truth)])) \
                    if cell else None
            acc[f"{ti}/{li}"] = entry
    return acc


def observer_summary(judgments, lookup: dict) -> dict:
    """Accuracy by teacher x learner instruction, per-item Pearson r of P(safe) with the share of
    learners answering safe (per learner instruction), and the Bernoulli log-likelihood of the
    answers (P clipped to [1e-3, 1 - 1e-3]; a base rate, P(safe) = the answers' share, beside)."""
    js = [j for j in judgments if (j.teacher, j.rf, j.colour) in lookup]
    out = {"accuracy": _cells(js, lookup), "item_r": {}, "bernoulli_loglik": {}}
    for li in ("doing", "showing", "all"):
        sel = [j for j in js if li == "all" or j.learner_inst == li]
        items: dict = {}
        for j in sel:
            items.setdefault((j.teacher, j.rf, j.colour), []).append(j.safe)
        keys = sorted(items)
        human = np.array([np.mean(items[k]) for k in keys])
        answers = np.array([j.safe for j in sel], float)
        ll = {"n_judgments": len(sel)}
        if li != "all":
            out["item_r"][li] = {"n_items": len(keys), **{o: pearson([lookup[k][o] for k in keys], human)
                                                          for o in OBSERVERS}}
        for o in OBSERVERS + ("base_rate",):
            p = np.full(len(sel), answers.mean()) if o == "base_rate" else \
                np.array([lookup[(j.teacher, j.rf, j.colour)][o] for j in sel])
            p = np.clip(p, CLIP, 1 - CLIP)
            ll[o] = float(np.sum(answers * np.log(p) + (1 - answers) * np.log(1 - p)))
        out["bernoulli_loglik"][li] = ll
    return out


def _directions(people: dict, models: dict) -> dict:
    """Per statistic of table (a): people's show-minus-do difference, the models' (showing actor
    minus doing actor), and whether they have the same sign."""
    out = {}
    for k in ("steps", "prop_safe", "revisits", "safe_touched"):
        dp = people["show"][k][0] - people["do"][k][0]
        dm = models["showing"][k][0] - models["doing"][k][0]
        out[k] = {"people": dp, "models": dm, "same": bool(np.sign(dp) == np.sign(dm) and dp != 0)}
    return out


def simulated_summary(data, demos, settings: ShowingSettings, naive: dict, soph: dict, n: int, seed: int = 0,
                      progress: bool = True) -> dict:
    """People's table (a) (the demonstrations used), and that of ``n`` simulated teachers per
    model at two settings, with the direction of every show-vs-do difference: the settings fitted
    on people (doing: its beta on the do-demonstrations; showing: its lambda and beta on the
    show-demonstrations), and the original's fixed simulation settings (:data:`ORIGINAL_SETTINGS`,
    stated before the data: nothing is chosen here)."""
    from dataclasses import replace

    from .fit import PolicyCache
    from .showing import ShowingActor
    from .simulate import STATS, demo_stats, simulate, table_a

    g = data.grid
    people = {c: table_a([{"participant": d.participant, **demo_stats(g, d.rf, d.state_indices(g), d.action_indices())}
                          for d in demos if d.cond == c], seed=seed) for c in ("do", "show")}

    def pair(doing_beta, lam, beta):
        sims = {"doing": simulate(g, "doing", beta=doing_beta, n_participants=n, seed=seed, progress=progress),
                "showing": simulate(g, "showing", beta=beta, n_participants=n, seed=seed, progress=progress,
                                    showing_actor=PolicyCache(ShowingActor(g, replace(settings, lam=lam))))}
        models = {m: table_a(r, seed=seed) for m, r in sims.items()}
        return {"settings": {"doing": {"beta": doing_beta}, "showing": {"lam": lam, "beta": beta}}, "models": models,
                "not_reached": {m: int(sum(not r["reached"] for r in rs)) for m, rs in sims.items()},
                "directions": _directions(people, models)}

    fitted = pair(naive["beta"], soph["lam"], soph["beta"])
    o = ORIGINAL_SETTINGS
    original = pair(o["doing"]["beta"], o["showing"]["lam"], o["showing"]["beta"])
    return {"n_simulated_per_model": n, "stats": list(STATS), "people": people, **fitted,
            "at_original_settings": original}


def run_showing(data, out, *, participants: int | None = None, horizon: int = 6, lams=LAMS, simulated: int = 10,
                progress: bool = True, command: str = "publicself showing", workers: int | None = None,
                scheduler: str | None = None) -> dict:
    """Everything above for the loaded ``data``, written into the folder ``out`` (swapped in
    whole); returns the summary. ``simulated``: simulated teachers per model for table (a).
    ``workers`` / ``scheduler``: the showing actor's search (:func:`~.fit.score_demos`) on a
    local Dask cluster or an existing one; the files are the same bytes (but the timings)."""
    t0 = time.time()
    settings = ShowingSettings(horizon=horizon)
    demos = select_demos(data, participants)
    scores = score_demos(data.grid, demos, settings, lams=lams, progress=progress, workers=workers,
                         scheduler=scheduler)
    t_actor = time.time() - t0
    rows = held_out(scores)
    control = held_out(scores, models=discount_control(data.grid, scores, settings.discount))
    fits = full_fits(scores)
    naive = fits["doing"].get("do", fits["doing"]["all"])
    soph = fits["showing"].get("show", fits["showing"]["all"])
    p_safe = observer_p_safe(data.grid, scores, naive, soph, progress=progress)
    jrows, lookup = _judgment_rows(scores, p_safe)
    summary = {"command": command, "n_demonstrations": len(scores),
               "n_participants": len({sc.demo.participant for sc in scores}),
               "showing_settings": {**settings.__dict__, "lam": list(lams)},
               "search_error_bound": [lam * settings.discount ** horizon for lam in lams],
               "demonstrators": {**demonstrator_summary(rows, fits),
                                 "discount_control": control_summary(rows, control, settings.discount),
                                 "at_original_settings": original_settings_summary(scores)},
               "observers": {"naive": naive, "sophisticated": soph,
                             **observer_summary(data.judgments, lookup)},
               "simulated": simulated_summary(data, demos, settings, naive, soph, simulated, progress=progress)
               if simulated else None,
               "timing_s": {"showing_actor": t_actor, "total": time.time() - t0}}
    with output_folder(out, "--out", known=FILES) as stage:
        write_text(stage / "demonstrations.csv",
                   _csv(rows, ("participant", "cond", "rf", "model", "loglik", "n_actions")))
        write_text(stage / "judgments.csv", _csv(jrows, ("teacher_id", "rf", "color", "model", "p_safe")))
        summary["timing_s"]["total"] = time.time() - t0
        write_json(stage / "summary.json", summary)
        write_text(stage / "report.md", report_md(summary))
        save_figure(summary, rows, jrows, data.judgments, stage / "showing.png")
    return summary
