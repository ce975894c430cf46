"""``publicself compare``: people's judgments against every model variant (the paper's section 5).

::

    publicself compare judgments.csv --out comparison/
    publicself compare judgments.csv --out comparison/ --fit                 # rationality by grid, held out
    publicself compare judgments.csv --out comparison/ --episodes mine.json  # an episode of your own

**Input.** A judgments CSV with (at least) the columns ``participant, episode, step, p_apple``:
``episode`` names an episode (the six shipped ones, ``simple_pi_a`` ..., or one given with
``--episodes``), ``step`` is ``t``, the row of the model's posterior
(:func:`ppl_publicself.inference.infer`: row ``t`` is after action ``t``, ``0 .. T - 1``), and
``p_apple`` in ``[0, 1]`` is the participant's P(the actor wants an apple) there. Other columns
(``rt_ms``, ``order``, ...) are kept and ignored. A column ``source`` labels where rows came from;
rows labelled ``synthetic`` (:mod:`ppl_publicself.study.synthetic`) are reported as synthetic
everywhere, and nothing is called human data unless the file says it came from the experiment
(``source = experiment``). Every value is checked; a bad one is an
:class:`~ppl_publicself.errors.InputError` naming the file, the line, the column, the value and
the fix.

**Model variants** (:data:`VARIANTS`): PublicSelf and BToM in both belief modes, and PrivateSelf
in both (its two modes differ: the actor's own perception is uncertain in the probabilistic one).
Deterministic beliefs are computed exactly (:class:`~ppl_publicself.inference.Enumeration`);
probabilistic ones by SIS with ``particles`` particles (seeded), whose Monte Carlo standard error
is carried into the tables (the largest s.e. of every variant) and the curves (bands of +/- 3
s.e.). That s.e. can understate the error where SIS loses every hypothesis that explains a later
step (see :data:`COMPARE_PARTICLES`), so every probabilistic posterior is also run with a second
seed (``seed + 1``, :meth:`PosteriorCache.seed_check`), and a note names each episode and the steps where the two
differ by more than 3 combined s.e. + 0.01 (the package's one rule, :func:`ppl_publicself.inference.pooling.pool_answers`). Posteriors are computed once per (variant, settings, episode) in a run
(:class:`PosteriorCache`). With the observer's assumed cone equal to the true one, deterministic
PublicSelf and deterministic BToM give the same curve by construction (an identity): they tie,
and the ranking says so.

**Exclusion rule** (the paper excluded two participants who read the actor's intention from its
spawn point, against instruction (iv)); on by default, ``exclude=False`` / ``--no-exclude`` turns
it off. The *pre-action steps* of an episode are the steps ``t`` before the first step at which
the observer sees an action (``action_observed`` of the observer's model, BToM): there nothing
about the intention has been seen, and the ideal answer is 0.5. A participant whose mean
``|p_apple - 0.5|`` over all their pre-action answers exceeds ``exclude_threshold`` (default
:data:`EXCLUDE_THRESHOLD` = 0.2: an answer of 0.7 or 0.3 at every such step) is excluded from
every figure and table; one with no pre-action answers cannot be judged and is kept. The report
lists every participant with their deviation and the verdict. On the shipped episodes only the
misleading ones have pre-action steps (steps 0-5 of ``misleading_pi_a`` and 0-3 of
``misleading_pi_p``); the observer sees the first action of the others. A participant drawn from
PrivateSelf (which knows its own intention from the first step) is excluded by this rule, as it
should be: it answers before it has seen anything.

**Outputs** (``out``, written aside and swapped in whole): ``summary.json`` (a list of rows
``{"model", "belief", "type", "episode", "r", "ci_low", "ci_high", "n", ...}``: Pearson r over
participant-steps per episode type (``episode`` null), per episode, and pooled (``type``
``"all"``), with percentile bootstrap intervals over participants), ``ranking.csv``,
``aligned.csv`` (every judgment beside every variant's P(apple)), ``exclusions.csv``,
``participants.csv`` (r and mean squared difference of each participant against each variant),
``reliability.json`` (split-half reliability of the people, Spearman-Brown corrected: the noise
ceiling of a model's correlation with the people's mean curve), ``fit.json`` (with ``fit``),
figures (``figures/scatter.png`` as the paper's figure 8, ``figures/steps_<episode>.png`` as its
figures 7, 9 and 10, ``figures/ranking.png``) and ``report.md`` / ``report.html``.

**Bootstrap.** ``bootstrap`` resamples of the participants (with replacement; seed ``seed``), the
same resamples for every variant and group; r is recomputed on each resample's participant-steps
and the interval is its 2.5 and 97.5 percentiles. Groups where r is undefined (a constant model
curve, as deterministic PublicSelf's is on the blind episodes: even odds throughout) have
``r = null``.

**Fitting** (``fit=True`` / ``--fit``). Settings are chosen on a grid (default
:data:`DEFAULT_GRID`: rationality 0.25, 0.5, 1, 2, 4; ``p_detect``, ``q_away`` and
``prior_apple`` may be added) by leave-one-episode-out cross-validation: for each episode, the
grid point with the best score (``fit_score="mse"``, the mean squared difference between
people and model over participant-steps, default; or ``"r"``, the pooled Pearson r) on the
*other* episodes predicts the held-out one. The fitted rows of the summary and the fitted ranking
report only these held-out predictions. ``p_detect`` and ``q_away`` do not enter deterministic
beliefs and are ignored there.

**Modules.** :mod:`.variants` (:class:`Variant`, :class:`Settings`), :mod:`.episodes` (the episodes
judged), :mod:`.cache` (:class:`PosteriorCache`), :mod:`.reading` (:func:`read_judgments`),
:mod:`.statistics` (r, its bootstrap, split-half reliability), :mod:`.exclusion` (the exclusion
rule), :mod:`.tables` (summary rows, ranking), :mod:`.fit` (the held-out fit), :mod:`.run`
(:func:`compare`), :mod:`.report` (the folder's files and ``report.md``) and :mod:`.figures`.
Every name is importable from this package.
"""

from .cache import COMPARE_PARTICLES, PosteriorCache, predictions
from .episodes import default_episodes, episode_type, load_episodes
from .exclusion import EXCLUDE_THRESHOLD, apply_exclusions, exclusions, pre_action_steps
from .fit import DEFAULT_GRID, FIT_PARAMS, fit_loeo, grid_points, parse_grid
from .reading import REQUIRED_COLUMNS, data_label, read_judgments
from .run import COMPARISON_FILES, compare, compare_into
from .statistics import bootstrap_counts, bootstrap_r, participant_sums, pearson, r_of_sums, split_half
from .tables import IDENTICAL
from .variants import VARIANTS, Settings, Variant, parse_variant

#: the earlier private names, kept importable (now public under the names above)
_participant_sums, _r_of_sums = participant_sums, r_of_sums

__all__ = ["compare", "compare_into", "read_judgments", "data_label", "Variant", "Settings", "VARIANTS", "parse_variant",
           "PosteriorCache", "predictions", "default_episodes", "load_episodes", "episode_type", "parse_grid",
           "grid_points", "fit_loeo", "pearson", "bootstrap_counts", "bootstrap_r", "participant_sums", "r_of_sums",
           "split_half", "pre_action_steps", "exclusions", "apply_exclusions", "COMPARISON_FILES", "EXCLUDE_THRESHOLD",
           "DEFAULT_GRID", "REQUIRED_COLUMNS", "FIT_PARAMS", "COMPARE_PARTICLES", "IDENTICAL"]
