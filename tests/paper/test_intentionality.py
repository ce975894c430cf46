"""The figures of :mod:`ppl_publicself.paper.intentionality` on the misleading episodes."""

import numpy as np

from ppl_publicself.paper.episodes import shipped_episode
from ppl_publicself.paper.intentionality import LATENTS, hesitant_steps, misleading_figures


def test_hesitant_steps_mark_idling_and_turning_back():
    ep = shipped_episode("misleading_pi_p")
    h = hesitant_steps(ep)
    a = np.asarray(ep.actions)
    turns = [t for t in range(len(a)) if a[t] in (2, 3)]
    for t in range(len(a)):
        prev = [u for u in turns if u < t]
        want = a[t] == 4 or (a[t] in (2, 3) and bool(prev) and a[prev[-1]] != a[t])
        assert h[t] == want, t


def test_intentionality_latents_keep_the_observer_further_from_certainty_on_the_misleading_episodes():
    """With the rationality grid and epsilon, the largest |logit P(apple)| over the seen steps is
    smaller than the paper's model gives on both misleading episodes, for BToM and PublicSelf;
    the paper's model reports every action goal-directed, epsilon does not."""
    rows = misleading_figures()
    assert len(rows) == 2 * 2 * len(LATENTS)
    by = {(r["episode"], r["perspective"], r["setting"]): r for r in rows}
    for ep in ("misleading_pi_a", "misleading_pi_p"):
        for persp in ("btom", "publicself"):
            paper, both = by[ep, persp, "paper"], by[ep, persp, "grid + epsilon 0.1"]
            assert both["max_abs_logit"] < paper["max_abs_logit"]
            assert paper["min_goal_directed"] == 1.0 and by[ep, persp, "epsilon 0.1"]["min_goal_directed"] < 0.9
            assert by[ep, persp, "paper"]["rationality_mean_end"] == 1.0
