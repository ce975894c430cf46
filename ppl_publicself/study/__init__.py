"""The paper's human study (section 5): the browser experiment, its lab server and database, and
the analysis of judgments against the models.

Participants watch episodes from the observer's view frame by frame and, at every frame, move a
0 to 100 slider: "How likely is it that the robot wants an apple?" (figure 6).

* :func:`build_site` (``publicself experiment build``): the stimuli and the page, a static folder
  (:mod:`~ppl_publicself.study.stimuli`, which documents how frames align with posterior rows);
* :class:`LabServer` (``publicself experiment serve``): serves the folder on 127.0.0.1 and stores
  every trial in SQLite as it arrives (:mod:`~ppl_publicself.study.server`);
* :class:`TrialStore`, :func:`export_csv` (``publicself experiment export``): the database and its
  tidy CSV ``participant, episode, step, p_apple, rt_ms, order, ...``
  (:mod:`~ppl_publicself.study.store`);
* :func:`compare_judgments` (``publicself compare judgments.csv --out comparison/``): judgments
  against every model variant (:mod:`~ppl_publicself.study.compare`; re-exported under this name
  so that ``ppl_publicself.study.compare`` stays the module);
* :func:`synthetic_judgments`: judgments drawn from a known model variant, labelled
  ``source = synthetic`` everywhere (:mod:`~ppl_publicself.study.synthetic`).

::

    from ppl_publicself import study
    study.build_site("site")
    with study.LabServer("site", "study.sqlite", port=0).start() as lab:
        print(lab.url)      # participants open this
        ...
    study.export_csv("study.sqlite", "judgments.csv")
    study.compare_judgments("judgments.csv", "comparison")
"""

from .compare import COMPARISON_FILES, VARIANTS, Settings, Variant, read_judgments
from .compare import compare as compare_judgments
from .server import LabServer
from .stimuli import (ALIGNMENT, QUESTION, build_site, episode_order, load_manifest, practice_episode,
                      stimulus_id, stimulus_key)
from .store import CSV_COLUMNS, TrialError, TrialStore, export_csv, validate_trials
from .synthetic import judgments_from_curves, synthetic_judgments, write_judgments

__all__ = ["build_site", "load_manifest", "practice_episode", "episode_order", "stimulus_id", "stimulus_key",
           "LabServer", "TrialStore",
           "TrialError", "validate_trials", "export_csv", "CSV_COLUMNS", "ALIGNMENT", "QUESTION",
           "compare_judgments", "read_judgments", "Variant", "Settings", "VARIANTS", "COMPARISON_FILES",
           "synthetic_judgments", "judgments_from_curves", "write_judgments"]
